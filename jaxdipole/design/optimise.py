"""Survey optimisation: optax over an unconstrained reparameterisation of the design.

Cost model (docs/fisher.md, "Survey optimisation"): the number of spectra is fixed,

    N_spec = area_deg2 x n(r < m_lim; bins' z range) per deg^2 = the preset's,

so a fainter limit buys a smaller area. Design variables: the magnitude limit m_lim
(the area follows from the cost), optionally the cell size l_p and the inner redshift
bin edges. Constraints become bounds, and bounds become a sigmoid (or softmax) of free
variables theta:

    m_lim = m_lo + (m_hi - m_lo) sigmoid(theta_m),   l_p = l_lo + (l_hi - l_lo) sigmoid(theta_l),
    bin widths = min_width + (span - n min_width) softmax(phi)

with m_lo the limit at which the area reaches ``area_max_deg2`` and m_hi the faintest
limit the galaxy model's grid covers. nbar(z), b(z) and sigma_kappa(z) follow m_lim
through the galaxy model of selection.py as ratios to its values at the preset's
r < 19.5, so that the fiducial design reproduces the preset forecast exactly:
nbar = nbar_preset n(m)/n(19.5), b = b_preset <b/b*>(m)/<b/b*>(19.5),
sigma_kappa = sigma_kappa,preset g(m)/g(19.5), where g follows what the survey's
sigma_kappa is (``Survey.kappa_estimator``): for 'optimal' and 'optimal-sigma-v' the
likelihood estimator's effective noise sqrt(1/<F>(m) + measured^2) (sizes/estimators/optimal.py), so
that the design accounts for the estimator's response and the flux limit; for 'eta1' (the
paper's assumption) the intrinsic size scatter sigma_int(m) of the paper's cells; for
'learned' (the likelihood estimator with its population fitted to the catalogue) the same
g as 'optimal': its noise is taken to stay the same multiple of the bound's at every limit
(1.02-1.06 in the bins that carry the S/N on every mock, docs/sizes.md), an assumption
the optimiser's output names. The other estimators are refused: the paper's response crosses zero (sigma/|eta| diverges) and the
lensing-invariant and fundamental-plane responses are known only by injection.

The l_p artefact: under the paper's ``cell`` noise model N_kappa = sigma_kappa^2 l_p^3,
so S/N grows without bound as l_p shrinks (docs/physics.md section 2). Freeing l_p under
``cell`` is refused with that reason; under ``galaxy`` (N_kappa = sigma^2/nbar, the
model the simulations support) l_p is a real design choice within its bounds.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxdipole._options import check_fields, choice, integer, number, switch
from jaxdipole.constants import GAMMA_FIDUCIAL
from jaxdipole.cosmology import Cosmology, growth, shell_volume_mpc3_h3
from jaxdipole.dipole.kernels import ForecastIntegrals
from jaxdipole.dipole.pipeline import forecast_from_integrals
from jaxdipole.dipole.prepare import Prepared, Tables, integrals, kernels
from jaxdipole.errors import ConfigError
from jaxdipole.fisher.matrix import FisherSetup, fisher_per_bin, parameter_names
from jaxdipole.fisher.multipoles import ClusteringIntegrals, integrate_clustering, jl_tables
from jaxdipole.fisher.run import check_b_prior
from jaxdipole.galaxies import selection
from jaxdipole.galaxies.selection import BinStatistics, GalaxyModel
from jaxdipole.survey import Survey, SurveyNumbers, dndz_counts_per_deg2

OBJECTIVES = ("snr", "sigma_f", "sigma_gamma")
PROBES = ("dipole", "both")
WHAT = "optimise option"


# the kappa estimators whose noise the galaxy model gives as a function of m_lim
FOLLOWED_ESTIMATORS = ("eta1", "optimal", "optimal-sigma-v", "learned")
# a coarse information quadrature: only ratios to the fiducial enter; its flux-limit step
# is as wide as its magnitude spacing (0.04 mag), so that the ratios are smooth in m_lim.
# Over r = 19-21 they agree with the default quadrature's to 1e-2 in the first bin at
# r = 21, 3e-3 in the next two and 2e-2 in the sparse last (tests/design/test_optimise.py)
SIGMA_QUADRATURE = {"n_per_bin": 3, "n_m": 200, "n_u": 6, "n_v": 6, "step_mag": 0.04}


@dataclasses.dataclass(frozen=True)
class OptimiseConfig:
    """What to optimise and within which bounds (all checked here).

    Parameters
    ----------
    objective : {"snr", "sigma_f", "sigma_gamma"}
        Maximise the combined dipole S/N, or minimise sigma(f)/f in ``f_bin``, or
        sigma(gamma).
    probe : {"dipole", "both"}
        For the sigma objectives: the dipole (with the b prior) or dipole and clustering.
    b_prior_frac : float
        Gaussian prior on each b_i, a fraction of b_i (the dipole alone).
    free_lp : bool
        Free the cell size l_p (refused under the ``cell`` noise model: module docstring).
    f_bin : int
        The redshift bin whose sigma(f)/f is minimised (objective sigma_f).
    free_edges : bool
        Move the inner redshift bin edges (the outer edges fixed).
    min_width : float
        The narrowest redshift bin allowed with ``free_edges``.
    area_max_deg2 : float
        The largest area in deg^2 (default LSST's wide footprint, 18,000: the most a
        spectroscopic survey could overlap); it sets the brightest limit m_lo.
    m_max : float
        The faintest r-band limit allowed (mag).
    lp_bounds_mpc_h : tuple of float
        l_p's bounds in Mpc/h (up to the separation spacing: Xi_3's shells must not
        overlap).
    m_fiducial : float
        The preset's r-band limit (mag), where the design's ratios are 1.
    steps : int
        optax steps.
    learning_rate : float
        optax's Adam learning rate.
    d_min_dipole_mpc_h, d_min_clustering_mpc_h : float or None
        Scale cuts of the Fisher objectives in Mpc/h (None: every separation); the S/N
        objective uses the survey's separations, which ``--d-min`` cuts before this.
    response_calibration : bool
        The sigma objectives free the kappa response's amplitude A_i per bin where the
        survey gives its calibration error, with the prior the design's own area implies
        (survey.response_prior_frac), as `jaxdipole fisher` does at the survey's area.
    """

    objective: str = choice("snr", OBJECTIVES, "what to optimise")
    probe: str = choice("dipole", PROBES, "the sigma objectives' probe")
    b_prior_frac: float = 0.1
    free_lp: bool = switch("also optimise the cell size l_p")
    f_bin: int = integer(0, 0, 1000, "the redshift bin of the sigma_f objective")
    free_edges: bool = switch("also move the inner redshift bin edges")
    min_width: float = number(0.02, "the narrowest redshift bin with free edges", "DZ")
    area_max_deg2: float = number(18000.0, "the largest area [deg^2]", "DEG2")
    m_max: float = 21.0
    lp_bounds_mpc_h: tuple[float, float] = (2.0, 10.0)
    m_fiducial: float = 19.5
    steps: int = integer(150, 1, 1_000_000, "optax steps")
    learning_rate: float = number(
        0.1, "optax's Adam learning rate", "LR", positive=True, unit="per step"
    )
    d_min_dipole_mpc_h: float | None = None
    d_min_clustering_mpc_h: float | None = None
    response_calibration: bool = switch(
        "free the kappa response's amplitude per bin where the survey gives its calibration error",
        default=True,
    )

    def __post_init__(self):
        check_fields(self, WHAT)
        check_b_prior(self.b_prior_frac, "optimise")
        lo, hi = self.lp_bounds_mpc_h
        if not 0 < lo < hi:
            raise ConfigError(
                f"{WHAT} 'lp_bounds_mpc_h' = {list(self.lp_bounds_mpc_h)}: need 0 < low < high"
            )
        # the one rule that ties two fields: the faint limit beyond the fiducial one
        if not 17.0 <= self.m_fiducial < self.m_max <= 21.0:
            raise ConfigError(
                f"{WHAT} 'm_max' = {self.m_max!r}: must be in ({self.m_fiducial}, 21] (the "
                "galaxy model's grid)",
                fields=("m_max",),
            )


@dataclasses.dataclass(frozen=True)
class Problem:
    """Everything the objective needs, concrete: the prepared survey (numbers, integrals,
    tables, forecast options), clustering integrals, galaxy model, cost and bounds."""

    config: OptimiseConfig
    prep: Prepared
    ci: ClusteringIntegrals | None
    model: GalaxyModel
    fid: BinStatistics  # galaxy-model statistics at m_fiducial
    n_spec: float
    m_lo: float
    b0: float = 0.0  # free_edges: b = b0 / D(z)
    sigma_fid: jax.Array | None = None  # kappa_noise(m_fiducial) in the survey's bins

    @property
    def m_hi(self) -> float:
        return self.config.m_max

    @property
    def survey(self) -> Survey:
        return self.prep.survey

    @property
    def cosmo(self) -> Cosmology:
        return self.prep.cosmo

    @property
    def numbers(self) -> SurveyNumbers:
        return self.prep.numbers

    @property
    def integ(self) -> ForecastIntegrals:
        return self.prep.integ

    @property
    def tables(self) -> Tables:
        return self.prep.tables


def make_problem(
    prep: Prepared, config: OptimiseConfig, ci: ClusteringIntegrals | None = None, params=None
) -> Problem:
    """The optimisation problem of ``config`` for a prepared survey (``ci``: the clustering
    integrals, needed by ``probe='both'``; ``params``: galaxy-model parameters, default the
    built-in mock's)."""
    from jaxdipole.galaxies.mock import load_mock_params

    survey, cosmo, numbers = prep.survey, prep.cosmo, prep.numbers
    if config.free_lp and prep.options.noise == "cell":
        raise ConfigError(
            "optimise free_lp with noise 'cell': under the cell model N_kappa = sigma_kappa^2 l_p^3, so "
            "S/N grows without bound as l_p -> 0 (a modelling artefact, docs/fisher.md); use noise 'galaxy'"
        )
    prep.options.refuse_forecast_only("the optimiser and its objectives")
    if prep.options.footprint is not None:
        raise ConfigError(
            f"optimise with footprint {prep.options.footprint.name!r}: the optimiser trades the "
            "area against depth, and a footprint fixes the area and its window; drop "
            "'footprint'",
            fields=("footprint",),
        )
    if config.free_lp and prep.options.shell_width_mpc_h is not None:
        raise ConfigError(
            "optimise 'free_lp' with contiguous separation shells: l_p then enters "
            "neither the kappa noise ('galaxy') nor Xi_3 (the shells' width does), so the "
            "objective does not depend on it; use 'shells' 'paper' to optimise the paper's l_p",
            fields=("free_lp", "shells"),
        )
    if config.objective != "snr" and config.probe == "both" and ci is None:
        raise ConfigError(
            "optimise probe 'both': pass the clustering integrals (fisher.matrix.clustering_integrals)"
        )
    model = selection.model_arrays(load_mock_params() if params is None else params)
    z_edges = np.asarray(survey.z_edges)
    if z_edges[0] < 0.1 - 1e-12:
        raise ConfigError(
            f"optimise: survey z_edges start at {z_edges[0]}: the galaxy model's grid needs z >= 0.1"
        )
    z_top = float(model.sample["z_max"])
    if z_edges[-1] > z_top + 1e-12:
        raise ConfigError(
            f"optimise: survey z_edges end at {z_edges[-1]}: the galaxy model (data/bgs_mock.toml) "
            f"stops at z = {z_top:g}"
        )
    fid = selection.bin_statistics(model, cosmo, z_edges, config.m_fiducial)
    n_spec = survey.area_deg2 * float(jnp.sum(fid.counts_per_deg2))
    if config.f_bin >= survey.n_bins:
        raise ConfigError(
            f"optimise f_bin = {config.f_bin}: the survey has {survey.n_bins} bins (0-{survey.n_bins - 1})"
        )
    if config.area_max_deg2 < survey.area_deg2:
        raise ConfigError(
            f"optimise area_max_deg2 = {config.area_max_deg2!r}: smaller than the preset's "
            f"{survey.area_deg2} deg^2, so no design at r <= {config.m_fiducial} is allowed"
        )
    spacing = (
        float(np.min(np.diff(survey.separations_mpc_h)))
        if len(survey.separations_mpc_h) > 1
        else math.inf
    )
    if config.free_lp and config.lp_bounds_mpc_h[1] > spacing + 1e-9:
        raise ConfigError(
            f"optimise lp_bounds_mpc_h = {list(config.lp_bounds_mpc_h)}: the upper bound exceeds the "
            f"separation spacing {spacing} Mpc/h (Xi_3 treats l_p as the width of non-overlapping shells)"
        )
    if survey.kappa_estimator not in FOLLOWED_ESTIMATORS:
        raise ConfigError(
            f"optimise: the survey's kappa_estimator = {survey.kappa_estimator!r}: the optimiser "
            f"follows the galaxy model's noise for {', '.join(FOLLOWED_ESTIMATORS)} only (the paper "
            "estimator's response crosses zero, so its sigma / |eta| diverges within the range of "
            "m_lim; invariant and fundamental-plane are known only by injection)"
        )
    b0 = _check_free_edges(survey, cosmo, numbers, config) if config.free_edges else 0.0
    m_lo = _limit_for_counts(
        model, cosmo, z_edges, n_spec / config.area_max_deg2, config.m_fiducial
    )
    prob = Problem(config, prep, ci, model, fid, n_spec, m_lo, b0)
    return dataclasses.replace(
        prob, sigma_fid=kappa_noise(prob, jnp.asarray(z_edges), config.m_fiducial, fid)
    )


def kappa_noise(prob: Problem, z_edges, m_lim, stats: BinStatistics):
    """g(m_lim) per bin (module docstring): the galaxy model's kappa noise for the survey's
    kappa_estimator, in the bins ``z_edges``; ``stats``: bin_statistics at (z_edges, m_lim)."""
    from jaxdipole.sizes.estimators.optimal import effective_sigma_kappa

    est = prob.survey.kappa_estimator
    if est == "eta1":
        return stats.sigma_kappa_intrinsic
    measured = prob.survey.sigma_kappa_measured
    measured = jnp.zeros(len(z_edges) - 1) if measured is None else jnp.asarray(measured)
    if len(measured) != len(z_edges) - 1 or prob.config.free_edges:
        z_mid = 0.5 * (z_edges[1:] + z_edges[:-1])
        measured = jnp.interp(z_mid, jnp.asarray(prob.survey.z_mid), measured)
    return effective_sigma_kappa(
        prob.model,
        prob.cosmo,
        z_edges,
        m_lim,
        measured,
        with_sigma_v=est == "optimal-sigma-v",
        **SIGMA_QUADRATURE,
    )


def _check_free_edges(survey: Survey, cosmo: Cosmology, numbers, config):
    """Moving the bin edges needs nbar(z) and b(z) as functions of z: the DESI FDR dN/dz
    table (nbar) and b = b0/D(z), which the preset uses; any other survey is refused.
    Returns b0."""
    z = np.asarray(survey.z_edges)
    if survey.n_bins < 2:
        raise ConfigError("optimise free_edges: the survey needs at least two redshift bins")
    if (z[-1] - z[0]) < survey.n_bins * config.min_width:
        raise ConfigError(
            f"optimise min_width = {config.min_width}: {survey.n_bins} bins do not fit in z {z[0]}-{z[-1]}"
        )
    nbar_fdr = np.asarray(_fdr_counts(jnp.asarray(z))) / np.asarray(
        shell_volume_mpc3_h3(cosmo, z[:-1], z[1:], 1.0)
    )
    d, _ = growth(cosmo, jnp.asarray(0.5 * (z[1:] + z[:-1])))
    b0 = np.asarray(survey.b) * np.asarray(d)
    if not (
        np.allclose(nbar_fdr, survey.nbar_h3_mpc3, rtol=1e-8) and np.allclose(b0, b0[0], rtol=1e-8)
    ):
        raise ConfigError(
            "optimise free_edges: needs a survey whose nbar comes from the DESI FDR dN/dz and whose "
            "b = b0 / D(z) (the desi-bgs-lsst-y1 preset), so that both follow moved bin edges"
        )
    return float(b0[0])


def _fdr_counts(z_edges):
    """Counts per deg^2 in each bin of the DESI FDR dN/dz (the preset's table)."""
    from jaxdipole.galaxies.mock import FDR_DNDZ_PER_DEG2, FDR_Z_EDGES

    return dndz_counts_per_deg2(z_edges, FDR_Z_EDGES, FDR_DNDZ_PER_DEG2)


def _log_counts(m, model, cosmo, z_edges):
    return jnp.log(jnp.sum(selection.bin_statistics(model, cosmo, z_edges, m).counts_per_deg2))


# compiled once for every problem: model, cosmology and edges are traced arguments
_log_counts_and_slope = jax.jit(jax.value_and_grad(_log_counts))


def _limit_for_counts(model, cosmo, z_edges, target_per_deg2, m_start) -> float:
    """The m_lim at which counts per deg^2 equal ``target``: Newton on log counts, which
    are close to linear in m_lim (converges to 1e-10 mag in a few steps)."""
    z_edges = jnp.asarray(z_edges, dtype=jnp.float64)
    m, target = float(m_start), math.log(target_per_deg2)
    for _ in range(20):
        val, slope = _log_counts_and_slope(jnp.asarray(m), model, cosmo, z_edges)
        dm = (float(val) - target) / float(slope)
        m -= max(min(dm, 1.0), -1.0)  # at most a magnitude a step
        if abs(dm) < 1e-10:
            return m
    raise ConfigError(
        f"optimise: no r-band limit gives {target_per_deg2:.4g} galaxies per deg^2 (last try {m:.3f})"
    )


def design_from_theta(theta, prob: Problem):
    """(m_lim, l_p, z_edges) from the unconstrained variables: theta = [theta_m, (theta_l),
    (phi_0..phi_{n-1})], the bin widths min_width + (span - n min_width) softmax(phi)."""
    cfg = prob.config
    m = prob.m_lo + (prob.m_hi - prob.m_lo) * jax.nn.sigmoid(theta[0])
    i = 1
    if cfg.free_lp:
        lo, hi = cfg.lp_bounds_mpc_h
        lp = lo + (hi - lo) * jax.nn.sigmoid(theta[i])
        i += 1
    else:
        lp = jnp.asarray(prob.survey.l_p_mpc_h)
    z = jnp.asarray(prob.survey.z_edges)
    if cfg.free_edges:
        n = prob.survey.n_bins
        span = z[-1] - z[0]
        widths = cfg.min_width + (span - n * cfg.min_width) * jax.nn.softmax(theta[i : i + n])
        z = jnp.concatenate([z[:1], z[0] + jnp.cumsum(widths)[:-1], z[-1:]])
    return m, lp, z


def theta_from_design(m_lim, l_p, prob: Problem, z_edges=None) -> np.ndarray:
    def logit(x):
        # a design on a bound (the fiducial area equal to --area-max) starts just inside it
        x = min(max(x, 1e-9), 1 - 1e-9)
        return math.log(x / (1 - x))

    cfg = prob.config
    t = [logit((m_lim - prob.m_lo) / (prob.m_hi - prob.m_lo))]
    if cfg.free_lp:
        lo, hi = cfg.lp_bounds_mpc_h
        t.append(logit((l_p - lo) / (hi - lo)))
    if cfg.free_edges:
        z = np.asarray(prob.survey.z_edges if z_edges is None else z_edges)
        n = len(z) - 1
        frac = (np.diff(z) - cfg.min_width) / ((z[-1] - z[0]) - n * cfg.min_width)
        t.extend(np.log(frac) - np.log(frac).mean())
    return np.asarray(t)


def numbers_for_design(m_lim, l_p, prob: Problem, z_edges=None) -> SurveyNumbers:
    """The forecast's survey numbers for a magnitude limit, cell size and (with free_edges)
    bin edges (module docstring). With moved edges: nbar = FDR counts / volume, b = b0/D,
    sigma_kappa interpolated in z between the preset's bin centres, each times the galaxy
    model's ratio at m_lim to r < 19.5 in the same bins, and f(z) from the cosmology."""
    n = prob.numbers
    if z_edges is None or not prob.config.free_edges:
        st = selection.bin_statistics(
            prob.model, prob.cosmo, jnp.asarray(prob.survey.z_edges), m_lim
        )
        fid = prob.fid
        nbar0, nbar_k0, b0, sk0, f = n.nbar_h3_mpc3, n.nbar_kappa_h3_mpc3, n.b, n.sigma_kappa, n.f
    else:
        st = selection.bin_statistics(prob.model, prob.cosmo, z_edges, m_lim)
        fid = selection.bin_statistics(prob.model, prob.cosmo, z_edges, prob.config.m_fiducial)
        z_mid = 0.5 * (z_edges[1:] + z_edges[:-1])
        nbar0 = _fdr_counts(z_edges) / shell_volume_mpc3_h3(
            prob.cosmo, z_edges[:-1], z_edges[1:], 1.0
        )
        nbar_k0 = nbar0
        d, f = growth(prob.cosmo, z_mid)
        b0 = prob.b0 / d
        zp = jnp.asarray(prob.survey.z_mid)
        sk0 = jnp.interp(z_mid, zp, jnp.asarray(prob.survey.sigma_kappa))
    area = prob.n_spec / jnp.sum(st.counts_per_deg2)
    ratio = st.nbar_h3_mpc3 / fid.nbar_h3_mpc3
    if z_edges is None or not prob.config.free_edges:
        noise = kappa_noise(prob, jnp.asarray(prob.survey.z_edges), m_lim, st) / prob.sigma_fid
    else:
        noise = kappa_noise(prob, z_edges, m_lim, st) / kappa_noise(
            prob, z_edges, prob.config.m_fiducial, fid
        )
    return dataclasses.replace(
        n,
        nbar_h3_mpc3=nbar0 * ratio,
        nbar_kappa_h3_mpc3=nbar_k0 * ratio,
        b=b0 * st.bias_factor / fid.bias_factor,
        f=f,
        sigma_kappa=sk0 * noise,
        area_deg2=area,
        l_p_mpc_h=l_p,
    )


def objective_at_design(m_lim, l_p, prob: Problem, z_edges=None, with_area: bool = False):
    """The quantity to minimise: -S/N (combined over bins), sigma(f)/f in bin ``f_bin``
    (f_i and b_i free, Gaussian priors of b_prior_frac b_i), or sigma(gamma) (gamma and b_i
    free). With free_edges and ``z_edges`` given, the k-integrals are rebuilt for those bins.
    ``with_area``: return (objective, area_deg2), the area from the same survey numbers."""
    nums = numbers_for_design(m_lim, l_p, prob, z_edges)
    value = _objective(nums, prob, z_edges)
    return (value, nums.area_deg2) if with_area else value


def _objective(nums: SurveyNumbers, prob: Problem, z_edges):
    cfg = prob.config
    integ, ci = prob.integ, prob.ci
    if z_edges is None or not cfg.free_edges:
        z_edges = jnp.asarray(prob.survey.z_edges)
    else:
        d = jnp.asarray(prob.survey.separations_mpc_h)
        integ = integrals(prob.cosmo, z_edges, d, prob.tables)
        if ci is not None:
            ci = integrate_clustering(
                kernels(prob.cosmo, z_edges, d, prob.tables),
                jl_tables(prob.tables.kgrid.k_h_mpc, d, prob.tables.shell_width_mpc_h),
            )
    opts = prob.prep.options
    if cfg.objective == "snr":
        return -forecast_from_integrals(
            nums, integ, noise=opts.noise, kappa_shot=opts.kappa_shot
        ).snr_all
    n_bins = len(prob.survey.b)
    resp_bins, resp_prior = response_prior_at_design(prob, nums)
    growth = "gamma" if cfg.objective == "sigma_gamma" else "f"
    names = parameter_names(n_bins, growth=growth, bias=True, response=resp_bins)
    theta = jnp.concatenate(
        [
            jnp.array([GAMMA_FIDUCIAL]) if growth == "gamma" else nums.f,
            nums.b,
            jnp.ones(len(resp_bins)),
        ]
    )
    setup = FisherSetup(
        names=names,
        probe=cfg.probe,
        noise=opts.noise,
        kappa_shot=opts.kappa_shot,
        d_min_dipole_mpc_h=cfg.d_min_dipole_mpc_h,
        d_min_clustering_mpc_h=cfg.d_min_clustering_mpc_h,
    )
    fisher = jnp.sum(fisher_per_bin(theta, setup, prob.cosmo, nums, z_edges, integ, ci), axis=0)
    n_growth = len(names) - n_bins - len(resp_bins)
    prior = jnp.concatenate(
        [jnp.zeros(n_growth), 1.0 / (cfg.b_prior_frac * nums.b) ** 2, 1.0 / resp_prior**2]
    )
    cov = jnp.linalg.inv(fisher + jnp.diag(prior))
    if cfg.objective == "sigma_gamma":
        return jnp.sqrt(cov[0, 0])
    return jnp.sqrt(cov[cfg.f_bin, cfg.f_bin]) / nums.f[cfg.f_bin]


def response_prior_at_design(prob: Problem, nums: SurveyNumbers):
    """(bins with a response amplitude A_i, their prior widths at the design's area): the
    survey's prior (Survey.response_prior_at, the law `jaxdipole fisher` uses) at
    ``nums.area_deg2``, in the bins where it is non-zero, as fisher's. None where the
    objective or the survey has none."""
    s = prob.survey
    bins = s.response_prior_bins if prob.config.response_calibration else ()
    if not bins:
        return (), jnp.zeros(0)
    return bins, s.response_prior_at(nums.area_deg2)[np.asarray(bins)]


@dataclasses.dataclass(frozen=True)
class Step:
    """One optimiser step, before its update: the objective minimised and the design."""

    step: int
    objective: float
    m_lim: float
    area_deg2: float
    l_p_mpc_h: float
    z_edges: tuple[float, ...]


@dataclasses.dataclass(frozen=True)
class History:
    """The optimiser's path, one entry per step: step [n], objective [n] (the value
    minimised: -S/N for 'snr'), m_lim [n], area_deg2 [n], l_p_mpc_h [n], z_edges [n, n_bins + 1]."""

    step: np.ndarray
    objective: np.ndarray
    m_lim: np.ndarray
    area_deg2: np.ndarray
    l_p_mpc_h: np.ndarray
    z_edges: np.ndarray

    @classmethod
    def from_steps(cls, steps: list[Step]) -> History:
        return cls(
            step=np.array([s.step for s in steps]),
            objective=np.array([s.objective for s in steps]),
            m_lim=np.array([s.m_lim for s in steps]),
            area_deg2=np.array([s.area_deg2 for s in steps]),
            l_p_mpc_h=np.array([s.l_p_mpc_h for s in steps]),
            z_edges=np.array([s.z_edges for s in steps]),
        )

    def last(self) -> Step:
        return Step(
            int(self.step[-1]),
            float(self.objective[-1]),
            float(self.m_lim[-1]),
            float(self.area_deg2[-1]),
            float(self.l_p_mpc_h[-1]),
            tuple(float(z) for z in self.z_edges[-1]),
        )


def optimise(prob: Problem, theta0=None, on_step=None) -> tuple[np.ndarray, History]:
    """Adam on theta from the preset's design (or ``theta0``). Returns (theta, :class:`History`);
    ``on_step`` is called with each :class:`Step`."""
    cfg = prob.config
    if theta0 is None:
        theta0 = theta_from_design(cfg.m_fiducial, prob.survey.l_p_mpc_h, prob)

    def loss(theta):
        m, lp, z = design_from_theta(theta, prob)
        return objective_at_design(m, lp, prob, z, with_area=True)

    import optax  # 0.13 s; imported by the run that optimises, not by every CLI start

    value_and_grad = jax.jit(jax.value_and_grad(loss, has_aux=True))
    # b2 = 0.9: a short memory of squared gradients, so Adam keeps its step size when the
    # gradient in theta fades as a design approaches a bound through the sigmoid
    opt = optax.adam(cfg.learning_rate, b2=0.9)
    theta = jnp.asarray(theta0, dtype=jnp.float64)
    state = opt.init(theta)
    history = []
    for step in range(cfg.steps + 1):
        (val, area), grad = value_and_grad(theta)
        m, lp, z = design_from_theta(theta, prob)
        history.append(
            Step(step, float(val), float(m), float(area), float(lp), tuple(float(x) for x in z))
        )
        if on_step is not None:
            on_step(history[-1])
        if step == cfg.steps:
            break
        updates, state = opt.update(grad, state, theta)
        theta = optax.apply_updates(theta, updates)
    return np.asarray(theta), History.from_steps(history)


def grid_scan(prob: Problem, m_grid, lp_grid=None, edge_grid=None, batch_size: int = 8):
    """The same objective on the product grid of m_grid x lp_grid x (edge_grid for every
    inner edge), by vmap in equal batches (each point's galaxy model holds ~50 MB of
    intermediates). Grid axes that are None stay at the survey's value. Points whose edges
    are out of order or closer than min_width are NaN. Returns an array shaped
    [n_m, (n_lp), (n_e, ... one axis per inner edge)]."""
    survey = prob.survey
    axes = [np.asarray(m_grid, dtype=float)]
    axes.append(np.asarray([survey.l_p_mpc_h] if lp_grid is None else lp_grid, dtype=float))
    n_inner = survey.n_bins - 1
    edge_axes = [np.asarray(edge_grid, dtype=float)] * n_inner if edge_grid is not None else []
    mesh = np.meshgrid(*axes, *edge_axes, indexing="ij")
    flat = [g.ravel() for g in mesh]
    z0 = np.asarray(survey.z_edges)
    if edge_grid is not None:
        inner = np.stack(flat[2:], axis=1)
        edges = np.concatenate(
            [np.full((len(inner), 1), z0[0]), inner, np.full((len(inner), 1), z0[-1])], axis=1
        )
        ok = np.all(np.diff(edges, axis=1) >= prob.config.min_width - 1e-12, axis=1)
    else:
        edges = np.tile(z0, (len(flat[0]), 1))
        ok = np.ones(len(flat[0]), dtype=bool)
    m, lp, edges = flat[0][ok], flat[1][ok], edges[ok]
    use_edges = edge_grid is not None
    fun = jax.jit(
        jax.vmap(lambda a, b, z: objective_at_design(a, b, prob, z if use_edges else None))
    )
    n = len(m)
    pad = -n % batch_size  # equal batches: one trace
    m, lp, edges = (np.concatenate([x, np.repeat(x[-1:], pad, axis=0)]) for x in (m, lp, edges))
    out = [
        np.asarray(fun(m[i : i + batch_size], lp[i : i + batch_size], edges[i : i + batch_size]))
        for i in range(0, n + pad, batch_size)
    ]
    vals = np.full(len(ok), np.nan)
    vals[ok] = np.concatenate(out)[:n]
    shape = (
        [len(axes[0])]
        + ([len(axes[1])] if lp_grid is not None else [])
        + [len(a) for a in edge_axes]
    )
    return vals.reshape(shape)
