"""The kappa response calibrated from the observed catalogue alone (docs/sizes.md,
"The response from the data").

A survey holds only the flux-limited sample. De-magnifying it by a uniform kappa = -k
(sizes x (1 - k), fluxes x (1 - 2k)) and re-applying the selection gives exactly the
sample the survey would have seen through that convergence: galaxies only leave, so
nothing beyond the limit is needed. With the estimator's calibration made once on the
observed sample and held fixed (as a survey holds it while the local kappa varies),

    D(k) = (<T>(0) - <T>(-k)) / k = eta - (1/2) <T>''(0) k + O(k^2),

and a polynomial in k through D at several steps, evaluated at k = 0 (Richardson
extrapolation), removes the O(k) term: two steps leave O(k^2).

When the one-sided derivative is the two-sided one: <T>(kappa) = int T p0(x(kappa)) S / N,
and kappa moves the selection boundary in the unlensed variables to m_lim + delta(kappa).
The derivative at 0 has a boundary term with the population's density *at* the limit,
which the observed side holds; <T> is differentiable at 0 (left = right derivative) when
the population's density is continuous across the limit, as a physical population's is.
It fails where the selection is not a function of the catalogue's own lensed observables
(a completeness that depends on something not in the catalogue), which the user must
model in ``select``.

Estimators follow one protocol: ``calibrate(base, z_edges) -> calib`` on the observed
selected sample and ``kappa_hat(cat, calib) -> [n]`` (NaN where undefined), as in
``sizes/estimators/calibrated.py``; score estimators are wrapped by :class:`ScoreEstimator`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxdipole.errors import ConfigError
from jaxdipole.galaxies.catalogue import BGS_BRIGHT, Catalogue
from jaxdipole.ranges import is_integer
from jaxdipole.sizes.estimators.response import Response, bin_means, magnify, selected_mask

# one-sided steps and a straight line in k through them: the line's O(k^2) residual is
# below 1e-3 for the power-law population (tests/sizes/test_calibration.py), and four steps
# to 0.04 halve the bootstrap error of two steps to 0.02 on the mock
DEFAULT_STEPS = (0.01, 0.02, 0.03, 0.04)
DEFAULT_DEGREE = 1


def extrapolate_to_zero(steps, values, degree: int = 1):
    """The least-squares polynomial of ``degree`` in k through (steps, values)
    [n_steps, ...], at k = 0; with len(steps) = degree + 1 it is Richardson's
    extrapolation (the interpolating polynomial)."""
    k = np.asarray(steps, dtype=float)
    v = np.asarray(values, dtype=float)
    basis = np.vander(k, degree + 1, increasing=True)
    coef = np.linalg.lstsq(basis, v.reshape(len(k), -1), rcond=None)[0]
    return coef[0].reshape(v.shape[1:])


def _check_steps(steps):
    s = tuple(steps)
    if (
        len(s) < 2
        or len(set(s)) != len(s)
        or not all(
            isinstance(k, (int, float)) and not isinstance(k, bool) and 0 < k < 0.2 for k in s
        )
    ):
        raise ConfigError(
            f"response steps = {list(s)!r}: must be two or more distinct numbers in (0, 0.2) (de-magnifications)"
        )
    return s


def _lensed_kappa_hats(base: Catalogue, estimator, calib, steps, select):
    """kappa_hat of every galaxy of ``base`` unlensed, and de-magnified by each step (NaN
    where it leaves the selection), the calibration held fixed."""
    t0 = estimator.kappa_hat(base, calib)
    return t0, [_kappa_hat_lensed(base, -k, estimator, calib, select) for k in steps]


def _differences(t0, lensed, z, z_edges, steps, idx):
    """D(k) per step and bin [n_steps, n_bins], <T>(0) and the counts per bin, over the
    galaxies ``idx`` (a bootstrap resampling, or all of them)."""
    m0, n, _ = bin_means(t0[idx], z[idx], z_edges)
    d = [(m0 - bin_means(t[idx], z[idx], z_edges)[0]) / k for k, t in zip(steps, lensed)]
    return np.array(d), m0, n


def one_sided_differences(base: Catalogue, z_edges, estimator, calib, steps, select):
    """D(k) per step and bin [n_steps, n_bins], and <T>(0) per bin, for the selected sample
    ``base`` with the calibration ``calib`` held fixed."""
    t0, lensed = _lensed_kappa_hats(base, estimator, calib, steps, select)
    return _differences(t0, lensed, base.z, z_edges, steps, np.arange(len(base)))


def response_from_kappa_hats(t0, lensed, z, z_edges, steps, degree, n_boot, seed):
    """(eta, its bootstrap error, galaxies) per bin from each galaxy's kappa_hat unlensed
    (``t0``) and de-magnified by each of ``steps`` (``lensed``, NaN where it leaves the
    selection), with the calibration fixed: each galaxy's values are then fixed too, so the
    bootstrap resamples galaxies."""
    rng = np.random.default_rng(seed)

    def measure(idx):
        d, _, n = _differences(t0, lensed, z, z_edges, steps, idx)
        return extrapolate_to_zero(steps, d, degree), n

    eta, n = measure(np.arange(len(z)))
    boot = [measure(rng.integers(0, len(z), len(z)))[0] for _ in range(n_boot)]
    return eta, np.std(boot, axis=0, ddof=1), n


def data_response(
    cat: Catalogue,
    z_edges,
    estimator,
    steps=DEFAULT_STEPS,
    r_max: float = BGS_BRIGHT["r_max"],
    n_boot: int = 40,
    seed: int = 0,
    recalibrate: bool = True,
    select=None,
    degree: int = DEFAULT_DEGREE,
    calib=None,
) -> Response:
    """eta per bin of ``estimator`` from the observed catalogue ``cat`` (module docstring):
    the one-sided differences at ``steps`` extrapolated to k = 0, with a bootstrap error
    over the catalogue's galaxies (the calibration redone on every resampling when
    ``recalibrate``; held at the full sample's otherwise, for estimators whose fit is
    costly: then the error is that of this calibration's response). ``select``: the
    survey's selection (catalogue -> mask), default the BGS Bright cuts at ``r_max`` within
    the bins' redshift range. ``calib``: a calibration already made on the observed
    sample (implies ``recalibrate`` False). The Response's ``scatter`` is that of kappa_hat
    on the selected sample with the full sample's calibration."""
    steps = _check_steps(steps)
    if not (is_integer(degree) and 1 <= degree < len(steps)):
        raise ConfigError(
            f"response degree = {degree!r}: must be an integer in [1, {len(steps) - 1}]"
        )
    z_edges = np.asarray(z_edges, dtype=float)
    if not (is_integer(n_boot) and n_boot >= 2):
        raise ConfigError(f"response n_boot = {n_boot!r}: must be an integer >= 2")
    degree, n_boot = int(degree), int(n_boot)
    if select is None:
        select = lambda c: selected_mask(c, z_edges, r_max)  # noqa: E731
    base = cat.take(select(cat))
    if len(base) == 0:
        raise ConfigError(f"data response: no galaxy of {cat.source!r} passes the selection")

    if recalibrate and calib is None:
        rng = np.random.default_rng(seed)

        def measure(sample):
            calib = estimator.calibrate(sample, z_edges)
            t0, lensed = _lensed_kappa_hats(sample, estimator, calib, steps, select)
            d, _, n = _differences(t0, lensed, sample.z, z_edges, steps, np.arange(len(sample)))
            return extrapolate_to_zero(steps, d, degree), n, t0

        eta, n, t0 = measure(base)
        boot = [measure(base.take(rng.integers(0, len(base), len(base))))[0] for _ in range(n_boot)]
        eta_error = np.std(boot, axis=0, ddof=1)
    else:
        calib = estimator.calibrate(base, z_edges) if calib is None else calib
        t0, lensed = _lensed_kappa_hats(base, estimator, calib, steps, select)
        eta, eta_error, n = response_from_kappa_hats(
            t0, lensed, base.z, z_edges, steps, degree, n_boot, seed
        )
    return Response(
        z_edges=tuple(float(z) for z in z_edges),
        eta=eta,
        eta_error=eta_error,
        n_galaxies=n,
        method="data",
        estimator=getattr(estimator, "name", type(estimator).__name__),
        kappa=-float(max(steps)),
        scatter=bin_scatter(t0, base.z, z_edges),
    )


