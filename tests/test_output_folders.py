"""Output folders are transactions: after any kill a folder holds the old set or the new one.

Real processes, real signals: each test runs ``dexplan map`` in a subprocess and kills it
at a chosen moment of its writing with ``DEXPLAN_KILL_AT=STAGE:SIGNAL`` (the hook in
``dexplan._io._checkpoint`` sends the signal to the process itself at that stage), then
checks the folder byte for byte against the set that was there before.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from dexplan._io import MANIFEST_NAME, OutputFolder, file_stems, output_folder, read_manifest
from dexplan.cli import main
from dexplan.errors import OutputError

OLD = ["--grid", "9", "--no-figures"]  # the set already in the folder
NEW = ["--grid", "11"]  # the run that is killed: other maps, and figures


def _dexplan(args: list[str], *, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    full = {k: v for k, v in os.environ.items() if not k.startswith("DEXPLAN_")}
    full.update(env or {})
    # SIGINT as in a terminal: a job started in the background of a non-interactive shell
    # (CI) inherits SIGINT ignored, and Python then installs no KeyboardInterrupt for it
    code = (
        "import signal, sys, dexplan.cli; signal.signal(signal.SIGINT, signal.default_int_handler);"
        " sys.exit(dexplan.cli.main(sys.argv[1:]))"
    )
    return subprocess.run(
        [sys.executable, "-c", code, *args], capture_output=True, text=True, env=full, timeout=300
    )


def _snapshot(folder: Path) -> dict[str, str]:
    """Every file of ``folder`` with the sha256 of its bytes."""
    return {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.iterdir())
        if p.is_file()
    }


def _leftovers(folder: Path) -> list[str]:
    """Hidden siblings of ``folder`` that a run left behind (staging sets, old sets, locks)."""
    return sorted(p.name for p in folder.parent.iterdir() if p.name.startswith(f".{folder.name}."))


@pytest.fixture(scope="module")
def old_set(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A complete set written by ``dexplan map`` (copied into each test's folder)."""
    out = tmp_path_factory.mktemp("old") / "m"
    r = _dexplan(["map", *OLD, "--quiet", "--out", str(out)])
    assert r.returncode == 0, r.stderr
    return out


def _fresh_copy(old_set: Path, tmp_path: Path) -> tuple[Path, dict[str, str]]:
    out = tmp_path / "m"
    shutil.copytree(old_set, out)
    return out, _snapshot(out)


@pytest.mark.parametrize(
    ("stage", "sig", "rc"),
    [
        ("write:maps.npz", "SIGKILL", -9),
        ("write:labels.png", "SIGKILL", -9),
        ("manifest", "SIGKILL", -9),
        ("swap", "SIGKILL", -9),
        ("write:maps.npz", "SIGINT", 130),
        ("write:mu_max.png", "SIGINT", 130),
        ("write:summary.json", "SIGTERM", 143),
        ("swap", "SIGTERM", 143),
    ],
)
def test_a_killed_run_leaves_the_old_set(
    old_set: Path, tmp_path: Path, stage: str, sig: str, rc: int
) -> None:
    out, before = _fresh_copy(old_set, tmp_path)
    r = _dexplan(
        ["map", *NEW, "--quiet", "--out", str(out)], env={"DEXPLAN_KILL_AT": f"{stage}:{sig}"}
    )
    assert r.returncode == rc, r.stderr
    if rc > 0:  # a signal Python sees: one line, no traceback
        assert "Traceback" not in r.stderr
        assert r.stderr.strip().splitlines() == [
            f"dexplan map: {'interrupted' if sig == 'SIGINT' else 'terminated'}"
        ]
        assert _leftovers(out) == []  # cleaned up on the way out
    assert _snapshot(out) == before  # the complete old set, byte for byte
    # the next run removes what a SIGKILL left behind and writes the complete new set
    r = _dexplan(["map", *NEW, "--quiet", "--out", str(out)])
    assert r.returncode == 0, r.stderr
    assert _leftovers(out) == []
    after = _snapshot(out)
    assert "labels.png" in after and after["maps.npz"] != before["maps.npz"]
    assert read_manifest(out)["files"] == sorted(set(after) - {MANIFEST_NAME})  # type: ignore[index]


