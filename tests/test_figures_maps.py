"""The map figures read at a glance (issue 16): the curves that make their structure, the
causes of infeasibility, colour scales, framing, titles and the mask of forces above
mu_max. Figures are rendered and their pixels, artists and legends checked."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import LogNorm, TwoSlopeNorm, to_rgb
from matplotlib.contour import ContourSet
from matplotlib.figure import Figure

from dexplan.maps import MapSet, compute_maps, load_maps
from dexplan.maps import structure as structure_module
from dexplan.maps.structure import NO_CAUSE, NO_POSE_CAUSE, compute_structure
from dexplan.mechanics import INFEASIBLE, why_invalid
from dexplan.model import Scene, default_scene
from dexplan.plotting import plot_labels, plot_mode_map, plot_quantity, plot_valid_region
from dexplan.plotting._common import LABEL_COLOURS, add_caption, caption_text
from dexplan.plotting.maps import (
    CONTACT_COLOURS,
    CURVE_ZORDER,
    CUT_LABEL,
    FOLD_ZORDER,
    LIMIT_COLOURS,
    LIMIT_TINTS,
    MASKED_COLOUR,
    QUANTITIES,
    ROBUST_PERCENTILES,
    view_box,
)

GRID = 81
DPI = 60


@pytest.fixture(scope="module")
def scene() -> Scene:
    return default_scene()


@pytest.fixture(scope="module")
def maps(scene: Scene) -> MapSet:
    return compute_maps(scene, grid=GRID)


@pytest.fixture(scope="module")
def maps_mu(scene: Scene) -> MapSet:
    return compute_maps(scene, grid=GRID, mu=0.3)


def _render(fig: Figure) -> np.ndarray:
    """The figure as an RGB array (rows from the top), drawn as it is saved (no tight bbox)."""
    fig.set_dpi(DPI)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].astype(float) / 255.0


def _pixel(img: np.ndarray, ax: Axes, x: float, y: float) -> np.ndarray:
    px, py = ax.transData.transform((x, y))
    return img[round(img.shape[0] - py), round(px)]


def _legend(fig: Figure) -> list[str]:
    (leg,) = fig.legends
    return [t.get_text() for t in leg.get_texts()]


def _interior(code: np.ndarray, value: int, margin: int = 3) -> list[tuple[int, int]]:
    """Cells of ``code == value`` whose whole (2 margin + 1)^2 neighbourhood has it too."""
    n1, n2 = code.shape
    out = []
    for i, j in np.argwhere(code == value):
        if margin <= i < n1 - margin and margin <= j < n2 - margin:
            block = code[i - margin : i + margin + 1, j - margin : j + margin + 1]
            if np.all(block == value):
                out.append((int(i), int(j)))
    return out


def _clear_of_curves(maps: MapSet, sheet: str, i: int, j: int, margin: int = 3) -> bool:
    """Whether no drawn curve (c_n = 0, a limit) can pass within ``margin`` cells."""
    sm = maps.sheets[sheet]
    sl = (slice(i - margin, i + margin + 1), slice(j - margin, j + margin + 1))
    cn = sm.frictionless_normal_forces[sl]
    st = maps.structure
    assert st is not None
    m = st.sheets[sheet].margins[sl]
    return bool(
        np.all(np.isfinite(cn))
        and np.all(np.abs(np.sign(cn).sum(axis=(0, 1))) == cn.shape[0] * cn.shape[1])
        and np.all(np.abs(np.sign(m).sum(axis=(0, 1))) == m.shape[0] * m.shape[1])
    )


# ----------------------------------------------------------------------------
# the structure: geometric limits and the cause of each infeasible cell
# ----------------------------------------------------------------------------


def test_every_infeasible_cell_with_a_pose_has_a_cause(maps: MapSet) -> None:
    st = maps.structure
    assert st is not None and st.stride == (1, 1)
    for sheet, sm in maps.sheets.items():
        ss = st.sheets[sheet]
        pose = np.isfinite(sm.det_wn)
        np.testing.assert_array_equal(ss.cause == NO_POSE_CAUSE, ~pose)
        # label 1 with a pose <=> some limit fails: the labels and the causes agree
        np.testing.assert_array_equal(ss.cause >= 0, pose & (sm.label == INFEASIBLE))
        assert np.all(ss.cause[pose & (sm.label != INFEASIBLE)] == NO_CAUSE)
        # the first failing limit fails there, and no earlier one does
        for k in range(len(ss.limits)):
            cells = ss.cause == k
            assert np.all(ss.margins[..., k][cells] < 0)
            assert np.all(ss.margins[..., :k][cells] >= -st.slack)


def test_causes_agree_with_why_invalid(scene: Scene, maps: MapSet) -> None:
    st = maps.structure
    assert st is not None
    words = {"next": "F_B2 of", "prev": "F_B3 of", "start": "before its start", "end": "beyond"}
    seen = 0
    for sheet in ("+", "-"):
        ss = st.sheets[sheet]
        for k, lim in enumerate(ss.limits):
            cells = np.argwhere(ss.cause == k)
            if cells.size == 0:
                continue
            i, j = cells[len(cells) // 2]
            text = why_invalid(scene, (maps.theta1_deg[i], maps.theta2_deg[j]), sheet=sheet)
            assert text.startswith("infeasible")
            assert words[lim.kind] in text and scene.contact_label(lim.contact) in text
            seen += 1
    assert seen >= 4


def test_limit_names_and_coinciding_curves(maps: MapSet) -> None:
    st = maps.structure
    assert st is not None
    ss = st.sheets["+"]
    curves = [lim.curve for lim in ss.limits]
    assert curves[0] == "edge 1-2 flush on finger1" and ss.limits[0].symbol == "F_B2"
    assert "edge 3-4 flush on finger2" in curves and "edge 4-5 flush on palm" in curves
    # vertex 1 at finger1's joint is vertex 1 at the palm's right end, on the palm's line:
    # the two limits are one curve
    a = curves.index("vertex 1 at the joint of finger1")
    b = curves.index("edge 5-1 flush on palm")
    assert ss.same_curve[b] == a and ss.same_curve[a] == a
    assert ss.same_curve[0] == 0


def test_structure_of_a_large_grid_is_sampled(
    scene: Scene, maps: MapSet, monkeypatch: pytest.MonkeyPatch
) -> None:
    full = maps.structure  # computed (and kept on the maps) before the limit is lowered
    assert full is not None and full.stride == (1, 1)
    monkeypatch.setattr(structure_module, "STRUCTURE_MAX_AXIS", 30)
    st = compute_structure(scene, maps)
    assert st.stride == (3, 3) and st.shape == (27, 27)
    np.testing.assert_array_equal(st.theta1_deg, maps.theta1_deg[::3])
    np.testing.assert_array_equal(st.sheets["+"].cause, full.sheets["+"].cause[::3, ::3])


def test_maps_read_from_a_file_draw_without_causes(tmp_path: Path, maps: MapSet) -> None:
    maps.save(tmp_path / "maps.npz")
    loaded = load_maps(tmp_path / "maps.npz")
    assert loaded.scene is None and loaded.structure is None
    fig = plot_labels(loaded)
    _render(fig)
    assert "1 infeasible (geometry)" in _legend(fig)
    assert not any(t.startswith("1 infeasible: vertex") for t in _legend(fig))
    assert "without their scene" in caption_text(fig.axes[0])
    region = plot_valid_region(loaded)
    assert "without their scene" in caption_text(region.axes[0])


# ----------------------------------------------------------------------------
# fig. 2: labels
# ----------------------------------------------------------------------------


def test_labels_tint_infeasible_cells_by_cause(maps: MapSet) -> None:
    fig = plot_labels(maps)
    img = _render(fig)
    ax = fig.axes[0]
    st = maps.structure
    assert st is not None
    ss = st.sheets["+"]
    texts = _legend(fig)
    # vertex 2 cutting into finger1 is the first limit in view: the first tint and colour
    k = [lim.curve for lim in ss.limits].index("edge 1-2 flush on finger1")
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    cells = [
        (i, j)
        for i, j in _interior(ss.cause, k)
        if x0 < maps.theta1_deg[i] < x1
        and y0 < maps.theta2_deg[j] < y1
        and _clear_of_curves(maps, "+", i, j)
    ]
    assert cells
    i, j = cells[len(cells) // 2]
    got = _pixel(img, ax, maps.theta1_deg[i], maps.theta2_deg[j])
    np.testing.assert_allclose(got, to_rgb(LIMIT_TINTS[0]), atol=0.02)
    assert any(t.startswith("1 infeasible: vertex 2 cuts into finger1") for t in texts)
    # an unstable and a valid cell keep their label colours
    sm = maps.sheets["+"]
    for label in (3, 4):
        cells = [
            (i, j)
            for i, j in _interior(sm.label, label)
            if x0 < maps.theta1_deg[i] < x1
            and y0 < maps.theta2_deg[j] < y1
            and _clear_of_curves(maps, "+", i, j)
        ]
        i, j = cells[len(cells) // 2]
        got = _pixel(img, ax, maps.theta1_deg[i], maps.theta2_deg[j])
        np.testing.assert_allclose(got, to_rgb(LABEL_COLOURS[label]), atol=0.02)


def test_labels_legend_names_each_thing_once_and_only_what_is_there(maps: MapSet) -> None:
    fig = plot_labels(maps)
    _render(fig)
    texts = _legend(fig)
    assert len(texts) == len(set(texts))
    # no grid cell is singular: label 2 appears only as the fold curve, once
    assert not any(t.startswith("2 singular") for t in texts)
    assert [t for t in texts if "label 2" in t] == [
        "fold: det W_n = 0, label 2 (singular; no grid cell lies on it)"
    ]
    # the generic grey "infeasible" is not needed: every such cell in view has its cause
    assert "1 infeasible (geometry)" not in texts
    # the limits far from the valid regions (vertex 5 past the palm's end) are left out
    assert not any("palm's 'from' end" in t for t in texts)
    for t in texts:
        if t.startswith("1 infeasible: vertex"):
            assert "(boundary: " in t or t.count(":") == 1


def test_labels_without_valid_cells_show_the_window_and_no_valid_entry(maps: MapSet) -> None:
    sheets = {
        s: dataclasses.replace(sm, label=np.where(sm.label == 4, 3, sm.label).astype(np.int8))
        for s, sm in maps.sheets.items()
    }
    fig = plot_labels(dataclasses.replace(maps, sheets=sheets))
    _render(fig)
    assert "4 valid" not in _legend(fig)
    assert CUT_LABEL not in _legend(fig)
    for ax in fig.axes:
        assert ax.get_xlim() == pytest.approx((59.375, 160.625))
        assert caption_text(ax).startswith("The whole window")


def test_labels_zoom_to_each_valid_region(maps: MapSet) -> None:
    fig = plot_labels(maps)
    for ax, sheet in zip(fig.axes, "+-", strict=True):
        box = view_box(maps, maps.sheets[sheet].valid)
        assert box is not None
        assert ax.get_xlim() == pytest.approx(box[:2]) and ax.get_ylim() == pytest.approx(box[2:])
        # a square in degrees, cut only by the window
        idx = np.argwhere(maps.sheets[sheet].valid)
        t1, t2 = maps.theta1_deg[idx[:, 0]], maps.theta2_deg[idx[:, 1]]
        assert box[0] < t1.min() and t1.max() < box[1] and box[2] < t2.min() and t2.max() < box[3]
        assert (box[1] - box[0]) * (box[3] - box[2]) < 0.5 * 105.0 * 105.0
    # sheet "+" is nowhere near the window's edge: its view is square
    (x0, x1), (y0, y1) = fig.axes[0].get_xlim(), fig.axes[0].get_ylim()
    assert x1 - x0 == pytest.approx(y1 - y0)


def test_labels_mark_a_region_cut_by_the_window(maps: MapSet) -> None:
    sm = maps.sheets["-"]
    assert sm.valid[0, :].any()  # the small valid patch of sheet "-" reaches theta1 = 60
    fig = plot_labels(maps)
    img = _render(fig)
    ax = fig.axes[1]
    assert "theta1 = 60 deg (left edge)" in caption_text(ax)
    assert "theta1 = 60" not in caption_text(fig.axes[0])
    assert CUT_LABEL in _legend(fig)
    poles = [ln for ln in ax.lines if ln.get_gid() == "window-cut"]
    assert len(poles) >= 1
    # the marks are black and white along the left edge, next to the valid cells
    run = np.flatnonzero(sm.valid[0, :])
    h = 0.5 * (maps.theta2_deg[1] - maps.theta2_deg[0])
    x = ax.get_xlim()[0]
    ys = np.linspace(maps.theta2_deg[run[0]] - h, maps.theta2_deg[run[-1]] + h, 41)[1:-1]
    cols = np.array([_pixel(img, ax, x + 0.05, y) for y in ys])
    assert (cols.max(axis=1) < 0.2).any() and (cols.min(axis=1) > 0.9).any()


def test_cn_curve_along_the_fold_is_drawn_over_it_and_named(scene: Scene) -> None:
    # at 401 points c_n,2 = 0 runs within a fraction of a degree of the fold
    ms = compute_maps(scene, grid=401)
    fig = plot_labels(ms)
    _render(fig)
    notes = caption_text(fig.axes[0]) + caption_text(fig.axes[1])
    assert "c_n,2 = 0 (vertex 5 on palm) runs along the fold here" in notes
    assert "drawn over the fold" in notes
    ax = fig.axes[0]
    contours = [c for c in ax.collections if isinstance(c, ContourSet)]
    fold = [c for c in contours if c.get_zorder() == FOLD_ZORDER]
    purple = [
        c for c in contours if np.allclose(c.get_edgecolor()[0][:3], to_rgb(CONTACT_COLOURS[1]))
    ]
    assert len(fold) == 1 and len(purple) == 1
    assert purple[0].get_zorder() == CURVE_ZORDER > fold[0].get_zorder()
    assert "c_n,2 = 0: vertex 5 on palm" in _legend(fig)


# ----------------------------------------------------------------------------
# fig. 3: the valid region
# ----------------------------------------------------------------------------


def test_valid_region_draws_and_names_its_limits(maps: MapSet) -> None:
    fig = plot_valid_region(maps)
    _render(fig)
    ax = fig.axes[0]
    texts = _legend(fig)
    for name in (
        "edge 1-2 flush on finger1",
        "edge 3-4 flush on finger2",
        "edge 4-5 flush on palm",
    ):
        assert any(t.startswith(name) for t in texts)
    limit_colours = {to_rgb(c) for c in LIMIT_COLOURS}
    drawn = [
        c
        for c in ax.collections
        if isinstance(c, ContourSet) and tuple(c.get_edgecolor()[0][:3]) in limit_colours
    ]
    assert len(drawn) >= 3
    assert len({tuple(c.get_edgecolor()[0][:3]) for c in drawn}) == len(drawn)
    assert ax.get_title() == "Valid region (paper fig. 3): sheet +"
    assert "connected component" in caption_text(ax) and "valid cells" in caption_text(ax)


# ----------------------------------------------------------------------------
# figs. 4, 6, 7, 8: quantities
# ----------------------------------------------------------------------------


def test_mu_max_and_margin_draw_the_rolling_curves(maps: MapSet) -> None:
    sm = maps.sheets["+"]
    for q in ("mu_max", "velocity_margin_deg"):
        fig = plot_quantity(maps, q)
        _render(fig)
        ax = fig.axes[0]
        # on a quantity map only the rolling curves take the contacts' colours
        contact = {to_rgb(c) for c in CONTACT_COLOURS}
        dotted = [
            c
            for c in ax.collections
            if isinstance(c, ContourSet) and tuple(c.get_edgecolor()[0][:3]) in contact
        ]
        texts = [t for t in _legend(fig) if t.startswith("xi_")]
        # each contact whose xi changes sign over the valid region has its curve
        crossing = [
            i
            for i in range(3)
            if (sm.xi[..., i][sm.valid] > 0).any() and (sm.xi[..., i][sm.valid] < 0).any()
        ]
        assert crossing and len(dotted) >= len(crossing)
        assert [t.split(" = 0")[0] for t in texts] == [f"xi_{i + 1}" for i in crossing]
        assert "Dotted: xi_i = 0" in caption_text(ax)
        assert all(c.get_zorder() == CURVE_ZORDER for c in dotted)


def test_torque_scale_is_two_slope_about_zero(maps: MapSet) -> None:
    fig = plot_quantity(maps, "joint_torque", index=0)
    _render(fig)
    ax, cax = fig.axes
    tau = maps.sheets["+"].joint_torques[..., 0][maps.sheets["+"].valid]
    lo, hi = np.percentile(tau, ROBUST_PERCENTILES)
    assert lo < 0 < hi and hi > 5 * abs(lo)  # a small negative range, a large positive one
    norm = ax.images[0].norm
    assert isinstance(norm, TwoSlopeNorm) and norm.vcenter == 0.0
    assert norm.vmin == pytest.approx(lo) and norm.vmax == pytest.approx(hi)
    # each half of the colour bar carries ticks
    ticks = cax.get_yticks()
    assert (ticks < 0).sum() >= 2 and (ticks > 0).sum() >= 2
    assert "two-slope colour scale centred at 0" in caption_text(ax)


def test_force_scale_is_logarithmic_between_percentiles(maps: MapSet) -> None:
    fig = plot_quantity(maps, "normal_force", index=0)
    _render(fig)
    ax = fig.axes[0]
    cn = maps.sheets["+"].normal_forces[..., 0][maps.sheets["+"].valid]
    lo, hi = np.percentile(cn[cn > 0], ROBUST_PERCENTILES)
    norm = ax.images[0].norm
    assert isinstance(norm, LogNorm)
    assert norm.vmin == pytest.approx(lo) and norm.vmax == pytest.approx(hi)
    assert cn.max() / cn.min() > 1e3  # why a log scale
    assert "log colour scale" in caption_text(ax)
    assert "log scale" in fig.axes[1].get_ylabel()


def test_forces_above_mu_max_are_masked(maps_mu: MapSet) -> None:
    sm = maps_mu.sheets["+"]
    beyond = sm.valid & ~(sm.mu_max >= 0.3)
    keep = sm.valid & ~beyond
    assert beyond.any() and keep.any()
    for q, index in (("normal_force", 0), ("joint_torque", 1)):
        fig = plot_quantity(maps_mu, q, index=index)
        img = _render(fig)
        ax = fig.axes[0]
        data = np.ma.asarray(ax.images[0].get_array())
        np.testing.assert_array_equal(~np.ma.getmaskarray(data), keep.T)
        # the colour scale is that of the cells kept
        values = (sm.normal_forces[..., 0] if q == "normal_force" else sm.joint_torques[..., 1])[
            keep
        ]
        pos = values[values > 0] if q == "normal_force" else values
        assert ax.images[0].norm.vmax == pytest.approx(np.percentile(pos, ROBUST_PERCENTILES[1]))
        if q == "normal_force":
            # a masked cell deep inside the masked part: white with black hatch lines, grey
            # where they blend, never a colour of the map
            cells = _interior(beyond.astype(int), 1, margin=1)
            assert cells
            i, j = cells[len(cells) // 2]
            x, y = maps_mu.theta1_deg[i], maps_mu.theta2_deg[j]
            d = 0.3 * (maps_mu.theta1_deg[1] - maps_mu.theta1_deg[0])
            block = np.array(
                [_pixel(img, ax, x + a, y + b) for a in (-d, 0, d) for b in (-d, 0, d)]
            )
            assert np.all(np.ptp(block, axis=1) < 0.05)  # grey levels only
            assert np.allclose(block.max(axis=0), to_rgb(MASKED_COLOUR), atol=0.02)
        n = int(beyond.sum())
        caption = caption_text(ax)
        assert f"Masked (white, hatched): {n} of {int(sm.valid.sum())} valid cells" in caption
        assert "all-sliding mode at this mu is not the motion" in caption
        assert "masked: mu = 0.3 > mu_max" in _legend(fig)


def test_mu_max_is_not_masked_at_mu(maps_mu: MapSet) -> None:
    fig = plot_quantity(maps_mu, "mu_max")
    data = np.ma.asarray(fig.axes[0].images[0].get_array())
    np.testing.assert_array_equal(~np.ma.getmaskarray(data), maps_mu.sheets["+"].valid.T)
    assert "Masked" not in caption_text(fig.axes[0])


@pytest.mark.parametrize("quantity", QUANTITIES)
def test_titles_have_at_most_two_lines(maps_mu: MapSet, quantity: str) -> None:
    fig = plot_quantity(maps_mu, quantity)
    assert fig.axes[0].get_title().count("\n") == 0
    for f in (plot_labels(maps_mu), plot_valid_region(maps_mu)):
        assert f.get_suptitle().count("\n") <= 1
        assert all(ax.get_title().count("\n") <= 1 for ax in f.axes)


def test_figures_are_framed_on_the_valid_region(maps: MapSet) -> None:
    box = view_box(maps, maps.sheets["+"].valid)
    assert box is not None
    for fig in (plot_quantity(maps, "mu_max"), plot_valid_region(maps)):
        ax = fig.axes[0]
        assert ax.get_xlim() == pytest.approx(box[:2]) and ax.get_ylim() == pytest.approx(box[2:])
    full = plot_quantity(maps, "mu_max", zoom=False).axes[0]
    assert full.get_xlim() == pytest.approx((59.375, 160.625))


# ----------------------------------------------------------------------------
# the contact-mode map
# ----------------------------------------------------------------------------


def test_mode_map_legend_names_only_what_is_shown(scene: Scene, maps: MapSet) -> None:
    from dexplan.maps.modes import compute_mode_map

    mm = compute_mode_map(scene, grid=GRID)
    valid = {s: sm.valid for s, sm in maps.sheets.items()}
    fig = plot_mode_map(mm, valid=valid)
    _render(fig)
    texts = _legend(fig)
    assert len(texts) == len(set(texts))
    for ax, sheet in zip(fig.axes, "+-", strict=True):
        box = view_box(maps, valid[sheet])
        assert box is not None and ax.get_xlim() == pytest.approx(box[:2])
    both = np.concatenate([mm.sheets[s].mode[valid[s]] for s in "+-"])
    assert any(t.endswith("% of valid points)") for t in texts)
    amb = (np.concatenate([mm.sheets[s].mode.ravel() for s in "+-"]) == -2).any()
    if not amb:
        assert not any(t.startswith("ambiguous") for t in texts)
    assert both.size == sum(int(v.sum()) for v in valid.values())


def test_a_second_caption_adds_to_the_first(maps: MapSet) -> None:
    fig = plot_quantity(maps, "mu_max")
    ax = fig.axes[0]
    before = caption_text(ax)
    add_caption(ax, ["paths on sheet +, mu = 0"])
    captions = [t for t in ax.texts if t.get_gid() == "caption"]
    assert len(captions) == 1
    assert caption_text(ax) == f"{before}\npaths on sheet +, mu = 0"
    # nothing to say: no caption added, the one there unchanged
    assert add_caption(ax, ["", ""]) is None
    assert caption_text(ax).endswith("\npaths on sheet +, mu = 0")
