"""Chunk files of the resumable runs (validate.py, sizes_run.py): atomic writes, and the
indices already on disk."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np


def write_atomic(path: Path, arrays: dict) -> None:
    """np.savez to a temporary name, then rename: a kill leaves no half-written chunk
    under a name the run reads (the temporary starts with '.partial_')."""
    tmp = path.with_name(f".partial_{path.name}")
    with open(tmp, "wb") as fh:
        np.savez(fh, **arrays)
    os.replace(tmp, path)


def indices_on_disk(folder: Path, pattern: str, key: str, what: str) -> set[int]:
    """The values of array ``key`` over the files ``pattern`` in ``folder``; an index in two
    files is an error (a run must never hold an item twice)."""
    done: set[int] = set()
    for p in sorted(Path(folder).glob(pattern)):
        with np.load(p) as f:
            idx = set(int(i) for i in f[key])
        if done & idx:
            raise RuntimeError(f"{p}: {what} {sorted(done & idx)[:5]} also in another chunk file")
        done |= idx
    return done
