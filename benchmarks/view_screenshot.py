"""The docs' screenshot of ``pymunkbed view`` (docs/view.png): the bubbling bed, gas,
in headless Chromium after a few seconds of wall time.

    python benchmarks/view_screenshot.py [OUT.png] [--scenario bubbling] [--seconds 20]
"""

from __future__ import annotations

import argparse
import shutil
import time

from playwright.sync_api import sync_playwright

from pymunkbed.view import LiveRun, serve, shutdown


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default="docs/view.png")
    ap.add_argument("--scenario", default="bubbling")
    ap.add_argument("--seconds", type=float, default=20.0, help="wall seconds the scene runs first")
    args = ap.parse_args()
    server, _ = serve(LiveRun(args.scenario), 0)
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(
                executable_path=exe, args=["--no-sandbox", "--disable-gpu", "--disable-background-networking"]
            )
            page = browser.new_page(viewport={"width": 1120, "height": 680})
            page.goto(server.url)
            time.sleep(args.seconds)
            page.screenshot(path=args.out)
            browser.close()
    finally:
        shutdown(server)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
