"""The fluid model's tradeoff, written: its table (CSV, Markdown), its figure and its
JSON, each whole or not at all."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from ...results import jsonable, write_atomic, write_json
from .analysis import _pct
from .measure import STATS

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
    from ...plotting import label_points, plt

    floor = 1e-4  # the reference (deviation 0) is drawn here
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    labelled = []  # (ax, xs, ys, labels): placed once the layout is final
    for ax, key, title in (
        (axes[0], "mean_height_std", "std of mean_height"),
        (axes[1], "pressure_drop_mean", "mean of pressure_drop"),
    ):
        xs, ys, names = [], [], []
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
            xs.append(r["cost"])
            ys.append(y)
            names.append(r["label"])
        labelled.append((ax, xs, ys, names))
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
    for ax, xs, ys, names in labelled:
        label_points(ax, xs, ys, names)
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
