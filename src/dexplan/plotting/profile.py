"""The path profile: every waypoint value of every planned path against its arc length.

One panel per quantity (mu_max, the velocity margin, each normal force c_n,i, each joint
torque tau_j), sharing the x axis (arc length in joint space, degrees); each path in its
objective's style (:func:`dexplan.plotting.objectives.path_styles`), its bottleneck (the
waypoint where its objective's value is worst) marked on its quantity's panel and by a
vertical line in every panel, and its contact-mode switches shaded.

A mode switch is a waypoint where the sign pattern of the sliding velocities xi changes
between the arriving and the leaving move. With a scene, the patterns are those of each
move's own direction at its first waypoint; without one (the plan does not carry xi),
the waypoints where mu_max is 0 or the velocity margin is at most 0 are shaded instead.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Final

import numpy as np
from matplotlib import patheffects
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import NDArray

from dexplan.errors import ConfigurationError
from dexplan.mechanics import analyse, unit_joint_velocity
from dexplan.model import Scene
from dexplan.planning import Plan
from dexplan.plotting._common import FONT_LABEL, FONT_LEGEND, FONT_TEXT, FONT_TITLE, new_figure
from dexplan.plotting.objectives import (
    PathStyle,
    bottleneck_index,
    bottleneck_quantity,
    bottleneck_text,
    path_label,
    path_styles,
)

__all__ = ["mode_switches", "plot_path_profile", "profile_panels"]

Array = NDArray[np.float64]

#: Line width of a profile and of the dark halo under it (points).
LINE_WIDTH: Final = 1.8
HALO_WIDTH: Final = 3.4
#: Half-width of a shaded mode switch (fraction of the longest path's length), and the
#: height of each path's strip of switches at the top of every panel (fraction).
SWITCH_HALF: Final = 0.003
SWITCH_STRIP: Final = 0.07


def _arc_length(path: Plan) -> Array:
    th = path.theta_deg
    if th.shape[0] < 2:
        return np.zeros(th.shape[0])
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(th, axis=0).T))])


def profile_panels(path: Plan) -> list[tuple[str, Array]]:
    """The panels' titles (with units) and the path's waypoint values for each: mu_max,
    the velocity margin, each c_n,i, each tau_j (infinite values as NaN)."""
    panels: list[tuple[str, Array]] = [
        ("mu_max", path.mu_max),
        ("velocity margin (deg)", path.velocity_margin_deg),
    ]
    for i in range(path.normal_forces.shape[1]):
        panels.append((f"c_n,{i + 1} (N)", path.normal_forces[:, i]))
    for j in range(path.joint_torques.shape[1]):
        panels.append((f"tau_{j + 1} (N m)", path.joint_torques[:, j]))
    return [(t, np.where(np.isfinite(v), v, np.nan).astype(float)) for t, v in panels]


def _bottleneck_panel(path: Plan, index: int) -> int | None:
    """The panel of the quantity a path's bottleneck is of (for a largest normal force or
    torque: the contact or joint that takes the worst value there)."""
    q = bottleneck_quantity(path.objective)
    if q is None:
        return None
    nc = path.normal_forces.shape[1]
    if q.name == "mu_max":
        return 0
    if q.name == "velocity_margin_deg":
        return 1
    if "normal_force" in q.name:
        f = path.normal_forces[index]
        return 2 + int(np.argmin(f) if q.sign > 0 else np.argmax(f))
    if "torque" in q.name:
        return 2 + nc + int(np.argmax(np.abs(path.joint_torques[index])))
    return None


def mode_switches(path: Plan, scene: Scene | None = None) -> NDArray[np.int64]:
    """Indices of the waypoints where the contact mode switches.

    With ``scene``: where the sign pattern of the sliding velocities of the move leaving
    the waypoint differs from that of the move arriving (each move's xi at its first
    waypoint, for its own direction; the nominal one for a ``"nominal"`` plan). Without:
    where mu_max is 0 or the velocity margin is at most 0.
    """
    k = path.n_waypoints
    if scene is None or k < 3:
        bad = (path.mu_max <= 0) | (path.velocity_margin_deg <= 0)
        return np.flatnonzero(bad).astype(np.int64)
    th = path.theta_deg
    nominal = unit_joint_velocity(scene, None)
    steps = np.diff(th, axis=0)
    norm = np.sqrt((steps * steps).sum(-1))[:, None]
    if path.direction_mode == "move":
        w = np.where(norm > 0, steps / np.where(norm > 0, norm, 1.0), nominal)
    else:
        w = np.broadcast_to(nominal, steps.shape)
    r = analyse(scene, np.radians(th[:-1]), sheet=path.sheet, mu=path.mu, joint_velocity=w)
    xi = np.asarray(r.xi, dtype=float)
    tol = 1e-9 * max(1.0, float(np.nanmax(np.abs(xi))) if xi.size else 1.0)
    sign = np.where(np.abs(xi) <= tol, 0, np.sign(xi)).astype(int)
    change = np.any(sign[1:] != sign[:-1], axis=-1)
    return (np.flatnonzero(change) + 1).astype(np.int64)


def _line(
    ax: Axes, s: Array, v: Array, style: PathStyle, zorder: float, label: str, style_key: str
) -> None:
    (line,) = ax.plot(
        s, v, color=style.colour, ls=style.dash, lw=LINE_WIDTH, zorder=zorder, label=label
    )
    line.set_gid(f"profile:{style_key}")
    line.set_path_effects(
        [patheffects.Stroke(linewidth=HALO_WIDTH, foreground=style.stroke), patheffects.Normal()]
    )


def plot_path_profile(
    paths: Mapping[str, Plan] | Sequence[Plan], *, scene: Scene | None = None
) -> Figure:
    """mu_max, the velocity margin, each c_n and each torque against arc length (deg) for
    every path: one panel per quantity (:func:`profile_panels`), one line per path
    (labelled by :func:`~dexplan.plotting.objectives.path_label`, gid
    ``"profile:<objective>"``), the bottleneck marked
    (artist gid ``"bottleneck:<objective>"``) and the mode switches shaded
    (:func:`mode_switches`; ``scene`` gives the sliding velocities)."""
    ps = list(paths.values()) if isinstance(paths, Mapping) else list(paths)
    if not ps:
        raise ConfigurationError("at least one path is needed")
    shapes = {(p.normal_forces.shape[1], p.joint_torques.shape[1]) for p in ps}
    if len(shapes) != 1:
        raise ConfigurationError("paths must have the same contacts and joints")
    titles = [t for t, _ in profile_panels(ps[0])]
    n = len(titles)
    fig = new_figure(10.5, 1.75 * n + 1.6)
    axes = np.atleast_1d(fig.subplots(n, 1, sharex=True)).ravel()
    lengths = [_arc_length(p) for p in ps]
    longest = max((float(s[-1]) for s in lengths if s.size), default=1.0) or 1.0
    handles = []
    for k, (p, s, style) in enumerate(zip(ps, lengths, path_styles(ps), strict=True)):
        switches = mode_switches(p, scene)
        label = f"{path_label(p, short=True)}; {switches.size} mode switches"
        for a, (ax, (_, v)) in enumerate(zip(axes, profile_panels(p), strict=True)):
            _line(ax, s, v, style, 5 + k, label if a == 0 else f"_{label}", p.objective)
            for i in switches:
                x = float(s[int(i)])
                h = SWITCH_HALF * longest
                top = 1.0 - SWITCH_STRIP * k
                band = ax.axvspan(
                    x - h, x + h, top - SWITCH_STRIP, top, color=style.colour, lw=0, zorder=2
                )
                band.set_edgecolor(style.stroke)
                band.set_linewidth(0.4)
        handles.append(axes[0].get_lines()[-1])
        b = bottleneck_index(p)
        if b is None:
            continue
        xb = float(s[b])
        for ax in axes:
            vline = ax.axvline(xb, color=style.colour, lw=1.2, ls=":", zorder=3)
            vline.set_path_effects(
                [patheffects.Stroke(linewidth=2.4, foreground=style.stroke), patheffects.Normal()]
            )
        panel = _bottleneck_panel(p, b)
        if panel is None:
            continue
        yb = float(profile_panels(p)[panel][1][b])
        (m,) = axes[panel].plot(
            xb,
            yb,
            marker=style.marker,
            ms=10,
            mfc=style.colour,
            mec=style.stroke,
            mew=1.6,
            ls="none",
            zorder=20 + k,
        )
        m.set_gid(f"bottleneck:{p.objective}")
        axes[panel].annotate(
            f"{p.objective} worst: {bottleneck_text(p, b)}",
            xy=(xb, yb),
            xytext=(8, 8),
            textcoords="offset points",
            fontsize=FONT_TEXT,
            bbox={"boxstyle": "round,pad=0.2", "facecolor": style.colour, "edgecolor": "black"},
            zorder=21 + k,
        )
    strips = SWITCH_STRIP * len(ps)
    for ax, title in zip(axes, titles, strict=True):
        lo, hi = ax.get_ylim()  # room at the top for the strips of switches
        ax.set_ylim(lo, hi + (hi - lo) * strips / max(1.0 - strips, 0.2))
        ax.set_ylabel(title, fontsize=FONT_LABEL)
        ax.grid(True, color="0.85", lw=0.6)
        ax.tick_params(labelsize=FONT_TEXT)
    axes[1].axhline(0.0, color="0.4", lw=0.8)
    axes[-1].set_xlabel("arc length along the path in joint space (deg)", fontsize=FONT_LABEL)
    axes[-1].set_xlim(0.0, longest)
    switches_how = (
        "sign changes of the sliding velocities" if scene is not None else "mu_max 0 or margin <= 0"
    )
    fig.legend(
        handles=handles,
        loc="outside lower center",
        ncols=1,
        fontsize=FONT_LEGEND,
        frameon=False,
    )
    p0 = ps[0]
    fig.suptitle(
        f"Along each path: scene {p0.scene_name!r}, sheet {p0.sheet}, mu = {p0.mu:g}\n"
        f"marker and dotted line: each path's bottleneck; bands along the top of each panel, "
        f"one row per path: mode switches ({switches_how})",
        fontsize=FONT_TITLE,
    )
    return fig
