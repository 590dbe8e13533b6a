"""Compiled functions kept on disk whole, so that a second process skips tracing too.

JAX's persistent compilation cache (_jaxconfig.py) keeps the XLA executable, but a process
must still trace and lower a function to find its entry: about 2 s of a warm
``jaxdipole forecast`` (benchmarks/README.md). :func:`stored_jit` is ``jax.jit`` that,
called with concrete arguments, keeps the compiled executable in a folder beside JAX's
(``jax.experimental.serialize_executable``) under a key of everything that decides what
the function compiles to:

- the function (module and qualified name) and a digest of the package's own files
  (every ``.py`` and data file under ``jaxdipole/``), so an edited or upgraded package
  never loads an old executable;
- the versions of the libraries traced through (jax, jaxlib, jax-cosmo, interpax,
  equinox, numpy) and of Python, the JAX settings that change tracing (x64, matmul
  precision, dtype promotion), ``XLA_FLAGS``, the device;
- the arguments' pytree structure (static dataclass fields included), every leaf's shape,
  dtype and weak type, and the static arguments' values.

The folder is ``<cache folder>/executables/<jax, jaxlib, CPU subfolder>`` (the same
precedence and the same off switches as the compilation cache: none when the cache is off
or when the user gave JAX a folder of their own). An entry that cannot be read, or whose
key does not match, is compiled again and rewritten (tests/test_stored.py). Entries are
Python pickles, trusted as JAX trusts its own cache folder: the user's own. The folder is
kept under :data:`MAX_BYTES` (oldest use evicted).

Under a transformation (``jax.grad``, ``vmap``, an enclosing ``jit``: any argument a
tracer) the call is plain ``jax.jit``; so is a static argument whose ``repr`` names a
memory address (it has no stable key).

Two things a fresh process needs that a reloaded executable does not bring, each found
as a crash here (tests/test_stored.py's CLI test repeats both): jaxlib's LAPACK kernels,
which JAX registers only when it lowers a linear-algebra operation (:func:`supported`
registers them before any load; an executable calling any other custom-call target is
not stored), and object code that an executable JAX itself loaded from its cache no
longer carries when serialised again (what is stored is compiled with JAX's cache
bypassed, :func:`_compile_fresh`, so JAX's folder holds none of these functions).
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import os
import pickle
import re
import sys
import tempfile
from importlib import metadata
from pathlib import Path

import jax

from jaxdipole import _jaxconfig

FORMAT = 1
MAX_BYTES = 512 << 20
_PACKAGE = Path(__file__).resolve().parent
_LIBRARIES = ("jax", "jaxlib", "jax-cosmo", "interpax", "equinox", "numpy")
_SETTINGS = ("jax_enable_x64", "jax_default_matmul_precision", "jax_numpy_dtype_promotion")


_CUSTOM_CALL = re.compile(r'custom_call_target="([^"]+)"')


@functools.lru_cache(maxsize=1)
def supported() -> bool:
    """Whether this JAX has the two private hooks the store relies on; where either is
    gone, nothing is stored and every call is plain ``jax.jit``.

    - ``jax._src.lax.linalg.initialize_lapack``: JAX registers jaxlib's LAPACK kernels
      only when it lowers a linear-algebra operation, and an executable loaded without
      lowering calls them unregistered and crashes (jax.export calls it for the same
      reason, jax/_src/export/_export.py); called here, once.
    - ``jax._src.compilation_cache.is_cache_used``: bypassed while compiling what is
      stored (:func:`_compile_fresh`).
    """
    try:
        from jax._src import compilation_cache
        from jax._src.lax import linalg

        linalg.initialize_lapack()
        return callable(compilation_cache.is_cache_used)
    except Exception:
        return False


def custom_calls(compiled) -> frozenset[str]:
    """The custom-call targets a compiled executable calls (from its optimised HLO)."""
    return frozenset(_CUSTOM_CALL.findall(compiled.as_text()))


def storable(targets) -> bool:
    """Whether an executable calling ``targets`` can be loaded in a fresh process: only
    LAPACK's kernels are known to be registered before a load (:func:`supported`)."""
    return all(t.startswith("lapack_") for t in targets)


