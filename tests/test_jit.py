"""The compiled-code cache: compiled Functions equal the interpreted ones, compile once."""

import os
import tempfile

import casadi as ca
import numpy as np
import pytest

from ocp import jit


def _function():
    x = ca.SX.sym("x", 3)
    return ca.Function("f_test", [x], [ca.sin(x[0]) * x[1] ** 2 + ca.exp(x[2]), ca.jacobian(
        ca.sin(x[0]) * x[1], x)])


@pytest.mark.skipif(not jit.enabled(), reason="no C compiler")
def test_compiled_equals_interpreted_and_is_cached(tmp_path, monkeypatch):
    """Same outputs to round-off (1e-14); the library is written once and reused."""
    monkeypatch.setenv("MINTIME_CACHE", str(tmp_path))
    f = _function()
    g = jit.compiled(f)
    x = np.array([0.3, -1.2, 0.5])
    for a, b in zip(f(x), g(x)):
        assert np.allclose(np.array(a), np.array(b), rtol=1e-14, atol=1e-14)
    libs = list(tmp_path.glob("f_test_*.so"))
    assert len(libs) == 1
    stamp = libs[0].stat().st_mtime_ns
    jit.compiled(_function())
    assert libs[0].stat().st_mtime_ns == stamp


def test_switched_off(monkeypatch):
    """MINTIME_JIT=0 returns the Function itself."""
    monkeypatch.setenv("MINTIME_JIT", "0")
    f = _function()
    assert jit.compiled(f) is f


