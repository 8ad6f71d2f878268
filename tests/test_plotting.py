"""Smoke and content tests of dexplan.plotting (small grids; figures are drawn, not looked at)."""

from __future__ import annotations

import dataclasses
import logging
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.colors import LogNorm, TwoSlopeNorm
from matplotlib.contour import ContourSet
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from dexplan.errors import ConfigurationError
from dexplan.maps import MapSet, compute_maps, region_summary
from dexplan.mechanics import analyse, world_points
from dexplan.model import default_scene, load_scene
from dexplan.planning import OBJECTIVES, PATH_QUANTITIES, Plan, plan_path, plan_paths
from dexplan.plotting import (
    QUANTITIES,
    draw_configuration,
    plot_labels,
    plot_quantity,
    plot_valid_region,
    save_figure,
)
from dexplan.plotting._common import caption_text, cell_outline
from dexplan.plotting.animate import animation_frame
from dexplan.plotting.maps import fold_field
from dexplan.plotting.objectives import path_label, path_styles, quantity_heading, table_rows
from dexplan.plotting.plan import plot_path_comparison
from dexplan.plotting.scene_artist import SceneArtist, contact_vertices, place_scene

SCENES = Path(__file__).parents[1] / "examples"
GRID = 31


@pytest.fixture(scope="module")
def maps() -> MapSet:
    # grid 21 over the default windows puts (105, 75) on a grid point (step 5 degrees)
    return compute_maps(default_scene(), grid=21)


@pytest.fixture(scope="module")
def maps31() -> MapSet:
    return compute_maps(default_scene(), grid=GRID, mu=0.3)


def _without_valid(ms: MapSet, sheet: str) -> MapSet:
    sm = ms.sheets[sheet]
    label = np.where(sm.label == 4, 3, sm.label).astype(np.int8)
    sheets = dict(ms.sheets)
    sheets[sheet] = dataclasses.replace(sm, label=label)
    return dataclasses.replace(ms, sheets=sheets)


@pytest.fixture(autouse=True)
def quiet(
    capsys: pytest.CaptureFixture[str],
    caplog: pytest.LogCaptureFixture,
    recwarn: pytest.WarningsRecorder,
) -> Iterator[None]:
    """Plotting never prints, logs a warning (e.g. matplotlib's layout complaints) or warns."""
    caplog.set_level(logging.WARNING)
    yield
    out, err = capsys.readouterr()
    assert out == "" and err == ""
    logged = [r.getMessage() for r in caplog.get_records("call") if r.levelno >= logging.WARNING]
    assert logged == []
    assert [str(w.message) for w in recwarn] == []


def _drawn(fig: Figure) -> Figure:
    assert isinstance(fig, Figure)
    fig.draw_without_rendering()
    return fig


def _contours(ax: object) -> list[ContourSet]:
    return [c for c in ax.collections if isinstance(c, ContourSet)]  # type: ignore[attr-defined]


def _outlines(ax: object) -> list[LineCollection]:
    return [c for c in ax.collections if type(c) is LineCollection]  # type: ignore[attr-defined]


def _legend_texts(fig: Figure) -> list[str]:
    legends = fig.legends or [ax.get_legend() for ax in fig.axes if ax.get_legend()]
    assert len(legends) == 1
    return [t.get_text() for t in legends[0].get_texts()]


# ----------------------------------------------------------------------------
# save_figure
# ----------------------------------------------------------------------------


def test_save_figure_writes_png_atomically(tmp_path: Path, maps: MapSet) -> None:
    dest = tmp_path / "sub" / "labels.png"
    out = save_figure(plot_valid_region(maps), dest, dpi=40)
    assert out == dest
    assert dest.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in dest.parent.iterdir()] == ["labels.png"]  # no temporary left


def test_save_figure_failure_leaves_nothing(tmp_path: Path) -> None:
    class Boom(Exception):
        pass

    fig = Figure()

    def fail(*args: object, **kwargs: object) -> None:
        raise Boom

    fig.savefig = fail  # type: ignore[method-assign]
    with pytest.raises(Boom):
        save_figure(fig, tmp_path / "x.png")
    assert list(tmp_path.iterdir()) == []


def test_plotting_does_not_import_pyplot() -> None:
    code = "import sys, dexplan.plotting; print('matplotlib.pyplot' in sys.modules)"
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "False"


# ----------------------------------------------------------------------------
# fig. 2: labels
# ----------------------------------------------------------------------------


