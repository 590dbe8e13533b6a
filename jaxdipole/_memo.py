"""Memoisation of concrete preparation steps, keyed by value.

The forecast's preparation (dipole/prepare.py) rebuilds, for every survey, tables that
depend only on the options, the separations or the cosmology: the Bessel kernels, the
k-integrals. A notebook user who changes one survey number should not pay for them again.
Unlike jax-cosmo's workspace (its issues #140, #145) nothing traced is ever stored: keys
are digests of concrete values, :func:`digest` refuses a tracer, and the callers memoise
only outside any transformation (a traced call computes afresh).
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict

import jax
import numpy as np


class Traced(Exception):
    """A value under a JAX transformation: not memoised."""


def digest(*values) -> str:
    """A hash of pytrees' structure (static fields included) and leaf values."""
    h = hashlib.sha256()
    for value in values:
        leaves, treedef = jax.tree_util.tree_flatten(value)
        h.update(str(treedef).encode())
        for leaf in leaves:
            if isinstance(leaf, jax.core.Tracer):
                raise Traced()
            a = np.asarray(leaf)
            h.update(f"{a.dtype}{a.shape}".encode())
            h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


class Memo:
    """A least-recently-used table of at most ``size`` values built by ``build(*args)``,
    keyed by :func:`digest` of ``args``; a traced argument bypasses it."""

    def __init__(self, build, size: int = 16):
        self._build, self._size = build, size
        self._table: OrderedDict[str, object] = OrderedDict()
        self.hits = self.misses = 0

    def __call__(self, *args):
        try:
            key = digest(*args)
        except Traced:
            return self._build(*args)
        if key in self._table:
            self._table.move_to_end(key)
            self.hits += 1
            return self._table[key]
        self.misses += 1
        value = self._build(*args)
        self._table[key] = value
        if len(self._table) > self._size:
            self._table.popitem(last=False)
        return value

    def clear(self) -> None:
        self._table.clear()
        self.hits = self.misses = 0
