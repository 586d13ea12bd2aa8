"""How interactive ``pymunkbed view`` is: frames per second reaching the page, the
time a control takes to show, and the time from a saved file to its new scene in
the frames, on the paper's bed and the 3,400-disc bubbling bed.

    python benchmarks/bench_view.py [--scenarios paper,bubbling] [--saves 4]

No browser: it reads the frames the server would send (``LiveRun.frame``).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from pymunkbed.scenario import bundled_scenarios
from pymunkbed.view import LiveRun


def _until(predicate, timeout=60.0):
    end = time.perf_counter() + timeout
    while not predicate():
        if time.perf_counter() > end:
            raise TimeoutError
        time.sleep(0.002)


def measure(name: str, saves: int) -> dict:
    text = Path(bundled_scenarios()[name]).read_text()
    path = Path(tempfile.mkdtemp()) / f"{name}.toml"
    path.write_text(text)
    live = LiveRun(path)
    live.start()
    try:
        _until(lambda: live.frame["t"] > 0)  # compiled and stepping
        seq = live.seq
        time.sleep(5)
        fps = (live.seq - seq) / 5
        rate = live.frame["rate"]
        t = time.perf_counter()
        live.command("pause")
        _until(lambda: live.frame["paused"])
        pause = time.perf_counter() - t
        live.command("resume")
        v = live.frame["controls"]["velocity"]
        t = time.perf_counter()
        live.command("velocity", 1.1 * v if v else 1.0)
        _until(lambda: live.frame["controls"]["velocity"] != v)
        velocity = time.perf_counter() - t
        reloads = []
        for k in range(saves):
            scene = live.scene_info["id"]
            t = time.perf_counter()
            path.write_text(text + f"\n# saved {k}\n")
            _until(lambda: live.scene_info["id"] != scene and live.frame["scene"] == live.scene_info["id"])
            reloads.append(time.perf_counter() - t)
            time.sleep(1.0)
    finally:
        live.stop()
    return {
        "n": live.scene_info["n"],
        "fps": fps,
        "rate": rate,
        "pause": pause,
        "velocity": velocity,
        "reloads": reloads,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default="paper,bubbling")
    ap.add_argument("--saves", type=int, default=4)
    args = ap.parse_args()
    print(
        "| scenario | N | frames/s | bed s per wall s | pause shown (s) | velocity shown (s) | save to new scene (s) |"
    )
    print("|---|---|---|---|---|---|---|")
    for name in args.scenarios.split(","):
        r = measure(name, args.saves)
        saves = ", ".join(f"{x:.2f}" for x in r["reloads"])
        print(
            f"| {name} | {r['n']:,} | {r['fps']:.1f} | {r['rate']:.3g} | {r['pause']:.2f} | {r['velocity']:.2f} | {saves} |"
        )


if __name__ == "__main__":
    main()