def test_plot_labels_panels_images_and_legend(maps: MapSet) -> None:
    fig = _drawn(plot_labels(maps, zoom=False))
    assert len(fig.axes) == 2
    assert "paper-figure-1" in fig.get_suptitle() and "21 x 21" in fig.get_suptitle()
    for ax, sheet in zip(fig.axes, "+-", strict=True):
        assert ax.get_title().startswith(f"sheet {sheet}")
        sm = maps.sheets[sheet]
        img = ax.images[0]
        arr = np.asarray(img.get_array())
        # transposed, origin lower: row = theta2 index, column = theta1 index
        want = np.where(np.isfinite(sm.det_wn), sm.label, 0).T
        np.testing.assert_array_equal(arr, want)
        assert img.origin == "lower"
        # cell centres on the grid points: half a step (2.5 degrees) beyond each end
        assert img.get_extent() == pytest.approx((57.5, 162.5, 37.5, 142.5))
        assert ax.get_xlim() == pytest.approx((57.5, 162.5))
        assert "finger1" in ax.get_xlabel() and "(deg)" in ax.get_xlabel()
        assert "finger2" in ax.get_ylabel()
    # (105, 75) is valid on "+": grid index i = 9 (theta1), j = 7 (theta2)
    assert np.asarray(fig.axes[0].images[0].get_array())[7, 9] == 4
    texts = _legend_texts(fig)
    # only the labels present, each once: no cell is singular, so label 2 is the fold alone;
    # infeasible cells with a pose are named by the limit they break
    assert texts[:3] == ["4 valid", "3 unstable: some c_n < 0", "1 infeasible: no pose"]
    assert not any(t.startswith("2 singular") for t in texts)
    assert sum(t.startswith("fold: det W_n = 0, label 2") for t in texts) == 1
    assert any(t.startswith("1 infeasible: vertex 2 cuts into finger1") for t in texts)
    # gravity is parallel to the palm normal: c_n,1 = 0 exactly where c_n,3 = 0, one curve
    assert any(t.startswith("c_n,1 = c_n,3 = 0: vertex 1 on finger1 and vertex 3") for t in texts)
    # c_n,2 < 0 only in a strip along the fold narrower than a cell of this grid: no sign
    # change among the cells, no curve drawn, no entry
    assert not any(t.startswith("c_n,2") for t in texts)
    assert len(texts) == len(set(texts))


def test_plot_labels_contours(maps: MapSet) -> None:
    fig = _drawn(plot_labels(maps, zoom=False))
    st = maps.structure
    assert st is not None
    for ax, sheet in zip(fig.axes, "+-", strict=True):
        sm = maps.sheets[sheet]
        ok = np.isfinite(sm.det_wn)
        expected = 1  # the fold: the window has cells with and without a pose
        for i in (0, 1):  # contact 2 (index 2) is drawn with contact 0
            c = sm.frictionless_normal_forces[..., i][ok]
            expected += int((c < 0).any() and (c > 0).any())
        # and each distinct geometric limit that changes sign on the sheet
        ss = st.sheets[sheet]
        for k in range(len(ss.limits)):
            m = ss.margins[..., k][np.isfinite(ss.margins[..., k])]
            expected += int(ss.same_curve[k] == k and (m < 0).any() and (m > 0).any())
        assert len(_contours(ax)) == expected


def test_plot_labels_example_scene_keeps_curves_apart() -> None:
    ms = compute_maps(load_scene(SCENES / "example1.toml"), grid=GRID)
    texts = _legend_texts(_drawn(plot_labels(ms, zoom=False)))
    curves = [t for t in texts if t.startswith("c_n,")]
    assert [t.split(" = 0")[0] for t in curves] == ["c_n,1", "c_n,2", "c_n,3"]
    assert "left_finger" in curves[0]


def test_plot_labels_sheet_without_valid_cells(maps: MapSet) -> None:
    fig = _drawn(plot_labels(_without_valid(maps, "-")))
    assert fig.axes[1].get_title().endswith(": 0 valid cells")
    assert any("no valid configurations on sheet -" in t.get_text() for t in fig.axes[1].texts)
    assert not any("no valid" in t.get_text() for t in fig.axes[0].texts)


def test_plot_labels_without_any_pose(maps: MapSet) -> None:
    sheets = {
        s: dataclasses.replace(
            sm,
            label=np.ones_like(sm.label),
            det_wn=np.full_like(sm.det_wn, np.nan),
            frictionless_normal_forces=np.full_like(sm.frictionless_normal_forces, np.nan),
        )
        for s, sm in maps.sheets.items()
    }
    fig = _drawn(plot_labels(dataclasses.replace(maps, sheets=sheets)))
    assert all(_contours(ax) == [] for ax in fig.axes)
    # nothing but cells without a pose: no fold, no curve, one legend entry
    assert _legend_texts(fig) == ["1 infeasible: no pose"]


