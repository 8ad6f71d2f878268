"""The explorer page in headless Chromium: it loads offline without console errors, the
maps render on the maps' own grid, a click on a valid cell redraws the hand there,
hovering shows values, the path slider and the play button move the hand, the map
selector and the sheet switch work; the colour scale switch changes the colour bar, the
mu and direction controls recompute the values (as dexplan.mechanics does), the curve
toggles show and hide the xi_i = 0 and limit curves, "no pose" and "infeasible" cells
differ in colour, and the first view is the valid region. Screenshots go to
build/screenshots (see conftest.py)."""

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


def _heatmap(b: Browser, what: str = "z") -> Any:
    """A property of the map's own heatmap (not the white one of the cells without a pose
    under it, nor the overlays)."""
    return b.page.evaluate(
        f"""() => document.getElementById('map').data.find(
            t => t.type === 'heatmap' && t.hovertemplate).{what}"""
    )


def _trace_names(b: Browser) -> list[str]:
    return list(b.page.evaluate("() => document.getElementById('map').data.map(t => t.name || '')"))


def _select_map(b: Browser, key: str) -> None:
    b.page.select_option("#map-select", key)
    b.page.wait_for_function(f"() => document.getElementById('map').dataset.map === '{key}'")


def _readout(b: Browser, column: int = 1) -> dict[str, str]:
    rows = b.page.locator("#readout tbody tr")
    return {
        rows.nth(k).locator("td").nth(0).inner_text(): rows.nth(k)
        .locator("td")
        .nth(column)
        .inner_text()
        for k in range(rows.count())
    }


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
        z = _heatmap(b)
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
    # no path on sheet "-": the heatmap and the limit curves only
    metas = page.evaluate("() => document.getElementById('map').data.map(t => t.meta)")
    assert all(m is None for m in metas)
    assert _heatmap(b, "type") == "heatmap"
    b.shot("07-sheet-minus")
    page.click("button.sheet[data-sheet='+']")
    page.wait_for_function("() => document.getElementById('map').dataset.sheet === '+'")


def test_the_page_grid_is_the_maps_grid(browser: Browser, explorer_page: Page) -> None:
    b, page = browser, browser.page
    grid = page.evaluate("() => dexplanExplorer.data.grid")
    assert grid["page"] == grid["map"] == [GRID, GRID] and grid["capped"] is False
    z = _heatmap(b)
    assert len(z) == GRID and {len(row) for row in z} == {GRID}  # z[j][i]: theta2 rows
    assert f"grid {GRID} × {GRID} (the maps' grid)" in page.inner_text("#info")
    x = _heatmap(b, "x")
    np.testing.assert_allclose(x, explorer_page.maps.theta1_deg)


def test_first_view_is_the_valid_region_and_the_window_button(
    browser: Browser, explorer_page: Page
) -> None:
    b, page = browser, browser.page
    zoom = page.evaluate("() => dexplanExplorer.data.sheets['+'].zoom")
    xr = page.evaluate("() => document.getElementById('map')._fullLayout.xaxis.range")
    yr = page.evaluate("() => document.getElementById('map')._fullLayout.yaxis.range")
    np.testing.assert_allclose(xr, zoom["x"])
    np.testing.assert_allclose(yr, zoom["y"])
    t1, t2 = explorer_page.maps.theta1_deg, explorer_page.maps.theta2_deg
    assert (xr[1] - xr[0]) * (yr[1] - yr[0]) < 0.6 * np.ptp(t1) * np.ptp(t2)
    assert page.get_attribute("button.zoom[data-zoom='valid']", "aria-pressed") == "true"
    page.click("button.zoom[data-zoom='window']")
    page.wait_for_function(
        f"() => document.getElementById('map')._fullLayout.xaxis.range[0] === {t1[0]}"
    )
    yr = page.evaluate("() => document.getElementById('map')._fullLayout.yaxis.range")
    np.testing.assert_allclose(yr, [t2[0], t2[-1]])
    b.shot("08-whole-window")
    page.click("button.zoom[data-zoom='valid']")
    page.wait_for_function(
        f"() => document.getElementById('map')._fullLayout.xaxis.range[0] === {zoom['x'][0]}"
    )


