"""The trade-off on disk and on screen: tradeoff.csv, tradeoff.json, tradeoff.md,
tradeoff.png, and the table ``pymunkbed tradeoff`` prints."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from ..results import jsonable, write_atomic, write_json
from .analysis import NEAR_TIE, near_ties
from .measure import columns, method_label, option_keys, options_label

ERROR_FLOOR = 1e-6  # the plot's lowest error (exact results sit here)


def _fmt(x) -> str:
    if isinstance(x, float):
        return f"{x:.6g}"
    return str(x)


def write(result: dict, out: str | Path) -> list[Path]:
    """tradeoff.csv, tradeoff.json, tradeoff.md and tradeoff.png into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    header = columns(option_keys(r["options"] for r in result["rows"]))
    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    w.writerow(header)
    for r in result["rows"]:
        w.writerow([_fmt(r[c]) for c in header])
    write_atomic(out / "tradeoff.csv", buf.getvalue().encode())
    write_json(out / "tradeoff.json", jsonable(result))  # inf (failed) and nan (not measured) as null
    write_atomic(out / "tradeoff.md", markdown(result) + "\n")
    tradeoff_figure(result, out / "tradeoff.png")
    return [out / n for n in ("tradeoff.csv", "tradeoff.json", "tradeoff.md", "tradeoff.png")]


def _pct(x: float) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    if math.isinf(x):
        return "failed"
    return f"{100 * x:.3g}%" if x >= 1e-4 else "<0.01%"


def _setting(r: dict) -> tuple[str, str]:
    """(engine, its options' values) of a row, for the table's first two columns."""
    return r["engine"], options_label(r["options"])


def _flags(r: dict) -> str:
    f = []
    if r["reference"]:
        f.append("ref")
    if r["refused"]:
        f.append("refused")
    if r["failures"]:
        f.append("failed")
    if r["pareto"]:
        f.append("front")
    return ",".join(f)


def table(result: dict) -> str:
    """The plain-text table ``pymunkbed tradeoff`` prints, and the choice."""
    obs = result["observables"]
    head = (
        f"{'engine':15s} {'integrator/iters':20s} {'dt (s)':>9s} {'wall (s)':>9s} "
        + " ".join(f"{o:>10s}" for o in obs)
        + f" {'max':>8s}  flags"
    )
    lines = [head]
    for r in result["rows"]:
        eng, opt = _setting(r)
        lines.append(
            f"{eng:15s} {opt:20s} {r['dt']:9.3g} {r['wall_time_s']:9.3f} "
            + " ".join(f"{_pct(r['error_' + o]):>10s}" for o in obs)
            + f" {_pct(r['max_error']):>8s}  {_flags(r)}"
        )
    lines.append(notes(result))
    lines.append(choice(result))
    return "\n".join(lines)


def notes(result: dict) -> str:
    """What the columns measure, in one line each."""
    refs = result["references"]
    lines = ["errors are relative, against: " + "; ".join(f"{k} {v['source']}" for k, v in refs.items())]
    if "u_mf" in refs:
        lines.append(
            f"u_mf's bisection resolves {100 * refs['u_mf']['resolution']:.3g}% of v_t: "
            "errors at that level are the bisection's, not the setting's"
        )
    lines.append(
        "flags: ref = the bed-height reference (its bed error is 0 by construction); refused = "
        "stability.check refuses it for the named cases (measured anyway); failed = a particle "
        "was lost or a value went non-finite; front = on the Pareto front of wall time against max error"
    )
    return "\n".join(lines)


def choice(result: dict) -> str:
    """One or two lines: the cheapest setting within the tolerance."""
    tol = result["tolerance"]
    best, unsafe = result["best"], result["best_unsafe"]
    if best is None and unsafe is None:
        return f"no setting is within {100 * tol:g}% on every observable"
    lines = []
    if best is not None:
        lines.append(f"cheapest within {100 * tol:g}% on every observable: {_describe(best)}")
    else:
        lines.append(f"no setting that stability.check accepts is within {100 * tol:g}% on every observable")
    if best is not None:
        close = [r for r in near_ties(result["rows"], best) if not r["refused"]]
        if close:
            lines.append(
                f"  as cheap within timing noise ({100 * NEAR_TIE:g}% of its wall time): "
                + "; ".join(_describe(r) for r in close)
            )
    if unsafe is not None and unsafe is not best:
        lines.append(f"cheaper, but refused by the stability check (run with --unsafe): {_describe(unsafe)}")
    return "\n".join(lines)


def _describe(r: dict) -> str:
    return (
        f"{method_label(r['engine'], r['options'])}, dt={r['dt']:.3g} s "
        f"({r['steps_per_contact']:.3g} steps per contact): "
        f"{r['wall_time_s']:.3g} s wall ({r['bed_s_per_sim_s']:.3g} s per simulated s of the bed), "
        f"max error {_pct(r['max_error'])}"
    )