def test_cell_outline_follows_cell_edges(maps: MapSet) -> None:
    fig = Figure()
    ax = fig.subplots()
    mask = np.zeros(maps.shape, dtype=bool)
    mask[3, 4] = True  # the cell centred at (75, 60); cells are 5 degrees wide
    mask[0, 0] = True  # a corner cell: closed along the window border
    mask[4, 5] = True  # touches (3, 4) at a corner only
    lines = cell_outline(ax, maps, mask)
    assert lines is not None
    segs = {tuple(map(tuple, np.round(s, 9))) for s in lines.get_segments()}
    assert len(segs) == 12
    assert ((72.5, 57.5), (72.5, 62.5)) in segs and ((72.5, 62.5), (77.5, 62.5)) in segs
    assert ((57.5, 37.5), (57.5, 42.5)) in segs and ((57.5, 37.5), (62.5, 37.5)) in segs
    assert cell_outline(ax, maps, np.zeros(maps.shape, dtype=bool)) is None


def test_fold_field_zero_between_cells() -> None:
    # det^2 = theta - 0.3 on a line of cells at 0, 1, 2, ...: no pose at 0, fold at 0.3
    d = np.sqrt(np.clip(np.arange(6.0) - 0.3, 0, None))
    d[0] = np.nan
    f = fold_field(np.tile(d, (4, 1)))
    assert f[2, 0] == pytest.approx(-0.3)
    np.testing.assert_allclose(f[2, 1:], np.arange(1.0, 6.0) - 0.3)
    # far from the pose set nothing is extrapolated
    far = np.full((5, 5), np.nan)
    far[4, 4] = 1.0
    assert np.isnan(fold_field(far)[0, 0])


# ----------------------------------------------------------------------------
# fig. 3: valid region
# ----------------------------------------------------------------------------


def test_plot_valid_region(maps: MapSet) -> None:
    fig = _drawn(plot_valid_region(maps, sheet="+"))
    assert len(fig.axes) == 1
    ax = fig.axes[0]
    summary = region_summary(maps)["sheets"]["+"]
    n = summary["n_components"]
    title = ax.get_title()
    assert "fig. 3" in title and "sheet +" in title and "\n" not in title
    caption = caption_text(ax)
    assert f"{n} connected component" in caption and f"{summary['n_holes']} hole" in caption
    assert f"{int(maps.sheets['+'].valid.sum())} valid cells" in caption
    labels = [t for t in _legend_texts(fig) if t.startswith("fold")]
    assert len(labels) == 1  # the fold, drawn with the c_n = 0 curves and the limits
    (outline,) = _outlines(ax)
    # one cell edge per valid/non-valid neighbour pair (the window border counts as non-valid)
    v = np.pad(maps.sheets["+"].valid, 1)
    edges = int((v[1:, :] != v[:-1, :]).sum() + (v[:, 1:] != v[:, :-1]).sum())
    assert len(outline.get_segments()) == edges
    assert _legend_texts(fig)[:4] == [
        "4 valid",
        "pose exists, not valid (1-3)",
        "no pose on sheet +",
        "outline of the valid region",
    ]
    arr = np.asarray(ax.images[0].get_array())
    np.testing.assert_array_equal(arr == 2, maps.sheets["+"].valid.T)


def test_plot_valid_region_empty_sheet_and_bad_sheet(maps: MapSet) -> None:
    fig = _drawn(plot_valid_region(_without_valid(maps, "-"), sheet="-"))
    ax = fig.axes[0]
    assert any("no valid configurations on sheet -" in t.get_text() for t in ax.texts)
    assert "no valid cells" in caption_text(ax)
    assert "outline of the valid region" not in _legend_texts(fig)
    assert _outlines(ax) == []
    with pytest.raises(ConfigurationError, match="sheet"):
        plot_valid_region(maps, sheet="0")


# ----------------------------------------------------------------------------
# figs. 4, 6, 7, 8: quantities
# ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("quantity", "fig_no", "unit"),
    [
        ("mu_max", "fig. 4", "dimensionless"),
        ("velocity_margin_deg", "fig. 6", "(deg)"),
        ("normal_force", "fig. 7", "(N"),
        ("joint_torque", "fig. 8", "(N m"),
    ],
)
def test_plot_quantity(maps: MapSet, quantity: str, fig_no: str, unit: str) -> None:
    assert quantity in QUANTITIES
    fig = _drawn(plot_quantity(maps, quantity))
    assert len(fig.axes) == 2  # map and colour bar
    ax, cax = fig.axes
    title = ax.get_title()
    assert fig_no in title and "sheet +" in title and "\n" not in title
    assert "paper-figure-1" in caption_text(ax)
    assert unit in cax.get_ylabel()
    valid = maps.sheets["+"].valid
    arr = np.ma.asarray(ax.images[0].get_array())
    np.testing.assert_array_equal(np.ma.getmaskarray(arr), ~valid.T)
    assert _legend_texts(fig)[:2] == ["not valid (labels 1-3)", "outline of the valid region"]
    assert len(_outlines(ax)) == 1


