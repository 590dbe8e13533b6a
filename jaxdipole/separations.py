"""Separation bins and which bin each separation falls in: used alike by the box estimator
(validation/), the catalogue estimator (measure/) and the footprint expectation, so it
stands below all of them."""

from __future__ import annotations

import numpy as np

from jaxdipole.errors import ConfigError


def bin_membership(r_mpc_h, d_mpc_h, width_mpc_h):
    """Index of the separation bin [d - w/2, d + w/2) holding each |r|, len(d) if none.

    A relative tolerance of 1e-9 keeps lags that sit exactly on an edge (lattice points
    often do) on the same side whatever the rounding. One search over the sorted lower
    edges (memory of the size of ``r``, so that the catalogue estimator's pair lists can
    use it); an |r| that two bins would both hold is an error.
    """
    r = np.asarray(r_mpc_h, dtype=float)
    d = np.asarray(d_mpc_h, dtype=float)
    eps = 1e-9 * width_mpc_h
    order = np.argsort(d, kind="stable")
    lo = d[order] - 0.5 * width_mpc_h - eps
    hi = d[order] + 0.5 * width_mpc_h - eps
    pos = np.searchsorted(lo, r, side="right") - 1
    safe = np.clip(pos, 0, len(d) - 1)
    inside = (pos >= 0) & (r < hi[safe])
    twice = inside & (pos >= 1) & (r < hi[np.clip(pos - 1, 0, len(d) - 1)])
    if np.any(twice):
        raise ConfigError(f"separation bins overlap: d = {d.tolist()} with width {width_mpc_h}")
    return np.where(inside, order[safe], len(d))
