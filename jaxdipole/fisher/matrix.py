"""Fisher matrices of the dipole and the clustering multipoles, by autodiff.

For each redshift bin the data vector is the dipole xi_dip(d) (signal.py), the Kaiser
multipoles xi_0, xi_2, xi_4 (multipoles.py), or both, with the Gaussian covariance C of
covariance.py and multipoles.py, cross block included. With theta the free parameters,

    F_ij = sum_bins  d_i x^T C^-1 d_j x      [+ (1/2) Tr(C^-1 d_i C C^-1 d_j C)]

through jax.jacfwd of the jit-compiled model. The bracketed covariance term is optional
and off by default: for a measured two-point function C scales as 1/V while that term
does not, so it adds volume-independent information that a real likelihood of the
estimator does not have (Carron 2013, A&A 551, A88).

Parameters (names as used everywhere, bins numbered from 0):
    f_i      growth rate in bin i (the default target), fiducial f(z) of the cosmology;
    gamma    growth index, f_i = Omega_m(z_i)^gamma for every bin, fiducial 0.55;
    b_i      linear bias in bin i (nuisance), fiducial the survey's b;
    A_i      the kappa response's calibration in bin i (nuisance), fiducial 1: kappa_hat is
             divided by a measured response eta (1 + e), so the measured dipole is
             xi_dip / (1 + e) ~ A_i xi_dip, with a Gaussian prior of the survey's fractional
             response error (Survey.response_error_frac); the dipole's covariance scales as
             A_i^2 and its cross-covariance with the multipoles as A_i;
    sigma8, Omega_c, Omega_b, h, n_s   the cosmology of the linear P_m(k) (and of calH, r
             and the bin volumes); when none of f_i or gamma is free, f follows the cosmology.
f_i and gamma exclude each other. A Gaussian prior of width sigma on any parameter adds
1/sigma^2 to its diagonal.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from jaxdipole._stored import stored_jit
from jaxdipole.constants import GAMMA_FIDUCIAL
from jaxdipole.cosmology import Cosmology, efunc, growth_rate
from jaxdipole.dipole.covariance import covariance_terms
from jaxdipole.dipole.kernels import ForecastIntegrals
from jaxdipole.dipole.prepare import Tables, as_tables, integrals, kernels
from jaxdipole.dipole.signal import doppler_prefactor, xi_dipole
from jaxdipole.errors import FisherError
from jaxdipole.fisher.multipoles import (
    ClusteringIntegrals,
    cross_covariance,
    integrate_clustering,
    jl_tables,
    multipole_covariance,
    multipoles,
)
from jaxdipole.ranges import is_integer
from jaxdipole.survey import SurveyNumbers

COSMO_PARAMS = ("sigma8", "Omega_c", "Omega_b", "h", "n_s")
PROBES = ("dipole", "clustering", "both")


def parameter_names(
    n_bins: int,
    growth: str = "f",
    bias: bool = True,
    cosmology: tuple[str, ...] = (),
    response: tuple[int, ...] = (),
) -> tuple[str, ...]:
    """The free parameters' names, in the order the Fisher matrices use (module docstring).

    Parameters
    ----------
    n_bins : int
        Number of redshift bins.
    growth : {"f", "gamma"}
        f_0, f_1, ... (one growth rate per bin) or the growth index gamma.
    bias : bool
        Add b_0, b_1, ... (the tracer bias per bin).
    cosmology : tuple of str
        Cosmological parameters to free, among sigma8, Omega_c, Omega_b, h, n_s.
    response : tuple of int
        The bins whose kappa response amplitude A_i is free.

    Returns
    -------
    tuple of str
        f_i or gamma, then b_i, then A_i, then the cosmology.
    """
    if growth not in ("f", "gamma"):
        raise FisherError(f"growth parameterisation {growth!r}: must be 'f' or 'gamma'")
    bad = [p for p in cosmology if p not in COSMO_PARAMS]
    if bad:
        raise FisherError(
            f"cosmological parameter(s) {bad}: must be among {', '.join(COSMO_PARAMS)}"
        )
    names = [f"f_{i}" for i in range(n_bins)] if growth == "f" else ["gamma"]
    if bias:
        names += [f"b_{i}" for i in range(n_bins)]
    bad = [i for i in response if not (is_integer(i) and 0 <= i < n_bins)]
    if bad:
        raise FisherError(f"response amplitudes for bins {bad}: bins are 0..{n_bins - 1}")
    names += [f"A_{int(i)}" for i in response]
    return tuple(names) + tuple(cosmology)


def omega_m_z(cosmo: Cosmology, z):
    """Omega_m(z) = Omega_m (1 + z)^3 / E(z)^2."""
    return cosmo.Omega_m * (1.0 + z) ** 3 / efunc(cosmo, z) ** 2


def check_names(names, n_bins: int) -> None:
    allowed = (
        {f"f_{i}" for i in range(n_bins)}
        | {f"b_{i}" for i in range(n_bins)}
        | {f"A_{i}" for i in range(n_bins)}
        | {"gamma"}
        | set(COSMO_PARAMS)
    )
    bad = [n for n in names if n not in allowed]
    if bad:
        raise FisherError(
            f"parameter(s) {bad}: not among f_i, b_i, A_i (i < {n_bins}), gamma, {', '.join(COSMO_PARAMS)}"
        )
    if len(set(names)) != len(names):
        raise FisherError(f"parameters {list(names)}: a name repeats")
    if "gamma" in names and any(n.startswith("f_") for n in names):
        raise FisherError("parameters: gamma and f_i both free; gamma fixes every f_i, choose one")


def fiducial_values(names, cosmo: Cosmology, numbers: SurveyNumbers, z_mid) -> np.ndarray:
    vals = []
    numbers = jax.tree.map(np.asarray, numbers)  # eager indexing of a JAX array compiles
    for n in names:
        if n == "gamma":
            vals.append(GAMMA_FIDUCIAL)
        elif n.startswith("f_"):
            vals.append(float(numbers.f[int(n[2:])]))
        elif n.startswith("b_"):
            vals.append(float(numbers.b[int(n[2:])]))
        elif n.startswith("A_"):
            vals.append(1.0)
        else:
            vals.append(float(getattr(cosmo, n)))
    return np.array(vals)


@dataclasses.dataclass(frozen=True)
class FisherSetup:
    """What the Fisher matrix is of (all static under jit).

    Parameters
    ----------
    names : tuple of str
        The free parameters (:func:`parameter_names`).
    probe : {"dipole", "clustering", "both"}
        The data vector: the dipole, the Kaiser multipoles xi_0, xi_2, xi_4, or both.
    noise : {"galaxy", "cell"}
        The kappa noise model (ForecastOptions.noise).
    kappa_shot : bool
        Add Xi_4 to the dipole's covariance.
    cross : bool
        Keep the clustering-dipole cross-covariance (probe "both").
    cov_term : bool
        Add (1/2) Tr(C^-1 dC C^-1 dC) (off by default: see the module docstring).
    d_min_dipole_mpc_h, d_min_clustering_mpc_h : float or None
        Each probe's scale cut in Mpc/h: separations below it are dropped (None: all kept).
    """

    names: tuple[str, ...]
    probe: str = "both"
    noise: str = "galaxy"
    kappa_shot: bool = False
    cross: bool = True
    cov_term: bool = False
    d_min_dipole_mpc_h: float | None = None
    d_min_clustering_mpc_h: float | None = None

    def __post_init__(self):
        if self.probe not in PROBES:
            raise FisherError(f"probe {self.probe!r}: must be one of {', '.join(PROBES)}")

    @property
    def varies_cosmology(self) -> bool:
        """Whether a cosmological parameter is free (the integrals then follow theta)."""
        return any(n in COSMO_PARAMS for n in self.names)


def data_mask(setup: FisherSetup, d_mpc_h):
    """1 for the data-vector entries each probe's scale cut keeps, 0 for the others:
    [n_d] (dipole), [3 n_d] (clustering, l-major) or [4 n_d] (both: dipole first)."""
    d = jnp.asarray(d_mpc_h)

    def keep(d_min):
        return jnp.ones_like(d) if d_min is None else (d >= d_min - 1e-9).astype(d.dtype)

    dip, clu = keep(setup.d_min_dipole_mpc_h), jnp.tile(keep(setup.d_min_clustering_mpc_h), 3)
    if setup.probe == "dipole":
        return dip
    return clu if setup.probe == "clustering" else jnp.concatenate([dip, clu])


def _apply(theta, setup: FisherSetup, cosmo: Cosmology, numbers: SurveyNumbers, z_mid):
    """The cosmology, survey numbers and response amplitudes [n_bins] at ``theta``."""
    vals = dict(zip(setup.names, theta))
    n_bins = numbers.b.shape[0]
    cosmo = dataclasses.replace(cosmo, **{p: vals[p] for p in COSMO_PARAMS if p in vals})
    if "gamma" in vals:
        f = omega_m_z(cosmo, z_mid) ** vals["gamma"]
    elif any(n.startswith("f_") for n in setup.names) or not setup.varies_cosmology:
        f = jnp.stack([vals.get(f"f_{i}", numbers.f[i]) for i in range(n_bins)])
    else:
        f = growth_rate(cosmo, z_mid)
    b = jnp.stack([vals.get(f"b_{i}", numbers.b[i]) for i in range(n_bins)])
    amp = jnp.stack([jnp.asarray(vals.get(f"A_{i}", 1.0), dtype=b.dtype) for i in range(n_bins)])
    return cosmo, dataclasses.replace(numbers, b=b, f=f), amp


def model(
    theta, setup: FisherSetup, cosmo, numbers, z_edges, integ, ci: ClusteringIntegrals, tables, jl
):
    """Data vector [n_bins, n_data] and covariance [n_bins, n_data, n_data] at ``theta``.

    ``integ`` and ``ci`` are the k-integrals at the fiducial cosmology; when a cosmological
    parameter is free they are rebuilt from the cosmology at ``theta`` with the same
    ``tables`` (:class:`~jaxdipole.dipole.prepare.Tables`: k-grid, P(k) table, shell width)
    and j_l table ``jl``. A tabulated P(k) does not follow the cosmology, so it is refused
    then.
    """
    z_edges = jnp.asarray(z_edges)
    z_mid = 0.5 * (z_edges[1:] + z_edges[:-1])
    cosmo, nums, resp = _apply(theta, setup, cosmo, numbers, z_mid)
    if setup.varies_cosmology:
        tables = as_tables(tables)
        if tables is None:
            raise FisherError(
                "cosmological parameters free: pass the tables the integrals were built with"
            )
        if not getattr(tables.power_table, "follows_cosmology", True):
            raise FisherError(
                f"cosmological parameters {[n for n in setup.names if n in COSMO_PARAMS]} free with a "
                "tabulated P(k): the table does not follow the cosmology; use power 'eh'"
            )
        # the footprint's window is geometry at the fiducial distances: held fixed
        windows = {
            "pair_window": integ.pair_window,
            "xi2_window_correction": integ.xi2_window_correction,
            "xi1_window": integ.xi1_window,
        }
        integ = dataclasses.replace(integrals(cosmo, z_edges, integ.d_mpc_h, tables), **windows)
        if setup.probe != "dipole":
            ci = integrate_clustering(kernels(cosmo, z_edges, integ.d_mpc_h, tables), jl)
    n_bins, n_d = integ.i_nu.shape[0], integ.i_nu.shape[-1]
    vol = integ.vol_per_deg2_mpc3_h3 * nums.area_deg2
    b, f, nbar = nums.b, nums.f, nums.nbar_h3_mpc3
    parts, blocks = [], None
    if setup.probe in ("dipole", "both"):
        parts.append(resp[:, None] * xi_dipole(nums, integ))
        c_dip = resp[:, None, None] ** 2 * covariance_terms(nums, integ, setup.noise).total(
            setup.kappa_shot
        )
    if setup.probe in ("clustering", "both"):
        parts.append(multipoles(b, f, ci).reshape(n_bins, 3 * n_d))
        width = nums.l_p_mpc_h if ci.shell_width_mpc_h is None else ci.shell_width_mpc_h
        c_mp = multipole_covariance(b, f, nbar, vol, integ.d_mpc_h, width, ci)
        c_mp = c_mp.transpose(0, 1, 3, 2, 4).reshape(n_bins, 3 * n_d, 3 * n_d)
    if setup.probe == "dipole":
        blocks = c_dip
    elif setup.probe == "clustering":
        blocks = c_mp
    else:
        amp = doppler_prefactor(integ, nums) * f * integ.calH_h_mpc
        cx = resp[:, None, None] * cross_covariance(b, f, nbar, vol, amp, ci).reshape(
            n_bins, 3 * n_d, n_d
        )  # rows xi_l(d), cols xi_dip(d')
        cx = cx if setup.cross else jnp.zeros_like(cx)
        top = jnp.concatenate([c_dip, cx.transpose(0, 2, 1)], axis=2)
        bottom = jnp.concatenate([cx, c_mp], axis=2)
        blocks = jnp.concatenate([top, bottom], axis=1)
    return jnp.concatenate(parts, axis=1), blocks


@stored_jit(static_argnames=("setup",))
def fisher_per_bin(
    theta: ArrayLike,
    setup: FisherSetup,
    cosmo: Cosmology,
    numbers: SurveyNumbers,
    z_edges: ArrayLike,
    integ: ForecastIntegrals,
    ci: ClusteringIntegrals | None,
    tables: Tables | None = None,
    jl: jax.Array | None = None,
) -> jax.Array:
    """F per redshift bin, F_ij = d_i x^T C^-1 d_j x (+ the optional covariance term), by
    jax.jacfwd of the jit-compiled model (module docstring).

    Parameters
    ----------
    theta : array_like
        The parameters' values, [n_par], in ``setup.names`` order (the fiducial).
    setup : FisherSetup
        What the matrix is of.
    cosmo : Cosmology
        The fiducial cosmology.
    numbers : SurveyNumbers
        The fiducial survey numbers.
    z_edges : array_like
        Redshift bin edges, [n_bins + 1].
    integ : ForecastIntegrals
        The dipole's k-integrals at the fiducial cosmology.
    ci : ClusteringIntegrals or None
        The multipoles' integrals (None for the dipole alone).
    tables : Tables or None
        The k-grid and spectra, to rebuild the integrals when a cosmological parameter is
        free.
    jl : jax.Array or None
        The multipoles' spherical Bessel table, likewise.

    Returns
    -------
    jax.Array
        [n_bins, n_par, n_par]; sum over bins for independent bins. Priors are not in it.
    """
    fun = lambda t: model(t, setup, cosmo, numbers, z_edges, integ, ci, tables, jl)  # noqa: E731
    x, cov = fun(theta)
    # scale cuts: the dropped entries get no derivative and a unit, uncorrelated variance,
    # which is the Fisher matrix of the kept entries alone, without changing shapes
    m = data_mask(setup, integ.d_mpc_h)
    mm = m[:, None] * m[None, :]
    cov = cov * mm + jnp.diag(1.0 - m)
    jac = jax.jacfwd(lambda t: fun(t)[0])(theta) * m[:, None]  # [n_bins, n_data, n_par]
    chol = jnp.linalg.cholesky(cov)
    a = jax.scipy.linalg.solve_triangular(chol, jac, lower=True)
    fisher = jnp.einsum("bip,biq->bpq", a, a)
    if setup.cov_term:
        dcov = (
            jax.jacfwd(lambda t: fun(t)[1])(theta) * mm[..., None]
        )  # [n_bins, n_data, n_data, n_par]
        m = jnp.linalg.solve(cov[..., None, :, :], jnp.moveaxis(dcov, -1, 1))  # C^-1 dC_p
        fisher = fisher + 0.5 * jnp.einsum("bpij,bqji->bpq", m, m)
    return fisher


def add_priors(fisher, names, priors: dict[str, float] | None):
    """F + diag(1/sigma^2) for the parameters named in ``priors`` (others untouched)."""
    if not priors:
        return np.asarray(fisher)
    f = np.array(fisher, dtype=float)
    for name, sigma in priors.items():
        if name not in names:
            raise FisherError(f"prior on {name!r}: not a free parameter ({', '.join(names)})")
        if not (np.isfinite(sigma) and sigma > 0):
            raise FisherError(f"prior on {name!r}: width {sigma!r} must be finite and > 0")
        i = names.index(name)
        f[i, i] += 1.0 / sigma**2
    return f


@dataclasses.dataclass(frozen=True)
class FisherErrors:
    """Marginalised and conditional 1-sigma errors, the parameter covariance and correlation."""

    names: tuple[str, ...]
    marginal: np.ndarray
    conditional: np.ndarray
    covariance: np.ndarray
    correlation: np.ndarray


def invert_fisher(
    fisher: ArrayLike, names: tuple[str, ...], degeneracy_tol: float = 1e-10
) -> FisherErrors:
    """Errors from F, or a :class:`FisherError` naming the unconstrained combination.

    F is scaled to unit diagonal first; an eigenvalue below ``degeneracy_tol`` times the
    largest means a direction F cannot see (to double-precision rounding, ~1e-16).

    Parameters
    ----------
    fisher : array_like
        The Fisher matrix, [n_par, n_par] (symmetrised here).
    names : tuple of str
        One name per row.
    degeneracy_tol : float
        The smallest eigenvalue of the unit-diagonal F, relative to the largest, taken as
        information.

    Returns
    -------
    FisherErrors
        ``marginal`` (sqrt of diag F^-1) and ``conditional`` (1/sqrt(diag F)) 1-sigma errors,
        the parameter ``covariance`` F^-1 and its ``correlation``, in ``names`` order.
    """
    f = np.asarray(fisher, dtype=float)
    if f.ndim != 2 or f.shape[0] != f.shape[1] or f.shape[0] != len(names):
        raise FisherError(
            f"Fisher matrix of shape {f.shape}: must be square, one row per parameter "
            f"({len(names)} names)"
        )
    f = 0.5 * (f + f.T)
    diag = np.diag(f)
    if np.any(~np.isfinite(f)):
        raise FisherError("Fisher matrix has non-finite entries: check the survey numbers")
    zero = [n for n, v in zip(names, diag) if not v > 0]
    if zero:
        raise FisherError(
            f"no information on {', '.join(zero)}: these parameters do not change the data"
        )
    s = np.sqrt(diag)
    fn = f / np.outer(s, s)
    w, v = np.linalg.eigh(fn)
    if w[0] < degeneracy_tol * w[-1]:
        vec = v[:, 0] / np.max(np.abs(v[:, 0]))
        combo = " ".join(f"{c:+.2f}*{n}" for c, n in zip(vec, names) if abs(c) > 0.05)
        raise FisherError(
            f"Fisher matrix is degenerate: the combination [{combo}] (each parameter in units of its conditional "
            f"error) is unconstrained (eigenvalue ratio {w[0] / w[-1]:.1e}); fix a parameter, add a prior "
            "(e.g. on b) or add the clustering multipoles"
        )
    cov = np.linalg.inv(fn) / np.outer(s, s)
    marg = np.sqrt(np.diag(cov))
    return FisherErrors(
        names=tuple(names),
        marginal=marg,
        conditional=1.0 / s,
        covariance=cov,
        correlation=cov / np.outer(marg, marg),
    )


def clustering_integrals(cosmo, z_edges, d_mpc_h, tables):
    """The multipole integrals at ``cosmo`` and the j_l table they used (``tables``: the
    :class:`~jaxdipole.dipole.prepare.Tables` of the dipole's integrals, or a k-grid)."""
    tables = as_tables(tables)
    jl = jl_tables(tables.kgrid.k_h_mpc, d_mpc_h, tables.shell_width_mpc_h)
    z_edges, d = np.asarray(z_edges, dtype=float), np.asarray(d_mpc_h, dtype=float)
    return _clustering(cosmo, z_edges, d, tables, jl), jl


@stored_jit
def _clustering(cosmo, z_edges, d_mpc_h, tables, jl):
    return integrate_clustering(kernels(cosmo, z_edges, d_mpc_h, tables), jl)
