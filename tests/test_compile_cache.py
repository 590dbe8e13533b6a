"""Start-up: a cheap ``import jaxdipole``, float64 either way round, and the persistent
compilation cache (jaxdipole/_jaxconfig.py): where it lives, what keys its folder, and
that an unreadable entry is recompiled, not fatal. Each case runs in a fresh interpreter,
since the settings take effect when JAX is first loaded."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from jaxdipole import _jaxconfig

ROOT = Path(__file__).resolve().parents[1]


def run_python(code: str, env_extra: dict | None = None, unset=()) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("JAX_", "JAXDIPOLE_"))}
    for name in unset:
        env.pop(name, None)
    env.update(env_extra or {})
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT, timeout=300
    )


def test_import_loads_neither_jax_nor_the_size_stage():
    out = run_python(
        "import sys, json, jaxdipole as jd\n"
        "heavy = [m for m in ('jax', 'galsim', 'matplotlib', 'dask', 'interpax', 'jaxdipole.sizes')"
        " if m in sys.modules]\n"
        "print(json.dumps({'heavy': heavy, 'n_names': len(jd.__all__)}))",
        {"JAXDIPOLE_NO_CACHE": "1"},
    )
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout)
    assert got["heavy"] == [] and got["n_names"] > 40


@pytest.mark.parametrize("jax_first", [pytest.param(False, marks=pytest.mark.slow), True])
def test_float64_whether_jax_is_imported_before_or_after(jax_first):
    first, second = (
        ("import jax", "import jaxdipole as jd")
        if jax_first
        else ("import jaxdipole as jd", "import jax")
    )
    out = run_python(
        f"{first}\n{second}\nimport jax.numpy as jnp\n"
        "print(jnp.ones(2).dtype, jd.growth_rate(jd.PLANCK18_PAPER, jnp.asarray([0.3])).dtype)",
        {"JAXDIPOLE_NO_CACHE": "1"},
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["float64", "float64"]


def test_every_public_name_resolves():
    import jaxdipole as jd

    for name in jd.__all__:
        assert getattr(jd, name) is not None, name
    with pytest.raises(AttributeError, match="no attribute 'nonsense'"):
        jd.nonsense  # noqa: B018


def test_cache_folder_precedence(tmp_path):
    assert _jaxconfig.cache_dir({"JAXDIPOLE_NO_CACHE": "1"}) is None
    assert _jaxconfig.cache_dir({"JAX_COMPILATION_CACHE_DIR": "/x"}) is None  # the user's own
    mine = _jaxconfig.cache_dir({"JAXDIPOLE_CACHE_DIR": str(tmp_path)})
    assert mine.parent == tmp_path and mine.name == _jaxconfig.cache_subfolder()
    default = _jaxconfig.cache_dir({"JAXDIPOLE_NO_CACHE": "0"})
    from platformdirs import user_cache_dir

    assert default.parent == Path(user_cache_dir("jaxdipole")) / "xla"


def test_cache_subfolder_keys_the_toolchain_and_the_instruction_set():
    base = _jaxconfig.cache_subfolder("0.10.2", "0.10.2", "x86_64 avx2 sse4_2")
    assert base != _jaxconfig.cache_subfolder("0.10.3", "0.10.2", "x86_64 avx2 sse4_2")
    assert base != _jaxconfig.cache_subfolder("0.10.2", "0.10.1", "x86_64 avx2 sse4_2")
    assert base != _jaxconfig.cache_subfolder("0.10.2", "0.10.2", "x86_64 avx2 avx512f sse4_2")
    assert base == _jaxconfig.cache_subfolder("0.10.2", "0.10.2", "x86_64 avx2 sse4_2")
    assert base.startswith("jax-0.10.2_jaxlib-0.10.2_x86_64-")


@pytest.mark.slow
def test_the_cache_is_configured_before_jax_loads(tmp_path):
    out = run_python(
        "import jaxdipole, jax\n"
        "print(jax.config.jax_compilation_cache_dir, jax.config.jax_enable_x64)",
        {"JAXDIPOLE_CACHE_DIR": str(tmp_path)},
    )
    assert out.returncode == 0, out.stderr
    folder, x64 = out.stdout.split()
    assert Path(folder) == tmp_path / _jaxconfig.cache_subfolder() and x64 == "True"
    # a folder the user gave JAX before importing jaxdipole is left alone
    out = run_python(
        "import jax\njax.config.update('jax_compilation_cache_dir', '/tmp/theirs')\n"
        "import jaxdipole\nprint(jax.config.jax_compilation_cache_dir)",
        {"JAXDIPOLE_CACHE_DIR": str(tmp_path)},
    )
    assert out.stdout.strip() == "/tmp/theirs", out.stderr


# under an outer jax.jit: JAX's own cache holds it (a bare call of the public function
# is a stored executable, tests/test_stored.py, which JAX's cache never sees)
GROWTH = (
    "import jax, jaxdipole as jd, jax.numpy as jnp\n"
    "f = jax.jit(lambda z: jd.growth_rate(jd.PLANCK18_PAPER, z))\n"
    "print(repr(float(f(jnp.linspace(0.1, 0.5, 7))[3])))"
)


@pytest.mark.slow
def test_an_unreadable_cache_entry_is_recompiled_not_fatal(tmp_path):
    env = {"JAXDIPOLE_CACHE_DIR": str(tmp_path)}
    first = run_python(GROWTH, env)
    assert first.returncode == 0, first.stderr
    entries = sorted(tmp_path.rglob("*-cache"))
    assert entries, "the growth ODE's compilation (~0.5 s) should have been written"
    again = run_python(GROWTH, env)
    assert again.stdout == first.stdout and "Error reading" not in again.stderr
    for i, path in enumerate(entries):  # one truncated, the others garbage
        path.write_bytes(b"" if i == 0 else os.urandom(64))
    broken = run_python(GROWTH, env)
    assert broken.returncode == 0, broken.stderr
    assert broken.stdout == first.stdout
    assert _jaxconfig.UNREADABLE in broken.stderr


def test_discard_unreadable_deletes_the_named_entries(tmp_path, monkeypatch):
    for name in ("jit_growth-aaa-cache", "jit_growth-bbb-cache", "jit_other-ccc-cache"):
        (tmp_path / name).write_bytes(b"x")
    monkeypatch.setattr(_jaxconfig, "cache_dir_in_use", lambda: str(tmp_path))
    message = f"{_jaxconfig.UNREADABLE}jit_growth': error: Error -3 while decompressing data"
    assert _jaxconfig.discard_unreadable([message, "an unrelated warning"]) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["jit_other-ccc-cache"]


def test_unwritable_entries_are_one_note_not_a_warning_each(capsys, recwarn):
    """Two processes sharing a cache make JAX warn once per entry it could not write; the
    CLI prints one note with the count and the first reason, and other warnings pass."""
    import warnings

    from jaxdipole.cli import _CacheWarnings

    with _CacheWarnings():
        for name in ("jit_a", "jit_b", "jit_c"):
            warnings.warn(f"{_jaxconfig.UNWRITABLE}{name}': Timeout: lock held", UserWarning)
        warnings.warn("an unrelated warning", UserWarning)
    err = capsys.readouterr().err
    assert err.count("jaxdipole: note:") == 1 and "3 compilation-cache entries" in err
    assert "Timeout: lock held" in err and _jaxconfig.UNWRITABLE not in err
    assert [str(w.message) for w in recwarn] == ["an unrelated warning"]


CLI = "import sys; from jaxdipole.cli import main; sys.exit(main())"


@pytest.mark.slow
def test_a_second_cli_run_finds_every_compilation_in_the_cache(tmp_path):
    """Two `jaxdipole forecast` processes on one cache: the same table, and the second
    writes nothing new (every compilation worth keeping was found); --no-cache writes none.
    (How much faster the second is: benchmarks/bench_startup.py.)"""
    cache = tmp_path / "cache"
    env = {"JAXDIPOLE_CACHE_DIR": str(cache)}
    argv = f"import sys; sys.argv = ['jaxdipole', 'forecast', '--no-figures', '--out', '{tmp_path}/o']\n"
    first = run_python(argv + CLI, env)
    assert first.returncode == 0, first.stderr

    def entries():  # JAX's cache and the stored executables (tests/test_stored.py)
        return sorted(p.name for p in cache.rglob("*") if p.name.endswith(("-cache", ".exe")))

    written = entries()
    assert len([n for n in written if n.endswith(".exe")]) >= 5
    second = run_python(argv + CLI, env)
    assert second.returncode == 0 and second.stdout == first.stdout
    assert entries() == written
    off = tmp_path / "off"
    none = run_python(
        argv.replace("'--no-figures'", "'--no-figures', '--no-cache'") + CLI,
        {"JAXDIPOLE_CACHE_DIR": str(off)},
    )
    assert none.returncode == 0 and none.stdout == first.stdout
    assert not off.exists()
