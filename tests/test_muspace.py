"""The mu-space at one configuration (dexplan.mechanics.muspace) and ``dexplan muspace``.

References share no code with the module under test beyond the mode decisions
themselves: ray bounds by bisection on the closed-form mode masks (not the friction
polynomials), equal-mu intervals against dense sampling, mode sets against
``contact_modes`` (the per-point LP reference).
"""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dexplan.cli import main
from dexplan.errors import ConfigurationError
from dexplan.mechanics import analyse, sliding_velocity_matrix
from dexplan.mechanics.modes import (
    ModeProblem,
    contact_modes,
    mode_code,
    mode_masks,
    mode_problem,
)
from dexplan.mechanics.muspace import CORNERS, MuSpace, mu_slices, mu_space
from dexplan.model import default_scene

SCENE = default_scene()
THETA = np.radians([105.0, 75.0])
W = np.array([1.0, 1.0])


@pytest.fixture(scope="module")
def example() -> MuSpace:
    return mu_space(SCENE, THETA, W, sheet="+")


def _sets(
    p: ModeProblem, mu: np.ndarray, theta: np.ndarray, w: Any, sheet: str
) -> list[tuple[str, ...]]:
    """Mode sets at friction vectors mu (n, 3): closed form, flagged points by
    contact_modes."""
    masks, flag = mode_masks(p, mu)
    out = []
    for i, m in enumerate(masks.tolist()):
        if flag[i]:
            out.append(contact_modes(SCENE, theta, w, mu[i], sheet=sheet).codes)
        else:
            out.append(tuple(mode_code(j) for j in range(64) if (int(m) >> j) & 1))
    return out


def _ray_bound_reference(
    theta: np.ndarray, w: Any, sheet: str, code: str, v: Any, top: float = 200.0
) -> float:
    """First s > 0 where the all-sliding mode ``code`` leaves the mode masks along s v,
    by dense sampling then bisection (inf if it never does up to ``top``)."""
    p = mode_problem(SCENE, theta, w, sheet=sheet)
    bit = 1 << sum("+-0x".index(ch) << (2 * i) for i, ch in enumerate(code))
    v = np.asarray(v, dtype=float)

    def inside(s: np.ndarray) -> np.ndarray:
        m, _ = mode_masks(p, s[:, None] * v)
        return (m.astype(np.int64) & bit) != 0

    s = np.concatenate([np.linspace(0, 2, 4001)[1:], np.geomspace(2, top, 4000)[1:]])
    ins = inside(s)
    if ins.all():
        return math.inf
    j = int(np.argmin(ins))
    lo, hi = (0.0 if j == 0 else s[j - 1]), s[j]
    while hi - lo > 1e-13 * max(1.0, hi):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if inside(np.array([mid]))[0] else (lo, mid)
    return 0.5 * (lo + hi)


def _valid_configurations(n: int, seed: int) -> list[tuple[np.ndarray, str]]:
    """n valid configurations of the default scene, alternating sheets."""
    rng = np.random.default_rng(seed)
    out: list[tuple[np.ndarray, str]] = []
    while len(out) < n:
        sheet = "+-"[len(out) % 2]
        th = np.radians(rng.uniform(0.0, 180.0, 2))
        if int(analyse(SCENE, th, sheet=sheet).label) == 4:
            out.append((th, sheet))
    return out


# ----------------------------------------------------------------------------
# the worked example


def test_worked_example_equal_mu(example: MuSpace) -> None:
    iv = example.equal_mu
    assert [i.modes for i in iv] == [("-+-",), ("0+x",), ()]
    mu_max = float(analyse(SCENE, THETA, sheet="+", joint_velocity=W).mu_max)
    assert abs(mu_max - 0.494774) < 1e-6
    assert iv[0].lower == 0.0 and iv[-1].upper == 2.0
    assert abs(iv[0].upper - mu_max) < 1e-9
    assert abs(iv[1].upper - 1.2076) < 1e-3
    assert all(a.upper == b.lower for a, b in itertools.pairwise(iv))
    assert example.all_sliding == "-+-"
    assert example.mu_max == pytest.approx(mu_max, abs=1e-12)