def test_plot_quantity_titles_defaults_and_colours(maps: MapSet) -> None:
    f7 = _drawn(plot_quantity(maps, "normal_force"))
    assert f7.axes[0].get_title().startswith("Normal force at vertex 5 on palm (fig. 7)")
    assert "mu = 0 (frictionless" in caption_text(f7.axes[0])
    assert isinstance(f7.axes[0].images[0].norm, LogNorm)
    f7b = _drawn(plot_quantity(maps, "normal_force", index=0))
    assert f7b.axes[0].get_title().startswith("Normal force at vertex 1 on finger1 (fig. 7)")
    f8 = _drawn(plot_quantity(maps, "joint_torque"))
    assert f8.axes[0].get_title().startswith("Joint torque, finger2 (fig. 8)")
    # tau_2 changes sign over the valid region: a two-slope diverging map and a zero curve
    tau = maps.sheets["+"].joint_torques[..., 1][maps.sheets["+"].valid]
    assert tau.min() < 0 < tau.max()
    norm = f8.axes[0].images[0].norm
    assert isinstance(norm, TwoSlopeNorm) and norm.vcenter == 0.0
    assert norm.vmin < 0.0 < norm.vmax
    assert f8.axes[0].images[0].get_cmap().name.startswith("RdBu")
    assert "zero torque" in _legend_texts(f8)
    f4 = _drawn(plot_quantity(maps, "mu_max"))
    assert f4.axes[0].images[0].norm.vmin == 0.0
    assert f4.axes[0].images[0].get_cmap().name.startswith("viridis")
    assert "joint velocity direction (0.707, 0.707)" in caption_text(f4.axes[0])


def test_plot_quantity_unbounded_mu_max(maps: MapSet) -> None:
    sm = maps.sheets["+"]
    mu = sm.mu_max.copy()
    cells = np.argwhere(sm.valid)[:5]
    mu[tuple(cells.T)] = np.inf
    ms = dataclasses.replace(maps, sheets={**maps.sheets, "+": dataclasses.replace(sm, mu_max=mu)})
    fig = _drawn(plot_quantity(ms, "mu_max"))
    ax = fig.axes[0]
    assert "mu_max unbounded (5 cells)" in _legend_texts(fig)
    overlay = np.ma.asarray(ax.images[1].get_array())
    assert int((~np.ma.getmaskarray(overlay)).sum()) == 5
    assert np.all(np.isfinite(np.ma.compressed(np.ma.asarray(ax.images[0].get_array()))))
    assert "(finite cells)" in caption_text(ax)


def test_plot_quantity_with_friction_marks_unphysical_cells(maps31: MapSet) -> None:
    fig = _drawn(plot_quantity(maps31, "normal_force", index=0))
    caption = caption_text(fig.axes[0])
    assert "mu = 0.3" in caption and "3S" in caption
    assert "masked: mu = 0.3 > mu_max" in _legend_texts(fig)


def test_plot_quantity_empty_sheet(maps: MapSet) -> None:
    ms = _without_valid(maps, "-")
    for q in QUANTITIES:
        fig = _drawn(plot_quantity(ms, q, sheet="-"))
        assert any("no valid configurations" in t.get_text() for t in fig.axes[0].texts)
        assert len(fig.axes) == 2


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"quantity": "torque"}, "quantity must be one of"),
        ({"quantity": "mu_max", "index": 0}, "index is not used"),
        ({"quantity": "normal_force", "index": 3}, "contact index in 0..2"),
        ({"quantity": "joint_torque", "index": -1}, "finger index in 0..1"),
        ({"quantity": "mu_max", "sheet": "+-"}, "sheet"),
    ],
)
def test_plot_quantity_rejects_bad_arguments(
    maps: MapSet, kwargs: dict[str, object], match: str
) -> None:
    with pytest.raises(ConfigurationError, match=match):
        plot_quantity(maps, **kwargs)  # type: ignore[arg-type]


# ----------------------------------------------------------------------------
# fig. 1: one configuration
# ----------------------------------------------------------------------------


def _object_polygons(fig: Figure) -> list[Polygon]:
    """The object polygons shown (the scene artist keeps a hidden one without a pose)."""
    return [
        p
        for p in fig.axes[0].patches
        if isinstance(p, Polygon) and p.get_hatch() is None and p.get_visible()
    ]


