// pymunkbed view: draws the frames the server sends (Server-Sent Events) on a
// plain canvas, and posts the controls back. No build step, no library.
"use strict";

const $ = (id) => document.getElementById(id);
const bed = $("bed"), plot = $("plot");
const PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f"];
const HISTORY = 1200; // points kept in the live plot
let scene = null, last = null, history = [];

function floats(b64) {
  const bytes = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
  return new Float32Array(bytes.buffer);
}
function bytes(b64) {
  return Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
}
function fmt(x, digits = 4) {
  return x === null || x === undefined ? "–" : Number(x).toPrecision(digits);
}

function control(action, value) {
  return fetch("/control", {
    method: "POST",
    headers: { "Content-Type": "application/json" },
    body: JSON.stringify({ action, value }),
  });
}

function onScene(info) {
  scene = info;
  scene.r = floats(info.radius);
  scene.kind = bytes(info.species);
  history = [];
  // The canvas keeps the box's aspect ratio, 600 px tall.
  const h = 600, w = Math.max(120, Math.min(900, Math.round((h * info.width) / info.height)));
  bed.width = w;
  bed.height = h;
  $("source").textContent = info.source;
  $("count").textContent = info.n;
  fetch("/scenario").then((r) => r.text()).then((t) => ($("scenario").textContent = t));
}

function speedColour(v, vmax) {
  const f = Math.max(0, Math.min(1, v / (vmax || 1)));
  // dark blue (still) through teal to yellow (fastest)
  const r = Math.round(40 + 215 * f * f), g = Math.round(40 + 180 * f), b = Math.round(120 + 60 * (1 - f));
  return `rgb(${r},${g},${b})`;
}

function drawVoidage(ctx, grid) {
  const { nx, ny } = grid, eps = bytes(grid.data);
  const img = new ImageData(nx, ny);
  for (let j = 0; j < ny; j++) {
    for (let i = 0; i < nx; i++) {
      const e = eps[j * nx + i] / 255, k = ((ny - 1 - j) * nx + i) * 4; // row 0 is the floor
      const solid = Math.min(1, (1 - e) / 0.6); // a packed bed's voidage is about 0.4
      img.data[k] = Math.round(255 - 190 * solid);
      img.data[k + 1] = Math.round(255 - 120 * solid);
      img.data[k + 2] = 255;
      img.data[k + 3] = 255;
    }
  }
  const off = new OffscreenCanvas(nx, ny);
  off.getContext("2d").putImageData(img, 0, 0);
  ctx.imageSmoothingEnabled = true;
  ctx.drawImage(off, 0, 0, bed.width, bed.height);
}

function drawBed(frame) {
  const ctx = bed.getContext("2d");
  const sx = bed.width / scene.width, sy = bed.height / scene.height;
  ctx.fillStyle = "#f7f7f7";
  ctx.fillRect(0, 0, bed.width, bed.height);
  if (frame.grid) drawVoidage(ctx, frame.grid);
  const pos = floats(frame.pos), speed = floats(frame.speed);
  const bySpeed = $("colour").value === "speed";
  let vmax = 0;
  if (bySpeed) for (const v of speed) vmax = Math.max(vmax, v);
  let drawn = 0;
  for (let i = 0; i < scene.n; i++) {
    const x = pos[2 * i] * sx, y = bed.height - pos[2 * i + 1] * sy, r = Math.max(0.7, scene.r[i] * sx);
    ctx.beginPath();
    ctx.arc(x, y, r, 0, 2 * Math.PI);
    ctx.fillStyle = bySpeed ? speedColour(speed[i], vmax) : PALETTE[scene.kind[i] % PALETTE.length];
    ctx.fill();
    drawn++;
  }
  ctx.strokeStyle = "#333"; // the walls
  ctx.lineWidth = 2;
  ctx.strokeRect(1, 1, bed.width - 2, bed.height - 2);
  bed.dataset.drawn = drawn;
  bed.dataset.t = frame.t;
}

