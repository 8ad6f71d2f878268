"""The command line, run in-process through ``main([...])``."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dexplan.cli import main
from dexplan.model import DEFAULT_SCENE_TOML, default_scene, scene_from_toml


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_point_json_matches_the_worked_example(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "point", "--theta", "105", "75", "--json")
    assert code == 0 and err == ""
    doc = json.loads(out)
    assert doc["scene"] == "paper-figure-1"
    assert doc["theta_deg"] == [105.0, 75.0]
    plus, minus = doc["sheets"]["+"], doc["sheets"]["-"]
    assert plus["solvable"] and plus["label"] == 4 and plus["label_name"] == "valid"
    assert minus["label"] == 3 and minus["label_name"] == "unstable"
    np.testing.assert_allclose(plus["pose"], [-0.0120, 1.5092, -8.949], atol=1e-3)
    np.testing.assert_allclose(minus["pose"], [-0.0620, 1.3956, 10.643], atol=1e-3)
    assert plus["det_wn"] == pytest.approx(0.7088, abs=1e-4)
    assert minus["det_wn"] == pytest.approx(-0.7088, abs=1e-4)
    np.testing.assert_allclose(
        plus["contact_points"], [[1.8126, 1.4460], [0.0664, 0.0], [-1.6137, 2.1880]], atol=1e-4
    )
    np.testing.assert_allclose(plus["normal_forces"], [1.0471, 10.3520, 1.0471], atol=1e-4)
    np.testing.assert_allclose(minus["normal_forces"], [-7.7518, 5.7974, -7.7518], atol=1e-4)
    np.testing.assert_allclose(plus["xi"], [-1.6218, 0.3719, -1.7167], atol=1e-4)
    assert plus["mu_max"] == pytest.approx(0.4948, abs=1e-4)
    assert plus["velocity_margin_deg"] == pytest.approx(4.581, abs=1e-3)
    np.testing.assert_allclose(plus["joint_torques"], [0.0441, -0.8484], atol=1e-4)
    assert doc["mu"] == 0.0 and doc["joint_velocity"] == [1.0, 1.0]


def test_point_json_with_friction(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "point", "--theta", "105", "75", "--json", "--mu", "0.3")
    assert code == 0
    plus = json.loads(out)["sheets"]["+"]
    np.testing.assert_allclose(plus["normal_forces"], [5.6696, 12.8856, 1.1216], atol=1e-4)
    np.testing.assert_allclose(plus["tangential_forces"], [1.7009, -3.8657, 0.3365], atol=1e-4)
    np.testing.assert_allclose(plus["joint_torques"], [6.9639, -1.0173], atol=1e-4)


def test_point_velocity_changes_the_mode(capsys: pytest.CaptureFixture[str]) -> None:
    _, out1, _ = run(capsys, "point", "--theta", "105", "75", "--json")
    _, out2, _ = run(capsys, "point", "--theta", "105", "75", "--json", "--velocity", "-1", "-1")
    a, b = json.loads(out1)["sheets"]["+"], json.loads(out2)["sheets"]["+"]
    np.testing.assert_allclose(b["xi"], -np.asarray(a["xi"]), atol=1e-12)
    assert json.loads(out2)["joint_velocity"] == [-1.0, -1.0]
    assert b["mu_max"] != pytest.approx(a["mu_max"])


def test_point_without_pose_gives_nulls(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "point", "--theta", "60", "140", "--json")
    assert code == 0
    for s in json.loads(out)["sheets"].values():
        assert s["solvable"] is False and s["label"] == 1 and s["label_name"] == "infeasible"
        assert s["pose"] is None and s["det_wn"] is None and s["normal_forces"] is None
        assert s["mu_max"] is None


def test_point_table_is_readable(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "point", "--theta", "105", "75")
    assert code == 0
    assert "sheet +: label 4 valid" in out and "sheet -: label 3 unstable" in out
    assert "mu_max = 0.4948" in out and "vertex 5 on palm" in out
    assert "-0.0000" not in out


def test_point_on_an_example_scene(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    p = tmp_path / "s.toml"
    p.write_text(DEFAULT_SCENE_TOML.replace('name = "paper-figure-1"', 'name = "copy"'))
    code, out, _ = run(capsys, "point", str(p), "--theta", "105", "75", "--json")
    assert code == 0 and json.loads(out)["scene"] == "copy"


def test_scene_default_prints_a_loadable_scene(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "scene", "--default")
    assert code == 0
    s = scene_from_toml(out)
    assert s.name == default_scene().name


def test_scene_check(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    good = tmp_path / "good.toml"
    good.write_text(DEFAULT_SCENE_TOML)
    code, out, _ = run(capsys, "scene", "check", str(good))
    assert code == 0 and "OK" in out and "contact 2: vertex 5 on palm" in out
    bad = tmp_path / "bad.toml"
    bad.write_text(DEFAULT_SCENE_TOML.replace("mass = 1.0", "mass = -1.0"))
    code, out, err = run(capsys, "scene", "check", str(bad))
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and "object.mass" in err and "-1.0" in err
    assert "Traceback" not in err


def test_scene_without_action_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(capsys, "scene")
    assert code == 2 and "--default" in err


def test_usage_errors_are_one_line_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["point", "--theta", "1"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--theta" in err
    with pytest.raises(SystemExit) as exc:
        main(["frobnicate"])
    assert exc.value.code == 2


def test_bad_argument_values_are_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(capsys, "point", "--theta", "105", "75", "--mu", "-1")
    assert code == 2 and "mu" in err and "-1" in err and err.count("\n") == 1
    code, _, err = run(capsys, "point", "--theta", "105", "75", "--velocity", "0", "0")
    assert code == 2 and "joint velocity" in err


def test_map_writes_npz_and_summary(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out = tmp_path / "m"
    code, stdout, _ = run(capsys, "map", "--grid", "21", "--out", str(out), "--no-figures", "-q")
    assert code == 0 and stdout == ""
    with np.load(out / "maps.npz") as z:
        assert z["theta1_deg"].shape == (21,) and z["theta1_deg"][0] == 60.0
        assert z["theta2_deg"][-1] == 140.0
        for s in ("pos", "neg"):
            assert z[f"label_{s}"].dtype == np.int8 and z[f"label_{s}"].shape == (21, 21)
            assert z[f"pose_{s}"].shape == (21, 21, 3)
            assert z[f"normal_forces_{s}"].shape == (21, 21, 3)
            assert z[f"joint_torques_{s}"].shape == (21, 21, 2)
            assert z[f"xi_{s}"].shape == (21, 21, 3)
            for k in ("det_wn", "mu_max", "velocity_margin_deg", "tangential_forces"):
                assert f"{k}_{s}" in z
            nopose = np.isnan(z[f"det_wn_{s}"])
            assert np.all(z[f"label_{s}"][nopose] == 1)
            assert np.all(np.isnan(z[f"pose_{s}"][nopose]))
        # element [i, j] is at (theta1[i], theta2[j]): spot-check against the engine
        from dexplan.mechanics import analyse

        i, j = 9, 7
        r = analyse(
            default_scene(), np.radians([z["theta1_deg"][i], z["theta2_deg"][j]]), sheet="+"
        )
        assert z["label_pos"][i, j] == r.label
    summary = json.loads((out / "summary.json").read_text())
    counts = sum(v["count"] for v in summary["sheets"]["+"]["labels"].values())
    assert counts == 21 * 21
    assert summary["sheets"]["+"]["labels"]["valid"]["count"] > 0
    # no temporary files left, inside or beside the folder; the set's manifest lists it all
    assert [p.name for p in out.glob(".*")] == [".dexplan-set"]
    assert [p.name for p in out.parent.glob(".*")] == []
    manifest = json.loads((out / ".dexplan-set").read_text())
    assert manifest["command"] == "map"
    assert manifest["files"] == sorted(p.name for p in out.iterdir() if p.name != ".dexplan-set")


def test_map_engine_choices_are_the_library_s() -> None:
    """The map command spells its --backend choices out (importing dexplan.maps to read
    them would slow down every command): they must stay the library's."""
    import argparse

    from dexplan.cli import build_parser
    from dexplan.maps import BACKENDS

    sub = next(a for a in build_parser("map")._actions if isinstance(a, argparse._SubParsersAction))
    backend = next(a for a in sub.choices["map"]._actions if a.dest == "backend")
    assert tuple(backend.choices) == BACKENDS