def markdown(result: dict) -> str:
    """The measured table as markdown, for the docs (validation.md)."""
    obs = result["observables"]
    lines = [
        "| engine | integrator / iterations | dt (s) | steps per t_c | wall (s) | bed s per sim s | "
        + " | ".join(f"{o} error" for o in obs)
        + " | max | notes |",
        "|" + "---|" * (8 + len(obs)),
    ]
    for r in result["rows"]:
        eng, opt = _setting(r)
        lines.append(
            f"| {eng} | {opt} | {r['dt']:.3g} | {r['steps_per_contact']:.3g} | {r['wall_time_s']:.3g} | "
            f"{r['bed_s_per_sim_s']:.3g} | "
            + " | ".join(_pct(r["error_" + o]) for o in obs)
            + f" | {_pct(r['max_error'])} | {_flags(r)} |"
        )
    return "\n".join(lines) + "\n\n" + notes(result).replace("\n", "\n\n") + "\n\n" + choice(result)


def tradeoff_figure(result: dict, path) -> None:
    """Max relative error against wall time, log–log, the Pareto front marked; then
    one small panel per observable."""
    from matplotlib.ticker import NullFormatter

    from ..plotting import plt

    rows = result["rows"]
    groups: dict[str, list[dict]] = {}
    for r in rows:
        groups.setdefault(method_label(r["engine"], r["options"]), []).append(r)
    keys = ["max_error"] + [f"error_{o}" for o in result["observables"]]
    finite = [r[k] for r in rows for k in keys if math.isfinite(r[k])]
    top = max(10.0, 3 * max(finite, default=1.0))
    bottom = max(ERROR_FLOOR, min((x for x in finite if x > 0), default=ERROR_FLOOR) / 3)
    cmap = plt.get_cmap("tab10")
    fig = plt.figure(figsize=(15, 7))
    grid_spec = fig.add_gridspec(2, 5)
    main = fig.add_subplot(grid_spec[:, :2])
    small = [fig.add_subplot(grid_spec[i // 3, 2 + i % 3]) for i in range(len(keys) - 1)]
    for ax, key in zip([main] + small, keys):
        for k, (name, rs) in enumerate(groups.items()):
            rs = sorted(rs, key=lambda r: -r["dt"])
            x = np.array([r["wall_time_s"] for r in rs])
            y = np.array([r[key] for r in rs])
            y = np.where(np.isfinite(y), np.maximum(y, bottom), top)
            color = cmap(k % 10)
            ax.plot(x, y, "-", color=color, lw=0.8, alpha=0.6)
            for xi, yi, r in zip(x, y, rs):
                ax.plot(
                    xi,
                    yi,
                    "o" if math.isfinite(r[key]) else "x",
                    color=color,
                    ms=6 if ax is main else 4,
                    mfc="none" if r["refused"] else color,
                    mew=1.2,
                )
            if ax is main:
                ax.plot([], [], "o", color=color, label=name)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_ylim(bottom / 2, top * 2)
        ax.grid(True, which="both", alpha=0.2)
        ax.xaxis.set_minor_formatter(NullFormatter())  # minor labels ran into each other ("3×10⁻¹4×10⁻¹")
        if ax is not main:
            ax.axhline(result["tolerance"], color="0.4", ls="--", lw=1)
            ax.set_title(key.removeprefix("error_"), fontsize=9)
            ax.tick_params(labelsize=7)
            ax.set_xlabel("wall time (s)", fontsize=7, labelpad=1)
            ax.set_ylabel("relative error", fontsize=7, labelpad=1)
    front = sorted((r for r in rows if r["pareto"]), key=lambda r: r["wall_time_s"])
    if front:
        main.step(
            [r["wall_time_s"] for r in front],
            [max(r["max_error"], bottom) for r in front],
            where="post",
            color="k",
            lw=1.5,
            label="Pareto front",
        )
    tol = result["tolerance"]
    main.axhline(tol, color="0.4", ls="--", lw=1, label=f"tolerance {100 * tol:g}%")
    best = result["best"]
    if best is not None:
        main.plot(
            best["wall_time_s"],
            max(best["max_error"], bottom),
            "*",
            color="gold",
            mec="k",
            ms=16,
            label="cheapest within tolerance",
            zorder=5,
        )
    main.plot([], [], "o", color="0.5", mfc="none", label="refused by stability.check")
    main.plot([], [], "x", color="0.5", label=f"failed (drawn at {top:.3g})")
    main.set_xlabel("wall time of the setting's measurements (s)")
    main.set_ylabel("max relative error over " + ", ".join(result["observables"]))
    main.set_title(
        f"speed against accuracy ({'quick' if result['quick'] else 'full'} grid; "
        f"errors below {bottom:.2g} drawn at {bottom:.2g})",
        fontsize=9,
    )
    handles, labels = main.get_legend_handles_labels()
    if len(small) < 6:  # the grid's free cell holds the legend, off every panel's data
        free = fig.add_subplot(grid_spec[len(small) // 3, 2 + len(small) % 3 :])
        free.axis("off")
        free.legend(handles, labels, fontsize=7, loc="center", ncol=1 if len(small) % 3 == 2 else 2)
        fig.tight_layout()
    else:
        fig.tight_layout(rect=(0, 0.1, 1, 1))
        fig.legend(handles, labels, fontsize=7, loc="lower center", ncol=5)
    fig.savefig(path, dpi=110)
    plt.close(fig)
