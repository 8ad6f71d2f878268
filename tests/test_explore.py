"""The explorer page (dexplan explore) and the plan animation (dexplan animate).

Fast checks only: the page's embedded data decodes to the maps and the paths, the HTML
is self-contained and of a reasonable size, the animation is a GIF with the expected
frames. The page's behaviour in a real browser is tested by tests/browser
(``make test-browser``).
"""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

import dexplan.cli as cli
from dexplan.errors import ConfigurationError
from dexplan.maps import MapSet, compute_maps
from dexplan.maps.modes import ModeMap, compute_mode_map, mode_label
from dexplan.mechanics import SHEETS, analyse
from dexplan.mechanics.modes import AMBIGUOUS, JAM, mode_code
from dexplan.model import Scene, default_scene, scene_from_dict, scene_from_toml, scene_to_toml
from dexplan.planning import Plan, plan_paths
from dexplan.plotting import animate, explorer
from dexplan.plotting.modes import AMBIGUOUS_COLOUR, JAM_COLOUR, MAX_MODE_COLOURS, MODE_COLOURS

START, GOAL = (105.0, 75.0), (130.0, 110.0)


@pytest.fixture(scope="module")
def maps41(scene: Scene) -> MapSet:
    return compute_maps(scene, grid=41, workers=1)


@pytest.fixture(scope="module")
def paths41(scene: Scene, maps41: MapSet) -> list[Plan]:
    planned = plan_paths(scene, maps41, start_deg=START, goal_deg=GOAL, objectives=("length", "mu"))
    return list(planned.values())


@pytest.fixture(scope="module")
def modes41(scene: Scene) -> ModeMap:
    """Equal mu = 0.5 in the nominal direction (above mu_max on most of the valid region)."""
    return compute_mode_map(scene, grid=41, mu=0.5, workers=1)


def _floats(s: str | None, width: int) -> np.ndarray:
    assert s is not None
    return explorer.unpack(s, "<f4").reshape(-1, width)


def _bytes(s: str) -> np.ndarray:
    return explorer.unpack(s, "u1")


def _modes(doc: dict[str, Any], sheet: str) -> np.ndarray:
    return explorer.unpack(doc["mode_map"]["sheets"][sheet]["mode"], "i1")


def _page_data(text: str) -> dict[str, Any]:
    m = re.search(r'<script type="application/json" id="dexplan-data">(.*?)</script>', text, re.S)
    assert m is not None, "no embedded data"
    return json.loads(m.group(1))


# ----------------------------------------------------------------------------
# the data document
# ----------------------------------------------------------------------------


def test_page_indices_keep_both_ends_and_an_even_stride() -> None:
    assert explorer.page_indices(401, 201).tolist() == list(range(0, 401, 2))
    assert explorer.page_indices(41, 11).tolist() == list(range(0, 41, 4))
    idx = explorer.page_indices(500, 201)
    assert idx[0] == 0 and idx[-1] == 499 and idx.size == 201
    assert np.all(np.diff(idx) > 0)
    assert explorer.page_indices(7, 201).tolist() == list(range(7))
    with pytest.raises(ConfigurationError, match="page grid"):
        explorer.page_indices(10, 1)


def test_data_holds_both_sheets_and_every_quantity(scene: Scene, maps41: MapSet) -> None:
    doc = explorer.explorer_data(scene, maps41)
    assert doc["grid"]["page"] == [41, 41] and doc["grid"]["map"] == [41, 41]
    assert doc["grid"]["theta1_deg"] == maps41.theta1_deg.tolist()
    keys = [m["key"] for m in doc["maps"]]
    assert keys == [
        "label",
        "mu_max",
        "velocity_margin_deg",
        "normal_force_1",
        "normal_force_2",
        "normal_force_3",
        "joint_torque_1",
        "joint_torque_2",
    ]
    assert sorted(doc["sheets"]) == sorted(SHEETS)
    for sheet in SHEETS:
        sm = maps41.sheets[sheet]
        d = doc["sheets"][sheet]
        assert np.array_equal(_bytes(d["label"]), sm.label.reshape(-1))
        has_pose = np.all(np.isfinite(sm.pose), axis=-1).reshape(-1)
        assert np.array_equal(_bytes(d["has_pose"]).astype(bool), has_pose)
        assert d["n_pose"] == int(has_pose.sum()) > 0
        assert d["n_valid"] == int(sm.valid.sum())
        v = d["values"]
        for name, width in (
            ("pose", 3),
            ("mu_max", 1),
            ("velocity_margin_deg", 1),
            ("normal_forces", 3),
            ("joint_torques", 2),
        ):
            got = _floats(v[name], width)
            want = getattr(sm, name).reshape(has_pose.size, width)[has_pose].astype(np.float32)
            np.testing.assert_array_equal(got, want, err_msg=f"{sheet} {name}")
        assert v["tangential_forces"] is None  # mu = 0: identically zero, not embedded
        # colour ranges lie within the values over the valid region
        mm = sm.mu_max[sm.valid & np.isfinite(sm.mu_max)]
        r = d["ranges"]["mu_max"]
        if mm.size:
            assert r["zmin"] == 0.0 and 0.0 < r["zmax"] <= mm.max()
    # the sheet shown first is the one with more valid cells; the initial cell is valid
    assert doc["initial_sheet"] == "+"
    ini = doc["initial"]
    assert maps41.sheets[ini["sheet"]].label[ini["i"], ini["j"]] == 4


