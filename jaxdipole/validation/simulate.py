"""Gaussian random-field boxes for the simulation check of the dipole forecast.

A periodic cube of n_side^3 cells of side l_p (Mpc/h), line of sight along the last axis
(plane parallel, n = e_z). In Fourier space, with mu = k_z / k,

    delta_k   Gaussian with power P_m(k, z)
    v_k       = i f calH delta_k k / k^2                     (linear continuity)
    Delta_k   = (b + f mu^2) delta_k                          (paper Eq. Delta: b delta - calH^-1 d_r v.n)
    kappa_k   = (1/(calH r) - 1) v_k . n = (1/(calH r) - 1) i f calH (k_z / k^2) delta_k

(paper Eq. kappa_v), which is the sign and prefactor of xi_dip in signal.py: with
xi(r) = <Delta(x) kappa(x + r)>, its dipole is (1/(2 pi^2)) (1 - 1/(calH r)) f calH
(b + 3f/5) I_nu(|r|) cos(beta). The odd factor k_z is zeroed on the k_z Nyquist plane,
where a real field cannot carry it (lattice.py uses the same lattice).

Noise, two ways (docs/validation.md):
- :func:`cell_noise`: Gaussian kappa noise of variance sigma_kappa^2 in every cell and
  Gaussian shot noise of variance 1/(nbar l_p^3) in Delta: the paper's ``cell`` model.
- :func:`galaxy_noise`: Poisson counts per cell; Delta from the counts, and kappa from the
  galaxies actually present, each with its own Gaussian noise sigma_kappa.

Every draw comes from an explicit ``jax.random`` key; :func:`realisation_key` derives the
key of realisation i from a seed, so a run gives the same fields whatever its chunking.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxdipole._pytree import pytree_dataclass, static_field
from jaxdipole.cosmology import Cosmology
from jaxdipole.errors import ConfigError
from jaxdipole.power import PowerTable, linear_power
from jaxdipole.ranges import is_integer

COUNTS = ("unclustered", "clustered")
KAPPA_GRIDDING = ("sum", "mean")


@pytree_dataclass
class Box:
    """Geometry of a periodic box: n_side cells of l_p_mpc_h on a side (both static).

    Parameters
    ----------
    n_side : int
        Cells per side, even and >= 4; the last axis is the line of sight.
    l_p_mpc_h : float
        The cell's side in Mpc/h.
    """

    n_side: int = static_field()
    l_p_mpc_h: float = static_field()

    def __post_init__(self):
        if not (is_integer(self.n_side) and self.n_side >= 4 and self.n_side % 2 == 0):
            raise ConfigError(f"box n_side = {self.n_side!r}: must be an even integer >= 4")
        object.__setattr__(self, "n_side", int(self.n_side))  # static: hashed as an int
        if not self.l_p_mpc_h > 0:
            raise ConfigError(f"box l_p_mpc_h = {self.l_p_mpc_h!r}: must be > 0")

    @property
    def size_mpc_h(self) -> float:
        """The box's side in Mpc/h."""
        return self.n_side * self.l_p_mpc_h

    @property
    def volume_mpc3_h3(self) -> float:
        """The box's volume in (Mpc/h)^3."""
        return self.size_mpc_h**3

    @property
    def n_cells(self) -> int:
        """Cells in the box, n_side^3."""
        return self.n_side**3

    @property
    def shape(self) -> tuple[int, int, int]:
        """The grid's shape, (n_side, n_side, n_side)."""
        return (self.n_side,) * 3


@pytree_dataclass
class FieldParams:
    """The numbers of one redshift bin that the fields need (scalars, traced).

    b, f; calH_h_mpc and r_mpc_h at the bin centre; sigma_kappa per galaxy (or cell);
    nbar_h3_mpc3 the galaxy density.
    """

    b: jax.Array
    f: jax.Array
    calH_h_mpc: jax.Array
    r_mpc_h: jax.Array
    sigma_kappa: jax.Array
    nbar_h3_mpc3: jax.Array


