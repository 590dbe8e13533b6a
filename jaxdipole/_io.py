"""Files of the resumable and long runs (validate, sizes, kappa, compare): atomic writes,
the lock that keeps a folder to one process, the manifest that keeps it to one
configuration, and the indices already on disk."""

from __future__ import annotations

import contextlib
import functools
import hashlib
import inspect
import json
import os
import zipfile
from pathlib import Path

import numpy as np

from jaxdipole._version import __version__
from jaxdipole.errors import RunStateError


def _partial(path: Path) -> Path:
    return path.with_name(f".partial_{path.name}")


@contextlib.contextmanager
def _replacing(path: Path):
    """A temporary name beside ``path`` to write, renamed onto ``path`` at the end; a
    failed write (a full disk, a file-size limit) removes it and leaves ``path`` as it
    was, so a resume never reads half a file."""
    tmp = _partial(Path(path))
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(exc, OSError) and exc.filename is None:
            # a full disk or a file-size limit fails a write() that names no file
            raise OSError(exc.errno, f"{exc.strerror} while writing", str(path)) from None
        raise


def write_atomic(path: Path, arrays: dict) -> None:
    """np.savez to a temporary name, then rename: a kill leaves no half-written chunk
    under a name the run reads (the temporary starts with '.partial_'). Every file records
    the version that wrote it (array ``jaxdipole_version``); readers take arrays by name."""
    arrays = {"jaxdipole_version": np.asarray(__version__), **arrays}
    with _replacing(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **arrays)


def write_text_atomic(path: Path, text: str) -> None:
    """Text to a temporary name, then rename (see :func:`write_atomic`)."""
    with _replacing(path) as tmp:
        tmp.write_text(text)


def save_npy_atomic(path: Path, array) -> None:
    """np.save to a temporary name, then rename (see :func:`write_atomic`)."""
    with _replacing(path) as tmp, open(tmp, "wb") as fh:
        np.save(fh, array)


LOCK_NAME = ".jaxdipole.lock"


@contextlib.contextmanager
def run_lock(out, what: str = "run"):
    """Hold folder ``out`` for this process: a second process (or a second call in this
    one) on the same folder is refused at once, naming the holder, instead of writing
    beside it. The lock is the operating system's (filelock: flock on POSIX), so a
    killed holder, even by SIGKILL, frees the folder."""
    from filelock import FileLock, Timeout

    out = Path(out)
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    lock = FileLock(out / LOCK_NAME, timeout=0, is_singleton=False)
    owner = out / f"{LOCK_NAME}.owner"
    try:
        lock.acquire()
    except Timeout:
        try:
            holder = owner.read_text().strip()
        except OSError:
            holder = "another process"
        raise RunStateError(
            f"{out}: in use by {holder}; wait for it to finish (or stop it) and run the "
            "same command again, or use another 'out' folder",
            fields=("out",),
        ) from None
    remove = False
    try:
        owner.write_text(f"the jaxdipole {what} of process {os.getpid()}\n")
        yield
    except BaseException:
        # refused input (nothing written yet) leaves no folder it did not find
        remove = created and {p.name for p in out.iterdir()} <= {LOCK_NAME, owner.name}
        raise
    finally:
        lock.release()
        if remove:
            for path in (owner, out / LOCK_NAME):
                with contextlib.suppress(OSError):
                    path.unlink()
            with contextlib.suppress(OSError):
                out.rmdir()


def holds_run_folder(what: str, arg: str = "out"):
    """Decorator: the call holds :func:`run_lock` on its argument ``arg`` throughout."""

    def decorate(fn):
        signature = inspect.signature(fn)

        @functools.wraps(fn)
        def wrapper(*args, **kwargs):
            out = signature.bind(*args, **kwargs).arguments[arg]
            with run_lock(out, what):
                return fn(*args, **kwargs)

        return wrapper

    return decorate


def write_manifest(
    path: Path,
    identity: dict,
    ignore: tuple[str, ...] = (),
    what: str = "run",
    *,
    results: tuple[str, ...],
) -> None:
    """Record a run's configuration at ``path``; if the folder already holds a run whose
    configuration differs in any key outside ``ignore``, refuse with the keys that differ.

    ``results``: glob patterns, relative to the manifest's folder, of the files a run of
    this kind writes its results to. The manifest binds the folder only while one of them
    exists: a manifest with no result beside it (left by a run refused or killed before
    its first result) is replaced, so the corrected command is not refused; a folder that
    holds results but no manifest is refused, since nothing says which settings made them
    (reusing them could mix two runs)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    held = first_result(path.parent, results, exclude=path)
    if path.exists():
        try:
            theirs = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise RunStateError(
                f"{path}: unreadable run manifest ({exc}); use another 'out' folder",
                fields=("out",),
            ) from None
        keys = sorted(
            k
            for k in set(identity) | set(theirs)
            if k not in ignore and theirs.get(k) != identity.get(k)
        )
        if keys and held is not None:
            diff = ", ".join(
                f"{k}: {theirs.get(k)!r} on disk, {identity.get(k)!r} now" for k in keys
            )
            raise RunStateError(
                f"{path.parent} holds a {what} with different settings ({diff}); "
                "use another 'out' folder or the same settings",
                fields=("out",),
            )
    elif held is not None:
        raise RunStateError(
            f"{path.parent} holds results of a {what} ({held}) but no {path.name} saying "
            "which settings made them; use another 'out' folder, or delete those results to "
            "start again",
            fields=("out",),
        )
    write_text_atomic(path, json.dumps(identity, indent=1))


def first_result(folder: Path, patterns: tuple[str, ...], exclude: Path | None = None):
    """The first file under ``folder`` matching one of the glob ``patterns`` (not
    ``exclude``, not a lock or temporary file), or None."""
    for pattern in patterns:
        for p in sorted(Path(folder).glob(pattern)):
            if p.is_file() and p != exclude and not p.name.startswith("."):
                return p
    return None


def read_chunk(path: Path, keys, what: str) -> dict[str, np.ndarray]:
    """Arrays ``keys`` of one chunk file; a file that cannot be read (truncated, empty,
    corrupted, missing an array) is a RunStateError that names it and how to repair it:
    its items are never skipped or mixed, they are recomputed once it is gone."""
    try:
        with np.load(path) as f:
            return {k: f[k] for k in keys}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as exc:
        raise RunStateError(
            f"{path}: unreadable chunk of {what} ({type(exc).__name__}: {exc}); delete it "
            f"(rm {path}) and rerun the same command, which recomputes its {what}"
        ) from None


def indices_on_disk(folder: Path, pattern: str, key: str, what: str) -> set[int]:
    """The values of array ``key`` over the files ``pattern`` in ``folder``; an index in two
    files is an error (a run must never hold an item twice)."""
    done: set[int] = set()
    for p in sorted(Path(folder).glob(pattern)):
        idx = set(int(i) for i in read_chunk(p, (key,), what)[key])
        if done & idx:
            raise RunStateError(
                f"{p}: {what} {sorted(done & idx)[:5]} also in another chunk file; delete one "
                f"of the two (rm {p}) and rerun the same command"
            )
        done |= idx
    return done


def file_sha256(path) -> str:
    """The SHA-256 of a file's bytes, read in 1 MiB blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