def test_tangential_forces_are_embedded_with_friction(scene: Scene) -> None:
    maps = compute_maps(scene, grid=21, mu=0.3, workers=1)
    d = explorer.explorer_data(scene, maps)["sheets"]["+"]
    has_pose = _bytes(d["has_pose"]).astype(bool)
    got = _floats(d["values"]["tangential_forces"], 3)
    want = maps.sheets["+"].tangential_forces.reshape(-1, 3)[has_pose].astype(np.float32)
    np.testing.assert_array_equal(got, want)
    assert np.any(got != 0)


def test_page_grid_takes_every_kth_map_point(scene: Scene, maps41: MapSet) -> None:
    doc = explorer.explorer_data(scene, maps41, page_grid=11)
    assert doc["grid"]["page"] == [11, 11] and doc["grid"]["stride"] == [4, 4]
    assert doc["grid"]["theta2_deg"] == maps41.theta2_deg[::4].tolist()
    for sheet in SHEETS:
        sub = maps41.sheets[sheet].label[::4, ::4]
        assert np.array_equal(_bytes(doc["sheets"][sheet]["label"]), sub.reshape(-1))


def test_page_grid_is_the_maps_grid_by_default(scene: Scene, maps41: MapSet) -> None:
    assert explorer.PAGE_GRID is None
    doc = explorer.explorer_data(scene, maps41)
    assert doc["grid"]["page"] == doc["grid"]["map"] == [41, 41]
    assert doc["grid"]["capped"] is False and doc["grid"]["stride"] == [1, 1]
    capped = explorer.explorer_data(scene, maps41, page_grid=21)
    assert capped["grid"]["capped"] is True and capped["grid"]["cap"] == 21
    # a cap above the maps' grid changes nothing
    assert explorer.explorer_data(scene, maps41, page_grid=500)["grid"]["capped"] is False


@pytest.mark.parametrize(
    ("values", "dtype"),
    [
        (np.array([0.5, -1.25, np.inf, np.nan], dtype="<f4"), "<f4"),
        (np.arange(1000, dtype="<u4") * 7, "<u4"),
        (np.array([3, 0, 4, 1], dtype="u1"), "u1"),
        (np.array([-3, 2, -1], dtype="<i1"), "<i1"),
        (np.zeros(0, dtype="<u2"), "<u2"),
    ],
)
def test_packed_arrays_round_trip(values: np.ndarray, dtype: str) -> None:
    s = explorer.pack(values, dtype)
    assert s.startswith(f"{explorer.PACKED_PREFIX}{np.dtype(dtype).itemsize}:")
    json.dumps(s)  # plain text
    np.testing.assert_array_equal(explorer.unpack(s, dtype), values)
    with pytest.raises(ValueError, match="bytes"):
        explorer.unpack(s, "<f8")


def _page_values(doc: dict[str, Any], sheet: str, mu: float, w: Any) -> dict[str, np.ndarray]:
    """What the page's script computes from the direction data (app.js dirValues), in
    NumPy: xi = K w, the margin, mu_max from the sign pattern, the all-sliding forces by
    solving (W_n - mu W_t Xi R) c_n = -g_ext, the torques from their linear form."""
    d = doc["sheets"][sheet]["directional"]
    c = doc["controls"]
    n = d["n"]
    k = explorer.unpack(d["k"], "<f4").reshape(n, 3, 2).astype(float)
    w = np.asarray(w, dtype=float) / np.hypot(*w)
    xi = k @ w
    kn = np.linalg.norm(k, axis=-1)
    margin = np.degrees(np.arcsin(np.clip(np.abs(xi) / kn, 0, 1))).min(-1)
    pattern = ((xi > 0) * (1 << np.arange(3))).sum(-1)
    table = explorer.unpack(d["mu_max"], "<f4").reshape(n, 8)
    mu_max = table[np.arange(n), pattern]
    wn = explorer.unpack(d["wn"], "<f4").reshape(n, 3, 3).astype(float)
    wt = explorer.unpack(d["wt"], "<f4").reshape(n, 3, 3).astype(float)
    f = mu * np.asarray(c["ratio"]) * np.sign(xi)
    rhs = -np.broadcast_to(np.asarray(c["g_ext"], dtype=float), (n, 3))[..., None]
    cn = np.linalg.solve(wn - wt * f[:, None, :], rhs)[..., 0]
    ct = -f * cn
    tau = explorer.unpack(d["tau0"], "<f4").reshape(n, 2)
    tau = tau + np.einsum("njc,nc->nj", explorer.unpack(d["tau_n"], "<f4").reshape(n, 2, 3), cn)
    tau = tau + np.einsum("njc,nc->nj", explorer.unpack(d["tau_t"], "<f4").reshape(n, 2, 3), ct)
    cells = explorer.unpack(d["cells"], "<u4")
    return {"cells": cells, "xi": xi, "margin": margin, "mu_max": mu_max, "cn": cn, "ct": ct,
            "tau": tau}  # fmt: skip


