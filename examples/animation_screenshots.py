"""Screenshots of animation.html for the docs, taken in headless Chromium (docs/animation.md).

    python3 examples/animation_screenshots.py OUT_DIR [--only cart_A,box,V4,V2]

Runs ``soagen simulate --animate`` for the cart's scenario A, the two arms squeezing the
box, and the vehicle's V4 (and V2, for its page size) into OUT_DIR/<name>, opens each
page in the system's Chromium (/usr/bin/chromium, through Playwright; no download), sets
the time shown and saves docs/animation_<name>.png; prints each page's size.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from soagen.cli import main

ROOT = Path(__file__).resolve().parents[1]
RUNS = {  # name: topology, scenario, time shown (s), screenshot
    "cart_A": ("two_wheeled_cart", "two_wheeled_cart_A", 1.0, True),
    "box": ("two_arms_box", "two_arms_box_squeeze", 1.0, True),
    "V4": ("four_wheel_vehicle", "four_wheel_vehicle_V4", 0.55, True),
    "V2": ("four_wheel_vehicle", "four_wheel_vehicle_V2", 2.0, False),
}
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def screenshot(page_path: Path, t: float, png: Path) -> None:
    """The page at the frame nearest t, as a 1280 x 720 PNG."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p, tempfile.TemporaryDirectory() as profile:
        context = p.chromium.launch_persistent_context(
            profile, executable_path="/usr/bin/chromium", args=ARGS, headless=True,
            viewport={"width": 1280, "height": 720},
        )  # fmt: skip
        page = context.new_page()
        page.goto(page_path.as_uri())
        page.wait_for_function("window.soagenView !== undefined", timeout=120_000)
        page.evaluate("window.soagenView.ready")
        frame = page.evaluate(f"SOAGEN.t.findIndex(s => s >= {t})")
        page.evaluate(f"window.soagenView.setFrame({frame})")
        page.wait_for_timeout(500)
        page.screenshot(path=str(png))
        context.close()


def run(out: Path, names: list[str]) -> None:
    for name in names:
        topology, scenario, t, shot = RUNS[name]
        folder = out / name
        code = main(["simulate", str(ROOT / "examples" / f"{topology}.yaml"), "--scenario",
                     str(ROOT / "examples" / "scenarios" / f"{scenario}.yaml"), "--out",
                     str(folder), "--animate", "--force"])  # fmt: skip
        page = folder / "animation.html"
        print(f"{name}: exit {code}, {page} {page.stat().st_size / 1e6:.2f} MB")
        if shot:
            png = ROOT / "docs" / f"animation_{name}.png"
            screenshot(page, t, png)
            print(f"wrote {png}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", help="folder for the runs")
    ap.add_argument("--only", default=",".join(RUNS), help="comma-separated names")
    args = ap.parse_args()
    run(Path(args.out), args.only.split(","))