def test_draw_configuration_valid() -> None:
    scene = default_scene()
    a = analyse(scene, np.radians([105.0, 75.0]), sheet="+")
    fig = _drawn(draw_configuration(scene, a))
    assert len(fig.axes) == 1
    ax = fig.axes[0]
    title = ax.get_title()
    assert "(105.0, 75.0) deg" in title and "sheet +" in title and "label 4 valid" in title
    (poly,) = _object_polygons(fig)
    xy = poly.get_xy()[:5]
    # the contact vertices are the analysis's contact points (vertices 1, 5, 3)
    np.testing.assert_allclose(xy[[0, 4, 2]], a.contact_points, atol=1e-12)
    texts = {t.get_text() for t in ax.texts}
    assert {"1", "2", "3", "4", "5", "palm"} <= texts
    legend = _legend_texts(fig)
    assert len(legend) == 8  # normal, tangent, force, 3 contacts, weight, com
    assert any("1 length unit = 5 N" in t for t in legend)
    assert any("c_n = 10.35 N" in t for t in legend)
    assert ax.get_aspect() == 1.0
    # everything drawn lies inside the limits
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    for f in scene.fingers:
        assert x0 < f.joint[0] < x1 and y0 < f.joint[1] < y1
    assert x0 < xy[:, 0].min() and xy[:, 0].max() < x1 and y1 > xy[:, 1].max()


def test_draw_configuration_with_friction_and_given_axes() -> None:
    scene = default_scene()
    a = analyse(scene, np.radians([105.0, 75.0]), sheet="+", mu=0.3)
    host = Figure(figsize=(7, 9), layout="constrained")
    ax = host.subplots()
    fig = _drawn(draw_configuration(scene, a, ax=ax, title="Start"))
    assert fig is host
    assert ax.get_title().startswith("Start\n")
    assert "forces at mu = 0.3" in ax.get_title()
    assert any("c_t = -3.866 N" in t for t in _legend_texts(fig))


def test_draw_configuration_without_pose() -> None:
    scene = default_scene()
    a = analyse(scene, np.radians([60.0, 140.0]), sheet="+")
    assert not bool(a.solvable)
    fig = _drawn(draw_configuration(scene, a))
    ax = fig.axes[0]
    assert "no pose on sheet +" in ax.get_title()
    assert _object_polygons(fig) == []
    assert fig.legends == [] and ax.get_legend() is None
    assert {"palm", *(f"{f.name}\nθ{j + 1}" for j, f in enumerate(scene.fingers))} <= {
        t.get_text().split(" =")[0] for t in ax.texts
    }


def test_draw_configuration_infeasible_pose_and_other_sheet() -> None:
    scene = default_scene()
    for theta, sheet, name in (((80.0, 50.0), "+", "infeasible"), ((105.0, 75.0), "-", "unstable")):
        a = analyse(scene, np.radians(theta), sheet=sheet)
        fig = _drawn(draw_configuration(scene, a))
        assert f"sheet {sheet}" in fig.axes[0].get_title()
        assert name in fig.axes[0].get_title()
        assert len(_object_polygons(fig)) == 1


def test_draw_configuration_rejects_batches() -> None:
    scene = default_scene()
    a = analyse(scene, np.radians([[105.0, 75.0], [100.0, 70.0]]), sheet="+")
    with pytest.raises(ConfigurationError, match="one configuration"):
        draw_configuration(scene, a)


@pytest.mark.parametrize("name", ["example2", "example3"])
def test_every_figure_on_example_scenes(tmp_path: Path, name: str) -> None:
    scene = load_scene(SCENES / f"{name}.toml")
    ms = compute_maps(scene, grid=GRID)
    makers: list[Callable[[], Figure]] = [
        lambda: plot_labels(ms),
        lambda: plot_valid_region(ms, sheet="-"),
        *(lambda q=q: plot_quantity(ms, q, sheet="-") for q in QUANTITIES),  # type: ignore[misc]
    ]
    for k, make in enumerate(makers):
        save_figure(make(), tmp_path / f"{k}.png", dpi=30)
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"{k}.png" for k in range(6)]


def test_zoom_frames_the_valid_region(maps: MapSet) -> None:
    valid = maps.sheets["+"].valid
    idx = np.argwhere(valid)
    t1, t2 = maps.theta1_deg, maps.theta2_deg
    for fig in (
        _drawn(plot_quantity(maps, "mu_max", zoom=True)),
        _drawn(plot_valid_region(maps, zoom=True)),
    ):
        (x0, x1), (y0, y1) = fig.axes[0].get_xlim(), fig.axes[0].get_ylim()
        assert x0 < t1[idx[:, 0].min()] and t1[idx[:, 0].max()] < x1
        assert y0 < t2[idx[:, 1].min()] and t2[idx[:, 1].max()] < y1
        assert x0 >= 57.5 and x1 <= 162.5 and y0 >= 37.5 and y1 <= 142.5
        assert (x1 - x0) < 100 or (y1 - y0) < 100  # smaller than the window


