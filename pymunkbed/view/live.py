"""A scene run live for :mod:`pymunkbed.view`: one thread steps it through
:class:`~pymunkbed.simulation.Simulation`, takes the page's controls between chunks
of steps, watches the scenario file, and publishes a frame at the display rate
(never every step).

The controls (:meth:`LiveRun.command`):

- ``velocity`` (m/s), ``fluid``, ``engine``: the scene is prepared again with the
  new value, as ``pymunkbed run`` would prepare it (the stability check included),
  and goes on from the particles' positions and velocities (spins, where the scene
  has friction, and contact histories start again); bed time goes on too;
- ``pause``, ``resume``, ``step`` (one ``[run] sample_interval`` of bed time), ``reset``
  (the scene from its start, t = 0);
- ``speed``: at most that much bed time per wall second (0: as fast as it runs).

A saved scenario file is read again (within :data:`WATCH_EVERY` s) and the scene
restarts from t = 0, with the page's fluid, velocity and engine except where the
file itself changed them. A file or a value that ``load_scenario`` or the stability
check refuses becomes the frame's one-line ``error``, and the last good scene runs on.
"""

from __future__ import annotations

import base64
import dataclasses
import math
import queue
import threading
import time
import warnings
from pathlib import Path

import numpy as np

from .. import engines, metrics
from ..preparation import prepare
from ..scenario import NO_FLUID, Scenario, ScenarioWarning, load_scenario

#: Seconds between looks at the scenario file's size and modification time.
WATCH_EVERY = 0.2
#: Wall seconds of stepping per chunk, between which the controls are taken.
CHUNK_WALL = 0.02


def _b64(a: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(a).tobytes()).decode("ascii")


def _one_line(err: BaseException) -> str:
    """An error as the page shows it: its first line (a refusal is one line, naming the key)."""
    return str(err).splitlines()[0] if str(err) else type(err).__name__


def velocity_range(scenario: Scenario) -> tuple[float, float]:
    """The slider's range (m/s): the scenario's sweep velocities, widened to hold
    its default velocity; a scenario with one velocity gets 0 to twice it (1 m/s at least)."""
    vs = list(scenario.velocities) + [scenario.default_velocity]
    lo, hi = min(vs), max(vs)
    if hi - lo <= 0:
        lo, hi = min(0.0, lo), max(2 * abs(hi), 1.0)
    return float(lo), float(hi)