@pytest.mark.parametrize(("mu", "w"), [(0.0, (1.0, 1.0)), (0.3, (1.0, 1.0)), (0.2, (-1.0, 0.3))])
def test_direction_data_give_the_mechanics_at_any_mu_and_direction(
    scene: Scene, mu: float, w: tuple[float, float]
) -> None:
    """At the valid cells (and around them) the direction data reproduce
    dexplan.mechanics.analyse at any friction and joint-velocity direction (float32 data)."""
    maps = compute_maps(scene, grid=41, mu=0.3, workers=1)
    doc = explorer.explorer_data(scene, maps)
    assert doc["controls"]["available"] and doc["controls"]["mu"] == 0.3
    assert doc["controls"]["ring"] == explorer.DIRECTION_RING
    for sheet in SHEETS:
        v = _page_values(doc, sheet, mu, w)
        cells = v["cells"]
        i, j = np.divmod(cells.astype(int), 41)
        valid = maps.sheets[sheet].valid[i, j]
        assert valid.sum() == maps.sheets[sheet].valid.sum() > 0  # every valid cell
        assert np.all(np.isfinite(maps.sheets[sheet].pose[i, j, 0]))  # ring: with a pose
        theta = np.radians(np.stack([maps.theta1_deg[i], maps.theta2_deg[j]], -1))
        r = analyse(scene, theta, sheet=sheet, mu=mu, joint_velocity=w)
        ok = valid & np.all(np.abs(r.xi) > 1e-4, axis=-1)  # signs of xi safely decided
        np.testing.assert_allclose(v["xi"][ok], r.xi[ok], rtol=1e-4, atol=1e-5)
        np.testing.assert_allclose(v["margin"][ok], r.velocity_margin_deg[ok], rtol=1e-3)
        np.testing.assert_allclose(v["mu_max"][ok], r.mu_max[ok], rtol=1e-5)
        for name, want in (("cn", r.normal_forces), ("ct", r.tangential_forces),
                           ("tau", r.joint_torques)):  # fmt: skip
            np.testing.assert_allclose(v[name][ok], want[ok], rtol=1e-3, atol=1e-4, err_msg=name)
        if mu == 0.3 and w == (1.0, 1.0):  # the maps' own state: the maps' values
            sm = maps.sheets[sheet]
            np.testing.assert_allclose(v["mu_max"][ok], sm.mu_max[i, j][ok], rtol=1e-5)
            np.testing.assert_allclose(v["cn"][ok], sm.normal_forces[i, j][ok], rtol=1e-3)


def test_limit_curves_lie_on_their_limits(scene: Scene, maps41: MapSet) -> None:
    from dexplan.mechanics import sheet_geometry

    for sheet in SHEETS:
        curves = explorer.limit_curves(scene, maps41, sheet)
        kinds = [(c["kind"], c["contact"]) for c in curves]
        assert len(set(kinds)) == len(kinds) and ("fold", None) in kinds
        assert {k for k, _ in kinds} <= set(explorer.LIMIT_KINDS)
        assert any(k == "stability" for k, _ in kinds)
        assert any(k in ("flush_next", "flush_prev", "link_start", "link_end") for k, _ in kinds)
        for c in curves:
            xy = explorer.unpack(c["xy"], "<f4").reshape(-1, 2).astype(float)
            pts = xy[np.all(np.isfinite(xy), axis=1)]
            assert pts.shape[0] >= 2
            assert np.all((pts[:, 0] >= 60 - 1e-3) & (pts[:, 0] <= 160 + 1e-3))
            if c["kind"] in ("fold", "stability"):
                continue
            g = sheet_geometry(scene, np.radians(pts), sheet=sheet)
            i = c["contact"]
            fields = {
                "flush_next": g.f_next[:, i],
                "flush_prev": g.f_prev[:, i],
                "link_start": g.extent[:, i],
                "link_end": g.length[i] - g.extent[:, i],
            }
            f = fields[c["kind"]]
            have = np.isfinite(f)
            # linear interpolation between grid points: zero to within the grid's curvature
            assert np.median(np.abs(f[have])) < 2e-3 * scene.length_scale, c


def test_first_view_is_the_valid_region_with_a_margin(
    scene: Scene, maps41: MapSet, paths41: list[Plan]
) -> None:
    doc = explorer.explorer_data(scene, maps41, paths41)
    for sheet in SHEETS:
        z = doc["sheets"][sheet]["zoom"]
        v = maps41.sheets[sheet].valid
        t1, t2 = maps41.theta1_deg[v.any(1)], maps41.theta2_deg[v.any(0)]
        assert z["whole"] is False
        assert 60 <= z["x"][0] <= t1.min() and t1.max() <= z["x"][1] <= 160
        assert 40 <= z["y"][0] <= t2.min() and t2.max() <= z["y"][1] <= 140
        # a margin on every side that is not the window's edge
        assert z["x"][0] == 60 or z["x"][0] < t1.min() - 2
        assert z["y"][1] == 140 or z["y"][1] > t2.max() + 2
        if sheet == "+":
            for p in paths41:
                assert np.all((p.theta_deg[:, 0] > z["x"][0]) & (p.theta_deg[:, 0] < z["x"][1]))
            # the box is smaller than the window: the valid region fills more of it
            area = (z["x"][1] - z["x"][0]) * (z["y"][1] - z["y"][0])
            assert area < 0.6 * 100 * 100


def test_no_pose_and_infeasible_and_the_colour_bars_with_units(
    scene: Scene, maps41: MapSet
) -> None:
    doc = explorer.explorer_data(scene, maps41)
    scale = doc["label_colourscale"]
    bands = [scale[2 * k][1] for k in range(5)]  # codes 0 (no pose), 1-4 (labels)
    assert len(scale) == 10 and len(set(bands)) == 5
    assert bands[0] == doc["no_pose_colour"] != bands[1]
    assert doc["no_pose_colour"] != doc["not_valid_colour"] != doc["unbounded_colour"]
    assert doc["unbounded_colour"] != doc["no_pose_colour"]
    bars = {m["key"]: m.get("bar") for m in doc["maps"]}
    assert bars["mu_max"] == "mu_max (dimensionless)"
    assert bars["velocity_margin_deg"] == "velocity margin (deg)"
    assert bars["normal_force_2"] == "c_n,2 (N)" and bars["joint_torque_1"] == "tau_1 (N m)"
    deps = {m["key"]: m.get("depends") for m in doc["maps"]}
    assert deps["label"] is None and deps["mu_max"] == "direction"
    assert deps["normal_force_1"] == deps["joint_torque_2"] == "mu_direction"