function drawPlot() {
  const ctx = plot.getContext("2d"), w = plot.width, h = plot.height, pad = 36;
  ctx.clearRect(0, 0, w, h);
  ctx.font = "11px system-ui";
  if (history.length < 2) return;
  const t0 = history[0][0], t1 = history[history.length - 1][0] || t0 + 1;
  const series = [
    { i: 1, colour: "#1f77b4", label: "mean height (m)", left: true },
    { i: 2, colour: "#d62728", label: "ΔP (Pa)", left: false },
  ];
  for (const s of series) {
    let lo = Infinity, hi = -Infinity;
    for (const p of history) if (p[s.i] !== null) { lo = Math.min(lo, p[s.i]); hi = Math.max(hi, p[s.i]); }
    if (!isFinite(lo)) continue;
    if (hi - lo < 1e-12) { hi += 0.5 * Math.abs(hi) + 1e-9; lo -= 0.5 * Math.abs(lo) + 1e-9; }
    ctx.strokeStyle = s.colour;
    ctx.beginPath();
    history.forEach((p, k) => {
      const x = pad + ((p[0] - t0) / (t1 - t0 || 1)) * (w - 2 * pad);
      const y = h - 18 - ((p[s.i] - lo) / (hi - lo)) * (h - 34);
      k ? ctx.lineTo(x, y) : ctx.moveTo(x, y);
    });
    ctx.stroke();
    ctx.fillStyle = s.colour;
    ctx.textAlign = s.left ? "left" : "right";
    ctx.fillText(`${s.label}: ${fmt(lo, 3)} – ${fmt(hi, 3)}`, s.left ? 2 : w - 2, 11);
  }
  ctx.fillStyle = "#444";
  ctx.textAlign = "center";
  ctx.fillText(`t = ${fmt(t0, 3)} – ${fmt(t1, 3)} s`, w / 2, h - 3);
}

function fillSelect(sel, values, current) {
  if (sel.dataset.values !== values.join("|")) {
    sel.innerHTML = "";
    for (const v of values) sel.add(new Option(v, v));
    sel.dataset.values = values.join("|");
  }
  if (document.activeElement !== sel) sel.value = current;
}

function onFrame(frame) {
  if (!scene || frame.scene !== scene.id) return; // a frame of a scene not yet announced
  last = frame;
  if (history.length && frame.t < history[history.length - 1][0]) history = [];
  history.push([frame.t, frame.mean_height, frame.pressure_drop]);
  if (history.length > HISTORY) history.splice(0, history.length - HISTORY);
  drawBed(frame);
  drawPlot();
  const c = frame.controls, slider = $("velocity");
  fillSelect($("fluid"), c.fluids, c.fluid);
  fillSelect($("engine"), c.engines, c.engine);
  slider.min = c.v_min;
  slider.max = c.v_max;
  slider.step = (c.v_max - c.v_min) / 200;
  if (document.activeElement !== slider) slider.value = c.velocity;
  $("velocity-value").textContent = fmt(slider.value, 4);
  $("t").textContent = frame.t.toFixed(3);
  $("rate").textContent = frame.rate ? `${fmt(frame.rate, 3)} s/s` : "–";
  $("mean-height").textContent = fmt(frame.mean_height, 5);
  $("pressure-drop").textContent = fmt(frame.pressure_drop, 4);
  $("pause").textContent = frame.paused ? "run" : "pause";
  $("status").textContent = frame.status || (frame.stopped ? `stopped: ${frame.stopped}` : frame.paused ? "paused" : "");
  const err = $("error");
  err.hidden = !frame.error;
  err.textContent = frame.error || "";
  const warn = $("warnings");
  warn.hidden = !frame.warnings.length;
  warn.textContent = frame.warnings.map((w) => `warning: ${w}`).join("\n");
}

$("velocity").addEventListener("input", (e) => ($("velocity-value").textContent = fmt(e.target.value, 4)));
$("velocity").addEventListener("change", (e) => control("velocity", Number(e.target.value)));
$("fluid").addEventListener("change", (e) => control("fluid", e.target.value));
$("engine").addEventListener("change", (e) => control("engine", e.target.value));
$("speed").addEventListener("change", (e) => control("speed", Number(e.target.value)));
$("pause").addEventListener("click", () => control(last && last.paused ? "resume" : "pause"));
$("step").addEventListener("click", () => control("step"));
$("reset").addEventListener("click", () => control("reset"));
$("colour").addEventListener("change", () => last && drawBed(last));

const events = new EventSource("/events");
events.addEventListener("scene", (e) => onScene(JSON.parse(e.data)));
events.addEventListener("frame", (e) => onFrame(JSON.parse(e.data)));
events.onerror = () => ($("status").textContent = "no connection to the server (stopped?)");
events.onopen = () => ($("status").textContent = "");
