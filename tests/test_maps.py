"""Maps: compute_maps equals analyse() at the grid points; region_summary topology."""

from __future__ import annotations

import importlib.util
import math

import numpy as np
import pytest

from dexplan.errors import ConfigurationError
from dexplan.maps import MapSet, SheetMaps, compute_maps, load_maps, region_summary
from dexplan.mechanics import INFEASIBLE, LABEL_NAMES, SHEETS, SINGULAR, UNSTABLE, VALID, analyse
from dexplan.model import Scene

# ----------------------------------------------------------------------------
# compute_maps against analyse()
# ----------------------------------------------------------------------------


def _has_numba() -> bool:
    return importlib.util.find_spec("numba") is not None


BACKEND_PARAMS = [
    pytest.param("numpy", 1e-13, id="numpy"),
    pytest.param(
        "compiled",
        1e-9,
        id="compiled",
        marks=pytest.mark.skipif(not _has_numba(), reason="numba is not installed"),
    ),
]


@pytest.mark.parametrize("backend,tol", BACKEND_PARAMS)
@pytest.mark.parametrize(
    "kwargs",
    [
        {"grid": (7, 9), "mu": 0.0},
        {"grid": (6, 5), "mu": 0.3, "joint_velocity": (1.0, -0.5), "chunk": 7, "workers": 2},
        {"grid": 4, "theta1": (-30.0, 200.0), "theta2": (0.0, 360.0), "mu": 0.1, "chunk": 3},
    ],
)
def test_compute_maps_equals_analyse(any_scene: Scene, kwargs, backend: str, tol: float) -> None:
    ms = compute_maps(any_scene, backend=backend, **kwargs)
    grid = kwargs["grid"]
    n1, n2 = grid if isinstance(grid, tuple) else (grid, grid)
    assert ms.shape == (n1, n2)
    a = any_scene.window
    w1 = kwargs.get("theta1", a.theta1)
    w2 = kwargs.get("theta2", a.theta2)
    np.testing.assert_allclose(ms.theta1_deg, np.linspace(w1[0], w1[1], n1), rtol=1e-15)
    np.testing.assert_allclose(ms.theta2_deg, np.linspace(w2[0], w2[1], n2), rtol=1e-15)
    t1, t2 = np.meshgrid(np.radians(ms.theta1_deg), np.radians(ms.theta2_deg), indexing="ij")
    th = np.stack([t1, t2], -1)
    jv = kwargs.get("joint_velocity")
    assert ms.mu == kwargs["mu"]
    assert ms.finger_names == tuple(f.name for f in any_scene.fingers)
    assert ms.contact_links == tuple(c.link for c in any_scene.contacts)
    assert ms.contact_vertices == tuple(c.vertex + 1 for c in any_scene.contacts)
    for sheet in SHEETS:
        r = analyse(any_scene, th, sheet=sheet, mu=kwargs["mu"], joint_velocity=jv)
        sm = ms.sheets[sheet]
        np.testing.assert_array_equal(sm.label, r.label)
        assert sm.label.dtype == np.int8
        pose = r.pose.copy()
        pose[..., 2] = np.degrees(pose[..., 2])
        np.testing.assert_allclose(sm.pose, pose, rtol=tol, atol=tol)
        for name in (
            "det_wn",
            "frictionless_normal_forces",
            "normal_forces",
            "tangential_forces",
            "xi",
            "mu_max",
            "velocity_margin_deg",
            "joint_torques",
        ):
            np.testing.assert_allclose(
                getattr(sm, name), getattr(r, name), rtol=tol, atol=tol, err_msg=name
            )
        np.testing.assert_array_equal(sm.valid, r.label == VALID)
    np.testing.assert_allclose(ms.joint_velocity, r.joint_velocity[0, 0], rtol=1e-15)


def test_compute_maps_threads_and_chunks_agree(scene: Scene) -> None:
    a = compute_maps(scene, grid=23, mu=0.2, workers=1)
    b = compute_maps(scene, grid=23, mu=0.2, workers=2, chunk=50)
    seen = []
    c = compute_maps(scene, grid=23, mu=0.2, chunk=100, progress=lambda d, t: seen.append((d, t)))
    for other in (b, c):  # every array of both sheets
        for name, x in a.to_arrays().items():
            np.testing.assert_array_equal(x, other.to_arrays()[name], err_msg=name)
    assert seen[-1] == (23 * 23, 23 * 23)
    assert [d for d, _ in seen] == sorted(d for d, _ in seen)


