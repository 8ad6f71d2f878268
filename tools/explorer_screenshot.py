"""Screenshot of the explorer page for the README (docs/explorer.png).

Builds the default scene's explorer page (maps on the scene's 401-point grid, which is
the page's grid; the length and mu plans from (105, 75) to (130, 110) deg), opens it in
the system's headless Chromium (Playwright with ``executable_path``; no browser
download), moves the hand to the middle of the mu plan on the mu_max map (zoomed to the
valid region, with the xi_i = 0 curves) and saves the page as a PNG. ``--map``,
``--scale``, ``--mu`` and ``--angle`` (the direction of joint motion, degrees) set the
page's controls first, and ``--page-grid`` caps the page's grid.

Usage::

    python tools/explorer_screenshot.py [OUT.png] [--html PAGE.html] [--map KEY]
        [--scale linear|log] [--mu MU] [--angle DEG] [--page-grid M]

Needs plotly and playwright (pip install 'dexplan[explore]' playwright) and
/usr/bin/chromium (tools/install-chromium.sh).
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

from dexplan._io import atomic_path
from dexplan.maps import compute_maps
from dexplan.model import default_scene
from dexplan.planning import plan_paths
from dexplan.plotting.explorer import write_explorer

CHROMIUM = os.environ.get("DEXPLAN_CHROMIUM", "/usr/bin/chromium")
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", nargs="?", default="docs/explorer.png", help="PNG to write")
    ap.add_argument("--html", default=None, help="also keep the page here")
    ap.add_argument("--map", default="mu_max", help="map shown (default mu_max)")
    ap.add_argument("--scale", choices=("linear", "log"), default="linear")
    ap.add_argument("--mu", type=float, default=None, help="the page's mu control")
    ap.add_argument("--angle", type=float, default=None, help="direction of joint motion, deg")
    ap.add_argument("--page-grid", type=int, default=None, help="cap the page's grid")
    args = ap.parse_args()

    from playwright.sync_api import sync_playwright

    scene = default_scene()
    maps = compute_maps(scene)
    paths = plan_paths(
        scene, maps, start_deg=(105.0, 75.0), goal_deg=(130.0, 110.0), objectives=("length", "mu")
    )
    with tempfile.TemporaryDirectory() as tmp:
        html = Path(args.html) if args.html else Path(tmp) / "explorer.html"
        write_explorer(
            html,
            scene,
            maps,
            [paths["length"], paths["mu"]],
            map_key=args.map,
            page_grid=args.page_grid,
        )
        with sync_playwright() as pw:
            ctx = pw.chromium.launch_persistent_context(
                str(Path(tmp) / "profile"),
                executable_path=CHROMIUM,
                headless=True,
                args=ARGS,
                viewport={"width": 1600, "height": 800},
            )
            page = ctx.new_page()
            page.goto(html.resolve().as_uri())
            page.wait_for_selector("body[data-ready='1']", timeout=60_000)
            state: dict[str, object] = {"scale": args.scale}
            if args.mu is not None:
                state["mu"] = args.mu
            if args.angle is not None:
                state["angle"] = args.angle
            page.evaluate("(s) => dexplanExplorer.setState(s)", state)
            page.select_option("#path-select", "1")
            k = paths["mu"].n_waypoints // 2
            page.locator("#path-slider").fill(str(k))
            page.evaluate("() => document.activeElement.blur()")  # no focus ring
            page.mouse.move(0, 0)
            page.wait_for_timeout(500)
            with atomic_path(args.out, suffix=".png") as dest:
                page.screenshot(path=str(dest), full_page=True)
            ctx.close()
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
