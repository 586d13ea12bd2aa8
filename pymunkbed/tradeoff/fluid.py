"""The fluid model as a fidelity axis: the imposed flow against the coupled fluid
(``[flow] coupling = "darcy"``), its coupling interval n and its cell size Δ.

:func:`fluid_tradeoff` is what ``pymunkbed tradeoff --fluid-model`` calls::

    from pymunkbed.tradeoff.fluid import fluid_tradeoff
    result = fluid_tradeoff(quick=True, out="runs/fluid_tradeoff")
    result["rows"][0]   # one setting: its CPU time and its bed statistics
    result["verdict"]   # when the coupled model is worth its cost

The bed is the bubbling scenario made small (1200 discs in a 0.045 × 0.3 m box),
with gas at 2 × the Wen–Yu u_mf, on spring-dashpot with one thread. The settings:

- ``imposed``: ``flow.coupling = "none"``, the bed law with one superficial velocity;
- ``cell 3d``, ``cell 4d`` (the default), ``cell 6d``: the coupled fluid at its
  default interval (n·dt ≤ τ_p/20, :meth:`~pymunkbed.fluid_grid.DarcyFluid.default_every`);
- ``every ×f``: 4 d at f times the default interval;
- ``picard 3``: 4 d, the default interval, 3 Picard solves per coupling;
- ``reference``: the finest, 3 d at a quarter of the default interval with 3 solves
  per coupling. It runs first, so that every later row's deviation is known as it is
  written.

Per setting: the process CPU time of the run (s; the machine is shared, and CPU
time is what this project reports), and over the run's second half the mean and
standard deviation of ``mean_height`` (m) and ``pressure_drop`` (Pa, the fluid force
over w·t: a column both models write), with the means of ``bubble_fraction`` and
``bed_surface`` (m) for coupled runs. Each statistic's relative deviation from the
reference's, and the cost relative to the imposed-flow run. ``noise`` is the
reference's own scatter: how far each statistic moves between the two halves of its
averaging window. Deviations below it are not resolved by runs this short.

Settings that :func:`pymunkbed.stability.check` refuses are run anyway (its bound on
the speed is a worst case from the initial state); their rows say so in ``refusal``.
"""

from __future__ import annotations

import csv
import io
import math
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from .. import engines
from ..drag import wen_yu_u_mf
from ..results import jsonable, write_atomic, write_json
from ..runner import prepare, run
from ..scenario import Scenario, ScenarioWarning, load_scenario

#: The bed statistics, each over the run's second half: (row key, timeseries column, "mean" or "std").
STATS = (
    ("mean_height_mean", "mean_height", "mean"),
    ("mean_height_std", "mean_height", "std"),
    ("pressure_drop_mean", "pressure_drop", "mean"),
    ("pressure_drop_std", "pressure_drop", "std"),
    ("bubble_fraction_mean", "bubble_fraction", "mean"),
    ("bed_surface_mean", "bed_surface", "mean"),
)
#: The statistics only the coupled fluid writes.
COUPLED_ONLY = ("bubble_fraction_mean", "bed_surface_mean")
#: A coupled setting "agrees" with the reference when these move less than :data:`AGREE`
#: (or than the reference's own scatter between its window's halves, where larger).
VERDICT_STATS = ("mean_height_mean", "mean_height_std", "pressure_drop_mean")
AGREE = 0.10
COLUMNS = (
    "label",
    "model",
    "cell_diameters",
    "cell_m",
    "every_steps",
    "every_s",
    "iterations",
    "reference",
    "cpu_s",
    "wall_s",
    "cost",
    "coupling_s",
    "couplings",
    "solves",
    "status",
    "refusal",
    *(k for k, _, _ in STATS),
    *(f"dev_{k}" for k, _, _ in STATS),
)


@dataclass(frozen=True)
class Plan:
    """What :func:`fluid_tradeoff` runs. ``t_end`` in s; ``cells`` the cell sizes (in
    particle diameters) run at the default interval; ``every`` the interval factors
    (× the default) run at ``base_cell`` d; ``picard`` the solves per coupling of the
    Picard row (0: no such row); ``reference`` (cell in d, interval factor, solves per
    coupling); ``overrides`` the ``section.key=value`` that make the bed;
    ``gas_factor`` the inlet velocity over the Wen–Yu u_mf."""

    t_end: float
    cells: tuple[float, ...] = (3.0, 4.0, 6.0)
    every: tuple[float, ...] = (0.25, 4.0, 16.0)
    picard: int = 3
    reference: tuple[float, float, int] = (3.0, 0.25, 3)
    base_cell: float = 4.0
    overrides: tuple[str, ...] = (
        "particles.count=1200",
        "box.width=0.045",
        "box.height=0.3",
        "run.sample_interval=0.02",
    )
    gas_factor: float = 2.0


