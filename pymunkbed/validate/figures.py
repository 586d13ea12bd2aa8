"""The validation report: validate.md's table, validate.png and validate_beds.png."""

from __future__ import annotations

from pathlib import Path

from .. import engines
from ..cases import FLUIDIZED_RISE
from ..scenario import load_scenario
from ..scene import build_scene
from .checks import EULER

MARKERS = "osd^v"  # one per engine, in registration order
LINES = ("-", "--", "-.", ":")


def _style(name: str) -> tuple[str, str]:
    """(marker, line style) of engine ``name``: the same engine looks the same in every panel."""
    i = engines.available().index(name) if name in engines.available() else 0
    return MARKERS[i % len(MARKERS)], LINES[i % len(LINES)]


def markdown(records: list[dict], quick: bool) -> str:
    lines = [
        f"# pymunkbed validate{' --quick' if quick else ''}",
        "",
        f"{sum(r['passed'] is True for r in records)}/{sum(r['passed'] is not None for r in records)} "
        "checks passed (rows marked 'compare' are comparisons with no tolerance of their own).",
        "",
        "| case | engine | measured | expected | tolerance | passed | note |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in records:
        tol = {"compare": "—", "above": "must exceed"}.get(
            r["mode"], f"{r['tolerance']:.3g}" + (" rel" if r["mode"] == "relative" else " abs")
        )
        verdict = "compare" if r["passed"] is None else ("yes" if r["passed"] else "**NO**")
        lines.append(
            f"| {r['case']} | {r['engine']} | {r['measured']:.6g} {r['units']} | {r['expected']:.6g} "
            f"{r['units']} | {tol} | {verdict} | {r['note']} |"
        )
    return "\n".join(lines) + "\n"


def figure(curves: dict, traces: dict, sweep: dict, path: Path) -> None:
    """One figure: Stokes rise error, the u_mf bisection, and explicit Euler's e_eff vs dt."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(15, 4.5))
    t, exact = curves["exact"]
    for name, (t_e, y) in ((k, v) for k, v in curves.items() if k != "exact"):
        ax[0].plot(t_e, (y - exact[: len(y)]) * 1e6, label=name)
    ax[0].set(xlabel="t (s)", ylabel="y − y_exact (µm)", title="Stokes rise at v_f = 60 m/s (dt = 1e-4 s)")
    ax[0].legend()
    for name, trace in traces.items():
        v, rise = zip(*trace)
        ax[1].plot(v, rise, _style(name)[0], label=name, alpha=0.7)
    v_t = build_scene(load_scenario(), "liquid", 0.0).terminal_velocity()
    ax[1].axvline(v_t, color="k", lw=0.8, label=f"Stokes v_t = {v_t:.2f} m/s")
    ax[1].axhline(FLUIDIZED_RISE, color="gray", ls="--", lw=0.8, label="fluidized threshold")
    ax[1].set(
        xlabel="fluid velocity (m/s)",
        ylabel="centroid rise (d)",
        yscale="symlog",
        title="Minimum fluidization: bisection",
    )
    ax[1].legend(fontsize=8)
    several = len({name for name, _, _ in sweep}) > 1
    for (name, k, integrator), pts in sweep.items():
        dt = [p[0] for p in pts]
        e = [p[1].mean() for p in pts]
        label = f"{name} " * several + f"{integrator}, k={k:g} N/m"
        ax[2].plot(dt, e, "o-" if integrator == EULER else "s--", label=label)
    ax[2].axhline(0.9, color="k", lw=0.8, label="e set = 0.9")
    ax[2].axhline(1.0, color="r", lw=0.8, ls=":", label="energy gain above")
    ax[2].set(
        xscale="log",
        yscale="log",
        xlabel="dt (s)",
        ylabel="effective e, one floor bounce",
        title="Explicit Euler (paper Eq. 12) gains energy",
    )
    ax[2].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def bed_figure(beds: dict, path: Path) -> None:
    """Fluidization curves under the bed drag laws, and the expansion against Richardson–Zaki."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(15, 4.5))
    for i, fluid in enumerate(("liquid", "gas")):
        for (law, fl, name), rows in ((k, v) for k, v in beds.items() if len(k) == 3 and k[1] == fluid):
            u = [r["u"] / r["wen_yu"] for r in rows]
            dp = [r["pressure_drop"] / r["bed_weight_pressure"] for r in rows]
            marker, line = _style(name)
            ax[i].plot(u, dp, marker + line, label=f"{law}, {name}", alpha=0.8)
        ax[i].axhline(1.0, color="k", lw=0.8, label="bed weight / area")
        ax[i].axvline(1.0, color="c", lw=0.8, ls="--", label="Wen–Yu u_mf")
        ax[i].set(xlabel="u / u_mf (Wen–Yu)", ylabel="ΔP / (bed weight / area)", title=f"paper's bed, {fluid}")
        ax[i].legend(fontsize=8)
    rz_drawn = False
    for key, pts in beds.items():
        if key[0] == "expansion":
            u, e, rz = zip(*pts)
            ax[2].plot(u, e, "o-", label=f"simulated, {key[1]}")
            if not rz_drawn:  # the same law for every engine: one line, one entry
                ax[2].plot(u, rz, "k:", label="Richardson–Zaki")
                rz_drawn = True
    ax[2].set(xlabel="u (m/s)", ylabel="bed voidage ε", title="Liquid bed expansion (gidaspow)")
    ax[2].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