@functools.lru_cache(maxsize=1)
def package_fingerprint() -> str:
    """A digest of every file of the package (sources and data) and of the libraries'
    versions: what a stored executable was built from."""
    h = hashlib.sha256(f"format {FORMAT} python {sys.version}".encode())
    for name in _LIBRARIES:
        try:
            h.update(f"{name} {metadata.version(name)}".encode())
        except metadata.PackageNotFoundError:
            h.update(f"{name} absent".encode())
    for path in sorted(_PACKAGE.rglob("*")):
        if path.is_file() and "__pycache__" not in path.parts and path.suffix != ".pyc":
            h.update(str(path.relative_to(_PACKAGE)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def store_dir() -> Path | None:
    """The folder of stored executables, or None when none is kept (module docstring)."""
    folder = _jaxconfig.own_cache_dir()
    if folder is None or not supported():
        return None
    return folder.parent / "executables" / folder.name


def _prune(folder: Path, max_bytes: int) -> None:
    entries = []
    for path in folder.glob("*.exe"):
        try:
            st = path.stat()
        except OSError:
            continue
        entries.append((st.st_mtime, st.st_size, path))
    total = sum(size for _, size, _ in entries)
    for _, size, path in sorted(entries):
        if total <= max_bytes:
            break
        _unlink(path)
        total -= size


def _write(folder: Path, path: Path, entry: dict) -> None:
    # a unique temporary (not _io's fixed '.partial_' name): two processes, such as the
    # test workers, may write the same entry at once
    folder.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            pickle.dump(entry, fh, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(tmp, path)  # atomic: a concurrent reader sees the old file or the new
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    _prune(folder, MAX_BYTES)


class StoredJit:
    """``jax.jit(fun, static_argnames=...)`` whose executables outlive the process
    (module docstring). Attributes other than the call (``lower``, ``trace``,
    ``eval_shape``) are the jitted function's."""

    def __init__(self, fun, static_argnames=()):
        if "<locals>" in fun.__qualname__:
            # a closure's compiled code depends on what it closes over: no stable key
            raise ValueError(f"stored_jit needs a module-level function, got {fun.__qualname__}")
        self.jitted = jax.jit(fun, static_argnames=static_argnames)
        self.name = f"{fun.__module__}.{fun.__qualname__}"
        params = list(inspect.signature(fun).parameters)
        self._static_names = frozenset(static_argnames)
        # position -> name, so that a static passed either way has one key
        self._static_at = {i: p for i, p in enumerate(params) if p in static_argnames}
        self._loaded: dict = {}
        self.loads = self.compiles = 0
        functools.update_wrapper(self, fun)

    def __getattr__(self, name):
        return getattr(self.jitted, name)

    def _cache_size(self) -> int:
        """Distinct executables this function holds in the process (stored or jitted)."""
        return len(self._loaded) + self.jitted._cache_size()

    def _split(self, args, kwargs):
        dyn_args = tuple(a for i, a in enumerate(args) if i not in self._static_at)
        dyn_kwargs = {k: v for k, v in kwargs.items() if k not in self._static_names}
        named = {self._static_at[i]: a for i, a in enumerate(args) if i in self._static_at}
        named |= {k: v for k, v in kwargs.items() if k in self._static_names}
        statics = tuple(f"{k}={v!r}" for k, v in sorted(named.items()))
        return dyn_args, dyn_kwargs, statics

    def __call__(self, *args, **kwargs):
        folder = store_dir()
        if folder is None:
            return self.jitted(*args, **kwargs)
        dyn_args, dyn_kwargs, statics = self._split(args, kwargs)
        leaves, treedef = jax.tree_util.tree_flatten((dyn_args, dyn_kwargs))
        if any(isinstance(x, jax.core.Tracer) for x in leaves) or any(
            " at 0x" in s for s in statics
        ):
            return self.jitted(*args, **kwargs)
        avals = tuple(str(jax.typeof(x)) for x in leaves)
        local_key = (treedef, avals, statics)
        compiled = self._loaded.get(local_key)
        if compiled is not None:
            return compiled(*dyn_args, **dyn_kwargs)
        key = self.key(treedef, avals, statics)
        path = folder / f"{self.name.rsplit('.', 1)[-1].lstrip('_')}-{key[:32]}.exe"
        compiled = _load(path, key)
        if compiled is not None:
            try:
                out = compiled(*dyn_args, **dyn_kwargs)
            except jax.errors.JaxRuntimeError:
                # a stored executable that does not run here (an XLA runtime that
                # serialises differently): drop it, compile afresh below
                _unlink(path)
                compiled = None
            else:
                self.loads += 1
                self._loaded[local_key] = compiled
                return out
        compiled = _compile_fresh(self.jitted, args, kwargs)
        self.compiles += 1
        _save(folder, path, key, compiled)
        self._loaded[local_key] = compiled
        return compiled(*dyn_args, **dyn_kwargs)

    def key(self, treedef, avals, statics) -> str:
        """The digest naming this call's stored executable (module docstring)."""
        device = jax.devices()[0]
        settings = tuple(str(getattr(jax.config, s, None)) for s in _SETTINGS)
        settings += (os.environ.get("XLA_FLAGS", ""),)
        text = repr(
            (self.name, package_fingerprint(), settings, device.platform, device.device_kind)
            + (str(treedef), avals, statics)
        )
        return hashlib.sha256(text.encode()).hexdigest()


def _unlink(path: Path) -> None:
    try:
        path.unlink()
    except OSError:
        pass


def _load(path: Path, key: str):
    """The executable stored at ``path`` under ``key``, or None (absent, unreadable,
    another key, or calling kernels a fresh process lacks)."""
    from jax.experimental import serialize_executable

    try:
        with open(path, "rb") as fh:
            entry = pickle.load(fh)
    except Exception:  # absent, truncated or foreign: (re)written after the compile
        return None
    try:
        if entry["key"] != key or not storable(entry["custom_calls"]):
            return None
        compiled = serialize_executable.deserialize_and_load(
            entry["executable"], entry["in_tree"], entry["out_tree"]
        )
    except Exception:
        return None
    os.utime(path)  # the eviction's "last used"
    return compiled


def _compile_fresh(jitted, args, kwargs):
    """``jitted.lower(...).compile()`` with JAX's persistent cache bypassed: an
    executable JAX loaded from its cache serialises again without its kernels' object
    code (a later process fails with 'Function ... not found'), so what is stored must be
    compiled here."""
    from jax._src import compilation_cache

    original = compilation_cache.is_cache_used
    compilation_cache.is_cache_used = lambda backend: False
    try:
        return jitted.lower(*args, **kwargs).compile()
    finally:
        compilation_cache.is_cache_used = original


def _save(folder: Path, path: Path, key: str, compiled) -> None:
    from jax.experimental import serialize_executable

    try:
        targets = custom_calls(compiled)
        if not storable(targets):
            return
        executable, in_tree, out_tree = serialize_executable.serialize(compiled)
        entry = {
            "key": key,
            "executable": executable,
            "in_tree": in_tree,
            "out_tree": out_tree,
            "custom_calls": sorted(targets),
        }
        _write(folder, path, entry)
    except Exception:  # a read-only or full disk costs speed, never the result
        pass


def stored_jit(fun=None, *, static_argnames=()):
    """Decorator: :class:`StoredJit` of ``fun`` (``jax.jit``'s ``static_argnames``)."""
    if fun is None:
        return functools.partial(stored_jit, static_argnames=static_argnames)
    if isinstance(static_argnames, str):
        static_argnames = (static_argnames,)
    return StoredJit(fun, tuple(static_argnames))