FULL = Plan(t_end=3.0)  # the second half, 1.5-3 s: past the start-up slug (it dies out by about 2 s)
QUICK = Plan(t_end=0.6, cells=(4.0, 6.0), every=(4.0,), picard=0)


@dataclass(frozen=True)
class FluidSetting:
    """One point: ``cell`` in d (None: the imposed flow, which reads none of the
    fields), ``every`` the coupling interval as a factor of the default (1: the run's
    own default), ``iterations`` the solves per coupling."""

    label: str
    cell: float | None = None
    every: float = 1.0
    iterations: int = 1
    reference: bool = False

    @property
    def coupled(self) -> bool:
        return self.cell is not None


def settings(plan: Plan) -> list[FluidSetting]:
    """The reference first, then the imposed flow, then the coupled settings."""
    b = plan.base_cell
    out = [FluidSetting("reference", *plan.reference, reference=True), FluidSetting("imposed")]
    out += [FluidSetting(f"cell {c:g}d", c) for c in plan.cells]
    out += [FluidSetting(f"cell {b:g}d every x{f:g}", b, f) for f in plan.every]
    if plan.picard > 1:
        out.append(FluidSetting(f"cell {b:g}d picard {plan.picard}", b, 1.0, plan.picard))
    return out


def bed(scenario: Scenario | str | Path | None, plan: Plan) -> Scenario:
    """The small bubbling bed with gas at ``plan.gas_factor`` × u_mf and ``plan.t_end``."""
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario or "bubbling")
    sc = sc.with_overrides(*plan.overrides)
    fluid = sc.fluid(None)
    u = plan.gas_factor * wen_yu_u_mf(sc.particles.diameter, sc.particles.density, fluid.density, fluid.viscosity)
    return sc.with_overrides(f"flow.velocity={u!r}", f"run.t_end={plan.t_end!r}")


def setting_scenario(base: Scenario, s: FluidSetting, every: int | None = None) -> Scenario:
    """``base`` at setting ``s``; ``every`` (engine steps) None keeps the default interval."""
    if not s.coupled:
        with warnings.catch_warnings():
            # The same file with the imposed flow: its [flow.inlet] and [fluid_grid] are ignored, as meant.
            warnings.filterwarnings("ignore", message=".*only read with \\[flow\\] coupling", category=ScenarioWarning)
            return base.with_overrides("flow.coupling=none")
    extra = [f"fluid_grid.cell={s.cell * base.particles.diameter!r}", f"fluid_grid.iterations={s.iterations}"]
    if every is not None:
        extra.append(f"fluid_grid.every={every}")
    return base.with_overrides("flow.coupling=darcy", *extra)


def _one_thread(sc: Scenario) -> dict:
    """One thread, where the scenario's engine has the option: the CPU time is then the run's alone."""
    return engines.get(sc.engine).declared({"threads": 1})


def default_every(sc: Scenario) -> int:
    """The coupling interval (engine steps) the run of ``sc`` would choose: n·dt ≤ τ_p/20."""
    prep = prepare(sc, unsafe=True, on_warning=lambda _: None, **_one_thread(sc))
    return prep.scene.drag.default_every(prep.scene, prep.dt / prep.substeps)


def window_stats(ts: dict, t0: float, t1: float, coupled: bool) -> dict:
    """The statistics of :data:`STATS` over the samples with t0 ≤ t ≤ t1 (s)."""
    t = np.asarray(ts["t"])
    w = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
    out = {}
    for key, col, what in STATS:
        if key in COUPLED_ONLY and not coupled:
            out[key] = None
            continue
        x = np.asarray(ts[col], dtype=float)[w]
        out[key] = float(np.mean(x) if what == "mean" else np.std(x)) if len(x) else math.nan
    return out


