"""Jackknife regions on a footprint: equal-area cells of the sky drawn from the randoms.

The randoms are the footprint sampled uniformly in solid angle, so equal numbers of them
are equal areas. The sky is cut into ``n_stripes`` declination stripes and stripe k into
m_k right-ascension segments (sum m_k = n_regions, m_k within one of each other); stripe
k's share of the randoms is m_k / n_regions and each segment holds 1 / m_k of its stripe,
so every region holds n_randoms / n_regions randoms up to ties: equal area to
1 / sqrt(n_randoms / n_regions). Right ascension is measured from the middle of the
randoms' widest empty RA interval, so that a footprint across RA = 0 is not cut at 0 and
no segment spans the gap. n_stripes defaults to round(sqrt(n_regions)).

The regions are the same for every redshift bin (sky cells, not volumes): a delete-one
jackknife then gives the covariance between bins as well.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxdipole.errors import ConfigError

# fewer randoms per region than this and the equal-area statement is worse than 10%
MIN_RANDOMS_PER_REGION = 100


@dataclasses.dataclass(frozen=True)
class Regions:
    """Equal-area jackknife regions (module docstring).

    Parameters
    ----------
    ra0_deg : float
        RA origin of the segments (the middle of the randoms' widest RA gap).
    dec_edges_deg : tuple of float
        Stripe edges [n_stripes + 1], the outer two at -90 and 90.
    ra_edges_deg : tuple of tuple of float
        Per stripe, the segments' inner edges in RA - ra0 (mod 360) [m_k - 1].
    """

    ra0_deg: float
    dec_edges_deg: tuple[float, ...]
    ra_edges_deg: tuple[tuple[float, ...], ...]

    @property
    def n_regions(self) -> int:
        """Number of regions."""
        return sum(len(e) + 1 for e in self.ra_edges_deg)

    def as_dict(self) -> dict:
        """JSON-ready (every output that used them records them)."""
        return {
            "n_regions": self.n_regions,
            "ra0_deg": self.ra0_deg,
            "dec_edges_deg": list(self.dec_edges_deg),
            "ra_edges_deg": [list(e) for e in self.ra_edges_deg],
            "rule": "equal numbers of randoms: declination stripes, then RA segments",
        }


def _ra_origin(ra_deg: np.ndarray) -> float:
    ra = np.sort(np.mod(ra_deg, 360.0))
    gaps = np.diff(np.concatenate([ra, [ra[0] + 360.0]]))
    k = int(np.argmax(gaps))
    return float(np.mod(ra[k] + 0.5 * gaps[k], 360.0))


def _quantile_edges(values: np.ndarray, fractions: np.ndarray) -> np.ndarray:
    """Edges between sorted ``values`` at cumulative ``fractions`` (inner edges only), midway
    between neighbours so that no object sits on an edge."""
    v = np.sort(values)
    idx = np.clip(np.round(fractions * len(v)).astype(int), 1, len(v) - 1)
    return 0.5 * (v[idx - 1] + v[idx])


def equal_area_regions(ra_deg, dec_deg, n_regions: int, n_stripes: int | None = None) -> Regions:
    """:class:`Regions` from the randoms' positions (module docstring)."""
    ra_deg, dec_deg = np.asarray(ra_deg, dtype=float), np.asarray(dec_deg, dtype=float)
    if not (isinstance(n_regions, (int, np.integer)) and n_regions >= 2):
        raise ConfigError(f"'jackknife' = {n_regions!r} regions: an integer >= 2", ("jackknife",))
    n = int(n_regions)
    if len(ra_deg) < MIN_RANDOMS_PER_REGION * n:
        raise ConfigError(
            f"'jackknife' = {n} regions: {len(ra_deg)} randoms, fewer than "
            f"{MIN_RANDOMS_PER_REGION} per region (their areas would not be equal to 10%)",
            ("jackknife",),
        )
    n_s = max(1, int(round(np.sqrt(n)))) if n_stripes is None else int(n_stripes)
    n_s = min(n_s, n)
    per = np.full(n_s, n // n_s) + (np.arange(n_s) < n % n_s)
    ra0 = _ra_origin(ra_deg)
    ra = np.mod(ra_deg - ra0, 360.0)
    inner = _quantile_edges(dec_deg, np.cumsum(per)[:-1] / n)
    dec_edges = np.concatenate([[-90.0], inner, [90.0]])
    stripe = np.clip(np.searchsorted(inner, dec_deg, side="right"), 0, n_s - 1)
    ra_edges = []
    for k in range(n_s):
        in_k = ra[stripe == k]
        if len(in_k) < per[k]:
            raise ConfigError(
                f"'jackknife' = {n} regions: declination stripe {k} holds {len(in_k)} randoms "
                f"for {per[k]} regions",
                ("jackknife",),
            )
        ra_edges.append(
            tuple(float(e) for e in _quantile_edges(in_k, np.arange(1, per[k]) / per[k]))
        )
    return Regions(ra0, tuple(float(e) for e in dec_edges), tuple(ra_edges))


def region_index(regions: Regions, ra_deg, dec_deg) -> np.ndarray:
    """The region of each position [n] (int): stripe by declination, segment by RA - ra0;
    every position on the sphere has one."""
    ra = np.mod(np.asarray(ra_deg, dtype=float) - regions.ra0_deg, 360.0)
    inner = np.asarray(regions.dec_edges_deg[1:-1])
    stripe = np.clip(
        np.searchsorted(inner, np.asarray(dec_deg, dtype=float), side="right"), 0, len(inner)
    )
    first = np.cumsum([0] + [len(e) + 1 for e in regions.ra_edges_deg])
    out = np.empty(len(ra), dtype=np.int64)
    for k, edges in enumerate(regions.ra_edges_deg):
        m = stripe == k
        out[m] = first[k] + np.searchsorted(np.asarray(edges), ra[m], side="right")
    return out


def jackknife_covariance(samples) -> np.ndarray:
    """The delete-one jackknife covariance (N - 1)/N sum_k (x_k - xbar)(x_k - xbar)^T of
    ``samples`` [N, p] (the statistic with region k left out), Efron (1982), Eq. (3.6)."""
    x = np.asarray(samples, dtype=float)
    n = len(x)
    dx = x - x.mean(axis=0)
    return (n - 1) / n * dx.T @ dx


def hartlap_factor(n_samples: int, n_data: int) -> float:
    """(N - p - 2) / (N - 1): the factor that makes the inverse of a covariance estimated
    from N samples of a p-vector unbiased (Hartlap, Simon & Schneider 2007, Eq. 17); N is
    taken as the number of jackknife regions."""
    if not n_samples > n_data + 2:
        raise ConfigError(
            f"'jackknife' = {n_samples} regions for the covariance of {n_data} data "
            f"points: needs more than {n_data + 2} regions for an invertible estimate (Hartlap et al. 2007)",
            ("jackknife",),
        )
    return (n_samples - n_data - 2) / (n_samples - 1)