def test_map_dtype_chooses_the_storage(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    args = ("map", "--grid", "9", "--no-figures", "-q", "--backend", "numpy")
    for dtype in ("float32", "float64", "auto"):
        out = tmp_path / dtype
        assert run(capsys, *args, "--dtype", dtype, "--out", str(out))[0] == 0
        with np.load(out / "maps.npz") as z:
            want = np.float32 if dtype == "float32" else np.float64  # auto: 81 points
            assert z["mu_max_pos"].dtype == want and z["pose_neg"].dtype == want, dtype
            assert z["label_pos"].dtype == np.int8
    with (
        np.load(tmp_path / "float32" / "maps.npz") as a,
        np.load(tmp_path / "float64" / "maps.npz") as b,
    ):
        np.testing.assert_array_equal(
            a["normal_forces_pos"], b["normal_forces_pos"].astype(np.float32)
        )
    with pytest.raises(SystemExit) as exc:  # a usage error: argparse exits
        main([*args, "--dtype", "float16", "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "float16" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


def test_map_with_bad_scene_writes_nothing(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(DEFAULT_SCENE_TOML.replace("grid = 401", "grid = 1"))
    out = tmp_path / "never"
    code, _, err = run(capsys, "map", str(bad), "--out", str(out))
    assert code == 2 and "analysis.grid" in err
    assert not out.exists()


def test_map_figures_and_draw(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    out = tmp_path / "m"
    code, _, _ = run(capsys, "map", "--grid", "31", "--out", str(out), "-q")
    assert code == 0
    for name in (
        "labels.png",
        "valid_region.png",
        "mu_max.png",
        "velocity_margin.png",
        "contact_force_finger1.png",
        "contact_force_palm.png",
        "contact_force_finger2.png",
        "joint_torque_finger1.png",
        "joint_torque_finger2.png",
    ):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    png = tmp_path / "d.png"
    code, _, _ = run(capsys, "draw", "--theta", "105", "75", "--out", str(png), "-q")
    assert code == 0 and png.read_bytes()[:4] == b"\x89PNG"


def test_demo_runs_on_a_small_grid(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    out = tmp_path / "demo"
    code, stdout, _ = run(capsys, "demo", "--grid", "41", "--out", str(out), "-q")
    assert code == 0
    assert "sheet +" in stdout and "mu_max" in stdout
    names = ("maps.npz", "summary.json", "labels.png", "draw_valid.png", "draw_infeasible.png")
    for name in (*names, "plan.gif"):
        assert (out / name).exists(), name


def test_import_is_light_and_layers_hold() -> None:
    code = (
        "import sys, dexplan, dexplan.maps, dexplan.cli; dexplan.cli.build_parser();"
        "bad = [m for m in ('matplotlib', 'scipy', 'numba', 'tqdm') if m in sys.modules];"
        "print(bad)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_only_the_cli_prints() -> None:
    import ast

    import dexplan

    root = Path(dexplan.__file__).parent
    offenders = []
    for path in root.rglob("*.py"):
        if "cli" in path.relative_to(root).parts:
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            is_print = isinstance(node, ast.Call) and getattr(node.func, "id", None) == "print"
            if is_print or (isinstance(node, ast.Attribute) and node.attr in ("stdout", "stderr")):
                offenders.append(f"{path.relative_to(root)}:{node.lineno}")
    assert offenders == []


def test_written_files_have_ordinary_permissions(tmp_path: Path) -> None:
    import os

    from dexplan._io import write_text_atomic

    p = tmp_path / "x.txt"
    write_text_atomic(p, "hello")
    umask = os.umask(0)
    os.umask(umask)
    assert p.stat().st_mode & 0o777 == 0o666 & ~umask
    assert p.read_text() == "hello"


def test_each_command_is_registered_by_the_module_commands_names() -> None:
    import argparse

    from dexplan.cli import COMMANDS, build_parser

    def choices(p: argparse.ArgumentParser) -> set[str]:
        sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
        return set(sub.choices)

    assert choices(build_parser()) == set(COMMANDS)
    for command in COMMANDS:
        assert command in choices(build_parser(command)), command


def test_point_loads_neither_the_planner_nor_the_maps() -> None:
    code = "\n".join(
        [
            "import contextlib, io, sys",
            "import dexplan.cli",
            "with contextlib.redirect_stdout(io.StringIO()):",
            "    rc = dexplan.cli.main(['point', '--theta', '105', '75'])",
            "heavy = ('dexplan.planning', 'dexplan.maps', 'dexplan.sim', 'matplotlib')",
            "print(rc, [m for m in heavy if m in sys.modules])",
        ]
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "0 []"