def test_worked_example_cube_and_axes(example: MuSpace) -> None:
    assert example.cube == pytest.approx(0.4947737519948785, abs=1e-9)
    assert example.cube == example.corner_bounds.min()
    assert example.axis_bounds.tolist()[:2] == pytest.approx([3.7320508075688, 1.0439655215442])
    assert math.isinf(example.axis_bounds[2])
    with pytest.raises(ValueError):
        example.axis_bounds[0] = 1.0  # read-only


def test_worked_example_volumes(example: MuSpace) -> None:
    assert example.volume_samples == 40**3
    fr = {v.modes: v.fraction for v in example.volume_fractions}
    assert sum(fr.values()) == pytest.approx(1.0, abs=1e-12)
    assert set(fr) == {("-+-",), ("0+x",), ()}
    # a direct count on an independent, coarser grid of cell centres
    n = 12
    c = (np.arange(n) + 0.5) / n * 2.0
    mu = np.stack(np.meshgrid(c, c, c, indexing="ij"), -1).reshape(-1, 3)
    p = mode_problem(SCENE, THETA, W, sheet="+")
    sets = _sets(p, mu, THETA, W, "+")
    small = mu_space(SCENE, THETA, W, sheet="+", volume_grid=n)
    for v in small.volume_fractions:
        assert v.fraction == pytest.approx(sets.count(v.modes) / n**3, abs=1e-12)


@pytest.mark.parametrize("k", range(len(CORNERS)))
def test_corner_bounds_against_bisection(example: MuSpace, k: int) -> None:
    ref = _ray_bound_reference(THETA, W, "+", example.all_sliding, CORNERS[k])
    got = example.corner_bounds[k]
    if math.isinf(ref):
        assert math.isinf(got)
    else:
        # the masks admit c_n >= -FORCE_TOL: where a force crosses 0 slowly, its window
        # is ~1e-6 wide in mu
        assert got == pytest.approx(ref, rel=1e-5)


def test_cube_is_the_largest_box(example: MuSpace) -> None:
    """Every point of [0, 0.999 m]^3 keeps the all-sliding mode; just beyond the corner
    that sets m, it is gone."""
    p = mode_problem(SCENE, THETA, W, sheet="+")
    m = example.cube
    g = np.linspace(0.0, 0.999 * m, 11)
    mu = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    assert all("-+-" in s for s in _sets(p, mu, THETA, W, "+"))
    k = int(np.argmin(example.corner_bounds))
    beyond = (1.0 + 1e-5) * m * np.asarray(CORNERS[k])
    assert "-+-" not in _sets(p, beyond[None], THETA, W, "+")[0]


def test_equal_mu_against_dense_sampling(example: MuSpace) -> None:
    p = mode_problem(SCENE, THETA, W, sheet="+")
    s = np.linspace(0.0, 2.0, 20001)
    sets = _sets(p, s[:, None] * np.ones(3), THETA, W, "+")
    breaks = np.array([iv.upper for iv in example.equal_mu[:-1]])
    for x, got in zip(s, sets, strict=True):
        if np.abs(breaks - x).min() < 1e-8:
            continue
        iv = next(i for i in example.equal_mu if i.lower <= x <= i.upper)
        assert got == iv.modes, x


def test_equal_mu_midpoints_against_contact_modes(example: MuSpace) -> None:
    for iv in example.equal_mu:
        mid = 0.5 * (iv.lower + iv.upper)
        assert contact_modes(SCENE, THETA, W, mid, sheet="+").codes == iv.modes