def test_paths_are_embedded_with_their_own_values(
    scene: Scene, maps41: MapSet, paths41: list[Plan]
) -> None:
    doc = explorer.explorer_data(scene, maps41, paths41)
    assert [p["objective"] for p in doc["paths"]] == ["length", "mu"]
    assert doc["initial"] == {"path": 0, "waypoint": 0}
    # asked for the other sheet: it is shown first, with a cell of it drawn
    other = explorer.explorer_data(scene, maps41, paths41, sheet="-")
    assert other["initial_sheet"] == "-" and other["initial"]["sheet"] == "-"
    for entry, p in zip(doc["paths"], paths41, strict=True):
        assert entry["sheet"] == p.sheet == "+"
        assert entry["n_waypoints"] == p.n_waypoints == len(entry["theta_deg"])
        np.testing.assert_array_equal(entry["theta_deg"], p.theta_deg)
        np.testing.assert_array_equal(entry["pose"], p.pose)
        np.testing.assert_array_equal(entry["normal_forces"], p.normal_forces)
        mm = [np.inf if m is None else m for m in entry["mu_max"]]
        np.testing.assert_array_equal(mm, p.mu_max)
        assert entry["objective"] in entry["label"]
    # the fixed view of the hand drawing holds the palm, the joints and every path pose
    xr, yr = doc["view"]["x"], doc["view"]["y"]
    for p in paths41:
        phi = np.radians(p.pose[:, 2])[:, None]
        off = scene.object.offsets
        vx = p.pose[:, :1] + np.cos(phi) * off[:, 0] - np.sin(phi) * off[:, 1]
        vy = p.pose[:, 1:2] + np.sin(phi) * off[:, 0] + np.cos(phi) * off[:, 1]
        assert xr[0] < vx.min() and vx.max() < xr[1]
        assert yr[0] < vy.min() and vy.max() < yr[1]
    for q in (scene.palm.start, scene.palm.end, *(f.joint for f in scene.fingers)):
        assert xr[0] < q[0] < xr[1] and yr[0] < q[1] < yr[1]
    assert doc["force_scale"]["force_per_unit"] > 0


def test_bad_arguments_are_named(scene: Scene, maps41: MapSet) -> None:
    with pytest.raises(ConfigurationError, match="map must be one of"):
        explorer.explorer_data(scene, maps41, map_key="torque")
    with pytest.raises(ConfigurationError, match="sheet"):
        explorer.explorer_data(scene, maps41, sheet="0")
    with pytest.raises(ConfigurationError, match="page grid"):
        explorer.explorer_data(scene, maps41, page_grid=1)
    # a scene whose contacts differ: vertex 1 on the palm, vertex 5 on finger1
    d = {
        "object": {"vertices": scene.object.vertices.tolist(), "mass": 1.0},
        "palm": {"from": [-2.2, 0.0], "to": [2.2, 0.0], "side": "left"},
        "fingers": [
            {"name": f.name, "joint": f.joint.tolist(), "length": f.length, "side": f.side,
             "link_mass": f.link_mass, "link_center": f.link_center}
            for f in scene.fingers
        ],
        "contacts": [{"vertex": 1, "link": "palm"}, {"vertex": 5, "link": "finger1"},
                     {"vertex": 3, "link": "finger2"}],
    }  # fmt: skip
    other = scene_from_dict(d)
    with pytest.raises(ConfigurationError, match="do not belong"):
        explorer.explorer_data(other, maps41)


# ----------------------------------------------------------------------------
# the contact-mode layer
# ----------------------------------------------------------------------------