def test_a_kill_between_the_two_renames_is_repaired_by_the_next_run(
    old_set: Path, tmp_path: Path
) -> None:
    # Without renameat2's exchange (other file systems) the swap is two renames; a SIGKILL
    # between them leaves the old set renamed aside, which the next run puts back first.
    out, before = _fresh_copy(old_set, tmp_path)
    env = {"DEXPLAN_KILL_AT": "mid-swap:SIGKILL", "DEXPLAN_NO_EXCHANGE": "1"}
    r = _dexplan(["map", *NEW, "--quiet", "--out", str(out)], env=env)
    assert r.returncode == -9
    assert not out.exists()
    aside = [n for n in _leftovers(out) if ".dexplan-old-" in n]
    assert len(aside) == 1
    assert _snapshot(out.parent / aside[0]) == before  # complete, only renamed
    # a run that fails early (bad option value) still repairs nothing it should not touch;
    # a run into the folder puts the old set back before it starts
    with output_folder(out, command="test") as folder:
        assert _snapshot(out) == before  # repaired before the new set is built
        (folder.path / "x.txt").write_text("new")
    assert _snapshot(out).keys() == {"x.txt", MANIFEST_NAME}
    assert _leftovers(out) == []


def test_two_rename_swap_gives_the_same_set(old_set: Path, tmp_path: Path) -> None:
    out, _ = _fresh_copy(old_set, tmp_path)
    r = _dexplan(["map", *NEW, "--quiet", "--out", str(out)], env={"DEXPLAN_NO_EXCHANGE": "1"})
    assert r.returncode == 0, r.stderr
    assert "labels.png" in _snapshot(out) and _leftovers(out) == []


def test_a_new_set_replaces_the_old_one_as_a_whole(old_set: Path, tmp_path: Path) -> None:
    out, _ = _fresh_copy(old_set, tmp_path)
    (out / "labels.png").write_bytes(b"stale figure of an earlier run")
    (out / ".maps.npz.abc123.npz").write_bytes(b"")  # an orphan of an old killed writer
    assert main(["map", "--grid", "9", "--no-figures", "--quiet", "--out", str(out)]) == 0
    names = set(_snapshot(out))
    assert names == {"maps.npz", "summary.json", MANIFEST_NAME}