def bin_scatter(values, z, z_edges) -> np.ndarray:
    """rms of ``values`` about their mean in each redshift bin (NaN values left out)."""
    mean, _, _ = bin_means(values, z, z_edges)
    sq, _, _ = bin_means(values**2, z, z_edges)
    return np.sqrt(np.maximum(sq - mean**2, 0.0))


def _kappa_hat_lensed(cat, kappa, estimator, calib, select):
    """kappa_hat of every galaxy of ``cat`` seen through ``kappa`` with the calibration
    fixed, NaN where the lensed galaxy is not selected."""
    lensed = magnify(cat, kappa)
    keep = select(lensed)
    out = np.full(len(cat), np.nan)
    out[keep] = estimator.kappa_hat(lensed.take(keep), calib)
    return out


def injection_response_fixed(
    deep: Catalogue,
    z_edges,
    estimator,
    calib,
    kappa: float = 0.02,
    r_max: float = BGS_BRIGHT["r_max"],
    n_boot: int = 40,
    seed: int = 0,
) -> Response:
    """The truth a data response is checked against: two-sided injection of +-``kappa``
    into a catalogue ``deep`` that reaches past the flux limit, with the estimator's
    calibration ``calib`` (made on the observed sample) held fixed, and the scatter of
    kappa_hat on the unlensed selection; bootstrap errors over the deep galaxies."""
    z_edges = np.asarray(z_edges, dtype=float)

    def select(c):
        return selected_mask(c, z_edges, r_max)

    t = {k: _kappa_hat_lensed(deep, k, estimator, calib, select) for k in (kappa, -kappa, 0.0)}

    def measure(idx):
        zz = deep.z[idx]
        plus, _, _ = bin_means(t[kappa][idx], zz, z_edges)
        minus, _, _ = bin_means(t[-kappa][idx], zz, z_edges)
        mean0, n, _ = bin_means(t[0.0][idx], zz, z_edges)
        sq, _, _ = bin_means(t[0.0][idx] ** 2, zz, z_edges)
        return (plus - minus) / (2 * kappa), np.sqrt(sq - mean0**2), n

    eta, scatter, n = measure(np.arange(len(deep)))
    rng = np.random.default_rng(seed)
    boot = [measure(rng.integers(0, len(deep), len(deep))) for _ in range(n_boot)]
    return Response(
        z_edges=tuple(float(z) for z in z_edges),
        eta=eta,
        eta_error=np.std([b[0] for b in boot], axis=0, ddof=1),
        n_galaxies=n,
        method="injection, calibration fixed",
        estimator=getattr(estimator, "name", type(estimator).__name__),
        kappa=float(kappa),
        scatter=scatter,
        scatter_error=np.std([b[1] for b in boot], axis=0, ddof=1),
    )


