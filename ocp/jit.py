"""Compile CasADi Functions to machine code once, and keep the result on disk.

The per-interval Jacobian and Hessian blocks (``ocp.derivatives``) are evaluated thousands of
times per solve; compiled C runs them about four times faster than CasADi's virtual machine.
Compiling costs a few seconds, so the shared library is cached under a key made of the
Function's serialized form and the CasADi version: a model with the same structure (only
parameter values changed) compiles once per machine.

Set ``MINTIME_JIT=0`` to turn compilation off, ``MINTIME_CACHE`` to move the cache (default
``~/.cache/mintime``; empty counts as unset, as the XDG base directory rule has it for
``XDG_CACHE_HOME``, so it never means the working directory).  Without a C compiler the
Functions are used as they are.

Every library ``KEY.so`` has a checksum file ``KEY.sha256`` (SHA-256 of the library, written
after the library, each by an atomic rename).  A library is loaded only if its checksum file
exists and matches; otherwise (a library truncated or overwritten in place, a 0-byte or text
file, a run killed between the two renames) it is compiled again and both are replaced.  Loading
a damaged shared library is not an error Python can catch -- it ends the process with SIGBUS or
SIGSEGV -- so the check comes before ``dlopen``.

Processes that share the cache (parallel test workers, the local workers of a sweep) compile a
missing library once: a process takes an exclusive lock on ``KEY.lock`` (``fcntl.flock``, POSIX;
without it each process compiles for itself, as before) before compiling, and a process that
finds the lock taken waits for it and then loads what the other one installed.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Callable

import casadi as ca

try:
    import fcntl
except ImportError:          # Windows: no locks, every process compiles what it lacks
    fcntl = None

FLAGS = ["-O1", "-fPIC", "-shared"]


def enabled() -> bool:
    """Whether compilation is wanted and a C compiler is available."""
    return os.environ.get("MINTIME_JIT", "1") != "0" and shutil.which(_compiler()) is not None


def _compiler() -> str:
    return os.environ.get("CC", "gcc")


def cache_dir() -> Path:
    """Directory of the compiled libraries (``MINTIME_CACHE`` unless unset or empty)."""
    given = os.environ.get("MINTIME_CACHE", "")
    return Path(given) if given else Path.home() / ".cache" / "mintime"


def _digest(path: Path) -> str:
    """SHA-256 of a file's bytes (hex)."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _checksum_file(library: Path) -> Path:
    return library.with_suffix(".sha256")


def verified(library: Path) -> bool:
    """Whether ``library`` exists and matches the checksum written beside it."""
    try:
        expected = _checksum_file(library).read_text(encoding="ascii").strip()
        return len(expected) == 64 and _digest(library) == expected
    except (OSError, ValueError):
        return False


def _install(built: Path, target: Path) -> None:
    """Copy the compiled ``built`` to ``target``, then its checksum beside it (each atomic)."""
    target.parent.mkdir(parents=True, exist_ok=True)
    tag = f".{os.getpid()}.part"
    partial = target.with_suffix(tag)
    shutil.copyfile(built, partial)
    os.replace(partial, target)      # atomic: a reader never sees half a file
    checksum = _checksum_file(target)
    partial = checksum.with_suffix(".sha256" + tag)
    partial.write_text(_digest(target) + "\n", encoding="ascii")
    os.replace(partial, checksum)    # written last: a library without it is not trusted


def _key(f: ca.Function, source: str | None = None) -> str:
    """Cache key of ``f``: its name and a hash of its serialized form (or of ``source``), the
    CasADi version and the compiler flags."""
    return _named_key(f.name(), f.serialize() if source is None else source)


def _named_key(name: str, text: str) -> str:
    digest = hashlib.sha256(text.encode() + ca.__version__.encode())
    digest.update(" ".join(FLAGS).encode())
    return f"{name}_{digest.hexdigest()[:24]}"


def compiled(f: ca.Function) -> ca.Function:
    """``f`` as compiled code (from the cache, or compiled now); ``f`` itself if unavailable."""
    return compiled_all([f])[0]


