"""The explorer page in headless Chromium: it loads offline without console errors, the
maps render, a click on a valid cell redraws the hand there, hovering shows values, the
path slider and the play button move the hand, the map selector and the sheet switch
work. Screenshots go to build/screenshots (see conftest.py)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dexplan.maps import MapSet, compute_maps
from dexplan.mechanics import VALID, analyse
from dexplan.model import Scene, default_scene
from dexplan.planning import Plan, plan_paths
from dexplan.plotting.explorer import write_explorer

Browser = Any  # conftest.Browser: .page (a Playwright page), .url, .errors(), .shot(name)

pytest.importorskip("plotly")

GRID = 81
START, GOAL = (105.0, 75.0), (130.0, 110.0)


@dataclass(frozen=True)
class Page:
    html: Path
    scene: Scene
    maps: MapSet
    paths: list[Plan]
    cell: tuple[int, int]  # a valid cell of sheet "+" well away from the paths


@pytest.fixture(scope="module")
def explorer_page(tmp_path_factory: pytest.TempPathFactory) -> Page:
    scene = default_scene()
    maps = compute_maps(scene, grid=GRID)
    paths = list(
        plan_paths(
            scene, maps, start_deg=START, goal_deg=GOAL, objectives=("length", "mu")
        ).values()
    )
    html = write_explorer(tmp_path_factory.mktemp("page") / "explorer.html", scene, maps, paths)
    # a valid cell with 8 valid neighbours, far (in degrees) from every path point
    v = maps.sheets["+"].valid
    inner = v.copy()
    inner[[0, -1], :] = inner[:, [0, -1]] = False
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            inner[1:-1, 1:-1] &= v[1 + di : GRID - 1 + di, 1 + dj : GRID - 1 + dj]
    ij = np.argwhere(inner)
    th = np.stack([maps.theta1_deg[ij[:, 0]], maps.theta2_deg[ij[:, 1]]], axis=-1)
    pts = np.concatenate([p.theta_deg for p in paths])
    dist = np.hypot(*(th[:, None, :] - pts[None, :, :]).transpose(2, 0, 1)).min(axis=1)
    assert dist.max() > 3.0, "no valid cell away from the paths"
    i, j = (int(x) for x in ij[int(np.argmax(dist))])
    return Page(html, scene, maps, paths, (i, j))


@pytest.fixture
def browser(context: Any, open_explorer: Any, explorer_page: Page) -> Any:
    b = open_explorer(context, explorer_page.html)
    yield b
    b.page.close()
    assert not b.blocked, f"the page asked the network for {b.blocked}"
    assert not b.errors(), f"console errors: {b.errors()}"


def _dataset(b: Browser, div: str) -> dict[str, str]:
    return dict(
        b.page.evaluate(f"() => Object.assign({{}}, document.getElementById('{div}').dataset)")
    )


def _pixel(b: Browser, theta: tuple[float, float]) -> tuple[float, float]:
    """Viewport pixel of joint angles (degrees) on the map."""
    x, y = b.page.evaluate(
        """([t1, t2]) => {
            const d = document.getElementById('map'), r = d.getBoundingClientRect();
            const xa = d._fullLayout.xaxis, ya = d._fullLayout.yaxis;
            return [r.left + xa._offset + xa.l2p(t1), r.top + ya._offset + ya.l2p(t2)];
        }""",
        [theta[0], theta[1]],
    )
    return float(x), float(y)


def _hand_title(b: Browser) -> str:
    return str(b.page.evaluate("() => document.querySelector('#hand .gtitle').textContent"))


def test_page_loads_offline_and_renders_the_maps(browser: Browser, explorer_page: Page) -> None:
    b = browser
    page = b.page
    assert b.url.startswith("file://")
    assert page.title().startswith("dexplan explorer")
    info = page.inner_text("#info")
    assert "paper-figure-1" in info and f"grid {GRID} × {GRID}" in info and "mu = 0" in info
    # plotly drew both plots; the map is a heatmap (an image in the heatmap layer)
    assert page.locator("#map .main-svg").count() >= 1
    assert page.locator("#hand .main-svg").count() >= 1
    assert page.evaluate("() => document.getElementById('map').data[0].type") == "heatmap"
    assert page.locator("#map .heatmaplayer image").count() >= 1
    box = page.locator("#map .heatmaplayer image").first.bounding_box()
    assert box is not None and box["width"] > 300 and box["height"] > 300
    # both paths on the map, with the legend naming them
    legend = page.locator("#map .legend").first.text_content()
    assert "length" in legend and "mu" in legend
    # the hand: palm, two fingers, joints, the object and arrows
    assert page.locator("#hand .scatterlayer .trace").count() >= 8
    ds = _dataset(b, "hand")
    assert ds["source"] == "path" and ds["hasPose"] == "1"
    assert ds["theta"] == ",".join(f"{t:.3f}" for t in explorer_page.paths[0].theta_deg[0])
    assert "waypoint 1 of" in _hand_title(b)
    b.shot("01-loaded")


def test_click_on_a_valid_cell_draws_the_hand_there(browser: Browser, explorer_page: Page) -> None:
    b, page = browser, browser.page
    i, j = explorer_page.cell
    maps = explorer_page.maps
    theta = (float(maps.theta1_deg[i]), float(maps.theta2_deg[j]))
    before = _hand_title(b)
    x, y = _pixel(b, theta)
    page.mouse.move(x, y)
    page.mouse.click(x, y)
    want = f"{theta[0]:.3f},{theta[1]:.3f}"
    page.wait_for_function(f"() => document.getElementById('hand').dataset.theta === '{want}'")
    ds = _dataset(b, "hand")
    assert ds == {
        "theta": want,
        "sheet": "+",
        "label": str(VALID),
        "source": "cell",
        "hasPose": "1",
        "contacts": "1,5,3",  # the formation drawn: the scene's own (1-based vertices)
        "flush": "",  # no edge lies flush on a link at a clicked cell
    }
    title = _hand_title(b)
    assert title != before and f"{theta[0]:.2f}, {theta[1]:.2f}" in title and "4 valid" in title
    # the drawing is the closed-form engine's configuration (float32 on the page)
    geo = page.evaluate("() => dexplanExplorer.geometry(dexplanExplorer.drawn())")
    r = analyse(explorer_page.scene, np.radians(theta), sheet="+")
    np.testing.assert_allclose(geo["contacts"], r.contact_points, atol=2e-5)
    np.testing.assert_allclose(geo["com"], r.pose[:2], atol=2e-5)
    # the readout's "drawn" column shows the cell's values
    rows = page.locator("#readout tbody tr")
    texts = {
        rows.nth(k).locator("td").nth(0).inner_text(): rows.nth(k) for k in range(rows.count())
    }
    shown = float(texts["mu_max"].locator("td").nth(1).inner_text())
    assert shown == pytest.approx(float(r.mu_max), rel=1e-3)
    # the marker on the map sits on the clicked cell
    shapes = page.evaluate("() => document.getElementById('map').layout.shapes")
    assert shapes and shapes[0]["xanchor"] == pytest.approx(theta[0])
    assert shapes[0]["yanchor"] == pytest.approx(theta[1])
    b.shot("02-clicked-cell")


def test_hover_shows_the_values_there(browser: Browser, explorer_page: Page) -> None:
    b, page = browser, browser.page
    page.select_option("#map-select", "mu_max")
    page.wait_for_function("() => document.getElementById('map').dataset.map === 'mu_max'")
    i, j = explorer_page.cell
    maps = explorer_page.maps
    theta = (float(maps.theta1_deg[i]), float(maps.theta2_deg[j]))
    x, y = _pixel(b, theta)
    page.mouse.move(x - 40, y + 30)
    page.wait_for_timeout(150)  # plotly throttles hover events
    page.mouse.move(x, y, steps=4)
    page.wait_for_timeout(150)
    page.mouse.move(x + 0.5, y)
    page.wait_for_selector("#map .hoverlayer .hovertext", timeout=5000)
    hover = page.locator("#map .hoverlayer .hovertext").first.text_content()
    mm = float(maps.sheets["+"].mu_max[i, j])
    assert "label 4 valid" in hover and "mu_max = " in hover
    assert f"{theta[0]:.2f}" in hover and f"{theta[1]:.2f}" in hover
    shown = float(hover.split("mu_max = ")[1].split()[0])
    assert shown == pytest.approx(mm, rel=1e-3)
    cursor = page.locator("#readout tbody tr").nth(1).locator("td").nth(2).inner_text()
    assert cursor == f"{theta[0]:.2f}, {theta[1]:.2f}"
    b.shot("03-hover-mu-max")


def test_path_slider_and_play_move_the_hand(browser: Browser, explorer_page: Page) -> None:
    b, page = browser, browser.page
    p = explorer_page.paths[0]
    k = p.n_waypoints // 2
    page.locator("#path-slider").fill(str(k))
    want = ",".join(f"{t:.3f}" for t in p.theta_deg[k])
    page.wait_for_function(f"() => document.getElementById('hand').dataset.theta === '{want}'")
    assert _dataset(b, "hand")["source"] == "path"
    assert page.inner_text("#path-pos").startswith(f"waypoint {k + 1} / {p.n_waypoints}")
    assert f"waypoint {k + 1} of {p.n_waypoints}" in _hand_title(b)
    shapes = page.evaluate("() => document.getElementById('map').layout.shapes")
    assert shapes[0]["xanchor"] == pytest.approx(p.theta_deg[k, 0])
    b.shot("04-path-slider")
    # another path from the selector, then play: the slider advances to the end
    page.select_option("#path-select", "1")
    q = explorer_page.paths[1]
    page.wait_for_function("() => document.getElementById('path-slider').value === '0'")
    assert page.get_attribute("#path-slider", "max") == str(q.n_waypoints - 1)
    page.click("#play")
    assert "Pause" in page.inner_text("#play")
    page.wait_for_function(
        f"() => document.getElementById('path-slider').value === '{q.n_waypoints - 1}'",
        timeout=20_000,
    )
    page.wait_for_function("() => document.getElementById('play').textContent.includes('Play')")
    want = ",".join(f"{t:.3f}" for t in q.theta_deg[-1])
    assert _dataset(b, "hand")["theta"] == want
    b.shot("05-played-to-the-goal")


def test_every_map_and_both_sheets_render(browser: Browser, explorer_page: Page) -> None:
    b, page = browser, browser.page
    keys = page.eval_on_selector_all("#map-select option", "os => os.map(o => o.value)")
    assert len(keys) == 3 + explorer_page.scene.n_contacts + explorer_page.scene.n_joints
    seen = set()
    for key in keys:
        page.select_option("#map-select", key)
        page.wait_for_function(f"() => document.getElementById('map').dataset.map === '{key}'")
        title = page.locator("#map .gtitle").first.text_content()
        assert title.startswith("sheet +:")
        z = page.evaluate("() => document.getElementById('map').data[0].z")
        finite = [v for row in z for v in row if v is not None]
        assert finite, key
        seen.add((key, round(sum(finite), 6)))
        if key == "normal_force_2":
            b.shot("06-normal-force-palm")
    assert len(seen) == len(keys)  # each map shows its own values
    page.select_option("#map-select", "label")
    page.click("button.sheet[data-sheet='-']")
    page.wait_for_function("() => document.getElementById('map').dataset.sheet === '-'")
    assert page.locator("#map .gtitle").first.text_content().startswith("sheet -:")
    assert page.get_attribute("button.sheet[data-sheet='-']", "aria-pressed") == "true"
    # no path on sheet "-": only the heatmap
    assert page.evaluate("() => document.getElementById('map').data.length") == 1
    b.shot("07-sheet-minus")
    page.click("button.sheet[data-sheet='+']")
    page.wait_for_function("() => document.getElementById('map').dataset.sheet === '+'")
