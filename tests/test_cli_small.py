"""Small command-line fixes: the memory check, negative and non-finite numbers,
``scene check -q``, figure formats, missing glyphs."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest
from matplotlib.figure import Figure

from conftest import cli_usage_error
from dexplan.cli import build_parser, main
from dexplan.errors import ConfigurationError
from dexplan.model import DEFAULT_SCENE_TOML
from dexplan.plotting._common import MissingGlyphWarning, _font_with_glyphs, save_figure

_fail = cli_usage_error


# ---------------------------------------------------------------------------- memory


@pytest.fixture
def limit(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("DEXPLAN_MEMORY_LIMIT", "12G")


@pytest.mark.parametrize(
    "argv",
    [
        ["map", "--grid", "100000"],
        ["map", "--grid", "8192"],
        ["plan", "--start", "105", "75", "--goal", "130", "110", "--grid", "100000"],
        ["explore", "--grid", "100000"],
        ["animate", "--start", "105", "75", "--goal", "130", "110", "--grid", "100000"],
        ["demo", "--grid", "100000"],
    ],
)
def test_too_much_memory_is_refused_before_anything_is_written(
    argv: list[str], limit: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    suffix = {"explore": "x.html", "animate": "x.gif"}.get(argv[0], "")
    line = _fail(capsys, [*argv, "--out", str(out / suffix if suffix else out)])
    n = argv[argv.index("--grid") + 1]
    assert f"{argv[0]} on the {n} x {n} grid" in line
    assert f"--grid {n}" in line
    assert "only 12 GB is available (DEXPLAN_MEMORY_LIMIT)" in line
    assert "--no-memory-check" in line
    assert not out.exists()


def test_scene_grid_is_checked_too(
    limit: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scene = tmp_path / "big.toml"
    scene.write_text(DEFAULT_SCENE_TOML.replace("grid = 401", "grid = 100000000"))
    out = tmp_path / "out"
    line = _fail(capsys, ["map", str(scene), "--out", str(out)])
    assert "100000000 x 100000000 grid (1e+16 points)" in line
    assert "analysis.grid = 100000000 of scene 'paper-figure-1'" in line
    assert not out.exists()
    line = _fail(capsys, ["plan", str(scene), "--start", "105", "75", "--goal", "130", "110"])
    assert "analysis.grid = 100000000" in line
    # --grid replaces the scene's grid: then it fits
    assert main(["map", str(scene), "--grid", "9", "--no-figures", "-q", "--out", str(out)]) == 0


def test_no_memory_check_goes_ahead(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("DEXPLAN_MEMORY_LIMIT", "1M")
    out = tmp_path / "out"
    argv = ["map", "--grid", "9", "--no-figures", "-q", "--out", str(out)]
    assert "needs about" in _fail(capsys, argv)
    assert not out.exists()
    assert main([*argv, "--no-memory-check"]) == 0
    assert (out / "maps.npz").is_file()


def test_plan_maps_file_grid_is_checked(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    maps = tmp_path / "m"
    assert main(["map", "--grid", "21", "--no-figures", "-q", "--out", str(maps)]) == 0
    monkeypatch.setenv("DEXPLAN_MEMORY_LIMIT", "1M")
    argv = ["plan", "--maps", str(maps / "maps.npz"), "--start", "105", "75"]
    line = _fail(capsys, [*argv, "--goal", "130", "110", "--out", str(tmp_path / "p")])
    assert f"21 x 21 grid (441 points) of --maps {maps / 'maps.npz'}" in line


# ---------------------------------------------------------------------------- numbers


@pytest.mark.parametrize(
    ("text", "value"), [("-1e5", -1e5), ("-1.5e-3", -1.5e-3), ("-75", -75.0), ("-.5", -0.5)]
)
def test_negative_numbers_are_values(text: str, value: float) -> None:
    args = build_parser().parse_args(["point", "--theta", text, "75"])
    assert args.theta == [value, 75.0]
    args = build_parser().parse_args(["plan", "--start", "1", text, "--goal", text, "2"])
    assert args.start == [1.0, value] and args.goal == [value, 2.0]


@pytest.mark.parametrize(
    "argv",
    [
        ["point", "--theta", "-inf", "75"],
        ["point", "--theta", "105", "-nan"],
        ["draw", "--theta", "inf", "75"],
        ["point", "--theta", "105", "75", "--velocity", "1", "-Infinity"],
        ["map", "--velocity", "nan", "1"],
        ["plan", "--start", "-inf", "75", "--goal", "130", "110"],
        ["plan", "--start", "105", "75", "--goal", "130", "-nan"],
        ["point", "--theta", "105", "75", "--mu", "-inf"],
    ],
)
def test_non_finite_numbers_are_refused_naming_the_option(
    argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    line = _fail(capsys, argv)
    bad = next(a for a in argv if a.lower().lstrip("-") in ("inf", "nan", "infinity"))
    option = next(a for a in reversed(argv[: argv.index(bad)]) if a.startswith("--"))
    assert f"argument {option}" in line
    assert f"must be a finite number, got '{bad}'" in line


def test_negative_inf_is_not_taken_for_an_option(capsys: pytest.CaptureFixture[str]) -> None:
    line = _fail(capsys, ["point", "--theta", "-inf", "75"])
    assert "expected 2 arguments" not in line
    assert "unrecognized" not in line


# ---------------------------------------------------------------------------- scene check


@pytest.fixture
def scene_file(tmp_path: Path) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(DEFAULT_SCENE_TOML)
    return p


@pytest.mark.parametrize("where", ["after", "before"])
def test_scene_check_quiet_prints_nothing(
    where: str, scene_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = (
        ["scene", "check", "-q", str(scene_file)]
        if where == "after"
        else ["scene", "-q", "check", str(scene_file)]
    )
    assert main(argv) == 0
    assert capsys.readouterr() == ("", "")


def test_scene_check_without_quiet_describes(
    scene_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["scene", "check", str(scene_file)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"{scene_file}: OK\n")
    assert "paper-figure-1" in out


def test_scene_check_quiet_still_reports_a_bad_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(DEFAULT_SCENE_TOML.replace("mass = 1.0", "mass = -1.0"))
    line = _fail(capsys, ["scene", "check", "--quiet", str(bad)])
    assert "object.mass" in line


# ---------------------------------------------------------------------------- formats


@pytest.mark.parametrize(
    ("name", "magic"),
    [
        ("x.jpg", b"\xff\xd8\xff"),
        ("x.JPEG", b"\xff\xd8\xff"),
        ("x.pdf", b"%PDF"),
        ("x.svg", b"<?xml"),
        ("x.png", b"\x89PNG"),
        ("noext", b"\x89PNG"),
    ],
)
def test_draw_writes_the_format_of_the_suffix(
    name: str, magic: bytes, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / name
    assert main(["draw", "--theta", "105", "75", "--out", str(out), "-q"]) == 0
    assert out.read_bytes().startswith(magic)
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]  # no temporary left


def test_draw_refuses_an_unknown_suffix_before_any_work(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import dexplan.cli.draw as draw

    def boom(*a: object, **k: object) -> None:
        raise AssertionError("computed before the suffix was checked")

    monkeypatch.setattr(draw, "analyse", boom)
    out = tmp_path / "x.bmp"
    line = _fail(capsys, ["draw", "--theta", "105", "75", "--out", str(out)])
    assert f"--out {out}: cannot write a figure as '.bmp'" in line
    for fmt in ("png", "pdf", "svg", "jpg", "jpeg"):
        assert f" {fmt}," in line or line.endswith(f" {fmt}")
    assert not out.exists()


def test_save_figure_format_and_atomicity(tmp_path: Path) -> None:
    fig = Figure()
    fig.add_subplot().plot([0, 1])
    assert save_figure(fig, tmp_path / "a.pdf").read_bytes().startswith(b"%PDF")
    assert save_figure(fig, tmp_path / "b.tiff").read_bytes()[:2] in (b"II", b"MM")
    with pytest.raises(ConfigurationError, match=r"'\.xyz'"):
        save_figure(fig, tmp_path / "c.xyz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.pdf", "b.tiff"]


# ---------------------------------------------------------------------------- glyphs


def test_missing_glyphs_give_one_warning(tmp_path: Path) -> None:
    fig = Figure()
    ax = fig.add_subplot()
    ax.set_title("指一 and 指二")
    ax.set_xlabel("指一 angle")
    ax.plot([0, 1], label="指二")
    ax.legend()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        save_figure(fig, tmp_path / "f.png")
    assert (tmp_path / "f.png").is_file()
    glyph = [w for w in caught if "Glyph" in str(w.message)]
    assert glyph == []
    ours = [w for w in caught if issubclass(w.category, MissingGlyphWarning)]
    assert len(ours) == 1
    msg = str(ours[0].message)
    assert "指 一 二" in msg
    assert "drawn as boxes" in msg
    assert "DejaVu Sans" in msg


def test_other_warnings_pass_through(tmp_path: Path) -> None:
    fig = Figure()
    ax = fig.add_subplot()
    ax.plot([0, 1])
    ax.set_title("plain")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        save_figure(fig, tmp_path / "f.png")
    assert not [w for w in caught if issubclass(w.category, MissingGlyphWarning)]


def test_cjk_finger_names_in_draw_warn_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scene = tmp_path / "cjk.toml"
    scene.write_text(
        DEFAULT_SCENE_TOML.replace('"finger1"', '"指一"').replace('"finger2"', '"指二"')
    )
    from dexplan.plotting import _common

    _common._REPORTED_GLYPHS.clear()  # one note per character and process: start afresh
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert (
            main(
                ["draw", str(scene), "--theta", "105", "75", "-q", "--out", str(tmp_path / "d.png")]
            )
            == 0
        )
    # the command line may turn warnings into notes on stderr: count both
    reports = [str(w.message) for w in caught] + capsys.readouterr().err.splitlines()
    assert not [m for m in reports if "Glyph" in m]
    ours = [m for m in reports if "drawn as boxes" in m]
    # one report, or none where a font with these glyphs is installed (then it is used)
    assert len(ours) == (0 if _font_with_glyphs("指一二") else 1)
    assert all("指 一 二" in m for m in ours)
    assert (tmp_path / "d.png").read_bytes().startswith(b"\x89PNG")