def _corrupt(library, how: str) -> None:
    """Damage a cached library the ways issue 11 saw: cut in half, overwritten in the middle
    (in place, same size), emptied, replaced by text; or its checksum file removed."""
    data = library.read_bytes()
    if how == "truncated":
        library.write_bytes(data[: len(data) // 2])
    elif how == "overwritten":
        mid = len(data) // 2
        library.write_bytes(data[:mid] + b"\xff" * 256 + data[mid + 256:])
    elif how == "empty":
        library.write_bytes(b"")
    elif how == "text":
        library.write_text("not a library\n")
    elif how == "no checksum":
        library.with_suffix(".sha256").unlink()


@pytest.mark.skipif(not jit.enabled(), reason="no C compiler")
@pytest.mark.parametrize("how", ["truncated", "overwritten", "empty", "text", "no checksum"])
def test_damaged_library_is_rebuilt(tmp_path, monkeypatch, how):
    """A library that no longer matches its checksum is compiled again before it is loaded:
    the Function gives the interpreted values (1e-14) and the library matches its checksum
    again.  The first library is built without being loaded (``_install`` of a fresh compile),
    so this process never maps the damaged file (dlopen of a damaged file is a SIGBUS)."""
    monkeypatch.setenv("MINTIME_CACHE", str(tmp_path))
    f = _function()
    target = tmp_path / (jit._key(f) + ".so")
    with tempfile.TemporaryDirectory() as tmp:
        proc, out = jit._start(f, tmp)
        assert proc.wait() == 0
        jit._install(out, target)
    assert jit.verified(target)
    _corrupt(target, how)
    assert not jit.verified(target)
    g = jit.compiled(_function())
    assert g is not f and jit.verified(target)
    x = np.array([0.3, -1.2, 0.5])
    for a, b in zip(f(x), g(x)):
        assert np.allclose(np.array(a), np.array(b), rtol=1e-14, atol=1e-14)


def test_empty_cache_variable_is_the_default(monkeypatch, tmp_path):
    """MINTIME_CACHE='' means unset (XDG rule): the default cache, never the working directory."""
    monkeypatch.setenv("MINTIME_CACHE", "")
    monkeypatch.setenv("HOME", str(tmp_path))
    assert jit.cache_dir() == tmp_path / ".cache" / "mintime"
    monkeypatch.setenv("MINTIME_CACHE", str(tmp_path / "c"))
    assert jit.cache_dir() == tmp_path / "c"


_WORKER = """
import sys
import casadi as ca
import numpy as np
from ocp import jit
x = ca.SX.sym("x", 3)
f = ca.Function("f_lock", [x], [ca.sin(x[0]) * x[1] ** 2 + ca.exp(x[2])])
g = jit.compiled(f)
assert g is not f and abs(float(g(np.ones(3))) - float(f(np.ones(3)))) < 1e-14
"""


@pytest.mark.skipif(not jit.enabled() or jit.fcntl is None, reason="no C compiler or no flock")
def test_processes_sharing_the_cache_compile_a_library_once(tmp_path):
    """Three processes started together, each needing the same missing library: the compiler
    runs once (a wrapper counts its calls; it sleeps 1 s, so all three are waiting on the
    lock before it finishes), and every process gets the compiled Function."""
    import os
    import shutil
    import subprocess
    import sys
    count = tmp_path / "calls"
    cc = tmp_path / "cc.sh"
    cc.write_text(f"#!/bin/sh\necho x >> {count}\nsleep 1\nexec {shutil.which(jit._compiler())} "
                  '"$@"\n')
    cc.chmod(0o755)
    env = dict(os.environ, MINTIME_CACHE=str(tmp_path / "cache"), CC=str(cc), MINTIME_JIT="1")
    procs = [subprocess.Popen([sys.executable, "-c", _WORKER], env=env) for _ in range(3)]
    assert [p.wait(timeout=120) for p in procs] == [0, 0, 0]
    assert count.read_text().count("x") == 1


def test_derivative_blocks_are_keyed_by_what_makes_them(monkeypatch):
    """The per-interval derivative blocks are keyed by the interval Function and the code of
    ``ocp.derivatives._local_functions``: the same for the same interval, another for another
    interval or an edited derivation (so a stale library is never loaded)."""
    from ocp import derivatives

    x, y = ca.SX.sym("x", 2), ca.SX.sym("y")
    one = ca.Function("interval", [x, y], [x * y])
    same = ca.Function("interval", [x, y], [x * y])
    other = ca.Function("interval", [x, y], [x * y ** 2])
    key = derivatives._recipe(one)
    assert key == derivatives._recipe(same) and key != derivatives._recipe(other)
    code = derivatives.inspect.getsource(derivatives._local_functions)
    monkeypatch.setattr(derivatives.inspect, "getsource", lambda f: code + "# edited\n")
    assert derivatives._recipe(one) != key
    f = _function()
    assert jit._key(f, "a") != jit._key(f, "b") and jit._key(f, "a") != jit._key(f)


@pytest.mark.skipif(not jit.enabled(), reason="no C compiler")
def test_cached_functions_are_loaded_without_being_formed(tmp_path, monkeypatch):
    """cached_or_compiled forms (and compiles) the Functions only when a library is missing or
    damaged; otherwise it loads them, with the same outputs (1e-14)."""
    monkeypatch.setenv("MINTIME_CACHE", str(tmp_path))
    made = []

    def make():
        made.append(1)
        return [_function()]
    first = jit.cached_or_compiled(["f_test"], ["recipe-1"], make)[0]
    again = jit.cached_or_compiled(["f_test"], ["recipe-1"], make)[0]
    assert len(made) == 1
    x = np.array([0.3, -1.2, 0.5])
    for a, b in zip(first(x), again(x)):
        assert np.allclose(np.array(a), np.array(b), rtol=1e-14, atol=1e-14)
    jit.cached_or_compiled(["f_test"], ["recipe-2"], make)     # another recipe: formed
    assert len(made) == 2
    library = tmp_path / (jit._named_key("f_test", "recipe-1") + ".so")
    damaged = tmp_path / "damaged.part"
    damaged.write_bytes(b"damaged")
    os.replace(damaged, library)    # a new file: the loaded one stays mapped (in place: SIGBUS)
    jit.cached_or_compiled(["f_test"], ["recipe-1"], make)     # damaged: formed, rebuilt
    assert len(made) == 3
