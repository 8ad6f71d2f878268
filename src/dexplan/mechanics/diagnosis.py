"""Why a configuration has the label it has: the reasons behind labels 1-3 in words.

Examples
--------
>>> from dexplan.model import default_scene
>>> print(why_invalid(default_scene(), (105, 75), sheet="-"))
... # doctest: +NORMALIZE_WHITESPACE
unstable: c_n of contact 1 (vertex 1 on finger1) = -7.752 < 0,
          c_n of contact 3 (vertex 3 on finger2) = -7.752 < 0
>>> why_invalid(default_scene(), (105, 75), sheet="+")
'valid'
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from dexplan.mechanics.analysis import analyse
from dexplan.mechanics.pose import sheet_geometry
from dexplan.mechanics.statics import (
    DEFAULT_TOLERANCES,
    LABEL_NAMES,
    SINGULAR,
    UNSTABLE,
    VALID,
    Tolerances,
)
from dexplan.model import Scene, VertexOnLink

__all__ = ["why_invalid"]


def why_invalid(
    scene: Scene, theta_deg: ArrayLike, *, sheet: str, tol: Tolerances = DEFAULT_TOLERANCES
) -> str:
    """Why joint angles (degrees) are not a valid grasp on ``sheet``: label and reason
    (``'valid'`` when they are)."""
    th = np.radians(np.asarray(theta_deg, dtype=np.float64))
    r = analyse(scene, th, sheet=sheet, tol=tol)
    label = int(r.label)
    name = LABEL_NAMES[label]
    if label == VALID:
        return name
    if label == UNSTABLE:
        cn = r.frictionless_normal_forces
        bad = [
            f"c_n of {scene.contact_label(i)} = {cn[i]:.4g} < 0"
            for i in range(scene.n_contacts)
            if cn[i] < 0
        ]
        return f"{name}: " + ", ".join(bad)
    if label == SINGULAR:
        return f"{name}: W_n is singular (det W_n = {float(r.det_wn):.3g}, the fold of the sheets)"
    g = sheet_geometry(scene, th, sheet=sheet)
    if not bool(g.solvable):
        return f"{name}: no pose on sheet '{sheet}'"
    slack = tol.geometry * scene.length_scale
    nv = scene.object.n_vertices
    reasons = []
    for i, c in enumerate(scene.contacts):
        cname = scene.contact_label(i)
        a = c.vertex if isinstance(c, VertexOnLink) else None
        after = "the next vertex" if a is None else f"vertex {(a + 1) % nv + 1}"
        before = "the previous vertex" if a is None else f"vertex {(a - 1) % nv + 1}"
        if g.f_next[i] < -slack:
            reasons.append(
                f"F_B2 of {cname} = {g.f_next[i]:.4g} < 0 ({after} would penetrate {c.link})"
            )
        if g.f_prev[i] < -slack:
            reasons.append(
                f"F_B3 of {cname} = {g.f_prev[i]:.4g} < 0 ({before} would penetrate {c.link})"
            )
        if g.extent[i] < -slack:
            reasons.append(f"{cname} lies off its link, {-g.extent[i]:.4g} before its start")
        elif g.extent[i] > g.length[i] + slack:
            reasons.append(
                f"{cname} lies off its link, {g.extent[i] - g.length[i]:.4g} beyond its end"
            )
    return f"{name}: " + ("; ".join(reasons) if reasons else "geometrically infeasible")
