"""Path figures: one style per objective everywhere, bottleneck markers, the path profile."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from dexplan.cli import main
from dexplan.maps import MapSet, compute_maps
from dexplan.model import default_scene
from dexplan.planning import OBJECTIVES, Plan, plan_paths
from dexplan.plotting import plot_path_profile
from dexplan.plotting.objectives import (
    OBJECTIVE_STYLES,
    bottleneck_index,
    bottleneck_quantity,
    objective_style,
    path_styles,
)
from dexplan.plotting.plan import (
    plot_path_comparison,
    plot_paths_on_labels,
    plot_paths_on_quantity,
    plot_paths_on_region,
)
from dexplan.plotting.profile import mode_switches, profile_panels

START = ("--start", "105", "75", "--goal", "130", "110")


@pytest.fixture(scope="module")
def maps() -> MapSet:
    return compute_maps(default_scene(), grid=41)


@pytest.fixture(scope="module")
def plans(maps: MapSet) -> dict[str, Plan]:
    return plan_paths(
        default_scene(),
        maps,
        start_deg=(105, 75),
        goal_deg=(130, 110),
        objectives=tuple(OBJECTIVES),
    )


def _drawn(fig: Figure) -> Figure:
    assert isinstance(fig, Figure)
    fig.draw_without_rendering()
    return fig


def _path_lines(fig: Figure) -> dict[str, Line2D]:
    """The path lines of a figure, by objective (their gid ``path:<objective>``; each
    labelled for the legend by its objective)."""
    out: dict[str, Line2D] = {}
    for ax in fig.axes:
        for line in ax.get_lines():
            gid = line.get_gid()
            if gid and gid.startswith("path:"):
                name = gid.split(":", 1)[1]
                assert str(line.get_label()).startswith(name)
                out[name] = line
    return out


def _key(line: Line2D) -> tuple[str, str]:
    return (str(line.get_color()), str(line.get_linestyle()))


def test_every_objective_has_a_distinct_fixed_style() -> None:
    assert set(OBJECTIVES) <= set(OBJECTIVE_STYLES)
    styles = [objective_style(o) for o in OBJECTIVES]
    assert len({(s.colour, str(s.dash)) for s in styles}) == len(OBJECTIVES)
    assert len({s.colour.lower() for s in styles}) == len(OBJECTIVES)
    for s in styles:
        # never black, never dashed: those are the maps' outlines and zero contours
        assert s.colour.lower() not in ("#000000", "black", "k")
        assert s.dash in ("solid", "-", "dashdot", "-.") or isinstance(s.dash, tuple)
        assert s.dash not in ("dashed", "--")


def test_styles_do_not_depend_on_which_paths_are_drawn(plans: dict[str, Plan]) -> None:
    every = path_styles(list(plans.values()))
    for p, s in zip(plans.values(), every, strict=True):
        assert path_styles([p]) == [s] == [objective_style(p.objective)]
    reversed_ = path_styles(list(plans.values())[::-1])
    assert reversed_ == every[::-1]


def test_the_same_style_in_every_path_figure(maps: MapSet, plans: dict[str, Plan]) -> None:
    shown = [plans["length"], plans["mu"]]
    figures = [
        plot_paths_on_labels(maps, shown),
        plot_paths_on_region(maps, shown),
        plot_paths_on_quantity(maps, shown, "mu_max"),
        plot_paths_on_quantity(maps, shown, "joint_torque", index=1),
        plot_path_comparison(maps, plans),
    ]
    lines = [_path_lines(_drawn(f)) for f in figures]
    for name in ("length", "mu"):
        colours = {str(ls[name].get_color()) for ls in lines}
        dashes = {str(ls[name].get_linestyle()) for ls in lines}
        assert colours == {objective_style(name).colour}
        assert len(dashes) == 1
    comparison = lines[-1]
    assert set(comparison) == set(OBJECTIVES)
    assert len({_key(line) for line in comparison.values()}) == len(OBJECTIVES)


def test_bottleneck_marker_sits_at_the_worst_waypoint(maps: MapSet, plans: dict[str, Plan]) -> None:
    fig = _drawn(plot_path_comparison(maps, plans))
    marks = {
        str(line.get_gid()).split(":", 1)[1]: line
        for line in fig.axes[0].get_lines()
        if str(line.get_gid()).startswith("bottleneck:")
    }
    assert "length" not in marks  # the length has no bottleneck
    for name in ("mu", "margin", "force", "torque", "grip", "mean-mu"):
        p = plans[name]
        q = bottleneck_quantity(name)
        assert q is not None
        i = bottleneck_index(p)
        assert i is not None
        assert float(p.values[q.name][i]) == pytest.approx(q.worst(p.values[q.name]))
        x, y = (np.asarray(v, dtype=float) for v in marks[name].get_data())
        np.testing.assert_allclose([x[0], y[0]], p.theta_deg[i])
    # a bottleneck objective's worst waypoint is its summary value
    mu = plans["mu"]
    j = bottleneck_index(mu)
    assert j is not None and float(mu.mu_max[j]) == pytest.approx(mu.min_mu_max)


def test_profile_has_a_panel_per_quantity_and_a_line_per_path(plans: dict[str, Plan]) -> None:
    shown = [plans["length"], plans["mu"], plans["margin"]]
    fig = _drawn(plot_path_profile(shown, scene=default_scene()))
    n_panels = 2 + shown[0].normal_forces.shape[1] + shown[0].joint_torques.shape[1]
    assert len(fig.axes) == n_panels == len(profile_panels(shown[0]))
    for ax in fig.axes:
        profiles = [line for line in ax.get_lines() if str(line.get_gid()).startswith("profile:")]
        assert len(profiles) == len(shown)
        for line, p in zip(profiles, shown, strict=True):
            assert line.get_gid() == f"profile:{p.objective}"
            assert line.get_color() == objective_style(p.objective).colour
            s = np.asarray(line.get_xdata(), dtype=float)
            assert s[0] == 0.0
            assert s[-1] == pytest.approx(p.length_deg, rel=1e-9)
    # the shared x axis
    assert len({ax.get_xlim() for ax in fig.axes}) == 1
    # the bottleneck markers: mu on the mu_max panel, margin on the margin panel
    for name, panel, field in (("mu", 0, "mu_max"), ("margin", 1, "velocity_margin_deg")):
        (mark,) = [
            line for line in fig.axes[panel].get_lines() if line.get_gid() == f"bottleneck:{name}"
        ]
        p = plans[name]
        i = bottleneck_index(p)
        assert i is not None
        x, y = (np.asarray(v, dtype=float) for v in mark.get_data())
        s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p.theta_deg, axis=0).T))])
        assert x[0] == pytest.approx(s[i])
        assert y[0] == pytest.approx(float(getattr(p, field)[i]))


def test_mode_switches(plans: dict[str, Plan]) -> None:
    p = plans["margin"]
    with_xi = mode_switches(p, default_scene())
    assert with_xi.dtype == np.int64
    assert np.all((with_xi > 0) & (with_xi < p.n_waypoints - 1))
    without = mode_switches(p)
    assert np.all((p.mu_max[without] <= 0) | (p.velocity_margin_deg[without] <= 0))


def test_plan_writes_the_profile(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out = tmp_path / "p"
    code = main(["plan", *START, "--grid", "41", "--compare", "mu", "--out", str(out), "-q"])
    capsys.readouterr()
    assert code == 0
    png = out / "paths_profile.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