# ----------------------------------------------------------------------------
# the scene artist: one drawer for fig. 1, the hand strip and the animation
# ----------------------------------------------------------------------------


def _shown_polygons(ax: Axes) -> list[Polygon]:
    return [
        p
        for p in ax.patches
        if isinstance(p, Polygon) and p.get_hatch() is None and p.get_visible()
    ]


@pytest.fixture(scope="module")
def mu_plan() -> Plan:
    scene = default_scene()
    return plan_path(
        scene,
        compute_maps(scene, grid=41),
        start_deg=(105, 75),
        goal_deg=(130, 110),
        objective="mu",
    )


def test_place_scene_uses_the_one_rigid_transform() -> None:
    scene = default_scene()
    theta = np.radians([[105.0, 75.0], [100.0, 80.0]])
    a = analyse(scene, theta, sheet="+")
    p = place_scene(scene, theta, a.pose, a.normal_forces, a.tangential_forces)
    assert p.batch_shape == (2,) and p.vertices.shape == (2, 5, 2)
    off = scene.object.offsets
    phi = a.pose[:, 2:3]
    x, y = world_points(
        a.pose[:, :1], a.pose[:, 1:2], np.cos(phi), np.sin(phi), off[:, 0], off[:, 1]
    )
    np.testing.assert_array_equal(p.vertices, np.stack([x, y], axis=-1))
    np.testing.assert_array_equal(p.contacts, a.contact_points)
    np.testing.assert_array_equal(p.vertices[:, [0, 4, 2]], p.contacts)  # vertices 1, 5, 3
    assert contact_vertices(scene) == (0, 4, 2)
    joints = np.array([f.joint for f in scene.fingers])
    lengths = np.array([f.length for f in scene.fingers])
    np.testing.assert_allclose(
        p.tips, joints + lengths[:, None] * np.stack([np.cos(theta), np.sin(theta)], -1)
    )
    one = place_scene(scene, theta[1], a.pose[1], a.normal_forces[1], a.tangential_forces[1])
    np.testing.assert_array_equal(p[1].vertices, one.vertices)
    np.testing.assert_array_equal(p[1].forces, one.forces)
    # no pose: NaN object, the hand still placed
    bare = place_scene(scene, theta[0])
    assert not bool(bare.has_pose) and np.all(np.isnan(bare.vertices))
    np.testing.assert_array_equal(bare.tips, p.tips[0])


def test_scene_artist_moves_its_artists_in_place() -> None:
    scene = default_scene()
    fig = Figure()
    ax = fig.subplots()
    ax.set_xlim(-4, 4)
    ax.set_ylim(-2, 7)
    artist = SceneArtist(ax, scene, size=6.0, force_per_unit=5.0, arrow_cap=1.0)
    n_patches, n_lines, n_texts = len(ax.patches), len(ax.lines), len(ax.texts)
    a = analyse(scene, np.radians([105.0, 75.0]), sheet="+")
    p = place_scene(scene, a.theta, a.pose, a.normal_forces, a.tangential_forces)
    moved = artist.update(p)
    assert artist.body in moved and artist.body.get_visible()
    np.testing.assert_allclose(artist.body.get_xy()[:5], p.vertices)
    for line, tip in zip(artist.fingers, p.tips, strict=True):
        np.testing.assert_allclose(np.asarray(line.get_xydata())[1], tip)
    # c_n,2 = 10.35 N at 5 N per unit is 2.07 units: shortened to the cap and dashed
    palm_arrow = artist.force_arrows[1]
    assert palm_arrow.get_visible() and palm_arrow.get_linestyle() == "--"
    assert all(a.get_visible() for a in artist.normal_arrows)
    # a configuration without a pose: the object and every arrow hidden, nothing added
    b = analyse(scene, np.radians([60.0, 140.0]), sheet="+")
    bare = place_scene(scene, b.theta, b.pose)
    artist.update(bare)
    assert not artist.body.get_visible() and not artist.weight_arrow.get_visible()
    assert not any(a.get_visible() for a in [*artist.force_arrows, *artist.vertex_texts])
    for line, tip in zip(artist.fingers, bare.tips, strict=True):
        np.testing.assert_allclose(np.asarray(line.get_xydata())[1], tip)
    assert (len(ax.patches), len(ax.lines), len(ax.texts)) == (n_patches, n_lines, n_texts)
    _drawn(fig)


