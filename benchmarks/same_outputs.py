"""Fingerprints of what a user sees, to show a refactor changes none of it.

``python benchmarks/same_outputs.py OUT.json`` runs a fixed set of short CLI runs
(both built-in engines, Stokes and bed drag laws, species, friction, the Darcy
fluid, a jet, ``--dump``, a kill and ``--resume``, ``check``), and writes, per
case, a SHA-256 of ``timeseries.csv``, of ``summary.json`` less its wall-clock
keys, of each other file written, and of the printed lines less the wall-clock
ones. ``--compare BASE.json`` then lists every case whose fingerprint differs.

Run it on the old commit and on the new one (same machine, same packages): the
two files must be equal. It is a refactoring check, not a test: the numbers are
the old code's, not physics.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import h5py
import numpy as np

HERE = Path(__file__).resolve().parent.parent
SHORT = ["--set", "run.sample_interval=0.01"]
# name: (arguments of `pymunkbed`, or of kill_at.py when the first is "kill")
CASES = {
    "pymunk-stokes-liquid": ["run", "paper", "--t-end", "0.3", "--velocity", "60"],
    "pymunk-gas-hash": ["run", "paper", "--t-end", "0.2", "--fluid", "gas", "--spatial-hash", "2"],
    "sd-stokes-verlet": ["run", "paper", "--engine", "spring-dashpot", "--t-end", "0.3", "--velocity", "60"],
    "sd-euler": [
        "run",
        "paper",
        "--engine",
        "spring-dashpot",
        "--t-end",
        "0.1",
        "--integrator",
        "euler",
        "--substeps",
        "auto",
    ],
    "sd-di-felice": [
        "run",
        "paper",
        "--engine",
        "spring-dashpot",
        "--t-end",
        "0.3",
        "--set",
        "flow.drag=di-felice",
        "--velocity",
        "0.02",
    ],
    "sd-friction": ["run", "paper", "--engine", "spring-dashpot", "--t-end", "0.3", "--set", "contact.friction=0.5"],
    "sd-species": ["run", "mixture", "--engine", "spring-dashpot", "--t-end", "0.2"],
    # The unequal-pair and friction kernels under each integrator, and the bed law on them.
    "sd-friction-verlet": [
        "run",
        "paper",
        "--engine",
        "spring-dashpot",
        "--t-end",
        "0.2",
        "--set",
        "contact.friction=0.5",
        "--integrator",
        "velocity-verlet",
        "--velocity",
        "40",
    ],
    "sd-friction-euler": [
        "run",
        "paper",
        "--engine",
        "spring-dashpot",
        "--t-end",
        "0.1",
        "--set",
        "contact.friction=0.5",
        "--integrator",
        "euler",
        "--substeps",
        "auto",
    ],
    "sd-species-verlet": [
        "run",
        "mixture",
        "--engine",
        "spring-dashpot",
        "--t-end",
        "0.2",
        "--integrator",
        "velocity-verlet",
    ],
    "sd-species-bed-law": [
        "run",
        "mixture",
        "--engine",
        "spring-dashpot",
        "--t-end",
        "0.2",
        "--set",
        "flow.drag=di-felice",
        "--velocity",
        "0.05",
    ],
    "pymunk-species": ["run", "mixture", "--engine", "pymunk", "--t-end", "0.2"],
    "sd-darcy": ["run", "bubbling", "--t-end", "0.05", "--set", "particles.count=600"],
    "sd-darcy-jet": [
        "run",
        "bubbling",
        "--t-end",
        "0.05",
        "--set",
        "particles.count=600",
        "--set",
        "flow.inlet.profile=jet",
        "--set",
        "flow.inlet.jet_width=0.01",
        "--set",
        "flow.inlet.jet_velocity=3.0",
        "--set",
        "flow.inlet.background_velocity=0.3",
    ],
    "sd-dump": ["run", "paper", "--engine", "spring-dashpot", "--t-end", "0.2", "--dump", "0.05"],
    "pymunk-dump": ["run", "paper", "--t-end", "0.2", "--dump", "0.05"],
    "sd-kill": [
        "kill",
        "time",
        "0.25",
        "--",
        "run",
        "paper",
        "--engine",
        "spring-dashpot",
        "--t-end",
        "0.4",
        "--checkpoint-every",
        "0.1",
    ],
    "sd-resume": ["resume", "sd-kill"],
    "darcy-kill": [
        "kill",
        "time",
        "0.03",
        "--",
        "run",
        "bubbling",
        "--t-end",
        "0.05",
        "--set",
        "particles.count=600",
        "--checkpoint-every",
        "0.01",
    ],
    "darcy-resume": ["resume", "darcy-kill"],
    "check-paper": ["check", "paper"],
    "check-bubbling": ["check", "bubbling"],
    "check-sd": ["check", "paper", "--engine", "spring-dashpot", "--integrator", "euler"],
}
# Wall-clock numbers in printed lines (masked), and the keys that hold them (dropped).
CLOCK = [
    (re.compile(r"about \S+ \S+ of wall time \([^)]*\)"), "about ? of wall time"),
    (re.compile(r"steps in \S+ s"), "steps in ? s"),
    (re.compile(r"coupled every (\d+) steps \(\S+ s\)"), r"coupled every \1 steps (? s)"),
    (re.compile(r"\S+ ms a coupling, \S+ of the run"), "? ms a coupling, ? of the run"),
    # Added with the memory estimate (issue 27): left out, so that older code compares.
    (re.compile(r", peak memory about \S+ \S+"), ""),
]
CLOCK_KEYS = re.compile(r"wall|seconds|elapsed|per_step|timing|speed|version|fraction_of_run", re.IGNORECASE)


def _strip(obj):
    if isinstance(obj, dict):
        return {k: _strip(v) for k, v in obj.items() if not CLOCK_KEYS.search(k)}
    if isinstance(obj, list):
        return [_strip(v) for v in obj]
    return obj


def _array_bytes(a: np.ndarray) -> bytes:
    if a.dtype.kind == "U":  # a checkpoint's meta: JSON, with the wall time in it
        return json.dumps(_strip(json.loads(str(a))), sort_keys=True).encode()
    return a.tobytes()


def _datasets(h) -> list[str]:
    names = []
    h.visititems(lambda name, obj: names.append(name) if isinstance(obj, h5py.Dataset) else None)
    return sorted(names)


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


def _lines(text: str, folder: Path) -> list[str]:
    text = text.replace(str(folder), "OUT")
    for pattern, mask in CLOCK:
        text = pattern.sub(mask, text)
    return [ln for ln in text.splitlines() if ln.strip()]


def run_case(name: str, args: list[str], root: Path) -> dict:
    out = root / name
    env = dict(os.environ, PYTHONHASHSEED="0", MPLBACKEND="Agg")
    if args[0] == "kill":
        cmd = [sys.executable, str(HERE / "tests" / "kill_at.py"), *args[1:], "--out", str(out)]
    elif args[0] == "resume":
        out = root / args[1]
        cmd = [sys.executable, "-m", "pymunkbed", "run", "--resume", str(out)]
    elif args[0] == "check":
        cmd = [sys.executable, "-m", "pymunkbed", *args]
    else:
        cmd = [sys.executable, "-m", "pymunkbed", *args, "--out", str(out)]
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=root)
    rec = {
        "rc": p.returncode,
        "printed": _sha("\n".join(_lines(p.stdout + p.stderr, out)).encode()),
        "lines": _lines(p.stdout + p.stderr, out),
    }
    if out.is_dir() and args[0] != "check":
        for f in sorted(out.rglob("*")):
            if not f.is_file() or f.suffix == ".png":
                continue  # figures embed matplotlib's metadata; their data are the csv's
            data = f.read_bytes()
            if f.suffix == ".npz":  # the zip's dates differ; the arrays must not
                with np.load(f) as z:
                    data = b"".join(k.encode() + _array_bytes(z[k]) for k in sorted(z) if not CLOCK_KEYS.search(k))
            elif f.suffix == ".h5":  # HDF5 stamps its objects' creation times
                with h5py.File(f) as h:
                    data = b"".join(k.encode() + h[k][()].tobytes() for k in _datasets(h))
            elif f.name == "summary.json":
                data = json.dumps(_strip(json.loads(data)), sort_keys=True).encode()
            rec[str(f.relative_to(out))] = _sha(data)
    return rec


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("--compare")
    ap.add_argument("--only", nargs="*")
    a = ap.parse_args()
    got = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, args in CASES.items():
            if a.only and name not in a.only and not any(name.startswith(o) for o in a.only):
                continue
            got[name] = run_case(name, args, Path(tmp))
            print(f"{name}: rc {got[name]['rc']}, {len(got[name]) - 3} files", flush=True)
    Path(a.out).write_text(json.dumps(got, indent=1, sort_keys=True))
    if not a.compare:
        return 0
    base = json.loads(Path(a.compare).read_text())
    bad = 0
    for name, rec in got.items():
        old = base.get(name)
        if old is None:
            continue
        diff = sorted(k for k in set(rec) | set(old) if rec.get(k) != old.get(k))
        if diff:
            bad += 1
            print(f"DIFFERS {name}: {', '.join(diff)}")
            if "lines" in diff:
                for ln in sorted(set(old["lines"]) ^ set(rec["lines"])):
                    print("   ", "-" if ln in old["lines"] else "+", ln)
    print(f"{len(got) - bad} of {len(got)} cases the same")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
