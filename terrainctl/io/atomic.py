"""Atomic output: write to a temporary beside the target, then rename it onto the target.

A failed or interrupted command therefore never leaves a partial or corrupted output. The
rules that keep a user's data safe live here, for every writer:

* an output replaces a *file*, never a folder: a folder at the target is refused (exit 2),
  except a folder this tool wrote itself (a ROS 2 bag, a Markdown report folder), and that
  only when the caller passes ``replace_folder=True`` (the commands' ``--force``);
* an output never replaces one of the command's inputs (same file after symlinks and hard
  links): the CLI declares its inputs with :func:`protect_inputs`;
* the temporary is a hidden folder ``.NAME~tctmp-PID-RANDOM`` beside the target, its name
  kept within NAME_MAX (255 bytes) for any target name; SIGTERM unwinds the ``with`` block
  (cli.common installs the handler) so it is removed, and temporaries left by a killed run
  (their PID no longer alive) for the same target are removed when the next run starts;
* environment errors (read-only folder, disk full, a file where a folder should be, a name
  too long) are an :class:`OutputError` with one clear line, not an internal error.
"""

from __future__ import annotations

import contextlib
import contextvars
import errno
import hashlib
import os
import re
import shutil
import tempfile
from pathlib import Path
from typing import Callable, Iterable, Iterator

from ..errors import OutputError

NAME_MAX = 255
_TMP_TAG = "~tctmp-"
# ".NAME" + "~tctmp-" + PID (<= 10 digits) + "-" + mkdtemp's 8 random characters
_RESERVE = 1 + len(_TMP_TAG) + 10 + 1 + 8
_TMP_RE = re.compile(re.escape(_TMP_TAG) + r"(\d+)-[A-Za-z0-9_]+$")

# The inputs of the command running in this context (a ContextVar, not a global: a batch
# worker runs one command after another, threads of one Dask worker each have their own).
_PROTECTED: contextvars.ContextVar[tuple[tuple[str, tuple[int, int] | None], ...]] = \
    contextvars.ContextVar("terrainctl_protected_inputs", default=())


def _identity(path: str | os.PathLike) -> tuple[str, tuple[int, int] | None]:
    real = os.path.realpath(path)
    try:
        st = os.stat(real)
        return real, (st.st_dev, st.st_ino)
    except (OSError, ValueError):
        return real, None


def same_file(a: tuple[str, tuple[int, int] | None], b: tuple[str, tuple[int, int] | None]) -> bool:
    return a[0] == b[0] or (a[1] is not None and a[1] == b[1])


@contextlib.contextmanager
def protect_inputs(paths: Iterable[str | os.PathLike]) -> Iterator[None]:
    """Within the block, :func:`atomic_path` refuses any target that is one of ``paths``
    (or lies inside one of them, for a folder input such as a ROS 2 bag)."""
    ids = tuple(_identity(p) for p in paths if p is not None and str(p) != "-")
    token = _PROTECTED.set(_PROTECTED.get() + ids)
    try:
        yield
    finally:
        _PROTECTED.reset(token)


def check_not_input(target: str | os.PathLike, what: str | None = None,
                    inputs: Iterable[str | os.PathLike] | None = None) -> None:
    """Raise OutputError when ``target`` resolves to an input (or into an input folder)."""
    ids = _PROTECTED.get() if inputs is None else tuple(_identity(p) for p in inputs)
    tid = _identity(target)
    for real, ino in ids:
        # An existing file inside an input folder (a ROS 2 bag's metadata.yaml) is input too.
        inside = (tid[1] is not None and os.path.isdir(real)
                  and tid[0].startswith(real.rstrip(os.sep) + os.sep))
        if same_file(tid, (real, ino)) or inside:
            label = what or str(target)
            raise OutputError(f"{label}: is an input of this command (resolves to {real}); "
                              "refusing to overwrite it")


def temp_stem(name: str) -> str:
    """The target's name as used in its temporary's name: ASCII only (pyarrow and others
    cannot open paths holding undecodable bytes) and short enough that the temporary's name
    stays within NAME_MAX; a hash of the full name keeps distinct targets apart."""
    safe = re.sub(r"[^A-Za-z0-9._-]", "_", name)
    room = NAME_MAX - _RESERVE
    if safe == name and len(safe) <= room:
        return name
    digest = hashlib.sha256(os.fsencode(name)).hexdigest()[:8]
    return safe[: room - 9] + "." + digest


def _tmp_prefix(target: Path) -> str:
    return "." + temp_stem(target.name) + _TMP_TAG + f"{os.getpid()}-"


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True
    return True