def test_draw_configuration_and_an_animation_frame_place_the_same_object(mu_plan: Plan) -> None:
    scene = default_scene()
    for k in (0, mu_plan.n_waypoints // 2, mu_plan.n_waypoints - 1):
        frame = _drawn(animation_frame(scene, mu_plan, k))
        hand_ax = frame.axes[0]
        (moving,) = _shown_polygons(hand_ax)
        a = analyse(scene, np.radians(mu_plan.theta_deg[k]), sheet=mu_plan.sheet)
        still = _drawn(draw_configuration(scene, a))
        (drawn,) = _shown_polygons(still.axes[0])
        np.testing.assert_allclose(moving.get_xy(), drawn.get_xy(), atol=1e-9)
        np.testing.assert_allclose(drawn.get_xy()[[0, 4, 2]], a.contact_points, atol=1e-12)
        # the same artists: the fingers end at the same tips in both
        tips = [np.asarray(ln.get_xydata())[-1] for ln in hand_ax.lines[1:3]]
        want = [np.asarray(ln.get_xydata())[-1] for ln in still.axes[0].lines[1:3]]
        np.testing.assert_allclose(tips, want, atol=1e-12)
        assert f"waypoint {k + 1:>2}/{mu_plan.n_waypoints}" in hand_ax.get_title(loc="left")
    with pytest.raises(ConfigurationError, match="waypoint"):
        animation_frame(scene, mu_plan, mu_plan.n_waypoints)


# ----------------------------------------------------------------------------
# objectives in the path figures: every registered objective, no table of names
# ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def every_plan() -> dict[str, Plan]:
    scene = default_scene()
    return plan_paths(
        scene,
        compute_maps(scene, grid=41),
        start_deg=(105, 75),
        goal_deg=(130, 110),
        objectives=tuple(OBJECTIVES),
    )


def test_path_labels_and_styles_come_from_the_registry(every_plan: dict[str, Plan]) -> None:
    grip = every_plan["grip"]
    assert path_label(grip, short=True) == (
        f"grip: smallest normal contact force {grip.min_normal_force:.4g} N"
    )
    assert path_label(grip) == (
        f"grip ({OBJECTIVES['grip'].title}): smallest normal contact force "
        f"{grip.min_normal_force:.4g} N"
    )
    margin = every_plan["margin"]
    assert path_label(margin, short=True).endswith(f"{margin.min_velocity_margin_deg:.4g} deg")
    assert path_label(every_plan["length"], short=True).startswith("length: length ")
    styles = path_styles(list(every_plan.values()))
    assert len({(s.colour, str(s.dash)) for s in styles}) == len(OBJECTIVES)
    # a second path of one objective is told apart from the first
    twice = path_styles([every_plan["mu"], every_plan["mu"]])
    assert twice[0] != twice[1]


def test_comparison_table_has_a_row_per_path_quantity(every_plan: dict[str, Plan]) -> None:
    fig = _drawn(plot_path_comparison(compute_maps(default_scene(), grid=41), every_plan))
    cells = fig.axes[1].tables[0].get_celld()
    heads = [cells[(0, c)].get_text().get_text() for c in range(len(every_plan))]
    assert heads == list(OBJECTIVES)
    rows = {cells[(r, -1)].get_text().get_text(): r for r in range(1, 1 + len(table_rows()))}
    for q in PATH_QUANTITIES.values():
        r = rows[quantity_heading(q)]
        vals = [getattr(p, q.summary) for p in every_plan.values()]
        best = max(vals) if q.sign > 0 else min(vals)
        for c, v in enumerate(vals):
            assert cells[(r, c)].get_text().get_text() == f"{v:.4g}"
            weight = cells[(r, c)].get_text().get_fontweight()
            assert (weight == "bold") == (v == best)
    assert "smallest normal contact force (N)" in rows
    # the objective optimised is the best of its own row
    c = list(every_plan).index("grip")
    assert (
        cells[(rows["smallest normal contact force (N)"], c)].get_text().get_fontweight() == "bold"
    )


def test_region_summary_isolated_cells_on_synthetic_labels() -> None:
    from dexplan.maps.topology import ValidRegion

    lab = np.full((8, 8), 1, dtype=np.int8)
    lab[1:4, 1:4] = 4  # one component of 9 cells
    lab[6, 6] = 4  # an isolated cell
    lab[0, 7] = 4  # another
    region = ValidRegion(lab)
    sizes = np.bincount(region.component_map.ravel())[1:]
    assert region.n_components == 3 and int(np.count_nonzero(sizes == 1)) == 2


def test_eight_connectivity_is_the_planners_32_move_rule() -> None:
    """A 32-direction move needs every cell its segment enters valid, so it never joins
    two 8-connected components: labelling with the planner's moves gives the same."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from dexplan.maps.topology import ValidRegion
    from dexplan.planning.grid_graph import DEFAULT_CONNECTIVITY, MOVES, passed_cells

    rng = np.random.default_rng(3)
    valid = rng.random((30, 30)) < 0.55
    n1, n2 = valid.shape
    ids = -np.ones(valid.shape, dtype=np.int64)
    ids[valid] = np.arange(int(valid.sum()))
    src, dst = [], []
    for i, j in np.argwhere(valid):
        for di, dj in MOVES[DEFAULT_CONNECTIVITY]:
            cells = [(di, dj), *passed_cells(di, dj)]
            if all(0 <= i + a < n1 and 0 <= j + b < n2 and valid[i + a, j + b] for a, b in cells):
                src.append(ids[i, j])
                dst.append(ids[i + di, j + dj])
    n = int(valid.sum())
    graph = coo_matrix((np.ones(len(src)), (src, dst)), shape=(n, n))
    n_planner, lab_planner = connected_components(graph, directed=False)
    region = ValidRegion(np.where(valid, 4, 1).astype(np.int8))
    assert region.n_components == n_planner
    ours = region.component_map[valid]
    # the same partition: a bijection between the two labellings
    pairs = set(zip(ours.tolist(), lab_planner.tolist(), strict=True))
    assert len(pairs) == n_planner


def test_region_summary_reports_isolated_cells(maps: MapSet) -> None:
    for sheet in region_summary(maps)["sheets"].values():
        single = sum(1 for c in sheet["components"] if c["cells"] == 1)
        assert sheet["isolated_cells"] == single
        assert "n_components" in sheet and "n_holes" in sheet


def test_drawing_has_a_tangent_arrow_per_contact() -> None:
    scene = default_scene()
    a = analyse(scene, np.radians([105.0, 75.0]), sheet="+")
    fig = _drawn(draw_configuration(scene, a))
    ax = fig.axes[0]
    gids = [p.get_gid() for p in ax.patches if p.get_visible()]
    for i in range(1, scene.n_contacts + 1):
        assert f"tangent-{i}" in gids and f"normal-{i}" in gids
    t_texts = [t for t in ax.texts if t.get_visible() and t.get_text() == "t"]
    assert len(t_texts) == scene.n_contacts
    # normals are drawn on top of the force arrows
    z = {p.get_gid(): p.get_zorder() for p in ax.patches}
    assert z["normal-1"] > z["force-1"]


def test_drawing_force_scale_is_the_scenes() -> None:
    from dexplan.plotting.scene_artist import force_scale

    scene = default_scene()
    want = f"1 length unit = {force_scale(scene):g} N"
    for th in ([105.0, 75.0], [120.0, 95.0]):
        a = analyse(scene, np.radians(th), sheet="+")
        assert any(want in t for t in _legend_texts(_drawn(draw_configuration(scene, a))))


def test_infeasible_title_names_the_reason() -> None:
    scene = default_scene()
    a = analyse(scene, np.radians([150.0, 30.0]), sheet="+")
    title = _drawn(draw_configuration(scene, a)).axes[0].get_title()
    assert "F_B2" in title and "penetrate" in title
    a = analyse(scene, np.radians([90.0, 90.0]), sheet="+")
    title = _drawn(draw_configuration(scene, a)).axes[0].get_title()
    assert "no pose" in title and "no object angle" in title


def test_vertex_labels_keep_off_the_links() -> None:
    scene = default_scene()
    a = analyse(scene, np.radians([105.0, 75.0]), sheet="+")
    fig = _drawn(draw_configuration(scene, a))
    ax = fig.axes[0]
    p = place_scene(scene, a.theta, a.pose)
    size = 1.0
    segs = [(scene.palm.start, scene.palm.end)]
    segs += [(f.joint, p.tips[j]) for j, f in enumerate(scene.fingers)]
    for t in ax.texts:
        if t.get_text() in {"1", "2", "3", "4", "5"}:
            xy = np.array(t.get_position())
            for a0, b0 in segs:
                ab = b0 - a0
                s = np.clip(np.dot(xy - a0, ab) / np.dot(ab, ab), 0, 1)
                assert np.hypot(*(xy - (a0 + s * ab))) > 0.03 * size


def test_hand_strip_panels_share_limits(mu_plan: Plan) -> None:
    from dexplan.plotting.plan import plot_hand_strip

    fig = _drawn(plot_hand_strip(default_scene(), mu_plan, frames=3))
    axes = [ax for ax in fig.axes if ax.get_title().startswith("waypoint")]
    assert len(axes) == 3
    assert len({ax.get_xlim() for ax in axes}) == 1 and len({ax.get_ylim() for ax in axes}) == 1