def test_scale_switch_changes_the_colour_bar(browser: Browser) -> None:
    b, page = browser, browser.page
    _select_map(b, "mu_max")
    bar = _heatmap(b, "colorbar")
    assert bar["title"]["text"] == "mu_max (dimensionless)" and "tickvals" not in bar
    linear = _heatmap(b)
    page.click("button.scale[data-scale='log']")
    page.wait_for_function("() => document.getElementById('map').dataset.scale === 'log'")
    assert page.get_attribute("button.scale[data-scale='log']", "aria-pressed") == "true"
    bar = _heatmap(b, "colorbar")
    assert bar["title"]["text"] == "mu_max (dimensionless), log scale"
    assert bar["ticktext"] and len(bar["tickvals"]) == len(bar["ticktext"])
    # each tick names the value at its place on the log scale
    for v, t in zip(bar["tickvals"], bar["ticktext"], strict=True):
        assert float(t) == pytest.approx(10**v, rel=1e-2)
    zmin, zmax = _heatmap(b, "zmin"), _heatmap(b, "zmax")
    assert zmin < np.log10(0.05) < zmax < 0.0  # mu_max from ~0.01 to ~0.5: decades
    logz = _heatmap(b)
    pairs = [
        (a, c) for ra, rc in zip(linear, logz, strict=True) for a, c in zip(ra, rc, strict=True)
    ]
    pos = [(a, c) for a, c in pairs if a is not None and a > 0]
    assert pos and all(c == pytest.approx(np.log10(a), abs=1e-6) for a, c in pos)
    assert "log colour scale" in page.locator("#map .gtitle").first.text_content()
    b.shot("09-mu-max-log")
    # the same scale on another map; back to linear
    _select_map(b, "normal_force_2")
    assert "log scale" in _heatmap(b, "colorbar")["title"]["text"]
    page.click("button.scale[data-scale='linear']")
    page.wait_for_function("() => document.getElementById('map').dataset.scale === 'linear'")
    assert _heatmap(b, "colorbar")["title"]["text"] == "c_n,2 (N)"


def test_overlays_toggle(browser: Browser) -> None:
    b, page = browser, browser.page
    _select_map(b, "mu_max")
    names = _trace_names(b)
    rolling = [n for n in names if n.startswith("ξ")]
    assert rolling and all("= 0 (rolls on" in n for n in rolling)
    assert page.evaluate("() => document.getElementById('map').dataset.overlays") == "rolling"
    assert page.is_enabled("#ov-rolling") and not page.is_enabled("#ov-limits")
    b.shot("10-mu-max-rolling-curves")
    page.uncheck("#ov-rolling")
    page.wait_for_function("() => document.getElementById('map').dataset.overlays === ''")
    assert not [n for n in _trace_names(b) if n.startswith("ξ")]
    page.check("#ov-rolling")
    page.wait_for_function("() => document.getElementById('map').dataset.overlays === 'rolling'")
    # the margin map has them too; the label map the limits and the c_n = 0 curves
    _select_map(b, "velocity_margin_deg")
    assert [n for n in _trace_names(b) if n.startswith("ξ")] == rolling
    _select_map(b, "label")
    names = _trace_names(b)
    assert "fold: det W_n = 0" in names
    assert any(" flush on " in n for n in names) and any(n.startswith("c_n,") for n in names)
    assert not page.is_enabled("#ov-rolling") and page.is_enabled("#ov-limits")
    b.shot("11-label-limits")
    page.uncheck("#ov-limits")
    page.wait_for_function("() => document.getElementById('map').dataset.overlays === 'stability'")
    names = _trace_names(b)
    assert "fold: det W_n = 0" not in names and any(n.startswith("c_n,") for n in names)
    page.uncheck("#ov-stability")
    page.wait_for_function("() => document.getElementById('map').dataset.overlays === ''")
    page.check("#ov-limits")
    page.check("#ov-stability")


def _cell_pixel_colour(b: Browser, theta: tuple[float, float]) -> tuple[int, int, int]:
    from PIL import Image

    x, y = _pixel(b, theta)
    path = b.shot("tmp-pixel")
    with Image.open(path) as im:
        r, g, bb = im.convert("RGB").getpixel((round(x), round(y)))
    return int(r), int(g), int(bb)


def _far_cell(maps: MapSet, mask: np.ndarray, paths: list[Plan]) -> tuple[float, float]:
    """The cell of ``mask`` farthest from the other cells and from the paths."""
    t1, t2 = np.meshgrid(maps.theta1_deg, maps.theta2_deg, indexing="ij")
    inside = np.argwhere(mask)
    outside = np.argwhere(~mask)
    pts = np.concatenate([p.theta_deg for p in paths])
    th = np.stack([t1[tuple(inside.T)], t2[tuple(inside.T)]], -1)
    other = np.stack([t1[tuple(outside.T)], t2[tuple(outside.T)]], -1)
    d = np.min(np.hypot(*(th[:, None] - other[None]).transpose(2, 0, 1)), axis=1)
    d = np.minimum(d, np.min(np.hypot(*(th[:, None] - pts[None]).transpose(2, 0, 1)), axis=1))
    # and away from the window's edges (edge cells are half drawn)
    lo = np.array([maps.theta1_deg[0], maps.theta2_deg[0]])
    hi = np.array([maps.theta1_deg[-1], maps.theta2_deg[-1]])
    d = np.minimum(d, np.minimum(th - lo, hi - th).min(axis=1))
    k = int(np.argmax(d))
    return float(th[k, 0]), float(th[k, 1])