def remove_stale_temporaries(target: Path) -> list[Path]:
    """Remove this tool's temporaries for ``target`` whose process is gone (SIGKILL, power
    loss). Only hidden folders named ``.NAME~tctmp-PID-<8 random characters>`` are candidates."""
    head = "." + temp_stem(target.name) + _TMP_TAG
    removed = []
    try:
        entries = list(os.scandir(target.parent))
    except OSError:
        return removed
    legacy = re.compile(re.escape(f".{target.name}.") + r"[A-Za-z0-9_]{8}$")
    for entry in entries:
        if entry.name.startswith(head):
            m = _TMP_RE.search(entry.name)
            stale = m is not None and not _pid_alive(int(m.group(1)))
        else:
            stale = legacy.match(entry.name) is not None and _legacy_stale(entry)
        if stale and entry.is_dir(follow_symlinks=False):
            shutil.rmtree(entry.path, ignore_errors=True)
            removed.append(Path(entry.path))
    return removed


def _legacy_stale(entry: os.DirEntry) -> bool:
    """A temporary of earlier terrainctl versions (``.NAME.<8 random characters>/part*``, no
    PID in its name): stale when it holds only ``part*`` entries and nothing touched it for an hour."""
    import time
    try:
        names = os.listdir(entry.path)
        age = time.time() - entry.stat(follow_symlinks=False).st_mtime
    except OSError:
        return False
    return bool(names) and all(n.startswith("part") for n in names) and age > 3600


def _environment_error(target: Path, exc: OSError) -> OutputError:
    reason = exc.strerror or str(exc) or type(exc).__name__
    if exc.errno == errno.ENAMETOOLONG:
        reason = "file name too long for this file system"
    elif exc.errno in (errno.ENOTDIR, errno.EEXIST) and not target.parent.is_dir():
        reason = f"{_blocking_file(target.parent)} is a file, not a folder"
    elif exc.errno == errno.ENOSPC:
        reason = "no space left on the device"
    return OutputError(f"cannot write {target}: {reason}")


def _blocking_file(folder: Path) -> Path:
    for p in [folder, *folder.parents]:
        if p.exists() and not p.is_dir():
            return p
    return folder


def _check_target(target: Path, replace_folder: bool,
                  is_own_folder: Callable[[Path], bool] | None) -> None:
    if not (target.is_dir() and not target.is_symlink()):
        if is_own_folder is not None and (target.exists() or target.is_symlink()):
            raise OutputError(f"{target}: exists and is not a folder; this output is a folder")
        return
    if is_own_folder is None:
        raise OutputError(f"{target}: is a folder; give a file name (an output never replaces a folder)")
    if not is_own_folder(target):
        raise OutputError(f"{target}: is a folder this tool did not write; give a new name")
    if not replace_folder:
        raise OutputError(f"{target}: exists (written earlier by terrainctl); pass --force to replace it")


def folder_holding_only(allowed: Callable[[str], bool]) -> Callable[[Path], bool]:
    """An ``is_own_folder`` test: the folder holds only entries ``allowed`` accepts (and at
    least one; an empty folder is nobody's data either and is replaced too)."""
    def test(folder: Path) -> bool:
        try:
            return all(allowed(e.name) for e in os.scandir(folder))
        except OSError:
            return False
    return test


is_ros2_bag = folder_holding_only(
    lambda name: name == "metadata.yaml" or name.endswith((".db3", ".mcap", ".db3-shm", ".db3-wal")))


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike, suffix: str | None = None, *,
                replace_folder: bool = False,
                is_own_folder: Callable[[Path], bool] | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``target``; on success rename it onto ``target``.

    The temporary path does not exist when yielded: the writer creates it (a file, or a
    folder for folder outputs). ``is_own_folder`` marks a folder output and says whether an
    existing folder at the target is one this tool wrote; only then, and only with
    ``replace_folder``, is that folder replaced.
    """
    target = Path(target)
    check_not_input(target)
    try:
        _check_target(target, replace_folder, is_own_folder)
        target.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_temporaries(target)
        sfx = suffix if suffix is not None else "".join(target.suffixes)
        if len(os.fsencode(f"part{sfx}")) > 64:
            sfx = target.suffix if len(target.suffix) < 32 else ""
        tmpdir = Path(tempfile.mkdtemp(prefix=_tmp_prefix(target), dir=target.parent))
    except OSError as exc:
        raise _environment_error(target, exc) from None
    tmp = tmpdir / f"part{sfx}"
    try:
        try:
            yield tmp
        except OSError as exc:
            raise _environment_error(target, exc) from None
        if not tmp.exists():
            raise FileNotFoundError(f"writer produced no output for {target}")
        # Re-checked after the (possibly long) write: the target may have changed meanwhile.
        _check_target(target, replace_folder, is_own_folder)
        try:
            if target.is_dir() and not target.is_symlink():
                os.replace(target, tmpdir / "previous")   # our old folder, removed below
            os.replace(tmp, target)
        except OSError as exc:
            raise _environment_error(target, exc) from None
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)


def write_text_atomic(target: str | os.PathLike, text: str) -> None:
    with atomic_path(target) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_bytes_atomic(target: str | os.PathLike, data: bytes) -> None:
    with atomic_path(target) as tmp:
        tmp.write_bytes(data)
