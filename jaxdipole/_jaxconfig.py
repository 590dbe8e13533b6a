"""JAX settings the package needs, made without importing JAX: float64 and the persistent
compilation cache.

``import jaxdipole`` must stay cheap (JAX alone takes ~2 s to import here), so the settings
go into JAX's own environment variables when JAX is not loaded yet (JAX reads them when it
is) and through ``jax.config`` when it is.

The compilation cache keeps XLA executables on disk, so that a second process (a second
CLI run, a new notebook kernel) loads what the first compiled instead of compiling it again.
Where it lives, in this order:

- ``JAXDIPOLE_NO_CACHE`` set to anything but '' or '0': no cache (the CLI's ``--no-cache``);
- ``JAX_COMPILATION_CACHE_DIR`` (JAX's own variable), or a folder already given to
  ``jax.config`` before ``import jaxdipole``: the user's choice, left alone;
- ``JAXDIPOLE_CACHE_DIR``: that folder;
- else platformdirs' per-user cache folder, ``<user cache>/jaxdipole/xla``.

Inside the folder each (jax, jaxlib, machine) gets a subfolder of its own
(:func:`cache_subfolder`). JAX keys every entry by the computation, the jaxlib version, the
platform and the XLA flags, but not by the host CPU's instruction set, and XLA compiles CPU
code for the host's: a home folder shared between machines must not hand one machine's
AVX-512 code to another. An entry that cannot be read (truncated, corrupt) is recompiled,
with JAX's warning (tests/test_compile_cache.py); the CLI then deletes it so that the next
run writes it afresh (:func:`discard_unreadable`).
"""

from __future__ import annotations

import hashlib
import os
import platform
import sys
from importlib import metadata
from pathlib import Path

# the forecast's compilations take 0.2-6 s, a load ~10 ms; the many tiny ones (eager
# operations, ~30 ms) are not worth a file each
_CACHE_SETTINGS = {
    "jax_persistent_cache_min_compile_time_secs": 0.1,
    "jax_persistent_cache_min_entry_size_bytes": -1,
}
# a per-user folder must not grow without bound: JAX evicts the least recently used
CACHE_MAX_BYTES = 1 << 30


def _version(package: str) -> str:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return "unknown"


def _cpu_flags() -> str:
    """The host CPU's instruction-set flags (Linux /proc/cpuinfo), or '' where unknown."""
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as fh:
            for line in fh:
                if line.startswith(("flags", "Features")):
                    return " ".join(sorted(line.split(":", 1)[1].split()))
    except OSError:
        pass
    return ""


def cache_subfolder(
    jax_version: str | None = None, jaxlib_version: str | None = None, cpu: str | None = None
) -> str:
    """'jax-<v>_jaxlib-<v>_<machine>-<hash of the CPU flags>': one folder per toolchain and
    instruction set (arguments default to this process's)."""
    jax_version = _version("jax") if jax_version is None else jax_version
    jaxlib_version = _version("jaxlib") if jaxlib_version is None else jaxlib_version
    cpu = f"{platform.machine()} {_cpu_flags()}" if cpu is None else cpu
    digest = hashlib.sha256(cpu.encode()).hexdigest()[:12]
    machine = (cpu.split() or ["unknown"])[0]
    return f"jax-{jax_version}_jaxlib-{jaxlib_version}_{machine}-{digest}"


def cache_dir(environ=None) -> Path | None:
    """The compilation-cache folder this process uses (module docstring), or None when the
    cache is off or the user gave JAX a folder of their own."""
    env = os.environ if environ is None else environ
    if env.get("JAXDIPOLE_NO_CACHE", "") not in ("", "0"):
        return None
    if env.get("JAX_COMPILATION_CACHE_DIR"):
        return None
    if environ is None and "jax" in sys.modules:
        import jax

        if jax.config.jax_compilation_cache_dir:
            return None
    base = env.get("JAXDIPOLE_CACHE_DIR")
    if not base:
        from platformdirs import user_cache_dir

        base = os.path.join(user_cache_dir("jaxdipole"), "xla")
    return Path(base) / cache_subfolder()


def _apply(settings: dict) -> None:
    if "jax" in sys.modules:
        import jax

        for name, value in settings.items():
            jax.config.update(name, value)
    else:
        for name, value in settings.items():
            os.environ[name.upper()] = "" if value is None else str(value)


# the folder configure() gave JAX (None: the cache is off or the folder is the user's own)
_OWN: list[Path | None] = [None]


def configure() -> None:
    """float64 and, unless turned off, the compilation cache (called on ``import jaxdipole``)."""
    settings = {"jax_enable_x64": True}
    folder = cache_dir()
    _OWN[0] = folder
    if folder is not None:
        settings |= _CACHE_SETTINGS
        settings["jax_compilation_cache_dir"] = str(folder)
        settings["jax_compilation_cache_max_size"] = CACHE_MAX_BYTES
    _apply(settings)


def disable_cache() -> None:
    """Turn the compilation cache off for this process (before its first compilation)."""
    os.environ["JAXDIPOLE_NO_CACHE"] = "1"
    if cache_dir_in_use() is not None:
        _apply({"jax_compilation_cache_dir": None})


def own_cache_dir() -> Path | None:
    """The folder :func:`configure` gave JAX, while JAX still uses it (None: the cache is
    off, or the folder is one the user chose; jaxdipole then keeps nothing of its own)."""
    folder = _OWN[0]
    if folder is None or os.environ.get("JAXDIPOLE_NO_CACHE", "") not in ("", "0"):
        return None
    return folder if cache_dir_in_use() == str(folder) else None


def cache_dir_in_use() -> str | None:
    """The folder JAX will cache in, as configured now (None: no cache)."""
    if "jax" in sys.modules:
        import jax

        return jax.config.jax_compilation_cache_dir
    return os.environ.get("JAX_COMPILATION_CACHE_DIR") or None


UNREADABLE = "Error reading persistent compilation cache entry for '"
# JAX's warning when an entry cannot be written (a second process writing or evicting in the
# same folder holds its lock): the run is unaffected, the entry is compiled again next time
UNWRITABLE = "Error writing persistent compilation cache entry for '"


def discard_unreadable(messages) -> int:
    """Delete the cache entries JAX could not read (``messages``: its warnings' texts, which
    name the computation), so that the next run writes them afresh; returns how many."""
    folder = cache_dir_in_use()
    if folder is None:
        return 0
    removed = 0
    for text in messages:
        if UNREADABLE not in text:
            continue
        name = text.split(UNREADABLE, 1)[1].split("'", 1)[0]
        for path in Path(folder).glob(f"{name}-*"):
            try:
                path.unlink()
                removed += 1
            except OSError:
                pass
    return removed
