"""kappa_hat's response to a peculiar velocity (docs/sizes.md, "The response to a peculiar
velocity").

A galaxy at background redshift z with line-of-sight velocity v (in units of c, receding
positive) is seen at z_obs = z + (1 + z) v and magnified by the Doppler convergence
kappa_v = (1/(r calH) - 1) v (the paper's Eq. kappa_v; galaxies/observation.py derives it from
the distances). An estimator compares each galaxy with the population *at z_obs*, while its
intrinsic properties are those of the population at z, so to first order

    <kappa_hat> = eta kappa_v + eta_z (z_obs - z) = eta_v kappa_v,
    eta_v = eta + eta_z (1 + z) / (1/(r calH) - 1),

with eta the response to a magnification at fixed redshift (calibration.py) and eta_z the
response to the observed redshift at fixed intrinsic properties and no magnification:
d<kappa_hat>/d z_obs through the population's evolution (luminosity, size, colour) and every
z-dependent term of the estimator (its cells, slices, its learned population). The forecast
takes the ratio

    epsilon_z = eta_z / eta,     eta_v / eta = 1 + epsilon_z (1 + z) / (1/(r calH) - 1),

per bin (Survey.redshift_response; dipole/signal.doppler_prefactor).

**From the catalogue.** A galaxy of the catalogue moved from z to z + dz at rest
(galaxies/observe.placed_at: its rest-frame properties recovered with a K-correction model,
seen from the new redshift) is what the population at z looks like from z_obs = z + dz. It
grows fainter, so galaxies only leave the selection and the catalogue holds every galaxy
needed, as for a de-magnification. With the calibration made on the observed sample held
fixed,

    D_z(dz) = (<T>(dz) - <T>(0)) / dz = eta_z + O(dz),

and the same least-squares polynomial in dz through several steps, at dz = 0, removes the
O(dz) term (calibration.extrapolate_to_zero). The steps DEFAULT_Z_STEPS move r by
0.03-0.12 mag at z = 0.15 and 0.014-0.057 at z = 0.35 through the distance modulus alone,
the range of the magnification steps' 0.02-0.09 mag. A peculiar velocity of 300 km/s is dz = 0.001.

What it needs beyond the catalogue is the K-correction model (the shift of r and g - r with
the redshift at fixed rest colour): ``K_CORRECTIONS`` names it, and every output records it.
A size-only estimator at fixed redshift cells responds to dz through the cells' size
evolution only; an estimator with no redshift dependence at all (none here) would have
eta_z = 0.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxdipole.cosmology import (
    PLANCK18_PAPER,
    Cosmology,
    comoving_distance_mpc_h,
    conformal_hubble_h_mpc,
)
from jaxdipole.errors import ConfigError
from jaxdipole.galaxies.catalogue import BGS_BRIGHT, Catalogue
from jaxdipole.ranges import is_integer
from jaxdipole.sizes.estimators.calibration import (
    DEFAULT_DEGREE,
    DEFAULT_STEPS,
    _check_steps,
    _differences,
    _kappa_hat_lensed,
    extrapolate_to_zero,
)
from jaxdipole.sizes.estimators.response import bin_means, selected_mask

DEFAULT_Z_STEPS = (0.002, 0.004, 0.006, 0.008)
K_CORRECTIONS = "smith2017"  # the GAMA K-corrections of galaxies/selection.py (bgs_mock.toml)


def doppler_kappa_per_velocity(cosmo: Cosmology, z):
    """kappa_v / (v_par / c) = 1/(r calH) - 1 at redshift ``z`` (the paper's Eq. kappa_v)."""
    z = np.asarray(z, dtype=float)
    r = np.asarray(comoving_distance_mpc_h(cosmo, z))
    return 1.0 / (r * np.asarray(conformal_hubble_h_mpc(cosmo, z))) - 1.0


def redshift_lever(cosmo: Cosmology, z):
    """(z_obs - z) / kappa_v = (1 + z) / (1/(r calH) - 1): what multiplies epsilon_z in
    eta_v / eta (module docstring); 0.113, 0.180, 0.256, 0.340 and 0.541 at z = 0.1, 0.15,
    0.2, 0.25 and 0.35 (tests/galaxies/test_observe.py)."""
    z = np.asarray(z, dtype=float)
    return (1.0 + z) / doppler_kappa_per_velocity(cosmo, z)


def _check_z_steps(steps):
    s = tuple(steps)
    if (
        len(s) < 2
        or len(set(s)) != len(s)
        or not all(
            isinstance(k, (int, float)) and not isinstance(k, bool) and 0 < k < 0.05 for k in s
        )
    ):
        raise ConfigError(
            f"redshift steps = {list(s)!r}: must be two or more distinct numbers in (0, 0.05)"
        )
    return s


def at_original_redshift(moved: Catalogue, cat: Catalogue) -> Catalogue:
    """``moved`` with ``cat``'s redshifts, for the selection only: a moved galaxy leaves the
    sample by its flux and colours, not by crossing the redshift range's edge. In a survey
    galaxies cross each edge both ways and, kappa_hat having zero mean at every z, the bin
    means do not move to first order; here only the loss would be seen, and at a step
    dz a bin's edge loses a fraction dz / width of its galaxies whose scatter, divided by dz,
    is noise of order sigma / sqrt(dz N) (6% of eta_z on 20,000 galaxies,
    tests/sizes/test_velocity.py)."""
    return dataclasses.replace(moved, z=cat.z)


def _placed_kappa_hat(model, cosmo, cat, dz, estimator, calib, select):
    """kappa_hat of every galaxy of ``cat`` moved to z + ``dz`` at rest, the calibration held
    fixed, NaN where the moved galaxy is not selected."""
    from jaxdipole.galaxies.observation import placed_at

    moved = placed_at(model, cat, dz, cosmo)
    keep = select(at_original_redshift(moved, cat))
    out = np.full(len(cat), np.nan)
    out[keep] = estimator.kappa_hat(moved.take(keep), calib)
    return out


@dataclasses.dataclass(frozen=True)
class VelocityResponse:
    """Per bin, from one bootstrap over the galaxies: the magnification response ``eta``,
    the redshift response ``eta_z``, their ratio ``epsilon_z`` = eta_z / eta, each with its
    error, the galaxies per bin, and the settings (steps, degree, K-corrections)."""

    z_edges: tuple
    eta: np.ndarray
    eta_error: np.ndarray
    eta_z: np.ndarray
    eta_z_error: np.ndarray
    epsilon_z: np.ndarray
    epsilon_z_error: np.ndarray
    n_galaxies: np.ndarray
    settings: dict

    def eta_v(self, cosmo: Cosmology, z) -> np.ndarray:
        """eta_v / eta at redshift ``z`` [n_bins] (module docstring)."""
        return 1.0 + self.epsilon_z * redshift_lever(cosmo, z)


def responses_from_kappa_hats(t0, lensed, moved, z, z_edges, steps, z_steps, degree, n_boot, seed):
    """(eta, eta_z) per bin [2, n_bins], their bootstrap resamplings [n_boot, 2, n_bins] and
    the counts, from each galaxy's kappa_hat at rest (``t0``), de-magnified by each of
    ``steps`` (``lensed``) and moved by each of ``z_steps`` (``moved``), NaN where it leaves
    the selection; one resampling of the galaxies serves both, so their ratio's error counts
    the galaxies they share once."""
    rng = np.random.default_rng(seed)

    def measure(idx):
        d, _, n = _differences(t0, lensed, z, z_edges, steps, idx)
        dzd, _, _ = _differences(t0, moved, z, z_edges, z_steps, idx)
        eta = extrapolate_to_zero(steps, d, degree)
        # _differences is (<T>(0) - <T>(step)) / step: the moved side is the other sign
        return np.stack([eta, -extrapolate_to_zero(z_steps, dzd, degree)]), n

    central, n = measure(np.arange(len(z)))
    boot = np.array([measure(rng.integers(0, len(z), len(z)))[0] for _ in range(n_boot)])
    return central, boot, n


def velocity_response(
    cat: Catalogue,
    z_edges,
    estimator,
    calib=None,
    steps=DEFAULT_STEPS,
    z_steps=DEFAULT_Z_STEPS,
    degree: int = DEFAULT_DEGREE,
    r_max: float = BGS_BRIGHT["r_max"],
    n_boot: int = 40,
    seed: int = 0,
    select=None,
    model=None,
    cosmo: Cosmology = PLANCK18_PAPER,
) -> VelocityResponse:
    """eta, eta_z and epsilon_z per bin of ``estimator`` from the observed catalogue ``cat``
    alone (module docstring), the calibration ``calib`` (made on the selected sample when
    None) held fixed; ``model``: the galaxy model whose K-corrections move galaxies in
    redshift (default the package's, ``K_CORRECTIONS``); ``select`` as in
    calibration.data_response."""
    steps, z_steps = _check_steps(steps), _check_z_steps(z_steps)
    if not (is_integer(degree) and 1 <= degree < min(len(steps), len(z_steps))):
        raise ConfigError(f"response degree = {degree!r}: must be below the number of steps")
    if not (is_integer(n_boot) and n_boot >= 2):
        raise ConfigError(f"response n_boot = {n_boot!r}: must be an integer >= 2")
    z_edges = np.asarray(z_edges, dtype=float)
    if select is None:
        select = lambda c: selected_mask(c, z_edges, r_max)  # noqa: E731
    if model is None:
        from jaxdipole.galaxies import selection as sel
        from jaxdipole.galaxies.mock import load_mock_params

        model = sel.model_arrays(load_mock_params())
    base = cat.take(select(cat))
    if len(base) == 0:
        raise ConfigError(f"velocity response: no galaxy of {cat.source!r} passes the selection")
    calib = estimator.calibrate(base, z_edges) if calib is None else calib
    t0 = estimator.kappa_hat(base, calib)
    lensed = [_kappa_hat_lensed(base, -k, estimator, calib, select) for k in steps]
    moved = [_placed_kappa_hat(model, cosmo, base, dz, estimator, calib, select) for dz in z_steps]
    central, boot, n = responses_from_kappa_hats(
        t0, lensed, moved, base.z, z_edges, steps, z_steps, int(degree), int(n_boot), seed
    )
    return _assemble(z_edges, central, boot, n, steps, z_steps, int(degree), int(n_boot))


def _assemble(z_edges, central, boot, n, steps, z_steps, degree, n_boot) -> VelocityResponse:
    with np.errstate(divide="ignore", invalid="ignore"):
        eps = central[1] / central[0]
        eps_boot = boot[:, 1] / boot[:, 0]
    err = np.std(boot, axis=0, ddof=1)
    return VelocityResponse(
        z_edges=tuple(float(z) for z in z_edges),
        eta=central[0],
        eta_error=err[0],
        eta_z=central[1],
        eta_z_error=err[1],
        epsilon_z=eps,
        epsilon_z_error=np.std(eps_boot, axis=0, ddof=1),
        n_galaxies=n,
        settings={
            "steps": list(steps),
            "z_steps": list(z_steps),
            "degree": degree,
            "n_boot": n_boot,
            "k_corrections": K_CORRECTIONS,
        },
    )


@dataclasses.dataclass(frozen=True)
class VelocityCheck:
    """The velocity response of a mock observed with a uniform line-of-sight velocity,
    against its prediction from the catalogue at rest, per bin: ``measured`` =
    (<kappa_hat>(+v) - <kappa_hat>(-v)) / 2v (the galaxies observed with +-v by
    galaxies/observation.py, the calibration of the sample at rest held), ``predicted`` =
    eta <kappa_v / v> + eta_z <1 + z> (this module's measurement from the sample at rest),
    ``magnification_only`` = eta <kappa_v / v> (the response a velocity was taken to have),
    the error of measured - predicted from the one bootstrap over the galaxies that
    resamples both, and the measured one's own error."""

    measured: np.ndarray
    predicted: np.ndarray
    magnification_only: np.ndarray
    difference_error: np.ndarray
    measured_error: np.ndarray

    @property
    def pull(self) -> np.ndarray:
        return (self.measured - self.predicted) / self.difference_error


def _moving_kappa_hat(moving, rest, estimator, calib, select):
    """kappa_hat of the galaxies observed moving, NaN where not selected (the redshift range
    by their redshifts at rest: :func:`at_original_redshift`)."""
    keep = select(at_original_redshift(moving, rest))
    out = np.full(len(rest), np.nan)
    out[keep] = estimator.kappa_hat(moving.take(keep), calib)
    return out


def velocity_check(
    observed_with,
    z_edges,
    estimator,
    calib=None,
    v_over_c: float = 0.002,
    steps=DEFAULT_STEPS,
    z_steps=DEFAULT_Z_STEPS,
    degree: int = DEFAULT_DEGREE,
    r_max: float = BGS_BRIGHT["r_max"],
    n_boot: int = 100,
    seed: int = 1,
    model=None,
    cosmo: Cosmology = PLANCK18_PAPER,
) -> VelocityCheck:
    """:class:`VelocityCheck` of a mock: ``observed_with(v)`` is its catalogue observed with
    line-of-sight velocity v (None: at rest), drawn past ``r_max`` so that galaxies a
    velocity brightens are in it; every catalogue has the same galaxies in the same order.
    The prediction uses the sample at rest only (what a survey has); the measurement sees
    the galaxies' real redshifts, which no survey does."""
    z_edges = np.asarray(z_edges, dtype=float)

    def select(c):
        return selected_mask(c, z_edges, r_max)

    if model is None:
        from jaxdipole.galaxies import selection as sel
        from jaxdipole.galaxies.mock import load_mock_params

        model = sel.model_arrays(load_mock_params())
    rest = observed_with(None)
    calib = estimator.calibrate(rest.take(select(rest)), z_edges) if calib is None else calib
    at_rest = _kappa_hat_lensed(rest, 0.0, estimator, calib, select)
    lensed = [_kappa_hat_lensed(rest, -k, estimator, calib, select) for k in steps]
    moved = [_placed_kappa_hat(model, cosmo, rest, dz, estimator, calib, select) for dz in z_steps]
    plus, minus = (
        _moving_kappa_hat(observed_with(s * v_over_c), rest, estimator, calib, select)
        for s in (1.0, -1.0)
    )
    z = rest.z
    kv = doppler_kappa_per_velocity(cosmo, z)
    on = np.where(np.isfinite(at_rest), 1.0, np.nan)  # the sample at rest

    def measure(idx):
        d, _, _ = _differences(at_rest, lensed, z, z_edges, steps, idx)
        dzd, _, _ = _differences(at_rest, moved, z, z_edges, z_steps, idx)
        eta = extrapolate_to_zero(steps, d, degree)
        eta_z = -extrapolate_to_zero(z_steps, dzd, degree)
        zz = z[idx]
        mean_kv = bin_means((on * kv)[idx], zz, z_edges)[0]
        mean_1z = bin_means((on * (1 + z))[idx], zz, z_edges)[0]
        truth = (bin_means(plus[idx], zz, z_edges)[0] - bin_means(minus[idx], zz, z_edges)[0]) / (
            2 * v_over_c
        )
        return truth, eta * mean_kv + eta_z * mean_1z, eta * mean_kv

    truth, pred, mag = measure(np.arange(len(z)))
    rng = np.random.default_rng(seed)
    boot = np.array([measure(rng.integers(0, len(z), len(z))) for _ in range(n_boot)])
    return VelocityCheck(
        measured=truth,
        predicted=pred,
        magnification_only=mag,
        difference_error=np.std(boot[:, 0] - boot[:, 1], axis=0, ddof=1),
        measured_error=np.std(boot[:, 0], axis=0, ddof=1),
    )