def test_slices_agree_with_mode_masks() -> None:
    sl = mu_slices(SCENE, THETA, W, sheet="+", mu3=[0.0, 0.8], grid=41)
    assert sl.set_index.shape == (2, 41, 41)
    assert set(sl.boundary_modes) == {"-+-", "0+x"}
    p = mode_problem(SCENE, THETA, W, sheet="+")
    a = sl.mu_axis
    for k, m3 in enumerate(sl.mu3):
        mu = np.stack(np.meshgrid(a, a, [m3], indexing="ij"), -1)[:, :, 0]
        sets = _sets(p, mu.reshape(-1, 3), THETA, W, "+")
        got = [sl.mode_sets[i] for i in sl.set_index[k].reshape(-1)]
        assert got == sets
        # the boundary functions are >= 0 exactly inside their mode's region (away from 0)
        for j, code in enumerate(sl.boundary_modes):
            f = sl.boundaries[k, j].reshape(-1)
            inside = np.array([code in s for s in sets])
            clear = np.abs(f) > 1e-6
            assert np.array_equal((f >= 0)[clear], inside[clear])
    # the default slices put one through the cube's top
    assert mu_slices(SCENE, THETA, W, grid=5).mu3.tolist() == pytest.approx(
        [0.0, 0.4947737519948785, 1.0, 1.5]
    )


# ----------------------------------------------------------------------------
# random configurations, both sheets


@pytest.mark.parametrize(("theta", "sheet"), _valid_configurations(6, seed=12))
def test_random_configurations(theta: np.ndarray, sheet: str) -> None:
    w = SCENE.window.nominal_joint_velocity
    sp = mu_space(SCENE, theta, w, sheet=sheet, max_mu=1.5, volume_grid=16)
    assert not sp.degenerate
    assert sp.cube == sp.corner_bounds.min() <= sp.axis_bounds.min()
    for k in range(len(CORNERS)):
        ref = _ray_bound_reference(theta, w, sheet, sp.all_sliding, CORNERS[k])
        got = sp.corner_bounds[k]
        assert (math.isinf(ref) and math.isinf(got)) or got == pytest.approx(ref, rel=1e-5)
    iv = sp.equal_mu
    assert iv[0].lower == 0.0 and iv[-1].upper == 1.5
    assert all(a.upper == b.lower and a.modes != b.modes for a, b in itertools.pairwise(iv))
    assert sp.all_sliding in iv[0].modes
    if sp.mu_max < 1.5:
        assert abs(iv[0].upper - sp.mu_max) < 1e-9 * max(1.0, sp.mu_max)
    p = mode_problem(SCENE, theta, w, sheet=sheet)
    s = np.linspace(0.0, 1.5, 3001)
    sets = _sets(p, s[:, None] * np.ones(3), theta, w, sheet)
    breaks = np.array([i.upper for i in iv[:-1]] or [np.inf])
    for x, got in zip(s, sets, strict=True):
        if np.abs(breaks - x).min() < 1e-8:
            continue
        assert got == next(i for i in iv if i.lower <= x <= i.upper).modes
    for i in iv:
        mid = 0.5 * (i.lower + i.upper)
        assert contact_modes(SCENE, theta, w, mid, sheet=sheet).codes == i.modes
    assert sum(v.fraction for v in sp.volume_fractions) == pytest.approx(1.0, abs=1e-12)


def test_rolling_contact_is_degenerate() -> None:
    """A direction that makes contact 1 roll: cube 0, every mu decided by the reference."""
    k = sliding_velocity_matrix(SCENE, THETA, sheet="+")
    w = np.array([-k[0, 1], k[0, 0]])
    sp = mu_space(SCENE, THETA, w, sheet="+", volume_grid=2)
    assert sp.degenerate and sp.cube == 0.0 and sp.all_sliding[0] == "0"
    assert sp.volume_samples == 8
    for iv in sp.equal_mu:
        mid = 0.5 * (iv.lower + iv.upper)
        assert contact_modes(SCENE, THETA, w, mid, sheet="+").codes == iv.modes


