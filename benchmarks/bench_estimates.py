"""How good the cost lines are: each command's stated wall time against the time it
then took, on the bundled scenes.

    python benchmarks/bench_estimates.py [--out runs/bench_estimates] [--skip-slow]

Each command runs twice, each time into a fresh folder, with an empty cost history
at the start (``PYMUNKBED_CACHE`` a fresh folder, the poured beds copied in so that
no pour is timed): the first is estimated from its start timing ("timed"), the
second from the first ("measured"). ``paper`` also runs at another velocity
("interpolated", from the nearest learned one). The time taken is from the moment
the cost line is printed to the command's last line of output (its result): what
the user waits for once told. Prints a Markdown table and
writes ``estimates.json``. Run it on a quiet machine: it measures wall time.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RUNS = [
    ("run paper", ["run", "paper"]),
    ("run paper (60 → 30 m/s)", ["run", "paper", "--velocity", "30"]),
    ("run rise", ["run", "rise"]),
    ("run drop", ["run", "drop"]),
    ("run pair", ["run", "pair"]),
    ("run experiment", ["run", "experiment", "--substeps", "auto"]),
    ("run mixture", ["run", "mixture"]),
    ("run densities", ["run", "densities"]),
    ("run bubbling", ["run", "bubbling"]),
    ("run paper --until steady", ["run", "paper", "--until", "steady"]),
    ("sweep --fluid liquid (the quick start's)", ["sweep", "--fluid", "liquid"]),
    ("tradeoff --quick", ["tradeoff", "--quick"]),
    ("tradeoff", ["tradeoff"]),
]
SLOW = {"run bubbling", "tradeoff"}
SECONDS = re.compile(r"about ([\d.]+) (s|min|h) of wall time")
UNIT = {"s": 1.0, "min": 60.0, "h": 3600.0}


BASES = (
    ("timed as", "timed"),
    ("as this scene's earlier runs", "measured"),
    ("at other velocities", "interpolated"),
    ("as earlier runs here", "measured"),
    ("from earlier runs here", "interpolated"),
    ("as it took here before", "measured"),
)


def timed_command(args: list[str], out: Path, env: dict) -> tuple[float | None, float, str, str]:
    """(stated s, taken s from the cost line to the last line, the cost line, its basis)."""
    cmd = [sys.executable, "-m", "pymunkbed", *args, "--out", str(out)]
    env = dict(env, PYTHONUNBUFFERED="1")  # each line as it is printed, stdout's and stderr's in order
    p = subprocess.Popen(cmd, stderr=subprocess.STDOUT, stdout=subprocess.PIPE, text=True, env=env)
    stated, line, start, last = None, "", None, None
    for text in p.stdout:
        last = time.perf_counter()
        m = SECONDS.search(text)
        if start is None and ("of wall time" in text or "no estimate yet" in text):
            start, line = last, text.strip()
            stated = float(m.group(1)) * UNIT[m.group(2)] if m else None
    p.wait()
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(args)}: exit {p.returncode}")
    taken = (last or 0.0) - (start or last or 0.0)
    basis = next((b for key, b in BASES if key in line), "none")
    return stated, taken, line, basis


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="runs/bench_estimates")
    ap.add_argument("--skip-slow", action="store_true", help="leave out the bubbling run and the full tradeoff")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    cache = Path(tempfile.mkdtemp(prefix="pymunkbed-costs-"))
    poured = Path(os.environ.get("PYMUNKBED_CACHE") or Path.home() / ".cache" / "pymunkbed") / "poured"
    if poured.exists():  # the poured beds, not the cost history: no pour is timed
        shutil.copytree(poured, cache / "poured")
    env = dict(os.environ, PYMUNKBED_CACHE=str(cache))
    rows = []
    for name, args in RUNS:
        if a.skip_slow and name in SLOW:
            continue
        tries = 1 if "→" in name else 2  # the interpolated one after both paper runs
        for k in range(tries):
            folder = out / f"{re.sub(r'[^A-Za-z0-9]+', '_', name)}_{k + 1}"
            shutil.rmtree(folder, ignore_errors=True)
            stated, taken, line, basis = timed_command(args, folder, env)
            rows.append(
                {"command": name, "try": k + 1, "basis": basis, "stated_s": stated, "taken_s": taken, "line": line}
            )
            ratio = f"{taken / stated:.2f}" if stated else "-"
            print(f"{name} #{k + 1}: said {stated} s, took {taken:.2f} s (took/said {ratio}) [{basis}]", flush=True)
    (out / "estimates.json").write_text(json.dumps(rows, indent=2) + "\n")
    print("\n| command | try | basis | said (s) | took (s) | took / said |\n|---|---|---|---|---|---|")
    for r in rows:
        said = f"{r['stated_s']:.3g}" if r["stated_s"] else "none"
        ratio = f"{r['taken_s'] / r['stated_s']:.2f}" if r["stated_s"] else "-"
        print(f"| {r['command']} | {r['try']} | {r['basis']} | {said} | {r['taken_s']:.3g} | {ratio} |")
    shutil.rmtree(cache, ignore_errors=True)


if __name__ == "__main__":
    main()
