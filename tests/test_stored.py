"""Stored executables (jaxdipole/_stored.py): a second process loads what the first
compiled, under a key that changes with everything the compiled code depends on, and a
bad entry costs a recompile, never a wrong number or a crash.

A "new process" is simulated in-process by a fresh :class:`StoredJit` of the same
function (its in-memory table empty) on the same folder; the whole-process cases
(LAPACK kernels registered before a load, an entry built from JAX's own cache) are the
slow CLI test at the end.
"""

import os
import pickle
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxdipole import _stored
from jaxdipole._pytree import pytree_dataclass, static_field

ROOT = Path(__file__).resolve().parents[1]


@pytree_dataclass
class Box:
    x: jax.Array
    label: str = static_field(default="a")


def solve_and_scale(m, box: Box, power: int = 2):
    # a LAPACK custom call (the kernels a fresh process must register before a load)
    return jnp.linalg.solve(m, box.x) ** power * (2.0 if box.label == "a" else 3.0)


@pytest.fixture
def store(tmp_path, monkeypatch):
    monkeypatch.setattr(_stored, "store_dir", lambda: tmp_path)
    return tmp_path


def fresh():
    """A StoredJit as a new process would have it: nothing loaded yet."""
    return _stored.StoredJit(solve_and_scale, ("power",))


M = np.array([[3.0, 1.0], [1.0, 2.0]])
X = np.array([1.0, -1.0])
EXPECTED = np.linalg.solve(M, X) ** 2 * 2.0


def test_a_new_process_loads_what_the_first_compiled(store):
    first = fresh()
    np.testing.assert_allclose(first(M, Box(X)), EXPECTED, rtol=1e-14)
    first(M, Box(X + 1.0))  # new values, same shapes: the same executable
    assert (first.compiles, first.loads, first._cache_size()) == (1, 0, 1)
    (entry,) = store.glob("*.exe")
    assert "lapack_" in " ".join(pickle.loads(entry.read_bytes())["custom_calls"])
    second = fresh()
    np.testing.assert_array_equal(second(M, Box(X)), first(M, Box(X)))
    assert (second.compiles, second.loads) == (0, 1)


def test_the_key_follows_shapes_statics_and_static_fields(store):
    f = fresh()
    f(M, Box(X))
    f(M, Box(X), power=3)  # a static argument
    f(M, Box(X, label="b"))  # a static dataclass field
    f(np.eye(3), Box(np.ones(3)))  # shapes
    f(M.astype(np.float32), Box(X.astype(np.float32)))  # dtype
    assert f.compiles == 5 and len(list(store.glob("*.exe"))) == 5
    np.testing.assert_allclose(f(M, Box(X), power=3), np.linalg.solve(M, X) ** 3 * 2.0)
    np.testing.assert_allclose(f(M, Box(X, label="b")), EXPECTED * 1.5)


def test_an_edited_package_never_loads_an_old_executable(store, monkeypatch):
    f = fresh()
    f(M, Box(X))
    # what an edit of any package file does to the key: a new fingerprint
    monkeypatch.setattr(_stored, "package_fingerprint", lambda: "edited")
    g = fresh()
    g(M, Box(X))
    assert (g.compiles, g.loads) == (1, 0) and len(list(store.glob("*.exe"))) == 2


def test_the_fingerprint_covers_sources_and_data(tmp_path, monkeypatch):
    (tmp_path / "data").mkdir()
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "data" / "table.json").write_text("[1]")
    monkeypatch.setattr(_stored, "_PACKAGE", tmp_path)

    def fingerprint():
        _stored.package_fingerprint.cache_clear()
        return _stored.package_fingerprint()

    try:
        base = fingerprint()
        assert fingerprint() == base
        (tmp_path / "data" / "table.json").write_text("[2]")
        edited_data = fingerprint()
        (tmp_path / "a.py").write_text("x = 2\n")
        assert len({base, edited_data, fingerprint()}) == 3
    finally:
        _stored.package_fingerprint.cache_clear()