def test_a_folder_of_other_files_is_refused_untouched(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("years of work")
    assert main(["map", "--grid", "9", "--quiet", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"dexplan map: error: output folder {out} holds files")
    assert "choose another --out" in err and len(err.splitlines()) == 1
    assert [p.name for p in out.iterdir()] == ["thesis.tex"]
    assert _leftovers(out) == []


def test_a_file_in_place_of_the_folder_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "f"
    out.write_text("x")
    assert main(["map", "--grid", "9", "--quiet", "--out", str(out)]) == 2
    assert "exists and is not a folder" in capsys.readouterr().err
    assert out.read_text() == "x"


def test_a_concurrent_run_is_refused_in_one_line(
    old_set: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out, before = _fresh_copy(old_set, tmp_path)
    # hold the folder's lock as a running dexplan would
    fd = os.open(out.parent / f".{out.name}.dexplan-lock", os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        os.write(fd, b"4242\n")
        assert main(["map", "--grid", "9", "--quiet", "--out", str(out)]) == 2
    finally:
        os.close(fd)
    err = capsys.readouterr().err.strip()
    assert err == (
        f"dexplan map: error: output folder {out} is being written by another dexplan run "
        "(pid 4242): wait for it to finish or choose another --out"
    )
    assert _snapshot(out) == before


def test_two_real_runs_into_one_folder_never_mix(old_set: Path, tmp_path: Path) -> None:
    out, _ = _fresh_copy(old_set, tmp_path)
    # SIGINT as in a terminal: a job started in the background of a non-interactive shell
    # (CI) inherits SIGINT ignored, and Python then installs no KeyboardInterrupt for it
    code = (
        "import signal, sys, dexplan.cli; signal.signal(signal.SIGINT, signal.default_int_handler);"
        " sys.exit(dexplan.cli.main(sys.argv[1:]))"
    )
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", code, "map", "--grid", str(g), "--quiet", "--out", str(out)],
            stderr=subprocess.PIPE,
            text=True,
        )
        for g in (13, 15)
    ]
    results = [(p.wait(timeout=300), p.stderr.read() if p.stderr else "") for p in procs]
    assert any(rc == 0 for rc, _ in results)
    for rc, err in results:
        assert rc == 0 or (rc == 2 and "being written by another dexplan run" in err), err
    # whichever run wrote last, its maps, summary and figures belong together
    with np.load(out / "maps.npz") as z:
        n = int(z["theta1_deg"].size)
    assert n in (13, 15)
    summary = json.loads((out / "summary.json").read_text())
    assert sum(v["count"] for v in summary["sheets"]["+"]["labels"].values()) == n * n
    assert set(read_manifest(out)["files"]) == set(_snapshot(out)) - {MANIFEST_NAME}  # type: ignore[index]
    assert _leftovers(out) == []


def test_write_errors_name_the_target_not_the_temporary_file(tmp_path: Path) -> None:
    out = tmp_path / "m"
    with pytest.raises(OSError) as info, output_folder(out, command="test") as folder:
        raise OSError(28, "No space left on device", str(folder.path / "maps.npz"))
    assert info.value.filename == str(out / "maps.npz")
    assert info.value.errno == 28
    assert not out.exists() and _leftovers(out) == []
    # a writer through a file object (savefig) names no file: the target is named
    from dexplan._io import atomic_path

    with pytest.raises(OSError) as info, atomic_path(tmp_path / "fig.png"):
        raise OSError(28, "No space left on device")
    assert info.value.filename == str(tmp_path / "fig.png")
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_output_names_are_checked() -> None:
    assert file_stems(["a/b", "a_b", "x" * 300]) == ["a_b_1", "a_b_2", "x" * 48 + "_3"]
    assert file_stems(["Palm", "palm"]) == ["Palm_1", "palm_2"]  # one file on macOS
    with pytest.raises(OutputError, match="both be named"):
        OutputFolder.check_names(["a.png", "A.png"])
    with pytest.raises(OutputError, match="bytes long"):
        OutputFolder.check_names(["é" * 150 + ".png"])
    with pytest.raises(OutputError, match="not a plain file name"):
        OutputFolder.check_names(["../x.png"])


def test_colliding_and_long_finger_names_write_distinct_files(tmp_path: Path) -> None:
    from dexplan.model import DEFAULT_SCENE_TOML

    text = DEFAULT_SCENE_TOML
    scene_file = tmp_path / "s.toml"
    names = ["a/b", "a_b"]
    for old, new in zip(("finger1", "finger2"), names, strict=True):
        text = text.replace(f'"{old}"', json.dumps(new))
    scene_file.write_text(text)
    out = tmp_path / "m"
    assert main(["map", str(scene_file), "--grid", "9", "--quiet", "--out", str(out)]) == 0
    figures = sorted(p.name for p in out.glob("joint_torque_*.png"))
    assert figures == ["joint_torque_a_b_1.png", "joint_torque_a_b_2.png"]
    long_file = tmp_path / "long.toml"
    long_file.write_text(DEFAULT_SCENE_TOML.replace('"finger1"', json.dumps("f" * 300)))
    out2 = tmp_path / "m2"
    assert main(["map", str(long_file), "--grid", "9", "--quiet", "--out", str(out2)]) == 0
    assert (out2 / f"joint_torque_{'f' * 48}_1.png").exists()


def _can_mount_tmpfs() -> list[str] | None:
    for prefix in (["unshare", "--mount"], ["unshare", "--mount", "--map-root-user"]):
        if shutil.which(prefix[0]) is None:
            return None
        r = subprocess.run(
            [*prefix, "sh", "-c", "mount -t tmpfs -o size=64k tmpfs /mnt && umount /mnt"],
            capture_output=True,
        )
        if r.returncode == 0:
            return prefix
    return None


def test_a_full_disk_leaves_the_old_set(tmp_path: Path) -> None:
    prefix = _can_mount_tmpfs()
    if prefix is None:
        pytest.skip("cannot mount a small tmpfs here (needs unshare --mount and mount)")
    # inside a private mount namespace: a 2 MB file system, an old set, a filler that leaves
    # too little room for the figures of the new set, then the new run
    # SIGINT as in a terminal: a job started in the background of a non-interactive shell
    # (CI) inherits SIGINT ignored, and Python then installs no KeyboardInterrupt for it
    code = (
        "import signal, sys, dexplan.cli; signal.signal(signal.SIGINT, signal.default_int_handler);"
        " sys.exit(dexplan.cli.main(sys.argv[1:]))"
    )
    script = textwrap.dedent(
        f"""
        set -e
        mount -t tmpfs -o size=2m tmpfs {tmp_path}
        {sys.executable} -c '{code}' map --grid 9 --no-figures --quiet --out {tmp_path}/m
        sha256sum {tmp_path}/m/* {tmp_path}/m/.dexplan-set > {tmp_path}/before.txt
        avail=$(df -k --output=avail {tmp_path} | tail -1)
        head -c $(( (avail - 300) * 1024 )) /dev/zero > {tmp_path}/filler
        set +e
        {sys.executable} -c '{code}' map --grid 41 --quiet --out {tmp_path}/m 2> {tmp_path}/err
        echo "rc=$?"
        cat {tmp_path}/err
        sha256sum {tmp_path}/m/* {tmp_path}/m/.dexplan-set > {tmp_path}/after.txt
        cmp {tmp_path}/before.txt {tmp_path}/after.txt && echo SAME
        ls -a {tmp_path}
        """
    )
    r = subprocess.run([*prefix, "bash", "-c", script], capture_output=True, text=True)
    out = r.stdout
    assert "rc=2" in out, out + r.stderr
    assert "No space left on device" in out
    assert f"cannot write {tmp_path}/m/" in out  # the target's name, not a temporary one
    assert "SAME" in out  # the old set, byte for byte
    assert ".m.dexplan" not in out  # no staging set, no lock left on the full disk