def test_mode_layer_holds_the_mode_map_codes_and_counts(
    scene: Scene, maps41: MapSet, modes41: ModeMap
) -> None:
    doc = explorer.explorer_data(scene, maps41, mode_map=modes41)
    spec = {m["key"]: m for m in doc["maps"]}["contact_mode"]
    assert spec["categorical"] is True and "field" not in spec
    assert [m["key"] for m in doc["maps"]][:2] == ["label", "contact_mode"]
    mm = doc["mode_map"]
    assert mm["friction"] == [0.5, 0.5, 0.5] and mm["friction_text"] == "0.5"
    np.testing.assert_array_equal(mm["joint_velocity"], modes41.joint_velocity)
    np.testing.assert_allclose(mm["joint_velocity"], maps41.joint_velocity)
    assert mm["grid"] == {"map": [41, 41], "same_as_maps": True}
    for sheet in SHEETS:  # every page cell is the mode map's value there
        np.testing.assert_array_equal(_modes(doc, sheet), modes41.sheets[sheet].mode.reshape(-1))
    cats = mm["categories"]
    # one category per value the mode map takes (no "other" at this size), and the
    # counts on the page are the mode map's own
    values = set(np.unique(np.concatenate([modes41.sheets[s].mode.ravel() for s in SHEETS])))
    assert len(values) - 3 <= MAX_MODE_COLOURS
    assert sorted(v for c in cats for v in c["values"]) == sorted(values | {JAM, AMBIGUOUS})
    by_code = {c["code"]: c for c in cats}
    for sheet in SHEETS:
        want = modes41.counts(sheet)
        got = {code: c["counts"][sheet] for code, c in by_code.items() if c["counts"][sheet]}
        assert got == want, sheet
    for c in cats:
        assert c["code"] == mode_label(c["values"][0])
    # colours: the modes most frequent over both sheets first, in modes.png's palette
    both = np.concatenate([modes41.sheets[s].mode.ravel() for s in SHEETS])
    n = {c["values"][0]: int((both == c["values"][0]).sum()) for c in cats}
    modes = [c for c in cats if c["values"][0] >= 0]
    assert [c["colour"] for c in modes] == list(MODE_COLOURS[: len(modes)])
    ns = [n[c["values"][0]] for c in modes]
    assert ns == sorted(ns, reverse=True)
    assert [c["code"] for c in cats[len(modes) :]] == ["ambiguous", "jam", "no pose"]
    assert by_code["jam"]["colour"] == JAM_COLOUR
    assert by_code["ambiguous"]["colour"] == AMBIGUOUS_COLOUR
    # the ambiguous cells name their consistent modes, from the masks
    for sheet in SHEETS:
        part = mm["sheets"][sheet]
        cells = explorer.unpack(part["ambiguous_cells"], "<u4")
        sets = explorer.unpack(part["ambiguous_set"], "<u2")
        mode, mask = modes41.sheets[sheet].mode.reshape(-1), modes41.sheets[sheet].mask.ravel()
        np.testing.assert_array_equal(cells, np.flatnonzero(mode == AMBIGUOUS))
        assert cells.size == modes41.counts(sheet).get("ambiguous", 0)
        for c, k in zip(cells.tolist(), sets.tolist(), strict=True):
            codes = mm["ambiguous_sets"][k]
            assert len(codes) >= 2
            assert codes == [mode_code(b) for b in range(64) if (int(mask[c]) >> b) & 1]


def test_mode_layer_names_the_modes_and_the_friction(
    scene: Scene, maps41: MapSet, modes41: ModeMap
) -> None:
    mm = explorer.explorer_data(scene, maps41, mode_map=modes41)["mode_map"]
    by_code = {c["code"]: c for c in mm["categories"]}
    assert (
        by_code["0+x"]["meaning"] == "1 finger1 sticks, 2 palm slides along +t, 3 finger2 separates"
    )
    assert by_code["---"]["meaning"] == (
        "1 finger1 slides along -t, 2 palm slides along -t, 3 finger2 slides along -t"
    )
    assert by_code["jam"]["meaning"].startswith("no consistent mode")
    assert by_code["ambiguous"]["meaning"] == "several consistent modes"
    assert mm["contact_links"] == ["finger1", "palm", "finger2"]
    assert mm["letters"] == {
        "+": "slides along +t",
        "-": "slides along -t",
        "0": "sticks",
        "x": "separates",
    }
    assert mm["letter_order"] == "+-0x"
    assert "contact order (finger1, palm, finger2)" in mm["explanation"]
    # mu = 0.5 is above mu_max on most of the valid region, and the title says so
    sm = maps41.sheets["+"]
    above = float(np.mean(sm.mu_max[sm.valid] < 0.5))
    assert mm["above_mu_max"]["+"] == pytest.approx(above) and above > 0.5
    assert mm["title"] == "contact modes at mu = 0.5, beyond mu_max"
    # within the friction bound: no such note; per-contact friction: no comparison
    low = compute_mode_map(scene, grid=41, mu=0.0, workers=1)
    mm0 = explorer.explorer_data(scene, maps41, mode_map=low)["mode_map"]
    assert mm0["title"] == "contact modes at mu = 0" and mm0["above_mu_max"]["+"] == 0.0
    mixed = compute_mode_map(scene, grid=41, mu=[0.1, 0.5, 0.3], workers=1)
    mmx = explorer.explorer_data(scene, maps41, mode_map=mixed)["mode_map"]
    assert mmx["title"] == "contact modes at mu = (0.1, 0.5, 0.3)"
    assert mmx["above_mu_max"] == {"+": None, "-": None}


def test_mode_layer_on_other_grids_takes_the_nearest_points(
    scene: Scene, maps41: MapSet, modes41: ModeMap
) -> None:
    coarse = explorer.explorer_data(scene, maps41, page_grid=11, mode_map=modes41)
    for sheet in SHEETS:
        sub = modes41.sheets[sheet].mode[::4, ::4]
        np.testing.assert_array_equal(_modes(coarse, sheet), sub.reshape(-1))
        want = {mode_label(v): int((sub == v).sum()) for v in np.unique(sub)}
        got = {
            c["code"]: c["counts"][sheet]
            for c in coarse["mode_map"]["categories"]
            if c["counts"][sheet]
        }
        assert got == want
    # a mode map on its own grid: each page cell takes the nearest mode-map point
    other = compute_mode_map(scene, grid=(31, 26), mu=0.5, workers=1)
    doc = explorer.explorer_data(scene, maps41, mode_map=other)
    assert doc["mode_map"]["grid"] == {"map": [31, 26], "same_as_maps": False}
    i = np.abs(other.theta1_deg[None, :] - maps41.theta1_deg[:, None]).argmin(axis=1)
    j = np.abs(other.theta2_deg[None, :] - maps41.theta2_deg[:, None]).argmin(axis=1)
    for sheet in SHEETS:
        want = other.sheets[sheet].mode[np.ix_(i, j)]
        np.testing.assert_array_equal(_modes(doc, sheet), want.reshape(-1))
    # one that does not cover the maps' window, or of another scene, is refused
    small = compute_mode_map(scene, theta1=(90.0, 120.0), grid=11, mu=0.5, workers=1)
    with pytest.raises(ConfigurationError, match="does not cover"):
        explorer.explorer_data(scene, maps41, mode_map=small)
    with pytest.raises(ConfigurationError, match="does not belong"):
        explorer.explorer_data(
            scene, maps41, mode_map=replace(modes41, contact_links=("palm", "finger1", "finger2"))
        )