def test_no_pose_and_infeasible_have_different_colours(
    browser: Browser, explorer_page: Page
) -> None:
    from dexplan.plotting.explorer import explorer_data

    b, page = browser, browser.page
    maps = explorer_page.maps
    sm = maps.sheets["+"]
    no_pose = ~np.isfinite(sm.pose[..., 0])
    infeasible = (sm.label == 1) & ~no_pose
    bar = _heatmap(b, "colorbar")
    assert bar["ticktext"][:2] == ["no pose", "1 infeasible"]
    page.uncheck("#ov-limits")  # nothing drawn over the cells
    page.uncheck("#ov-stability")
    page.click("button.zoom[data-zoom='window']")
    page.wait_for_function("() => document.getElementById('map').dataset.overlays === ''")
    page.wait_for_timeout(300)
    doc = explorer_data(explorer_page.scene, maps)
    colours = {}
    for name, mask in (("no pose", no_pose), ("infeasible", infeasible)):
        theta = _far_cell(maps, mask, explorer_page.paths)
        colours[name] = _cell_pixel_colour(b, theta)
    assert colours["no pose"] != colours["infeasible"]
    assert colours["no pose"] == (255, 255, 255)
    want = doc["label_colours"]["1"].lstrip("#")
    assert colours["infeasible"] == tuple(int(want[k : k + 2], 16) for k in (0, 2, 4))
    b.shot("12-no-pose-and-infeasible")
    # on a quantity map: no pose white, a pose but not valid grey, each in the legend
    _select_map(b, "mu_max")
    page.wait_for_timeout(300)
    names = _trace_names(b)
    assert "no pose" in names and "pose, not valid" in names
    theta = _far_cell(maps, no_pose, explorer_page.paths)
    assert _cell_pixel_colour(b, theta) == (255, 255, 255)
    theta = _far_cell(maps, infeasible, explorer_page.paths)
    grey = doc["not_valid_colour"].lstrip("#")
    assert _cell_pixel_colour(b, theta) == tuple(int(grey[k : k + 2], 16) for k in (0, 2, 4))


def test_mu_and_direction_controls_recompute_the_values(
    browser: Browser, explorer_page: Page
) -> None:
    b, page = browser, browser.page
    i, j = explorer_page.cell
    maps, scene = explorer_page.maps, explorer_page.scene
    theta = (float(maps.theta1_deg[i]), float(maps.theta2_deg[j]))
    x, y = _pixel(b, theta)
    page.mouse.click(x, y)
    want = f"{theta[0]:.3f},{theta[1]:.3f}"
    page.wait_for_function(f"() => document.getElementById('hand').dataset.theta === '{want}'")
    assert "the maps'" in page.inner_text("#state-note")
    rows = _readout(b)
    assert float(rows["mu_max"]) == pytest.approx(float(maps.sheets["+"].mu_max[i, j]), rel=1e-3)
    _select_map(b, "normal_force_2")
    # mu = 0.3: the forces of the all-sliding mode of the maps' direction
    page.fill("#mu-input", "0.3")
    page.press("#mu-input", "Enter")
    page.wait_for_function("() => dexplanExplorer.state().mu === 0.3")
    page.wait_for_function(
        "() => document.getElementById('state-note').textContent.includes('Recomputed')"
    )
    r = analyse(scene, np.radians(theta), sheet="+", mu=0.3)
    rows = _readout(b)
    for k in range(3):
        key = next(n for n in rows if n.startswith(f"c_n,{k + 1} "))
        assert float(rows[key]) == pytest.approx(float(r.normal_forces[k]), rel=2e-3)
    assert "forces at mu = 0.3" in _hand_title(b)
    assert "recomputed on the page: mu = 0.3" in page.locator("#map .gtitle").first.text_content()
    assert "Not on the page" in page.inner_text("#state-note")
    b.shot("13-mu-0.3-force")
    # the direction: -135 deg is (-1, -1): mu_max and the margin of the reversed motion
    page.fill("#dir-input", "-135")
    page.press("#dir-input", "Enter")
    page.wait_for_function("() => dexplanExplorer.state().w[0] < 0")
    w = (np.cos(np.radians(-135.0)), np.sin(np.radians(-135.0)))
    r2 = analyse(scene, np.radians(theta), sheet="+", mu=0.3, joint_velocity=w)
    rows = _readout(b)
    assert float(rows["mu_max"]) == pytest.approx(float(r2.mu_max), rel=1e-3)
    assert float(rows["velocity margin (°)"]) == pytest.approx(
        float(r2.velocity_margin_deg), rel=1e-3
    )
    xi = [float(v) for v in rows["ξ, unit joint velocity"].split(", ")]
    np.testing.assert_allclose(xi, r2.xi, rtol=2e-3, atol=1e-4)
    assert float(r2.mu_max) != pytest.approx(float(r.mu_max), rel=1e-2)
    assert "w = (-0.707, -0.707)" in page.inner_text("#dir-text")
    _select_map(b, "mu_max")
    b.shot("14-direction-minus-135")
    # the maps' state again: the maps' values
    page.click("#reset-state")
    page.wait_for_function("() => dexplanExplorer.state().mu === 0")
    rows = _readout(b)
    assert float(rows["mu_max"]) == pytest.approx(float(maps.sheets["+"].mu_max[i, j]), rel=1e-3)
    assert "the maps'" in page.inner_text("#dir-text")