@dataclasses.dataclass(frozen=True)
class PairedResponse:
    """A data response and its injected truth on the same galaxies, per bin: the data
    response (one-sided, :func:`data_response`'s with the calibration fixed), the injected
    one (:func:`injection_response_fixed`'s), the bootstrap error of each, and the error of
    their difference from the one bootstrap that resamples both together."""

    data: np.ndarray
    truth: np.ndarray
    data_error: np.ndarray
    truth_error: np.ndarray
    difference_error: np.ndarray

    @property
    def pull(self) -> np.ndarray:
        return (self.data - self.truth) / self.difference_error


def paired_response(
    deep: Catalogue,
    z_edges,
    estimator,
    calib,
    steps=DEFAULT_STEPS,
    degree: int = DEFAULT_DEGREE,
    kappa: float = 0.02,
    r_max: float = BGS_BRIGHT["r_max"],
    n_boot: int = 200,
    seed: int = 1,
    cuts=(),
) -> PairedResponse:
    """The data response of the observed sample (``deep`` cut at ``r_max``) against
    two-sided injection of +-``kappa`` into the same galaxies of ``deep`` (which reaches
    past the limit), the calibration ``calib`` of the observed sample held fixed in both;
    ``cuts``: the survey's own cuts (galaxies/cuts.py), re-applied to every catalogue.

    Every galaxy's kappa_hat is computed once unlensed, de-magnified by each step and
    magnified by +-kappa (NaN outside the selection), so both responses are functions of
    which galaxies are drawn: one bootstrap over ``deep`` resamples them together, and the
    scatter of their difference counts the galaxies they share once (two independent
    bootstraps combined in quadrature count them twice; measured 0.022 against 0.047 in the
    lowest bin for the paper estimator on the package mock, tests/sizes/test_calibration.py).
    """
    steps = _check_steps(steps)
    z_edges = np.asarray(z_edges, dtype=float)

    def select(c):
        return selected_mask(c, z_edges, r_max, cuts)

    def at(k):
        return _kappa_hat_lensed(deep, k, estimator, calib, select)

    t0, lensed, plus, minus = at(0.0), [at(-k) for k in steps], at(kappa), at(-kappa)

    def measure(idx):
        d, _, _ = _differences(t0, lensed, deep.z, z_edges, steps, idx)
        zz = deep.z[idx]
        truth = (bin_means(plus[idx], zz, z_edges)[0] - bin_means(minus[idx], zz, z_edges)[0]) / (
            2 * kappa
        )
        return extrapolate_to_zero(steps, d, degree), truth

    data, truth = measure(np.arange(len(deep)))
    rng = np.random.default_rng(seed)
    boot = np.array([measure(rng.integers(0, len(deep), len(deep))) for _ in range(n_boot)])
    return PairedResponse(
        data=data,
        truth=truth,
        data_error=np.std(boot[:, 0], axis=0, ddof=1),
        truth_error=np.std(boot[:, 1], axis=0, ddof=1),
        difference_error=np.std(boot[:, 0] - boot[:, 1], axis=0, ddof=1),
    )