def test_mode_layer_groups_the_rarer_modes(
    scene: Scene, maps41: MapSet, modes41: ModeMap, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Past the palette's colours (2 here) the rarer modes share one category, "other"."""
    from dexplan.plotting.explorer import data as explorer_data_module

    monkeypatch.setattr(explorer_data_module, "MAX_MODE_COLOURS", 2)
    cats = explorer.explorer_data(scene, maps41, mode_map=modes41)["mode_map"]["categories"]
    assert [c["code"] for c in cats][2:] == ["other", "ambiguous", "jam", "no pose"]
    other = cats[2]
    assert other["colour"] == explorer.OTHER_MODES_COLOUR and len(other["values"]) >= 2
    for sheet in SHEETS:
        mode = modes41.sheets[sheet].mode
        assert other["counts"][sheet] == int(np.isin(mode, other["values"]).sum())
    assert all(mode_code(v) in other["meaning"] for v in other["values"])


def test_page_without_a_mode_map_has_no_mode_layer(scene: Scene, maps41: MapSet) -> None:
    doc = explorer.explorer_data(scene, maps41)
    assert doc["mode_map"] is None
    assert "contact_mode" not in [m["key"] for m in doc["maps"]]
    with pytest.raises(ConfigurationError, match="map must be one of"):
        explorer.explorer_data(scene, maps41, map_key="contact_mode")
    assert doc["version"] == explorer.DATA_VERSION == 4
    assert doc["formations"] is None


def test_html_with_a_mode_map(scene: Scene, maps41: MapSet, modes41: ModeMap) -> None:
    pytest.importorskip("plotly")
    text = explorer.explorer_html(scene, maps41, mode_map=modes41, map_key="contact_mode")
    doc = _page_data(text)
    assert doc == explorer.explorer_data(scene, maps41, mode_map=modes41, map_key="contact_mode")
    assert doc["initial_map"] == "contact_mode"
    head = re.search(r'<p id="info">(.*?)</p>', text, re.S)
    assert head is not None
    assert "contact modes at <b>mu = 0.5</b>, joint velocity (0.707, 0.707)" in head.group(1)
    assert text.count("<script") == 3
    # the app draws the layer: categories as flat bands, the valid region outlined, and
    # the letters named in the title
    assert "modeLayer" in text and 'type: "contour"' in text and "one letter per contact" in text
    plain = re.search(r'<p id="info">(.*?)</p>', explorer.explorer_html(scene, maps41), re.S)
    assert plain is not None and "contact modes at" not in plain.group(1)


# ----------------------------------------------------------------------------
# the HTML page
# ----------------------------------------------------------------------------


def test_html_is_self_contained(
    scene: Scene, maps41: MapSet, paths41: list[Plan], tmp_path: Path
) -> None:
    pytest.importorskip("plotly")
    out = explorer.write_explorer(tmp_path / "sub" / "page.html", scene, maps41, paths41)
    text = out.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>")
    # every script is inline, nothing is linked: no src/href/@import/url() anywhere in the
    # markup outside the inline scripts (plotly.js itself mentions URLs in strings only)
    assert not re.search(r"<script\b[^>]*\bsrc\s*=", text, re.I)
    markup = re.sub(r"<script\b[^>]*>.*?</script>", "<script></script>", text, flags=re.S | re.I)
    for bad in ("http:", "https:", "<link", "<iframe", "<img", "@import", "url(", "src="):
        assert bad not in markup.lower(), bad
    assert markup.count("<script") == 3  # plotly.js, the data, the app
    assert "Plotly.react" in text and "plotly.js v" in text.lower()[:2000000]
    doc = _page_data(text)
    assert doc == explorer.explorer_data(scene, maps41, paths41)  # the data round-trips
    assert "http" not in json.dumps(doc)
    # the header names the scene, the grid and mu
    head = re.search(r'<p id="info">(.*?)</p>', text, re.S)
    assert head is not None
    assert "paper-figure-1" in head.group(1)
    assert "grid 41 &times; 41" in head.group(1)
    assert "mu = 0" in head.group(1)
    assert not list(out.parent.glob(".page.html*"))  # no temporary file left behind


def test_html_header_names_a_coarser_page_grid(scene: Scene, maps41: MapSet) -> None:
    pytest.importorskip("plotly")
    text = explorer.explorer_html(scene, maps41, page_grid=11, title="A <b> title")
    assert "page grid 11 &times; 11</b> (every 4 points of the 41 &times; 41 map grid" in text
    assert "capped at 11 points per axis" in text
    assert "<h1>A &lt;b&gt; title</h1>" in text
    plain = explorer.explorer_html(scene, maps41)
    assert "grid 41 &times; 41 (the maps' grid)" in plain and "capped" not in _header_of(plain)


def _header_of(text: str) -> str:
    head = re.search(r'<p id="info">(.*?)</p>', text, re.S)
    assert head is not None
    return head.group(1)


def test_html_names_that_look_like_markers_stay_names(scene: Scene) -> None:
    """A scene named like a template marker is text on the page, not a place to cut it."""
    pytest.importorskip("plotly")
    odd = replace(scene, name="@@DATA@@ @@APP@@")
    maps = compute_maps(odd, grid=11)
    text = explorer.explorer_html(odd, maps, title="@@PLOTLY@@")
    assert text.count("<script") == 3
    assert _page_data(text) == explorer.explorer_data(odd, maps)
    assert "<h1>@@PLOTLY@@</h1>" in text


def test_html_size_at_the_default_grid(scene: Scene) -> None:
    """The page has the maps' grid (the default scene's 401 x 401) at about 12 MB: the
    per-cell arrays are packed; --page-grid 201 makes it smaller and says so."""
    pytest.importorskip("plotly")
    from plotly.offline import get_plotlyjs

    maps = compute_maps(scene)
    assert maps.shape == (401, 401)
    text = explorer.explorer_html(scene, maps)
    data = _page_data(text)
    assert data["grid"]["page"] == data["grid"]["map"] == [401, 401]
    assert data["grid"]["capped"] is False and data["grid"]["cap"] is None
    size = len(text.encode("utf-8"))
    extra = size - len(get_plotlyjs())
    # both sheets of 401 x 401 cells, the direction data and the curves: ~8 MB next to
    # plotly.js's ~4.8 MB (unpacked base64 it was 10 MB without the direction data)
    assert 3e6 < extra < 9.5e6, extra
    assert size < 14.5e6
    capped = explorer.explorer_html(scene, maps, page_grid=201)
    assert _page_data(capped)["grid"]["page"] == [201, 201]
    assert len(capped.encode("utf-8")) < size - 3e6
    assert "capped at 201 points per axis" in _header_of(capped)
    # the mode layer: one byte per cell and sheet, packed: little, a few kB of categories
    modes = compute_mode_map(scene, grid=201, mu=0.5)
    maps201 = compute_maps(scene, grid=201)
    base = len(explorer.explorer_html(scene, maps201).encode("utf-8"))
    with_modes = len(explorer.explorer_html(scene, maps201, mode_map=modes).encode("utf-8"))
    assert 0 < with_modes - base < 0.1e6, with_modes - base


def test_missing_plotly_is_a_one_line_error(
    scene: Scene, maps41: MapSet, monkeypatch: pytest.MonkeyPatch
) -> None:
    import builtins

    real_import = builtins.__import__

    def no_plotly(name: str, *args: Any, **kwargs: Any) -> Any:
        if name.startswith("plotly"):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_plotly)
    with pytest.raises(ConfigurationError, match=r"dexplan\[explore\]"):
        explorer.explorer_html(scene, maps41)