@pytest.mark.parametrize("damage", ["truncated", "garbage", "another key"])
def test_a_bad_entry_is_recompiled_and_rewritten(store, damage):
    fresh()(M, Box(X))
    (entry,) = store.glob("*.exe")
    if damage == "truncated":
        entry.write_bytes(entry.read_bytes()[:100])
    elif damage == "garbage":
        entry.write_bytes(os.urandom(4096))
    else:
        content = pickle.loads(entry.read_bytes())
        entry.write_bytes(pickle.dumps(content | {"key": "0" * 64}))
    f = fresh()
    np.testing.assert_allclose(f(M, Box(X)), EXPECTED, rtol=1e-14)
    assert (f.compiles, f.loads) == (1, 0)
    g = fresh()  # rewritten: the next process loads it
    g(M, Box(X))
    assert (g.compiles, g.loads) == (0, 1)


def test_transformations_trace_through_the_plain_jit(store):
    f = fresh()
    grad = jax.grad(lambda a: f(M, Box(a)).sum())(jnp.asarray(X))
    # d/dx sum (M^-1 x)^2 * 2 = 4 M^-T (M^-1 x)
    np.testing.assert_allclose(grad, 4.0 * np.linalg.solve(M.T, np.linalg.solve(M, X)), rtol=1e-12)
    batch = jax.vmap(lambda a: f(M, Box(a)))(jnp.stack([X, 2 * X]))
    np.testing.assert_allclose(batch[1], 4.0 * EXPECTED, rtol=1e-14)
    assert f.compiles == 0 and not list(store.glob("*.exe"))  # nothing traced is stored


def test_no_store_is_plain_jit(monkeypatch):
    monkeypatch.setattr(_stored, "store_dir", lambda: None)
    f = fresh()
    np.testing.assert_allclose(f(M, Box(X)), EXPECTED, rtol=1e-14)
    assert f.compiles == 0 and f.jitted._cache_size() == 1


def test_a_closure_is_refused():
    def local(x):
        return x

    with pytest.raises(ValueError, match="module-level"):
        _stored.stored_jit(local)


def test_the_folder_stays_under_its_budget(tmp_path):
    for i, size in enumerate([300, 300, 300]):
        path = tmp_path / f"e{i}.exe"
        path.write_bytes(b"x" * size)
        os.utime(path, (1000 + i, 1000 + i))  # e0 is the least recently used
    _stored._prune(tmp_path, 700)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["e1.exe", "e2.exe"]


def test_positional_and_keyword_statics_share_an_executable(store):
    f = fresh()
    a = f(M, Box(X), 3)
    b = f(M, Box(X), power=3)
    np.testing.assert_array_equal(a, b)
    assert f.compiles == 1


CLI = "import sys; from jaxdipole.cli import main; sys.exit(main())"


def run_cli(argv, cache: Path):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("JAX_", "JAXDIPOLE_"))}
    env["JAXDIPOLE_CACHE_DIR"] = str(cache)
    code = f"import sys; sys.argv = {['jaxdipole', *argv]!r}\n" + CLI
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT, timeout=600
    )


@pytest.mark.slow
def test_cli_runs_load_stored_executables_even_after_jax_cached_them(tmp_path):
    """Three `jaxdipole forecast` processes: the first compiles and stores, the second
    loads (the same table); then the stored folder is deleted while JAX's own cache keeps
    its entries, so the third must compile afresh (an executable JAX loaded from its cache
    serialises without its kernels and would crash a fourth), and the fourth loads that."""
    cache = tmp_path / "cache"
    argv = ["forecast", "--no-figures", "--out", str(tmp_path / "o")]
    first = run_cli(argv, cache)
    assert first.returncode == 0, first.stderr
    stored = sorted(cache.rglob("executables/*/*.exe"))
    names = {p.name.rsplit("-", 1)[0] for p in stored}
    assert {"integrals_of", "centre", "growth", "make_separations"} <= names
    second = run_cli(argv, cache)
    assert second.returncode == 0 and second.stdout == first.stdout, second.stderr
    assert sorted(cache.rglob("executables/*/*.exe")) == stored
    for path in stored:
        path.unlink()
    third = run_cli(argv, cache)
    assert third.returncode == 0 and third.stdout == first.stdout, third.stderr
    fourth = run_cli(argv, cache)
    assert fourth.returncode == 0 and fourth.stdout == first.stdout, fourth.stderr