def measure(base: Scenario, s: FluidSetting, default: int) -> dict:
    """One run at setting ``s`` (``default``: the interval factor's unit, engine steps):
    its CPU and wall time (s), its coupling's cost and its bed statistics."""
    every = None if not s.coupled or s.every == 1.0 else max(1, round(default * s.every))
    sc = setting_scenario(base, s, every)
    refusals: list[str] = []
    c0, w0 = time.process_time(), time.perf_counter()
    res = run(sc, unsafe=True, on_warning=refusals.append, **_one_thread(sc))
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    grid = res.summary.get("fluid_grid", {})
    row = {
        "label": s.label,
        "model": "coupled" if s.coupled else "imposed",
        "cell_diameters": s.cell,
        "cell_m": grid.get("cell_m"),
        "every_steps": grid.get("every_steps"),
        "every_s": grid["every_steps"] * res.summary["dt"] if grid else None,
        "iterations": s.iterations if s.coupled else None,
        "reference": s.reference,
        "cpu_s": cpu,
        "wall_s": wall,
        "coupling_s": grid.get("seconds"),
        "couplings": grid.get("couplings"),
        "solves": grid.get("solves"),
        "status": res.summary["status"],
        "refusal": "; ".join(refusals) or None,
    }
    t_end = sc.t_end
    row.update(window_stats(res.timeseries, t_end / 2, t_end, s.coupled))
    # The statistics' own scatter: the window's two halves, for the reference's noise.
    row["_halves"] = [
        window_stats(res.timeseries, a, b, s.coupled) for a, b in ((t_end / 2, 3 * t_end / 4), (3 * t_end / 4, t_end))
    ]
    return row


def _rel(x, ref):
    if x is None or ref is None:
        return None
    if ref == 0:
        return 0.0 if x == 0 else math.inf
    return (x - ref) / abs(ref)


def derive(rows: list[dict]) -> dict:
    """Fill each row's ``cost`` (CPU s over the imposed run's) and ``dev_*`` (relative
    deviation from the reference's statistic, signed); the reference's ``noise``."""
    ref = next((r for r in rows if r["reference"]), None)
    imposed = next((r for r in rows if r["model"] == "imposed"), None)
    for r in rows:
        r["cost"] = r["cpu_s"] / imposed["cpu_s"] if imposed else None
        for key, _, _ in STATS:
            r[f"dev_{key}"] = _rel(r[key], ref[key]) if ref else None
    noise = {}
    if ref:
        a, b = ref["_halves"]
        noise = {k: abs(_rel(a[k], b[k])) if a[k] is not None and b[k] not in (None, 0) else None for k, _, _ in STATS}
    return noise


def _pct(x) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return "inf" if math.isinf(x) else f"{100 * x:+.1f}%"


def verdict(result: dict) -> str:
    """When the coupled model is worth its cost, in one paragraph, from the numbers."""
    rows = result["rows"]
    ref = next((r for r in rows if r["reference"]), None)
    imp = next((r for r in rows if r["model"] == "imposed"), None)
    if ref is None or imp is None:
        return "Not enough settings measured for a verdict (the reference and the imposed flow are both needed)."
    b = result["plan"]["base_cell"]
    default = next((r for r in rows if r["label"] == f"cell {b:g}d"), None)
    coupled = [r for r in rows if r["model"] == "coupled" and not r["reference"] and r["status"] == "ok"]
    noise = result["noise"].get("mean_height_std")

    # A statistic agrees within AGREE, or within the reference's own scatter where that is larger.
    tol = {k: max(AGREE, result["noise"].get(k) or 0.0) for k in VERDICT_STATS}

    text = [
        f"On this bed ({result['bed']['particles']} discs, gas at {result['bed']['velocity']:.3g} m/s = "
        f"{result['plan']['gas_factor']:g} u_mf, statistics over the last {result['plan']['t_end'] / 2:g} s) "
        f"the imposed flow's mean centre height is {_pct(imp['dev_mean_height_mean'])} and its mean pressure "
        f"drop {_pct(imp['dev_pressure_drop_mean'])} from the coupled reference's. Its centre height "
        f"fluctuates by {1e3 * imp['mean_height_std']:.3g} mm (std) against the reference's "
        f"{1e3 * ref['mean_height_std']:.3g} mm, and it makes no bubbles (the reference's bubble fraction is "
        f"{100 * ref['bubble_fraction_mean']:.3g} % of the bed)."
    ]
    if default is not None:
        text.append(
            f"The default coupled setting ({b:g} d, every {default['every_steps']} steps) costs "
            f"{default['cost']:.2f}x the imposed flow's CPU time (the reference {ref['cost']:.2f}x); its "
            f"mean height is {_pct(default['dev_mean_height_mean'])}, its height std "
            f"{_pct(default['dev_mean_height_std'])} and its mean pressure drop "
            f"{_pct(default['dev_pressure_drop_mean'])} from the reference's."
        )
    within = ", ".join(f"{k} within {100 * tol[k]:.2g} %" for k in VERDICT_STATS)
    ok = sorted(
        (r for r in coupled if all(abs(r[f"dev_{k}"]) <= tol[k] for k in VERDICT_STATS)), key=lambda r: r["cost"]
    )
    if ok:
        text.append(
            f"Coupled settings with {within} of the reference (10 %, or its own scatter where larger): "
            + ", ".join(f"{r['label']} ({r['cost']:.2f}x)" for r in ok)
            + "."
        )
    else:
        text.append(f"No coupled setting other than the reference has {within} of the reference.")
    if coupled:
        far = max(coupled, key=lambda r: abs(r["dev_mean_height_mean"]))
        text.append(f"The setting furthest off is {far['label']}: mean height {_pct(far['dev_mean_height_mean'])}.")
    if noise is not None:
        text.append(
            f"The reference's own height std moves by {100 * noise:.2g} % between the two halves of its "
            "window, so deviations of the std below that are not resolved by runs this short."
        )
    cheap = default is not None and default["cost"] < 1.25
    mean_ok = max(abs(imp["dev_mean_height_mean"]), abs(imp["dev_pressure_drop_mean"])) < AGREE
    text.append(
        "So: "
        + (
            f"the coupled model costs only {default['cost']:.2f}x the imposed flow here, so it is "
            "worth it wherever bubbles, the bed's fluctuations or the pressure signal matter"
            if cheap
            else "the coupled model is worth its cost only where bubbles, the bed's "
            "fluctuations or the pressure signal matter"
        )
        + (
            f"; for the mean pressure drop and the mean expansion alone the imposed flow is within {100 * AGREE:g} %."
            if mean_ok
            else f"; and the imposed flow's mean bed is more than {100 * AGREE:g} % off as well."
        )
    )
    return " ".join(text)