def test_maps_save_load_roundtrip(scene: Scene, tmp_path) -> None:
    ms = compute_maps(scene, grid=9, mu=0.1)
    path = tmp_path / "sub" / "maps.npz"
    ms.save(path)
    back = load_maps(path)
    assert back.scene_name == ms.scene_name and back.mu == ms.mu
    assert back.contact_links == ms.contact_links and back.finger_names == ms.finger_names
    assert back.contact_vertices == ms.contact_vertices
    for name, x in ms.to_arrays().items():
        np.testing.assert_array_equal(back.to_arrays()[name], x, err_msg=name)
    assert [p.name for p in path.parent.iterdir()] == ["maps.npz"]  # no temporary left


@pytest.mark.parametrize(
    "kwargs",
    [
        {"grid": 1},
        {"grid": (5, 1)},
        {"theta1": (10.0, 5.0)},
        {"mu": -1.0},
        {"theta2": (0, math.inf)},
    ],
)
def test_compute_maps_argument_errors(scene: Scene, kwargs) -> None:
    with pytest.raises(ConfigurationError):
        compute_maps(scene, **{"grid": 5, **kwargs})


# ----------------------------------------------------------------------------
# region_summary on hand-made label arrays
# ----------------------------------------------------------------------------


def sheet_maps(label: np.ndarray) -> SheetMaps:
    n1, n2 = label.shape

    def nan(*k: int) -> np.ndarray:
        return np.full((n1, n2, *k), np.nan)

    return SheetMaps(
        label=np.asarray(label, dtype=np.int8),
        pose=nan(3),
        det_wn=nan(),
        frictionless_normal_forces=nan(3),
        normal_forces=nan(3),
        tangential_forces=nan(3),
        xi=nan(3),
        mu_max=nan(),
        velocity_margin_deg=nan(),
        joint_torques=nan(2),
    )


def map_set(plus: np.ndarray, minus: np.ndarray | None = None) -> MapSet:
    n1, n2 = plus.shape
    minus = np.full_like(plus, INFEASIBLE) if minus is None else minus
    return MapSet(
        scene_name="synthetic",
        theta1_deg=np.linspace(10.0, 10.0 + 2.0 * (n1 - 1), n1),
        theta2_deg=np.linspace(-5.0, -5.0 + 0.5 * (n2 - 1), n2),
        friction=np.zeros(3),
        joint_velocity=np.array([1.0, 1.0]) / math.sqrt(2.0),
        contact_links=("a", "palm", "b"),
        contact_vertices=(1, 2, 3),
        finger_names=("a", "b"),
        sheets={"+": sheet_maps(plus), "-": sheet_maps(minus)},
    )


def grid_from(rows: list[str]) -> np.ndarray:
    """'#' valid, '.' unstable, 'x' infeasible, '2' singular."""
    code = {"#": VALID, ".": UNSTABLE, "x": INFEASIBLE, "2": SINGULAR}
    return np.array([[code[c] for c in r] for r in rows], dtype=np.int8)


def topology(rows: list[str]) -> tuple[int, int, list[tuple[int, int]]]:
    s = region_summary(map_set(grid_from(rows)))["sheets"]["+"]
    assert s["n_components"] == len(s["components"])
    assert s["n_holes"] == sum(c["holes"] for c in s["components"])
    return s["n_components"], s["n_holes"], [(c["cells"], c["holes"]) for c in s["components"]]


RING = ["xxxxxxx", "x#####x", "x#...#x", "x#.x.#x", "x#...#x", "x#####x", "xxxxxxx"]


def test_ring_is_one_component_with_one_hole() -> None:
    assert topology(RING) == (1, 1, [(16, 1)])
    s = region_summary(map_set(grid_from(RING)))["sheets"]["+"]
    assert s["components"][0]["hole_cells"] == 9


def test_two_blobs_are_two_components() -> None:
    rows = ["##xxxxx", "##xxxxx", "xxxx###", "xxxx###", "xxxx###"]
    assert topology(rows) == (2, 0, [(9, 0), (4, 0)])


def test_diagonal_cells_are_connected() -> None:
    # the valid region is 8-connected (as the planner moves)
    assert topology(["#xx", "x#x", "xx#"]) == (1, 0, [(3, 0)])


