"""Gauss-Legendre nodes, computed once per order on first use.

NumPy's ``leggauss(n)`` solves an n x n eigenproblem (~45 ms at n = 512); module-level
tables of that size cost every process at import, including the warm ones that never
trace the code using them (jaxdipole/_stored.py).
"""

from __future__ import annotations

import functools

import numpy as np


@functools.cache
def gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights on [-1, 1] (read-only arrays)."""
    x, w = np.polynomial.legendre.leggauss(n)
    x.flags.writeable = w.flags.writeable = False
    return x, w