# --- files ----------------------------------------------------------------------


def _fmt(x) -> str:
    if x is None:
        return ""
    if isinstance(x, float):
        return f"{x:.6g}"
    if isinstance(x, list):
        return " ".join(_fmt(v) for v in x)
    return str(x)


def markdown(result: dict) -> str:
    """The table: one row per setting, deviations from the reference in parentheses."""
    head = (
        "| setting | every (steps) | CPU s | cost | mean height mm | height std mm | ΔP mean Pa | ΔP std Pa "
        "| bubble fraction | bed surface mm |"
    )
    lines = [head, "|" + "---|" * (head.count("|") - 1)]

    def cell(r, key, scale=1.0, fmt=".4g"):
        if r[key] is None:
            return "-"
        dev = "" if r["reference"] else f" ({_pct(r['dev_' + key])})"
        return f"{scale * r[key]:{fmt}}{dev}"

    for r in result["rows"]:
        flags = " (ref)" if r["reference"] else ""
        flags += " †" if r["refusal"] else ""
        flags += f" [{r['status']}]" if r["status"] != "ok" else ""
        cost = "-" if r["cost"] is None else f"{r['cost']:.2f}x"
        lines.append(
            f"| {r['label']}{flags} | {r['every_steps'] or '-'} | {r['cpu_s']:.3g} | {cost} | "
            f"{cell(r, 'mean_height_mean', 1e3)} | "
            f"{cell(r, 'mean_height_std', 1e3, '.3g')} | {cell(r, 'pressure_drop_mean', 1, '.4g')} | "
            f"{cell(r, 'pressure_drop_std', 1, '.3g')} | {cell(r, 'bubble_fraction_mean', 1, '.3g')} | "
            f"{cell(r, 'bed_surface_mean', 1e3)} |"
        )
    notes = [
        f"Reference: {result['reference']}. Cost: CPU time over the imposed flow's. Statistics over "
        "the run's second half; deviations relative to the reference's."
    ]
    if any(r["refusal"] for r in result["rows"]):
        notes.append("† refused by stability.check (its worst-case speed bound), run anyway.")
    if result["noise"]:
        notes.append(
            "The reference's own scatter (its window's two halves): "
            + ", ".join(f"{k} {100 * v:.2g} %" for k, v in result["noise"].items() if v is not None)
            + "."
        )
    return "\n".join(lines + [""] + notes + ["", result["verdict"]]) + "\n"