def test_diamond_ring_closed_diagonally_has_a_hole() -> None:
    rows = ["xx#xx", "x#.#x", "#...#", "x#.#x", "xx#xx"]
    assert topology(rows) == (1, 1, [(8, 1)])


def test_open_ring_has_no_hole() -> None:
    rows = ["xxxxxxx", "x#####x", "x#...#x", "x#....x", "x#...#x", "x#####x", "xxxxxxx"]
    assert topology(rows) == (1, 0, [(15, 0)])


def test_ring_on_the_grid_border_has_a_hole() -> None:
    rows = ["#####", "#...#", "#...#", "#####"]
    assert topology(rows) == (1, 1, [(14, 1)])


def test_region_touching_the_border_is_not_a_hole() -> None:
    # the non-valid region in the middle column reaches the border
    assert topology(["#.#", "#.#", "###"]) == (1, 0, [(7, 0)])


def test_two_holes_in_one_component() -> None:
    rows = ["#######", "#.#.#.#", "#######"]
    assert topology(rows) == (1, 3, [(18, 3)])
    # two non-valid cells meeting only at a corner are two holes (dual connectivity)
    rows = ["####", "#.##", "##.#", "####"]
    assert topology(rows) == (1, 2, [(14, 2)])


def test_empty_and_full() -> None:
    assert topology(["xxx", "x.x"]) == (0, 0, [])
    assert topology(["###", "###"]) == (1, 0, [(6, 0)])


def test_island_inside_a_ring_leaves_the_ring_its_hole() -> None:
    """A valid island inside the ring's hole: two components; the ring still has its hole
    (the non-valid annulus between them is bounded and surrounded by the ring)."""
    rows = [
        "xxxxxxxxx",
        "x#######x",
        "x#.....#x",
        "x#.....#x",
        "x#..#..#x",
        "x#.....#x",
        "x#.....#x",
        "x#######x",
        "xxxxxxxxx",
    ]
    assert topology(rows) == (2, 1, [(24, 1), (1, 0)])


def test_label_counts_and_areas() -> None:
    rng = np.random.default_rng(0)
    plus = rng.choice(np.array([1, 2, 3, 4], dtype=np.int8), size=(13, 17))
    minus = grid_from(RING)
    minus = np.pad(minus, ((0, 6), (0, 10)), constant_values=UNSTABLE)
    ms = map_set(plus, minus)
    res = region_summary(ms)
    assert res["grid"] == [13, 17]
    assert res["cell_area_deg2"] == pytest.approx(2.0 * 0.5)
    assert res["theta1_deg"] == [10.0, 34.0] and res["theta2_deg"] == [-5.0, 3.0]
    for sheet, lab in (("+", plus), ("-", minus)):
        s = res["sheets"][sheet]
        assert sum(v["count"] for v in s["labels"].values()) == 13 * 17
        assert sum(v["area_fraction"] for v in s["labels"].values()) == pytest.approx(1.0)
        for code, name in LABEL_NAMES.items():
            assert s["labels"][name]["label"] == code
            assert s["labels"][name]["count"] == int((lab == code).sum())
        cells = [c["cells"] for c in s["components"]]
        assert sum(cells) == int((lab == VALID).sum())
        assert cells == sorted(cells, reverse=True)
        for c in s["components"]:
            assert c["area_deg2"] == pytest.approx(c["cells"] * 1.0)
            assert c["area_fraction"] == pytest.approx(c["cells"] / (13 * 17))
    ring = res["sheets"]["-"]["components"][0]
    assert ring["theta1_deg"] == [12.0, 20.0] and ring["theta2_deg"] == [-4.5, -2.5]
    assert ring["centroid_deg"] == pytest.approx([16.0, -3.5])
    assert res["sheets"]["-"]["n_holes"] == 1


def test_region_summary_of_default_maps(scene: Scene) -> None:
    ms = compute_maps(scene, grid=61)
    res = region_summary(ms)
    for sheet in SHEETS:
        s = res["sheets"][sheet]
        lab = ms.sheets[sheet].label
        assert sum(v["count"] for v in s["labels"].values()) == lab.size
        assert sum(c["cells"] for c in s["components"]) == int((lab == VALID).sum())
    # docs/mechanics.md, "The default scene and the worked example": the valid region is a
    # band on sheet "+"
    plus = res["sheets"]["+"]
    assert plus["n_components"] >= 1 and plus["labels"]["valid"]["count"] > 50
