"""Atomic output: nothing dexplan writes is ever left half-written.

Files
    Each writer writes to a temporary file in the destination's folder and renames it
    over the destination only once the content is complete (:func:`atomic_path`).
Folders
    A command that writes a folder of files (``map``, ``plan``, ``demo``, ``verify``)
    writes them as one set (:func:`output_folder`): into a hidden staging folder beside
    the target, which is swapped in as a whole at the end. The target then holds either
    the complete old set or the complete new one, whatever happens to the process: a
    kill between the two renames of the swap is repaired by the next run into the same
    folder, which also removes what earlier killed runs left behind. A lock file beside
    the target refuses a second run into the same folder while one is writing it.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import json
import os
import shutil
import signal
import tempfile
import time
from collections.abc import Iterable, Iterator
from pathlib import Path

from dexplan.errors import OutputError

__all__ = [
    "MANIFEST_NAME",
    "MAX_NAME_BYTES",
    "OutputFolder",
    "atomic_path",
    "file_stems",
    "output_folder",
    "read_manifest",
    "write_bytes_atomic",
    "write_text_atomic",
]

#: The file whose presence marks a complete output set (written last, inside the set).
MANIFEST_NAME = ".dexplan-set"

#: The longest file name dexplan writes, in bytes of UTF-8: NAME_MAX of Linux, macOS and
#: Windows file systems is 255, and the staging names add a prefix and a suffix to it.
MAX_NAME_BYTES = 200

# Name parts of the hidden siblings of an output folder DIR (all in DIR's parent).
_NEW = "dexplan-new"  # .DIR.dexplan-new-PID: a set being written
_OLD = "dexplan-old"  # .DIR.dexplan-old-PID: the previous set during a two-rename swap
_LOCK = "dexplan-lock"  # .DIR.dexplan-lock: held (flock) while a run writes DIR


#: The longest stem :func:`file_stems` makes from a name (characters), so that
#: ``paths_contact_force_<stem>.png`` stays far below :data:`MAX_NAME_BYTES`.
MAX_STEM_CHARS = 48


def file_stems(names: Iterable[str]) -> list[str]:
    """File-name stems for ``names`` (finger, link or objective names): safe and distinct.

    Every character but letters, digits, "-" and "_" becomes "_"; a name longer than
    :data:`MAX_STEM_CHARS` is cut there. Stems that would then coincide (ignoring case,
    as macOS and Windows do), or that were cut, get their 1-based position in ``names``
    appended, so that no two outputs share a file.

    Examples
    --------
    >>> file_stems(["finger1", "a/b", "a_b", "palm"])
    ['finger1', 'a_b_2', 'a_b_3', 'palm']
    """
    names = list(names)
    stems = []
    cut = []
    for name in names:
        safe = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in name) or "_"
        cut.append(len(safe) > MAX_STEM_CHARS)
        stems.append(safe[:MAX_STEM_CHARS])
    keys = [s.casefold() for s in stems]
    return [f"{s}_{i + 1}" if cut[i] or keys.count(keys[i]) > 1 else s for i, s in enumerate(stems)]


def _checkpoint(stage: str) -> None:
    """Test hook: ``DEXPLAN_KILL_AT=STAGE:SIGNAL`` sends SIGNAL to this process at STAGE.

    The test suite uses it to kill a real run at chosen moments of its writing
    (``tests/test_output_folders.py``); unset, it costs one dictionary lookup.
    """
    want = os.environ.get("DEXPLAN_KILL_AT")
    if not want:
        return
    where, _, sig = want.rpartition(":")
    if where == stage:
        os.kill(os.getpid(), getattr(signal, sig))


@contextlib.contextmanager
def atomic_path(path: str | Path, *, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` if the block succeeds.

    ``suffix`` (default: the destination's own) lets writers that insist on a file
    extension (``numpy.savez``, ``matplotlib.savefig``) see the right one.
    """
    dest = Path(path)
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(
        prefix=f".{dest.name}.", suffix=dest.suffix if suffix is None else suffix, dir=dest.parent
    )
    os.close(fd)
    tmp_path = Path(tmp)
    # mkstemp makes the file private (0600); give it the permissions a plain open() would.
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp_path, 0o666 & ~umask)
    try:
        yield tmp_path
        _checkpoint(f"write:{dest.name}")
        os.replace(tmp_path, dest)
    except OSError as exc:
        if exc.errno is not None and (exc.filename is None or Path(exc.filename) == tmp_path):
            # name the file the user asked for, not the hidden temporary one (writers that
            # write through a file object, as savefig does, name no file at all)
            raise OSError(exc.errno, exc.strerror, str(dest)) from exc
        raise
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_bytes_atomic(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


# ----------------------------------------------------------------------------
# Output folders


def _rename_exchange(a: Path, b: Path) -> bool:
    """Swap ``a`` and ``b`` atomically (Linux renameat2 RENAME_EXCHANGE); False if unsupported."""
    if os.environ.get("DEXPLAN_NO_EXCHANGE"):  # test hook: exercise the two-rename swap
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    rc = renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange)
    if rc == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP, errno.EPERM):
        return False
    raise OSError(err, os.strerror(err), str(b))


def read_manifest(folder: str | Path) -> dict[str, object] | None:
    """The manifest of a complete output set in ``folder``, or None if it has none."""
    try:
        doc = json.loads((Path(folder) / MANIFEST_NAME).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) else None


def _siblings(target: Path, kind: str) -> list[Path]:
    prefix = f".{target.name}.{kind}-"
    try:
        return sorted(p for p in target.parent.iterdir() if p.name.startswith(prefix))
    except OSError:
        return []