# ----------------------------------------------------------------------------
# the animation
# ----------------------------------------------------------------------------


def test_frame_indices_spread_along_the_path(paths41: list[Plan]) -> None:
    p = paths41[1]
    assert animate.frame_indices(p, 1000).tolist() == list(range(p.n_waypoints))
    idx = animate.frame_indices(p, 6)
    assert idx[0] == 0 and idx[-1] == p.n_waypoints - 1
    assert 2 <= idx.size <= 6 and np.all(np.diff(idx) > 0)
    with pytest.raises(ConfigurationError, match="frames"):
        animate.frame_indices(p, 1)


def test_animation_is_a_gif_with_the_expected_frames(
    scene: Scene, maps41: MapSet, paths41: list[Plan], tmp_path: Path
) -> None:
    p = paths41[0]
    out = tmp_path / "plan.gif"
    res = animate.save_animation(scene, p, out, maps=maps41, max_frames=5, fps=5, dpi=40)
    assert res.format == "gif" and res.path == out and res.fps == 5
    assert res.frames == res.waypoints.size == animate.frame_indices(p, 5).size
    assert res.waypoints[0] == 0 and res.waypoints[-1] == p.n_waypoints - 1
    with Image.open(out) as im:
        assert im.format == "GIF"
        assert im.n_frames == res.frames
        assert im.size == (round(8.0 * 40), round(4.3 * 40))
        assert im.info.get("duration") == 200
        first = np.asarray(im.convert("RGB"))
        im.seek(im.n_frames - 1)
        last = np.asarray(im.convert("RGB"))
    assert not np.array_equal(first, last)  # the hand moved
    assert not list(tmp_path.glob(".plan.gif*"))


def test_animation_without_maps(scene: Scene, paths41: list[Plan], tmp_path: Path) -> None:
    res = animate.save_animation(scene, paths41[1], tmp_path / "a.gif", max_frames=3, dpi=30)
    with Image.open(res.path) as im:
        assert im.n_frames == res.frames == 3


def test_animation_format_errors(monkeypatch: pytest.MonkeyPatch) -> None:
    assert animate.animation_format("x.GIF") == "gif"
    with pytest.raises(ConfigurationError, match=r"\.gif or \.mp4"):
        animate.animation_format("x.png")
    monkeypatch.setattr(animate.shutil, "which", lambda name: None)
    with pytest.raises(ConfigurationError, match="ffmpeg"):
        animate.animation_format("x.mp4")
    monkeypatch.setattr(animate.shutil, "which", lambda name: "/usr/bin/ffmpeg")
    assert animate.animation_format("x.mp4") == "mp4"


def test_bad_fps_and_dpi(scene: Scene, paths41: list[Plan], tmp_path: Path) -> None:
    with pytest.raises(ConfigurationError, match="fps"):
        animate.save_animation(scene, paths41[0], tmp_path / "a.gif", fps=0)
    with pytest.raises(ConfigurationError, match="dpi"):
        animate.save_animation(scene, paths41[0], tmp_path / "a.gif", dpi=float("nan"))
    assert not (tmp_path / "a.gif").exists()