@pytree_dataclass
class LatticePower:
    """P_m(|k|, z) on the box's rfft lattice [n, n, n//2 + 1] and the mode geometry.

    mu2 = k_z^2 / k^2; kz_over_k2 = k_z / k^2 (h^-1 Mpc), zero at k = 0 and on the k_z
    Nyquist plane. p_mpc3_h3 is zero at k = 0 (the box mean is fixed).
    """

    p_mpc3_h3: jax.Array
    mu2: jax.Array
    kz_over_k2: jax.Array


def lattice_wavenumbers(box: Box):
    """(kx, ky, kz) in h/Mpc broadcastable to the rfft lattice, as NumPy arrays."""
    n, l_p = box.n_side, box.l_p_mpc_h
    k_full = 2 * np.pi * np.fft.fftfreq(n, d=l_p)
    k_half = 2 * np.pi * np.fft.rfftfreq(n, d=l_p)
    return k_full[:, None, None], k_full[None, :, None], k_half[None, None, :]


def make_lattice_power(
    cosmo: Cosmology, box: Box, z, power_table: PowerTable | None = None
) -> LatticePower:
    """Tabulate P_m(|k|, z) on the lattice (explicit input of the field functions)."""
    kx, ky, kz = lattice_wavenumbers(box)
    k2 = kx**2 + ky**2 + kz**2
    k = np.sqrt(k2)
    safe = np.where(k2 > 0, k2, 1.0)
    kz_odd = np.where(np.arange(kz.shape[-1]) == box.n_side // 2, 0.0, kz[0, 0])[None, None, :]
    p = linear_power(cosmo, jnp.asarray(np.where(k > 0, k, 1.0)), z, power_table)
    return LatticePower(
        p_mpc3_h3=jnp.where(k2 > 0, p, 0.0),
        mu2=jnp.asarray(np.where(k2 > 0, kz**2 / safe, 0.0)),
        kz_over_k2=jnp.asarray(np.where(k2 > 0, kz_odd / safe, 0.0)),
    )


def doppler_amplitude(params: FieldParams):
    """(1/(calH r) - 1) f calH in h/Mpc: kappa_k = i amplitude (k_z/k^2) delta_k."""
    return (1.0 / (params.calH_h_mpc * params.r_mpc_h) - 1.0) * params.f * params.calH_h_mpc


def realisation_key(seed: int, index):
    """The key of realisation ``index`` of the run with ``seed`` (independent of chunking)."""
    return jax.random.fold_in(jax.random.PRNGKey(seed), index)


def gaussian_fields(key, box: Box, lp: LatticePower, params: FieldParams):
    """Noise-free (Delta, kappa) on the grid, each [n, n, n] (dimensionless).

    Unit white noise per cell, Fourier transformed, has <|w_k|^2> = n_cells, so scaling by
    sqrt(P / l_p^3) gives cell values with <delta(x) delta(x + r)> = V^-1 sum_k P(k) e^{ikr}.
    """
    white = jax.random.normal(key, box.shape)
    delta_k = jnp.fft.rfftn(white) * jnp.sqrt(lp.p_mpc3_h3 / box.l_p_mpc_h**3)
    big_delta = jnp.fft.irfftn((params.b + params.f * lp.mu2) * delta_k, s=box.shape)
    kappa = jnp.fft.irfftn(1j * doppler_amplitude(params) * lp.kz_over_k2 * delta_k, s=box.shape)
    return big_delta, kappa


def mean_count(box: Box, params: FieldParams):
    """nbar l_p^3: the mean number of galaxies per cell."""
    return params.nbar_h3_mpc3 * box.l_p_mpc_h**3


def poisson_counts(key, rate, shape, n_max: int = 64):
    """Poisson draws of mean ``rate`` (a scalar, or an array of ``shape``) by inverting the CDF.

    jax.random.poisson's rejection loop costs ~30x a normal draw on CPU; for the cell
    rates here (nbar l_p^3 <~ few) the CDF is summed to ``n_max`` terms instead: exact up to
    P(N > n_max), below 1e-8 for rates < 30 at n_max = 64. A scalar rate looks its
    uniform draws up in one CDF table.
    """
    u = jax.random.uniform(key, shape)
    rate = jnp.asarray(rate, dtype=float)
    if rate.ndim == 0:
        n = jnp.arange(n_max)
        log_pmf = n * jnp.log(rate) - rate - jax.scipy.special.gammaln(n + 1.0)
        cdf = jnp.cumsum(jnp.exp(log_pmf))
        return jnp.searchsorted(cdf, u, side="right").astype(float)

    def term(n, carry):
        count, p, cdf = carry
        count = count + (cdf <= u)
        p = p * rate / (n + 1)
        return count, p, cdf + p

    p0 = jnp.exp(-rate)
    count, _, _ = jax.lax.fori_loop(0, n_max, term, (jnp.zeros(shape), p0, p0))
    return count


def cell_noise(key, box: Box, params: FieldParams, big_delta, kappa):
    """The ``cell`` model's data: Delta + Gaussian shot noise (variance 1/(nbar l_p^3)) and
    kappa + Gaussian noise of variance sigma_kappa^2 in every cell.

    Returns (Delta_obs, kappa_obs, kappa_noise); kappa_noise = kappa_obs - kappa.
    """
    k_shot, k_kappa = jax.random.split(key)
    shot = jax.random.normal(k_shot, box.shape) / jnp.sqrt(mean_count(box, params))
    noise = params.sigma_kappa * jax.random.normal(k_kappa, box.shape)
    return big_delta + shot, kappa + noise, noise


def galaxy_noise(
    key, box: Box, params: FieldParams, big_delta, kappa, counts="unclustered", gridding="sum"
):
    """Poisson-sampled galaxies, each with kappa + N(0, sigma_kappa^2), gridded per cell.

    counts:
      'unclustered': N ~ Poisson(nbar l_p^3); Delta_obs = Delta + (N - Nbar)/Nbar. Positions
        carry no clustering, so the Gaussian signal stays exactly Gaussian and the shot
        noise of Delta and the kappa sampling come from the same galaxies.
      'clustered': N ~ Poisson(nbar l_p^3 max(1 + Delta, 0)); Delta_obs = N/Nbar - 1. At
        l_p = 4 Mpc/h, Delta has rms ~1, so the clipping at -1 is not small (it scales the
        mean dipole by P(Delta > -1), see docs/validation.md).
    gridding (how cells with no galaxy enter):
      'sum':  kappa_j = sum_g kappa_g / Nbar, Nbar the realised mean count; empty cells are
        0, the natural weight of a galaxy pair count (noise variance N_j sigma^2 / Nbar^2).
      'mean': kappa_j = mean of the galaxies in cell j, empty cells 0, divided by the
        realised occupied fraction so that the signal is unbiased.
    The sum of N_j Gaussian noises is drawn as sqrt(N_j) sigma z_j, the same distribution.

    Returns (Delta_obs, kappa_obs, kappa_noise), kappa_noise = kappa_obs - kappa.
    """
    if counts not in COUNTS:
        raise ConfigError(f"counts {counts!r}: must be one of {', '.join(COUNTS)}")
    if gridding not in KAPPA_GRIDDING:
        raise ConfigError(
            f"kappa gridding {gridding!r}: must be one of {', '.join(KAPPA_GRIDDING)}"
        )
    k_count, k_kappa = jax.random.split(key)
    lam = mean_count(box, params)
    rate = lam if counts == "unclustered" else lam * jnp.maximum(1.0 + big_delta, 0.0)
    n_gal = poisson_counts(k_count, rate, box.shape)
    nbar_real = jnp.mean(n_gal)
    if counts == "unclustered":
        delta_obs = big_delta + n_gal / nbar_real - 1.0
    else:
        delta_obs = n_gal / nbar_real - 1.0
    z = jax.random.normal(k_kappa, box.shape)
    if gridding == "sum":
        kappa_obs = (n_gal * kappa + jnp.sqrt(n_gal) * params.sigma_kappa * z) / nbar_real
    else:
        occupied = n_gal > 0
        frac = jnp.mean(occupied)
        per_cell = kappa + params.sigma_kappa * z / jnp.sqrt(jnp.where(occupied, n_gal, 1.0))
        kappa_obs = jnp.where(occupied, per_cell, 0.0) / frac
    return delta_obs, kappa_obs, kappa_obs - kappa
