"""Output directories written as a whole or not at all, and claimed by one run at a time.

:func:`write_atomically` writes everything into a hidden temporary directory next to the output
directory and only then puts it in place, so a run that fails half-way leaves no half-written
results, and an existing results directory is either replaced as a whole or left untouched.
A directory that holds files mintime did not write is never replaced (:func:`check_out_dir`).

Before a solve, :func:`check_out_dir` also finds every problem of the path itself
-- a parent that is a file, a name longer than the file system allows (with the hidden
siblings' suffix), a parent that cannot be written (probed by creating a file: permissions, a
read-only file system) -- and :func:`out_lock` claims the directory: a lock file
``.NAME.lock`` beside it holds the writer's pid under an exclusive ``flock``, so a second run
writing to the same ``--out`` is refused with that pid, and the lock of a killed run (the kernel
drops the ``flock`` with the process) is taken over.  The holder of the lock removes the hidden
``.NAME.tmp-PID-*`` directories of runs that are no longer alive; a ``.NAME.old-PID-*`` left by
a run killed between its two renames is the previous result and is put back if ``NAME`` is
missing.  Every job that writes a results directory uses it.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import shutil
import tempfile
import uuid
from pathlib import Path
from typing import Callable

from ocp.errors import InputError, MintimeError


def check_out_dir(out_dir: Path, files=(), dirs=()) -> None:
    """Raise InputError unless ``out_dir`` may be (re)placed by a results directory.

    Allowed: a path that does not exist, an empty directory, or a directory holding only the
    ``files`` and subdirectories ``dirs`` mintime writes (a previous result).  Anything else
    would be lost on replacing it.
    """
    out_dir = Path(out_dir)
    _check_out_path(out_dir)
    if out_dir.resolve() in (Path.cwd(), *Path.cwd().parents):
        raise InputError(f"--out '{out_dir}' is the working directory or one above it; mintime "
                         "replaces the whole results directory, so give a new subdirectory")
    if not out_dir.exists() and not out_dir.is_symlink():
        return
    if out_dir.is_symlink() or not out_dir.is_dir():
        raise InputError(f"--out '{out_dir}' exists and is not a directory; give a directory "
                         "for the results")
    foreign = sorted(p.name for p in out_dir.iterdir()
                     if not (p.name in dirs and p.is_dir()) and (p.name not in files or p.is_dir()))
    if foreign:
        shown = ", ".join(foreign[:5]) + (", ..." if len(foreign) > 5 else "")
        raise InputError(f"--out '{out_dir}' holds files mintime did not write ({shown}); "
                         "it would replace the whole directory, so choose another --out")


SIBLING_OVERHEAD = 32   # characters the hidden siblings add to the name: '.', '.tmp-PID-8hex'


def _first_existing(path: Path) -> Path:
    """``path`` or its nearest ancestor that exists (lstat), InputError if the system refuses."""
    probe = path
    while True:
        try:
            os.lstat(probe)
            return probe
        except OSError as exc:
            if exc.errno not in (errno.ENOENT, errno.ENOTDIR, errno.ENAMETOOLONG):
                reason = exc.strerror or str(exc)
                raise InputError(f"--out '{_cut(path)}' is not a usable path ({reason}); give "
                                 "a path of plain names") from None
            if probe.parent == probe:
                return probe
            probe = probe.parent
        except ValueError as exc:
            reason = getattr(exc, "strerror", None) or str(exc)
            raise InputError(f"--out '{_cut(path)}' is not a usable path ({reason}); give a "
                             "shorter path of plain names") from None


def _cut(path: Path, limit: int = 120) -> str:
    """A path cut to ``limit`` characters for messages."""
    text = str(path)
    return text if len(text) <= limit else text[:limit // 2] + "..." + text[-limit // 2:]


def _check_out_path(out_dir: Path) -> None:
    """InputError for an ``--out`` that cannot be created or written, found before a solve.

    A NUL character, a name longer than the file system's ``NAME_MAX`` less
    :data:`SIBLING_OVERHEAD` (the hidden siblings next to it), an ancestor that is a file, and a
    nearest existing directory in which no file can be created (permissions, read-only file
    system; probed by creating and removing a file, since ``os.access`` says yes to root).
    """
    if "\0" in str(out_dir):
        raise InputError(f"--out {_cut(out_dir)!r} contains a NUL character; give a plain path")
    absolute = Path(os.path.abspath(out_dir))
    base = _first_existing(absolute)
    anchor = base if base.is_dir() else base.parent
    try:
        name_max = os.pathconf(anchor, "PC_NAME_MAX")
    except (OSError, ValueError):
        name_max = 255
    too_long = [p for p in absolute.parts if len(os.fsencode(p)) > name_max]
    if too_long or len(os.fsencode(absolute.name)) > name_max - SIBLING_OVERHEAD:
        raise InputError(f"--out '{_cut(out_dir)}': the name {_cut(Path((too_long or [absolute.name])[0]), 40)!r} "
                         f"is too long for the file system (at most {name_max - SIBLING_OVERHEAD} "
                         "characters for the results directory); give a shorter name")
    if base != absolute and not base.is_dir():
        raise InputError(f"--out '{_cut(out_dir)}' lies under '{base}', which is a file, not a "
                         "directory; give a path under a directory")
    _probe_writable(out_dir, base if base != absolute else absolute.parent)   # renames go there


def _probe_writable(out_dir: Path, directory: Path) -> None:
    """InputError unless a file can be created in ``directory``."""
    try:
        fd, name = tempfile.mkstemp(prefix=".mintime-probe-", dir=directory)
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        raise InputError(f"--out '{_cut(out_dir)}' cannot be written: '{directory}' refuses new "
                         f"files ({exc.strerror or exc}); give a writable --out") from None


# ------------------------------------------------------------------- lock, stale siblings
_HELD: dict[str, int] = {}   # lock path -> nesting depth of out_lock in this process


def _pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` exists (a pid of another user counts as alive)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


def lock_path(out_dir: Path) -> Path:
    """The lock file of ``out_dir``: ``.NAME.lock`` beside it (the directory is replaced)."""
    out_dir = Path(os.path.abspath(out_dir))
    return out_dir.parent / f".{out_dir.name}.lock"


def _acquire(lock: Path, out_dir: Path) -> int | None:
    """An open descriptor of ``lock`` under an exclusive flock holding our pid; InputError if
    another live process holds it.  None where the file system has no locks (then unlocked)."""
    for _ in range(10):
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise InputError(f"--out '{out_dir}' is being written by another mintime run (pid "
                             f"{holder}; lock '{lock}'); wait for it to finish or give another "
                             "--out") from None
        except OSError:
            os.close(fd)
            return None
        try:
            same = os.stat(lock).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
            return fd
        os.close(fd)   # the holder removed it between our open and flock: try again
    raise InputError(f"--out '{out_dir}': could not take the lock '{lock}' (it keeps changing); "
                     "another run is using this --out")


def clean_stale(out_dir: Path) -> None:
    """Remove the hidden siblings of ``out_dir`` left by runs that are no longer alive.

    ``.NAME.tmp-PID-*``: half-written results, removed.  ``.NAME.old-PID-*``: the previous
    result of a run killed between its two renames: put back at ``out_dir`` if that is missing,
    else removed.  Siblings of live processes are left alone.
    """
    out_dir = Path(os.path.abspath(out_dir))
    prefix = f".{out_dir.name}."
    try:
        entries = [p for p in out_dir.parent.iterdir() if p.name.startswith(prefix)]
    except OSError:
        return
    for entry in sorted(entries):
        kind, _, rest = entry.name[len(prefix):].partition("-")
        pid = rest.partition("-")[0]
        if kind not in ("tmp", "old") or not pid.isdigit() or _pid_alive(int(pid)):
            continue
        if kind == "old" and not os.path.lexists(out_dir):
            with contextlib.suppress(OSError):
                os.replace(entry, out_dir)
                continue
        shutil.rmtree(entry, ignore_errors=True)


@contextlib.contextmanager
def out_lock(out_dir: Path):
    """Hold the lock of ``out_dir`` (see the module notes) for the ``with`` block.

    Creates the parent directories (so before a solve, the lock can be taken), removes stale
    siblings of dead runs once the lock is held.  Re-entrant within one process.

    Raises
    ------
    InputError
        Another live mintime process writes to ``out_dir``, or the lock cannot be created.
    """
    _check_out_path(Path(out_dir))
    lock = lock_path(out_dir)
    key = str(lock)
    if key in _HELD:
        _HELD[key] += 1
        try:
            yield
        finally:
            _HELD[key] -= 1
        return
    created = [d for d in (lock.parent, *lock.parent.parents) if not os.path.lexists(d)]
    try:
        lock.parent.mkdir(parents=True, exist_ok=True)
        fd = _acquire(lock, Path(out_dir))
    except OSError as exc:
        _remove_empty(created)
        raise InputError(f"--out '{_cut(Path(out_dir))}': cannot create the lock file '{lock}' "
                         f"({exc.strerror or exc}); give a writable --out") from None
    except InputError:
        _remove_empty(created)
        raise
    _HELD[key] = 1
    try:
        clean_stale(Path(out_dir))
        yield
    finally:
        del _HELD[key]
        if fd is not None:
            with contextlib.suppress(OSError):
                os.unlink(lock)
            os.close(fd)
        _remove_empty(created)


def _remove_empty(created: list[Path]) -> None:
    """Remove the directories ``out_lock`` created that are still empty (a failed run leaves
    nothing behind, not even the parents of ``--out``)."""
    for directory in created:        # deepest first
        with contextlib.suppress(OSError):
            os.rmdir(directory)


def _sibling(out_dir: Path, kind: str) -> Path:
    """A fresh hidden path next to ``out_dir`` (``.NAME.KIND-UNIQUE``)."""
    return out_dir.parent / f".{out_dir.name}.{kind}-{os.getpid()}-{uuid.uuid4().hex[:8]}"


def _swap(tmp: Path, out_dir: Path) -> None:
    """Put the directory ``tmp`` at ``out_dir``, replacing a previous result as a whole."""
    old = None
    if out_dir.exists():
        old = _sibling(out_dir, "old")
        os.replace(out_dir, old)
    try:
        os.replace(tmp, out_dir)
    except OSError:
        if old is not None:
            os.replace(old, out_dir)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def write_atomically(out_dir: Path, fill: Callable[[Path], dict], files=(), dirs=()) -> dict:
    """Call ``fill(tmp)`` on a fresh directory next to ``out_dir``, then put it at ``out_dir``
    as a whole: a run that fails half-way leaves nothing half-written, and a previous result is
    either replaced as a whole or left untouched; ``files``, ``dirs`` as :func:`check_out_dir`.

    Raises
    ------
    InputError
        ``out_dir`` is not a directory or holds files mintime did not write.
    MintimeError
        The files could not be written (the message has the operating system's reason).
    """
    check_out_dir(out_dir, files, dirs)
    with out_lock(out_dir):
        out_dir = Path(out_dir).resolve()
        tmp = None
        try:
            out_dir.parent.mkdir(parents=True, exist_ok=True)
            tmp = _sibling(out_dir, "tmp")
            tmp.mkdir()
            info = fill(tmp)
            _swap(tmp, out_dir)
        except OSError as exc:
            raise MintimeError(f"cannot write the results to '{out_dir}': {exc}") from None
        finally:
            if tmp is not None and tmp.exists():
                shutil.rmtree(tmp, ignore_errors=True)
    return info