def _remove_tree(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(OSError):
            path.unlink()


class _Lock:
    """An exclusive flock on ``.DIR.dexplan-lock`` beside the output folder DIR."""

    def __init__(self, target: Path) -> None:
        import fcntl

        self.path = target.parent / f".{target.name}.{_LOCK}"
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                try:
                    holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
                finally:
                    os.close(fd)
                who = f" (pid {holder})" if holder.isdigit() else ""
                raise OutputError(
                    f"output folder {target} is being written by another dexplan run{who}: "
                    "wait for it to finish or choose another --out"
                ) from None
            # the holder before us may have removed the file between our open and flock:
            # the lock is ours only if the path still names the file we locked
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
        self.fd = fd

    def release(self) -> None:
        with contextlib.suppress(OSError):
            self.path.unlink()
        os.close(self.fd)


class OutputFolder:
    """The folder a command is writing as one set (see :func:`output_folder`).

    Write every file to :meth:`file` (``folder.file("maps.npz")``); the files appear in
    the target folder together, when the block that created the folder ends without an
    error.
    """

    def __init__(self, target: Path, staging: Path) -> None:
        self.target = target
        #: Where the files are written until the set is complete.
        self.path = staging
        self._names: set[str] = set()

    @staticmethod
    def check_names(names: Iterable[str]) -> list[str]:
        """Refuse names that are empty, contain a separator, are too long or repeat.

        Commands call it with every name they will write before they compute anything,
        so that a bad name fails in a second instead of after the maps are written.
        """
        seen: dict[str, str] = {}
        out = []
        for name in names:
            if not name or name in (".", "..") or "/" in name or "\x00" in name:
                raise OutputError(f"output file name {name!r} is not a plain file name")
            if len(name.encode("utf-8")) > MAX_NAME_BYTES:
                raise OutputError(
                    f"output file name {name[:40]!r}... is {len(name.encode('utf-8'))} bytes "
                    f"long; dexplan writes names up to {MAX_NAME_BYTES} bytes"
                )
            key = name.casefold()  # case-insensitive file systems (macOS, Windows)
            if key in seen:
                raise OutputError(f"two output files would both be named {name!r}")
            seen[key] = name
            out.append(name)
        return out

    def file(self, name: str) -> Path:
        """The path to write the set's file ``name`` to (each name once)."""
        self.check_names([*self._names, name])
        self._names.add(name)
        return self.path / name

    @property
    def names(self) -> list[str]:
        """The names handed out by :meth:`file`, sorted."""
        return sorted(self._names)


def _prepare_target(target: Path) -> None:
    """Refuse a target that is not a folder dexplan may replace; repair an interrupted swap."""
    if target.exists() and not target.is_dir():
        raise OutputError(f"output folder {target} exists and is not a folder")
    olds = [p for p in _siblings(target, _OLD) if read_manifest(p) is not None]
    if not target.exists() and olds:
        # killed between the two renames of a swap: the newest old set is the current one
        os.replace(olds[-1], target)
    for p in _siblings(target, _NEW) + _siblings(target, _OLD):
        _remove_tree(p)  # left by killed runs; no live run owns them while we hold the lock
    if (
        target.is_dir()
        and read_manifest(target) is None
        and any(p.name != MANIFEST_NAME for p in target.iterdir())
    ):
        raise OutputError(
            f"output folder {target} holds files that dexplan did not write as a set "
            f"(it has no {MANIFEST_NAME}): refusing to replace them; choose another --out "
            "or remove that folder"
        )


@contextlib.contextmanager
def output_folder(path: str | Path, *, command: str) -> Iterator[OutputFolder]:
    """Write a folder of files as one set: all of the new files, or the old set untouched.

    Parameters
    ----------
    path : str or Path
        The output folder. It may be absent, empty, or hold an earlier dexplan set (which
        is replaced as a whole: files of the old set that the new one lacks disappear); a
        folder of other files is refused.
    command : str
        The command writing it (recorded in the set's manifest).

    Yields
    ------
    OutputFolder
        Write each file to ``folder.file(name)``.

    Raises
    ------
    OutputError
        The folder is being written by another run, or holds files that are not a
        dexplan set.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     out = pathlib.Path(tmp) / "run"
    ...     with output_folder(out, command="doc") as folder:
    ...         _ = folder.file("a.txt").write_text("1")
    ...     sorted(p.name for p in out.iterdir())
    ['.dexplan-set', 'a.txt']
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    lock = _Lock(target)
    staging: Path | None = None
    try:
        _prepare_target(target)
        staging = target.parent / f".{target.name}.{_NEW}-{os.getpid()}"
        staging.mkdir()
        folder = OutputFolder(target, staging)
        try:
            yield folder
        except OSError as exc:
            if exc.filename is not None and Path(exc.filename).parent == staging:
                name = Path(exc.filename).name
                raise OSError(exc.errno, exc.strerror, str(target / name)) from exc
            raise
        _checkpoint("manifest")
        manifest = {
            "command": command,
            "files": sorted(p.name for p in staging.iterdir()),
            "written": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        }
        (staging / MANIFEST_NAME).write_text(json.dumps(manifest, indent=2) + "\n")
        _checkpoint("swap")
        _swap_in(staging, target)
        staging = None
    finally:
        if staging is not None:
            _remove_tree(staging)
        lock.release()


def _swap_in(staging: Path, target: Path) -> None:
    """Put ``staging`` at ``target`` (SIGINT and SIGTERM held back until it is done)."""
    held = {signal.SIGINT, signal.SIGTERM}
    old_mask = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        if not target.exists():
            os.rename(staging, target)
            return
        if _rename_exchange(staging, target):
            _remove_tree(staging)  # now the old set
            return
        old = target.parent / f".{target.name}.{_OLD}-{os.getpid()}"
        os.rename(target, old)
        _checkpoint("mid-swap")
        os.rename(staging, target)
        _remove_tree(old)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)