class LiveRun:
    """The live scene of ``path`` (a scenario file, a bundled name, or None for the
    embedded default) with ``overrides`` (``--set``). ``fluid``, ``velocity`` and
    ``engine`` start the controls (default: the scenario's). Raises
    :class:`~pymunkbed.errors.ScenarioError` if the first scene cannot be prepared;
    afterwards nothing raises: errors become the frame's ``error``."""

    def __init__(self, path=None, *, fluid=None, velocity=None, engine=None, overrides=(), fps: float = 25.0):
        self.overrides, self.fps = tuple(overrides), float(fps)
        self.path = path
        self.scenario, read = self._load()
        self.path = Path(self.scenario.source)
        self.controls = {"fluid": fluid, "velocity": velocity, "engine": engine}
        self.paused, self.speed_cap = False, 0.0
        self.error: str | None = None
        self.warnings: list[str] = []
        self.frame: dict | None = None
        self.scene_info: dict | None = None
        self.seq = 0
        self._dirty = False  # a control taken since the last frame
        self.changed = threading.Condition()
        self._commands: queue.Queue = queue.Queue()
        self._stop = threading.Event()
        self._stamp = self._file_stamp()
        self._scene_id = 0
        self._start(self.scenario, keep=False)  # the first scene's errors are the caller's
        self.warnings[:0] = read
        self._thread = threading.Thread(target=self._loop, name="pymunkbed-view", daemon=True)

    # --- the controls, from any thread ---------------------------------------------
    def command(self, action: str, value=None) -> None:
        """Queue one control (see the module notes); taken between chunks of steps."""
        if action not in {"velocity", "fluid", "engine", "pause", "resume", "step", "reset", "speed"}:
            raise ValueError(f"unknown action {action!r}")
        if action in {"velocity", "speed"}:
            value = float(value)
            if not math.isfinite(value):
                raise ValueError(f"{action}: must be a finite number, got {value!r}")
        self._commands.put((action, value))

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        with self.changed:
            self.changed.notify_all()
        if self._thread.is_alive():
            self._thread.join(timeout=5)

    @property
    def stopping(self) -> bool:
        return self._stop.is_set()

    # --- building a scene -------------------------------------------------------
    def _load(self) -> tuple[Scenario, list[str]]:
        """The scenario file read again, with the values outside their physical range
        (each a :class:`ScenarioWarning`) as lines."""
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ScenarioWarning)
            scenario = load_scenario(self.path, self.overrides)
        return scenario, [str(w.message) for w in caught if issubclass(w.category, ScenarioWarning)]

    def _prepare(self, scenario: Scenario):
        c, caught = self.controls, []
        fluid = c["fluid"]
        if fluid is not None and fluid != NO_FLUID and fluid not in scenario.fluids:
            fluid = None  # the edited file has no such fluid: its default
        prep = prepare(scenario, fluid, c["velocity"], engine=c["engine"], on_warning=caught.append)
        return prep, caught

    def _start(self, scenario: Scenario, keep: bool) -> None:
        """Prepare ``scenario`` with the controls and build its simulation; ``keep``:
        go on from the particles' present positions and velocities (same count)."""
        prep, caught = self._prepare(scenario)
        if keep:
            pos, vel = self.sim.positions(), self.sim.velocities()
            if len(pos) == len(prep.scene.radius) and np.isfinite(pos).all() and not self.sim.reason:
                prep.scene = dataclasses.replace(prep.scene, positions=pos.copy(), velocities=vel.copy())
                # dataclasses.replace builds the scene anew; its drag is the new velocity's
            else:
                keep = False
        self._publish_status("building the engine (numba compiles it on first use)")
        sim = prep.simulation()
        self.t0 = self.sim.t + self.t0 if keep else 0.0
        self.scenario, self.prep, self.sim = scenario, prep, sim
        self.warnings = caught
        s = prep.scene
        self.controls = {
            "fluid": s.fluid.name if s.fluid else NO_FLUID,
            "velocity": s.fluid_velocity,
            "engine": prep.choice.name,
        }
        if not keep:
            self._scene_id += 1
            self.scene_info = {
                "id": self._scene_id,
                "n": int(len(s.radius)),
                "width": s.width,
                "height": s.height,
                "radius": _b64(s.radius.astype(np.float32)),
                "species": _b64(np.zeros(len(s.radius), np.uint8) if s.species is None else s.species.astype(np.uint8)),
                "names": list(s.species_names),
                "source": str(self.path),
            }
        self._rate = self._rate if keep else 0.0  # the same bed, going on: its last speed until measured anew
        self._window = (time.perf_counter(), self.sim.t)
        self._publish()

    # --- the stepping thread ------------------------------------------------------
    def _loop(self) -> None:
        per_step, last_frame, next_look = 1e-4, 0.0, 0.0
        while not self._stop.is_set():
            running, once = self._take_commands()
            now = time.perf_counter()
            if now >= next_look:
                next_look = now + WATCH_EVERY
                self._watch()
            if not running and not once:
                if now - last_frame > 0.5 or self._dirty:
                    self._publish()  # paused: the page still sees errors and controls
                    last_frame, self._dirty = now, False
                continue
            steps = once or max(1, int(CHUNK_WALL / per_step))
            if self.speed_cap > 0 and not once:  # at most speed_cap bed seconds per wall second
                t_wall, t_bed = self._window
                ahead = (self.sim.t - t_bed) / self.speed_cap - (time.perf_counter() - t_wall)
                if ahead > 0:
                    time.sleep(min(ahead, CHUNK_WALL))
                    continue
                steps = max(1, min(steps, int(self.speed_cap * CHUNK_WALL / self.prep.dt)))
            t = time.perf_counter()
            try:
                self.sim.run(steps)
            except Exception as err:  # an engine's own failure: kept, shown, paused
                self.sim.reason = f"{type(err).__name__}: {err}"
            per_step = 0.7 * per_step + 0.3 * max(1e-8, (time.perf_counter() - t) / steps)
            if self.sim.reason or once:
                self.paused = True
            now = time.perf_counter()
            if now - last_frame >= 1.0 / self.fps or self.paused or self._dirty:
                self._publish()
                last_frame, self._dirty = now, False

    def _take_commands(self) -> tuple[bool, int]:
        """Apply the queued controls; returns (whether it runs on, a number of steps
        to take once, for ``step``: 0 for none)."""
        once = 0
        while True:
            try:
                if self.paused and not once:  # paused: wait a little for a control
                    action, value = self._commands.get(timeout=0.05)
                else:
                    action, value = self._commands.get_nowait()
            except queue.Empty:
                break
            once = self._apply(action, value) or once
            self._dirty = True  # the page sees the control taken at once
        return not self.paused, once

    def _apply(self, action, value):
        if action == "pause":
            self.paused = True
        elif action == "resume":
            if not self.sim.reason:
                self.paused = False
        elif action == "speed":
            self.speed_cap = max(0.0, value)
            self._window = (time.perf_counter(), self.sim.t)
        elif action == "step":
            self.paused = True
            return 0 if self.sim.reason else max(1, round(self.scenario.sample_interval / self.prep.dt))
        elif action == "reset":
            self._rebuild(self.scenario, keep=False)
            self.paused = False
        else:  # velocity, fluid, engine: prepared again, from where the particles are
            self._rebuild(self.scenario, keep=True, **{action: value})
        return 0

    def _rebuild(self, scenario: Scenario, keep: bool, **controls) -> bool:
        """:meth:`_start` with ``controls`` changed; where it fails (a refusal, or any
        error), the controls stay as they were and the old scene runs on."""
        before = dict(self.controls)
        self.controls.update(controls)
        try:
            self._start(scenario, keep)
        except Exception as err:
            self.controls, self.error = before, _one_line(err)
            self._publish()
            return False
        self.error = None
        return True

    def _file_stamp(self):
        try:
            st = self.path.stat()
        except OSError:
            return None
        return (st.st_mtime_ns, st.st_size)

    def _watch(self) -> None:
        stamp = self._file_stamp()
        if stamp == self._stamp or stamp is None:
            return
        self._stamp = stamp
        try:
            scenario, read = self._load()
        except Exception as err:
            self.error = _one_line(err)
            self._publish()
            return
        # A value the file itself changed wins over the page's control of it (None: the file's).
        old = self.scenario
        changed = {
            key: None
            for key, now, before in (
                ("velocity", scenario.default_velocity, old.default_velocity),
                ("fluid", scenario.default_fluid, old.default_fluid),
                ("engine", scenario.engine, old.engine),
            )
            if now != before
        }
        if self._rebuild(scenario, keep=False, **changed):
            self.warnings[:0] = read
            self.paused = False

    # --- frames ---------------------------------------------------------------------
    def _publish_status(self, status: str) -> None:
        if self.frame is not None:
            self._send(dict(self.frame, status=status))

    def _publish(self) -> None:
        sim, s = self.sim, self.prep.scene
        pos, vel = sim.positions(), sim.velocities()
        now = time.perf_counter()
        t_wall, t_bed = self._window
        if now - t_wall >= 0.5:  # bed seconds per wall second, over the last half second or more
            self._rate = (sim.t - t_bed) / (now - t_wall)
            self._window = (now, sim.t)
        finite = np.isfinite(pos).all(axis=1)
        lo, hi = velocity_range(self.scenario)
        frame = {
            "scene": self._scene_id,
            "t": self.t0 + sim.t,
            "pos": _b64(np.nan_to_num(pos).astype(np.float32)),
            "speed": _b64(np.nan_to_num(np.hypot(vel[:, 0], vel[:, 1])).astype(np.float32)),
            "mean_height": metrics.mean_height(pos[finite]) if finite.any() else None,
            "max_height": metrics.max_height(pos[finite]) if finite.any() else None,
            "pressure_drop": metrics.pressure_drop(sim.drag, vel, s.width, s.thickness, pos),
            "rate": self._rate,
            "paused": self.paused,
            "stopped": sim.reason,
            "error": self.error,
            "warnings": self.warnings,
            "status": None,
            "grid": self._voidage(pos, vel),
            "controls": dict(
                self.controls,
                v_min=lo,
                v_max=hi,
                fluids=[*self.scenario.fluids, NO_FLUID],
                engines=list(engines.available()),
                speed=self.speed_cap,
                dt=self.prep.dt,
            ),
        }
        self._send(frame)

    def _voidage(self, pos, vel):
        """The fluid model's voidage on its grid (rows from the floor up), 0–255, or None."""
        try:
            got = self.prep.scene.fluid_model.grid_fields(self.prep.scene, pos, vel, self.sim)
        except Exception:  # a state the grid cannot hold (a particle out of the box): no field drawn
            return None
        if not got or "voidage" not in got[1]:
            return None
        eps = np.clip(np.nan_to_num(np.asarray(got[1]["voidage"], dtype=float), nan=1.0), 0.0, 1.0)
        return {"ny": int(eps.shape[0]), "nx": int(eps.shape[1]), "data": _b64((eps * 255).round().astype(np.uint8))}

    def _send(self, frame: dict) -> None:
        with self.changed:
            self.frame = frame
            self.seq += 1
            self.changed.notify_all()