# ------------------------------------------------------------------ score estimators


@dataclasses.dataclass(frozen=True)
class ScoreCalibration:
    """A score estimator's calibration: its population model (``model``), the mean score
    per z slice of the observed sample (subtracted: a model that is not the population's
    leaves a mean offset) and the mean information per bin used as normaliser."""

    model: object
    z_slices: np.ndarray
    slice_mean: np.ndarray
    norm: np.ndarray
    z_edges: np.ndarray


@dataclasses.dataclass(frozen=True)
class ScoreEstimator:
    """kappa_hat = (s - <s>_slice) / <s^2>_bin for a per-galaxy score s = d ln p / d kappa
    of a population model: ``fit(base, z_edges) -> model`` and ``score(model, cat) -> [n]``.
    The normaliser is the score's variance on the observed sample (the model's own <F> is
    what an over-confident model inflates), so the response is 1 only where the
    model is the population; the data response measures what it is."""

    name: str
    fit: object
    score: object
    z_slice: float = 0.01

    def calibrate(self, base: Catalogue, z_edges, model=None) -> ScoreCalibration:
        """The calibration on the observed sample ``base``; ``model``: a population already
        fitted to it (a resumed run's), else ``fit`` is called."""
        z_edges = np.asarray(z_edges, dtype=float)
        model = self.fit(base, z_edges) if model is None else model
        s = np.asarray(self.score(model, base))
        n_sl = max(1, int(round((z_edges[-1] - z_edges[0]) / self.z_slice)))
        z_slices = np.linspace(z_edges[0], z_edges[-1], n_sl + 1)
        mean, _, _ = bin_means(s, base.z, z_slices)
        centred = s - _lookup(mean, base.z, z_slices)
        var, _, _ = bin_means(centred**2, base.z, z_edges)
        return ScoreCalibration(model, z_slices, np.nan_to_num(mean), var, z_edges)

    def kappa_hat(self, cat: Catalogue, calib: ScoreCalibration) -> np.ndarray:
        s = np.asarray(self.score(calib.model, cat))
        centred = s - _lookup(calib.slice_mean, cat.z, calib.z_slices)
        return centred / _lookup(calib.norm, cat.z, calib.z_edges)


def _lookup(per_cell, z, edges):
    i = np.clip(np.digitize(z, edges) - 1, 0, len(edges) - 2)
    return np.asarray(per_cell)[i]


def known_model_estimator(p=None, cosmo=None, m_lim: float = BGS_BRIGHT["r_max"]):
    """The ``optimal`` estimator (sizes/estimators/optimal.py) with the built-in mock's own galaxy
    model as its population: the bound on the package mock, and only there."""
    from jaxdipole.cosmology import PLANCK18_PAPER
    from jaxdipole.galaxies import selection as sel
    from jaxdipole.galaxies.mock import load_mock_params
    from jaxdipole.sizes.estimators.optimal import galaxy_scores

    p = sel.model_arrays(load_mock_params()) if p is None else p
    cosmo = PLANCK18_PAPER if cosmo is None else cosmo
    return ScoreEstimator(
        "optimal",
        fit=lambda base, z_edges: (p, cosmo, (float(z_edges[0]), float(z_edges[-1]))),
        score=lambda model, cat: galaxy_scores(
            model[0], model[1], cat, m_lim, z_range=(model[2][0] - 0.01, model[2][1] + 0.01)
        ),
    )