# ----------------------------------------------------------------------------
# the command line
# ----------------------------------------------------------------------------


@pytest.fixture
def run_cli(monkeypatch: pytest.MonkeyPatch) -> Any:
    """``dexplan.cli.main`` with the explore module registered (whether listed yet or not)."""
    if "dexplan.cli.explore" not in cli.SUBCOMMANDS:
        monkeypatch.setattr(cli, "SUBCOMMANDS", (*cli.SUBCOMMANDS, "dexplan.cli.explore"))
    return cli.main


def test_cli_defaults_match_the_library() -> None:
    from dexplan.cli import explore as explore_cli

    assert explore_cli.PAGE_GRID == explorer.PAGE_GRID
    assert explore_cli.ANIMATE_DEFAULTS == {
        "frames": animate.MAX_FRAMES,
        "fps": animate.DEFAULT_FPS,
        "dpi": animate.DEFAULT_DPI,
    }


def test_cli_explore_writes_the_page(
    run_cli: Any, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("plotly")
    out = tmp_path / "e.html"
    argv = ["explore", "--grid", "41", "--plan", "105", "75", "130", "110", "--out", str(out)]
    assert run_cli([*argv, "--objective", "mu", "--map", "mu_max"]) == 0
    printed = capsys.readouterr().out
    assert str(out) in printed and "41 x 41" in printed and "mu " in printed
    doc = _page_data(out.read_text(encoding="utf-8"))
    assert [p["objective"] for p in doc["paths"]] == ["mu"]
    assert doc["initial_map"] == "mu_max" and doc["grid"]["map"] == [41, 41]
    assert "contact modes" in printed
    assert doc["mode_map"]["friction"] == [0.0, 0.0, 0.0]  # the command's (default) --mu
    # the page has the maps' grid unless --page-grid caps it, and then says so
    assert doc["grid"]["page"] == [41, 41] and "41 x 41 map grid on the page" in printed
    capped = tmp_path / "c.html"
    assert run_cli(["explore", "--grid", "41", "--page-grid", "21", "--out", str(capped)]) == 0
    printed = capsys.readouterr().out
    assert "shown on a 21 x 21 page grid (capped by --page-grid)" in printed
    text = capped.read_text(encoding="utf-8")
    assert _page_data(text)["grid"]["page"] == [21, 21]
    assert "capped at 21 points per axis" in _header_of(text)


def test_cli_explore_page_has_the_mode_map_of_mu_and_velocity(
    run_cli: Any, tmp_path: Path, scene: Scene
) -> None:
    pytest.importorskip("plotly")
    out = tmp_path / "e.html"
    argv = ["explore", "--grid", "31", "--mu", "0.5", "--velocity", "1", "0.5", "--out", str(out)]
    assert run_cli([*argv, "--map", "contact_mode", "-q"]) == 0
    doc = _page_data(out.read_text(encoding="utf-8"))
    assert doc["initial_map"] == "contact_mode"
    want = compute_mode_map(scene, grid=31, mu=0.5, joint_velocity=[1.0, 0.5])
    mm = doc["mode_map"]
    assert mm["friction"] == [0.5, 0.5, 0.5]
    np.testing.assert_allclose(mm["joint_velocity"], want.joint_velocity)
    np.testing.assert_allclose(mm["joint_velocity"], doc["joint_velocity"])
    for sheet in SHEETS:
        np.testing.assert_array_equal(_modes(doc, sheet), want.sheets[sheet].mode.reshape(-1))
        counts = {c["code"]: c["counts"][sheet] for c in mm["categories"] if c["counts"][sheet]}
        assert counts == want.counts(sheet)


def test_cli_explore_scene_file(
    run_cli: Any, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("plotly")
    src = scene_to_toml(default_scene()).replace('name = "paper-figure-1"', 'name = "mine"')
    f = tmp_path / "s.toml"
    f.write_text(src)
    assert scene_from_toml(src).name == "mine"
    out = tmp_path / "e.html"
    assert run_cli(["explore", str(f), "--grid", "21", "--out", str(out), "-q"]) == 0
    assert capsys.readouterr().out == ""
    assert _page_data(out.read_text(encoding="utf-8"))["scene"] == "mine"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["explore", "--objective", "mu"], "--objective needs --plan"),
        (["explore", "--map", "torque"], "--map must be one of"),
        (["explore", "--page-grid", "1"], "--page-grid must be at least 2"),
        (["explore", "--grid", "21", "--plan", "60", "140", "130", "110"], "not a valid grasp"),
        (["animate", "--start", "105", "75", "--goal", "130", "110", "--out", "a.png"], ".gif"),
        (["animate", "--start", "105", "75", "--goal", "130", "110", "--frames", "1"], "frames"),
    ],
)
def test_cli_errors_are_one_line_and_exit_2(
    run_cli: Any,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    argv: list[str],
    message: str,
) -> None:
    monkeypatch.chdir(tmp_path)
    assert run_cli([*argv, "-q"]) == 2  # -q: no progress bar on stderr
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and err.startswith(f"dexplan {argv[0]}: error")
    assert not list(tmp_path.iterdir())  # nothing written


def test_cli_animate_writes_a_gif(
    run_cli: Any, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "p.gif"
    argv = ["animate", "--start", "105", "75", "--goal", "130", "110", "--grid", "41"]
    assert run_cli([*argv, "--frames", "4", "--dpi", "30", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "4 frames" in printed and str(out) in printed
    with Image.open(out) as im:
        assert im.n_frames == 4