def _start(f: ca.Function, tmp: str) -> tuple[subprocess.Popen, Path]:
    """Generate C for ``f`` in ``tmp`` and start compiling it; the process and its output."""
    source = Path(tmp) / f"{f.name()}.c"
    gen = ca.CodeGenerator(source.name, {"with_header": False})
    gen.add(f)
    gen.generate(tmp + os.sep)
    out = Path(tmp) / f"{f.name()}.so"
    proc = subprocess.Popen([_compiler(), *FLAGS, "-o", str(out), str(source), "-lm"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return proc, out


@contextlib.contextmanager
def _locked(targets: list[Path]):
    """Exclusive locks on ``KEY.lock`` of the missing ``targets``, taken in sorted order (two
    processes needing overlapping sets cannot deadlock) and held while the body runs."""
    missing = sorted({t for t in targets if not verified(t)})
    handles = []
    try:
        if fcntl is not None and missing:
            missing[0].parent.mkdir(parents=True, exist_ok=True)
            for t in missing:
                fh = open(t.with_suffix(".lock"), "a")
                handles.append(fh)
                fcntl.flock(fh, fcntl.LOCK_EX)       # waits while another process compiles it
        yield
    finally:
        for fh in handles:
            fh.close()                               # closing releases the lock


def compiled_all(functions: list[ca.Function], options: list[dict] | None = None,
                 sources: list[str] | None = None) -> list[ca.Function]:
    """Like :func:`compiled` for several Functions, compiling the missing ones in parallel (one
    compiler process each: the first solve on a machine waits for the slowest, not the sum);
    a library another process is compiling meanwhile is waited for, not compiled twice.

    ``options``: one dict of ``ca.external`` options per Function (e.g. ``{"enable_fd": True}``
    for one that CasADi must be able to differentiate: compiled code has no derivatives).
    ``sources``: one string per Function that determines it, hashed for its cache key instead of
    its serialized form (a Function derived from a smaller one by fixed code: serializing the
    skid-pad's Hessian block alone takes 0.19 s, 6.8 MB).
    """
    if not enabled():
        return list(functions)
    sources = sources or [None] * len(functions)
    targets = [cache_dir() / (_key(f, src) + ".so") for f, src in zip(functions, sources)]
    try:
        with _locked(targets), tempfile.TemporaryDirectory() as tmp:
            jobs = {i: _start(f, tmp) for i, (f, t) in enumerate(zip(functions, targets))
                    if not verified(t)}
            for i, (proc, out) in jobs.items():
                if proc.wait() != 0:
                    raise subprocess.CalledProcessError(proc.returncode, "cc")
                _install(out, targets[i])
        if not all(verified(t) for t in targets):   # replaced meanwhile by a damaged file
            return list(functions)
        options = options or [{}] * len(functions)
        return [ca.external(f.name(), str(t), o) for f, t, o in zip(functions, targets, options)]
    except (OSError, subprocess.CalledProcessError, RuntimeError):
        return list(functions)


def cached_or_compiled(names: list[str], sources: list[str], make: Callable[[], list],
                       options: list[dict] | None = None) -> list[ca.Function]:
    """Functions ``names`` keyed by ``sources`` (see :func:`compiled_all`): loaded from the cache
    without forming them when every library is there, else ``make()`` (the Functions, in that
    order) compiled as :func:`compiled_all` does.  Forming the symbolic derivative blocks of
    the skid-pad model takes longer than loading them (about 0.25 s of each build)."""
    options = options or [{}] * len(names)
    if enabled():
        targets = [cache_dir() / (_named_key(n, src) + ".so") for n, src in zip(names, sources)]
        if all(verified(t) for t in targets):
            try:
                return [ca.external(n, str(t), o) for n, t, o in zip(names, targets, options)]
            except RuntimeError:             # not loadable after all: compile it again below
                pass
    return compiled_all(make(), options, sources)