# ----------------------------------------------------------------------------
# bad inputs


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"max_mu": 0.0}, "max_mu"),
        ({"max_mu": -1.0}, "max_mu"),
        ({"max_mu": math.inf}, "max_mu"),
        ({"max_mu": math.nan}, "max_mu"),
        ({"sheet": "x"}, "sheet"),
    ],
)
def test_bad_arguments(kwargs: dict[str, Any], match: str) -> None:
    with pytest.raises(ConfigurationError, match=match):
        mu_space(SCENE, THETA, W, **kwargs)


def test_bad_configuration_and_velocity() -> None:
    with pytest.raises(ConfigurationError, match="no pose"):
        mu_space(SCENE, np.radians([0.0, 0.0]), W)
    with pytest.raises(ConfigurationError, match="non-zero"):
        mu_space(SCENE, THETA, [0.0, 0.0])
    with pytest.raises(ConfigurationError, match="theta"):
        mu_space(SCENE, [1.0, 2.0, 3.0], W)


# ----------------------------------------------------------------------------
# the command line


def test_cli_json(capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["muspace", "--theta", "105", "75", "--velocity", "1", "1", "--json"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    for key in (
        "scene",
        "theta_deg",
        "sheet",
        "joint_velocity",
        "max_mu",
        "cube",
        "axis_bounds",
        "equal_mu",
        "volume_fractions",
        "volume_samples",
    ):
        assert key in doc
    assert doc["theta_deg"] == [105.0, 75.0]
    assert doc["axis_bounds"][2] is None  # unbounded
    assert [iv["modes"] for iv in doc["equal_mu"]] == [["-+-"], ["0+x"], []]
    assert doc["equal_mu"][0]["from"] == 0 and doc["equal_mu"][-1]["to"] == 2
    assert sum(v["fraction"] for v in doc["volume_fractions"]) == pytest.approx(1.0)


def test_cli_table_and_out(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out = tmp_path / "ms"
    rc = main(["muspace", "--theta", "105", "75", "--velocity", "1", "1", "--out", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "0+x" in text and "none (jam)" in text and "64000 samples" in text
    for name in ("muspace.json", "muspace_slices.png", "muspace_equal_mu.png"):
        assert (out / name).stat().st_size > 0
    doc = json.loads((out / "muspace.json").read_text())
    assert doc["sheet"] == "+"


@pytest.mark.parametrize(
    "extra",
    [
        ["--max-mu", "0"],
        ["--max-mu", "-1"],
        ["--max-mu", "inf"],
        ["--velocity", "0", "0"],
        ["--sheet", "x"],
    ],
)
def test_cli_bad_inputs(capsys: pytest.CaptureFixture[str], extra: list[str]) -> None:
    rc_or_exit: int
    try:
        rc_or_exit = main(["muspace", "--theta", "105", "75", *extra])
    except SystemExit as exc:  # argparse usage errors
        rc_or_exit = int(exc.code or 0)
    assert rc_or_exit == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1


def test_cli_no_pose(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["muspace", "--theta", "0", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no pose" in err[0]


def test_an_unstable_configuration_has_no_all_sliding_cube(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """At (105, 75) on sheet "-" (label 3) the frictionless forces are negative: the
    all-sliding region does not contain mu = 0, so no box [0, m]^3 lies in it."""
    from dexplan.cli import main
    from dexplan.model import default_scene as _default

    sp = mu_space(_default(), np.radians([105.0, 75.0]), [1, 1], sheet="-")
    assert sp.label == 3
    assert sp.cube == 0.0 and sp.mu_max == 0.0 and np.all(sp.axis_bounds == 0.0)
    # consistent with its own equal-mu intervals: no all-sliding mode at small mu
    assert all(sp.all_sliding not in iv.modes for iv in sp.equal_mu if iv.lower < 1e-3)
    assert main(["muspace", "--theta", "105", "75", "--sheet", "-"]) == 0
    out = capsys.readouterr().out
    assert "label 3 unstable" in out and "cube [0, m]^3 with m = 0" in out


def test_a_bad_out_is_refused_before_any_work(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from dexplan.cli import main

    assert main(["muspace", "--theta", "105", "75", "--out", "/dev/null/x"]) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and "--out /dev/null/x" in cap.err