def figure(result: dict, path) -> None:
    """Cost against |deviation| of the height std and of the mean ΔP, one labelled marker per setting."""
    from ..plotting import plt

    floor = 1e-4  # the reference (deviation 0) is drawn here
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    for ax, key, title in (
        (axes[0], "mean_height_std", "std of mean_height"),
        (axes[1], "pressure_drop_mean", "mean of pressure_drop"),
    ):
        for r in result["rows"]:
            dev = r[f"dev_{key}"]
            if r["cost"] is None or dev is None or not math.isfinite(dev):
                continue
            y = max(abs(dev), floor)
            ax.plot(
                r["cost"],
                y,
                "s" if r["model"] == "imposed" else ("*" if r["reference"] else "o"),
                ms=10 if r["reference"] else 7,
                color="C1" if r["model"] == "imposed" else "C0",
                mfc="none" if r["refusal"] else None,
            )
            ax.annotate(r["label"], (r["cost"], y), textcoords="offset points", xytext=(5, 4), fontsize=8)
        noise = result["noise"].get(key)
        if noise:
            ax.axhline(noise, color="0.5", ls="--", lw=1, label="reference's own scatter")
        if any(r["refusal"] for r in result["rows"]):
            ax.plot([], [], "o", color="C0", mfc="none", label="refused by stability.check, run anyway")
        ax.legend(fontsize=8, loc="lower left")
        ax.margins(x=0.15)
        ax.set_yscale("log")
        ax.set_xlabel("CPU time over the imposed flow's")
        ax.set_ylabel("|relative deviation| from the reference")
        ax.set_title(f"{title} (reference drawn at {floor:g})", fontsize=9)
        ax.grid(True, which="both", alpha=0.2)
    fig.suptitle(f"fluid model: cost against fidelity ({result['reference']})", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


FILES = ("fluid_tradeoff.json", "fluid_tradeoff.csv", "fluid_tradeoff.md", "fluid_tradeoff.png")


def write(result: dict, out: str | Path, final: bool = True) -> None:
    """fluid_tradeoff.json and .csv into ``out``; with ``final``, the .md and .png too."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    plain = {**result, "rows": [{k: v for k, v in r.items() if not k.startswith("_")} for r in result["rows"]]}
    write_json(out / FILES[0], jsonable(plain))
    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    w.writerow(COLUMNS)
    for r in result["rows"]:
        w.writerow([_fmt(r.get(c)) for c in COLUMNS])
    write_atomic(out / FILES[1], buf.getvalue().encode())
    if final:
        write_atomic(out / FILES[2], markdown(result))
        figure(result, out / FILES[3])


def fluid_tradeoff(
    scenario: Scenario | str | Path | None = "bubbling",
    quick: bool = False,
    out: str | Path | None = None,
    progress: Callable[[int, int], None] | None = None,
    plan: Plan | None = None,
) -> dict:
    """Measure every setting of :data:`QUICK` or :data:`FULL` (or ``plan``) on the small
    bubbling bed made from ``scenario`` (a Scenario, a path or a name). With ``out``,
    writes fluid_tradeoff.json and .csv after each setting and the .md and .png at the
    end. Returns ``{"rows", "reference", "noise", "verdict", "plan", "bed", ...}``."""
    plan = plan or (QUICK if quick else FULL)
    base = bed(scenario, plan)
    t_start = time.perf_counter()
    plan_settings = settings(plan)
    # The interval factors' unit: the default interval at the base cell.
    default = default_every(setting_scenario(base, FluidSetting("base", plan.base_cell)))
    # Compile numba's kernels (or load them) before anything is timed.
    for s in plan_settings[:2]:
        run(
            setting_scenario(base, s),
            t_end=2 * base.sample_interval,
            unsafe=True,
            on_warning=lambda _: None,
            **_one_thread(base),
        )
    c, f, n = plan.reference
    result = {
        "scenario": base.source,
        "quick": plan is QUICK,
        "plan": dict(plan.__dict__),
        "bed": {
            "particles": base.particles.count,
            "box_m": [base.box.width, base.box.height],
            "diameter_m": base.particles.diameter,
            "velocity": base.default_velocity,
            "u_mf": base.default_velocity / plan.gas_factor,
            "t_end": base.t_end,
            "engine": base.engine,
        },
        "default_every_steps": default,
        "reference": f"the finest setting: cell {c:g} d, every {f:g} x the default interval, {n} solves per coupling",
        "rows": [],
        "noise": {},
        "verdict": "",
    }
    for i, s in enumerate(plan_settings):
        result["rows"].append(measure(base, s, default))
        result["noise"] = derive(result["rows"])
        result["total_wall_s"] = time.perf_counter() - t_start
        if out is not None:
            write(result, out, final=False)  # an interrupted run keeps what it measured
        if progress:
            progress(i + 1, len(plan_settings))
    result["verdict"] = verdict(result)
    result["total_wall_s"] = time.perf_counter() - t_start
    if out is not None:
        write(result, out)
    for r in result["rows"]:
        r.pop("_halves", None)
    return result
