"""The amplitude of the measured dipole: A_D per redshift bin and combined, against the
expectation for the catalogue's own pairs.

A_D scales the linear-theory template t(d) of :func:`jaxdipole.measure.expectation.
footprint_expectation`, the mean of the estimator over the measurement's own footprint,
n(z) and kappa positions, with the kappa estimator's response to a Doppler convergence
(dipole/doppler.py): ``doppler_response = "velocity"`` puts epsilon_z = eta_z / eta of
each bin into the kappa galaxy's coefficient, "magnification" takes kappa_hat = kappa_v.
Generalised least squares with the precision Psi = h C^-1 (h the Hartlap factor for a
jackknife C, 1 for the exact noise covariance):

    A_D = t^T Psi xi / t^T Psi t,   sigma(A_D) = (t^T Psi t)^(-1/2),
    chi^2 = (xi - A_D t)^T Psi (xi - A_D t),   dof = n_d - 1

per bin, and on the bins stacked (the jackknife's covariance between bins included; the
noise covariance is block-diagonal: the bins share no kappa object) for the combined A_D.
The covariance: ``jackknife`` (MeasureConfig.jackknife: the data's own, cosmic variance
included) or ``noise`` (MeasureConfig.noise_errors: the exact kappa-noise part alone, a lower
bound on the error).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.linalg import block_diag

from jaxdipole._options import check_fields, choice, integer, number, text
from jaxdipole.errors import ConfigError
from jaxdipole.sky.regions import hartlap_factor, jackknife_covariance

COVARIANCES = ("jackknife", "noise", "file")
DOPPLER_RESPONSES = ("velocity", "magnification")
POWERS = ("camb-emu", "eh")
WHAT = "fit option"


@dataclasses.dataclass(frozen=True)
class FitConfig:
    """What the fit depends on besides the measurement folder.

    Parameters
    ----------
    bias_b0 : float
        The number counts' bias b(z) = b0 / D(z) (DESI's convention for BGS).
    redshift_response : tuple of float or None
        epsilon_z per bin (kappa.json's ``redshift_response``); needed with
        ``doppler_response = "velocity"``.
    doppler_response : {"velocity", "magnification"}
    covariance : {"jackknife", "noise", "file"}
    covariance_file : str or None
        With ``covariance = "file"``: a .npy array, [n_bins, n_d, n_d] (bins independent)
        or [n_bins n_d, n_bins n_d] (joint), on the measurement's separations: a
        covariance that does not come from the catalogue being fitted (the mean over mocks
        of the survey; docs/analysis.md on why).
    covariance_samples : int
        The number of mocks ``covariance_file`` was estimated from (the Hartlap factor);
        0 for an exact covariance.
    power : {"camb-emu", "eh"}
        The linear P(k) of the template.
    smoothing_mpc_h : float
        The number counts' Gaussian smoothing in the template, W(k) = exp(-k^2 R^2 / 2):
        0 for data; a mock's own where its density is smoothed (validation/lightcone.py).
    d_min_mpc_h : float or None
        Separations below it are left out of the fit (None: none).
    n_numbers, n_kappa : int
        The template's Monte Carlo subsamples per bin (footprint_expectation).
    seed : int
        Their seed.
    """

    bias_b0: float = number(dataclasses.MISSING, "number-count bias b0 of b(z) = b0 / D(z)", "B0")
    redshift_response: tuple[float, ...] | None = None
    doppler_response: str = choice(
        "velocity",
        DOPPLER_RESPONSES,
        "velocity: kappa_hat's response to a Doppler convergence, epsilon_z per bin from "
        "kappa.json (default); magnification: kappa_hat = kappa_v",
    )
    covariance: str = choice(
        "jackknife",
        COVARIANCES,
        "jackknife: the measurement's jackknife covariance (default); noise: the exact "
        "kappa-noise part alone; file: covariance_file's (e.g. from mocks of the survey)",
    )
    covariance_file: str | None = text(
        None,
        "a .npy covariance of xi: [n_bins, n_d, n_d] per bin or [n_bins n_d, n_bins n_d] "
        "joint, on the measurement's separations (with covariance 'file')",
        "PATH",
    )
    covariance_samples: int = integer(
        0,
        0,
        10**7,
        "the number of mocks covariance_file was estimated from, for the Hartlap factor "
        "(0: an exact covariance, no factor)",
    )
    power: str = choice("camb-emu", POWERS, "linear P(k) of the template")
    smoothing_mpc_h: float = number(
        0.0,
        "Gaussian smoothing R of the number counts in the template [Mpc/h] (0 for data; a "
        "mock's own where its density field is smoothed)",
        "MPC_H",
    )
    d_min_mpc_h: float | None = number(
        None, "smallest separation fitted [Mpc/h] (default: all)", "MPC_H", positive=True
    )
    n_numbers: int = integer(2000, 100, 10**7, "number-count positions per bin of the template")
    n_kappa: int = integer(20000, 100, 10**8, "kappa positions per bin of the template")
    seed: int = integer(0, 0, 2**31 - 1, "seed of the template's subsamples")

    def __post_init__(self):
        check_fields(self, WHAT)
        if self.redshift_response is not None:
            eps = tuple(float(v) for v in self.redshift_response)
            if not all(np.isfinite(eps)):
                raise ConfigError(
                    f"{WHAT} 'redshift_response' = {list(eps)}: finite numbers",
                    fields=("redshift_response",),
                )
            object.__setattr__(self, "redshift_response", eps)
        if self.covariance_file is not None and not isinstance(self.covariance_file, str):
            raise ConfigError(
                f"{WHAT} 'covariance_file' = {self.covariance_file!r}: a path",
                fields=("covariance_file",),
            )
        if self.covariance == "file" and self.covariance_file is None:
            raise ConfigError(
                f"{WHAT} 'covariance' = 'file' needs 'covariance_file' (a .npy covariance)",
                fields=("covariance", "covariance_file"),
            )
        if self.covariance != "file" and self.covariance_file is not None:
            raise ConfigError(
                f"{WHAT} 'covariance_file' = {self.covariance_file!r} is read only with "
                f"'covariance' = 'file' (now {self.covariance!r})",
                fields=("covariance_file", "covariance"),
            )
        if self.doppler_response == "velocity" and self.redshift_response is None:
            raise ConfigError(
                f"{WHAT} 'doppler_response' = 'velocity' needs 'redshift_response' (epsilon_z per "
                "bin: a kappa.json of jaxdipole kappa gives it), or 'magnification'",
                fields=("doppler_response", "redshift_response"),
            )

    def epsilon(self, n_bins: int) -> np.ndarray:
        """epsilon_z per bin as the template uses it (0 with 'magnification')."""
        if self.doppler_response == "magnification":
            return np.zeros(n_bins)
        eps = np.asarray(self.redshift_response, dtype=float)
        if len(eps) != n_bins:
            raise ConfigError(
                f"{WHAT} 'redshift_response' has {len(eps)} values for the measurement's "
                f"{n_bins} redshift bins",
                fields=("redshift_response",),
            )
        return eps

    def as_dict(self) -> dict:
        """JSON-ready (tuples as lists)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in vars(self).items()}


def gls_amplitude(xi, template, precision) -> dict:
    """A, its error, chi^2 and dof of xi = A t by generalised least squares (module
    docstring), for one data vector xi [p] with precision [p, p]."""
    xi, t, psi = (np.asarray(v, dtype=float) for v in (xi, template, precision))
    fisher = float(t @ psi @ t)
    if not fisher > 0:
        raise ConfigError("fit: the template is zero on the fitted separations")
    a = float(t @ psi @ xi) / fisher
    r = xi - a * t
    return {
        "A_D": a,
        "A_D_error": fisher**-0.5,
        "chi2": float(r @ psi @ r),
        "dof": int(len(xi) - 1),
        "chi2_null": float(xi @ psi @ xi),
    }


def _diagonal_blocks(joint, n_bins: int) -> list:
    """The per-bin blocks [p, p] on the diagonal of a joint [n_bins p, n_bins p] covariance."""
    p = len(joint) // n_bins
    return [joint[i * p : (i + 1) * p, i * p : (i + 1) * p] for i in range(n_bins)]


def covariances(summary: dict, config: FitConfig, keep) -> dict:
    """Per-bin and joint covariances of the kept separations and their Hartlap factors,
    from measure.json's ``summary`` (module docstring)."""
    bins = summary["bins"]
    n_bins, p = len(bins), int(np.count_nonzero(keep))
    if config.covariance == "jackknife":
        if "xi_jackknife" not in bins[0]:
            raise ConfigError(
                f"{WHAT} 'covariance' = 'jackknife': the measurement has no jackknife (rerun "
                "the measurement with 'jackknife' = N regions, N >= 100)",
                fields=("covariance",),
            )
        samples = np.concatenate(
            [np.asarray(b["xi_jackknife"], dtype=float)[:, keep] for b in bins], axis=1
        )
        n_reg = len(samples)
        joint = jackknife_covariance(samples)
        return {
            "kind": "jackknife",
            "n_regions": n_reg,
            "per_bin": _diagonal_blocks(joint, n_bins),
            "joint": joint,
            "hartlap_per_bin": hartlap_factor(n_reg, p),
            "hartlap_joint": hartlap_factor(n_reg, n_bins * p),
        }
    if config.covariance == "file":
        return _file_covariance(config, n_bins, keep)
    if "noise_cov" not in bins[0]:
        raise ConfigError(
            f"{WHAT} 'covariance' = 'noise': the measurement has no noise covariance (rerun "
            "the measurement with 'noise_errors')",
            fields=("covariance",),
        )
    per = [np.asarray(b["noise_cov"], dtype=float)[np.ix_(keep, keep)] for b in bins]
    joint = block_diag(*per)
    return {
        "kind": "noise",
        "per_bin": per,
        "joint": joint,
        "hartlap_per_bin": 1.0,
        "hartlap_joint": 1.0,
    }


def _file_covariance(config: FitConfig, n_bins: int, keep) -> dict:
    """covariances() of a covariance_file (FitConfig)."""
    from pathlib import Path

    path, n_d = Path(config.covariance_file), len(keep)
    try:
        c = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise ConfigError(
            f"{WHAT} 'covariance_file' = {str(path)!r}: cannot read a .npy array ({exc})",
            fields=("covariance_file",),
        ) from None
    if c.shape == (n_bins, n_d, n_d):
        joint = block_diag(*c.astype(float))
    elif c.shape == (n_bins * n_d, n_bins * n_d):
        joint = c.astype(float)
    else:
        raise ConfigError(
            f"{WHAT} 'covariance_file' = {str(path)!r}: shape {list(c.shape)}; the measurement "
            f"needs [{n_bins}, {n_d}, {n_d}] or [{n_bins * n_d}, {n_bins * n_d}]",
            fields=("covariance_file",),
        )
    if not (np.all(np.isfinite(joint)) and np.allclose(joint, joint.T, rtol=1e-10, atol=0)):
        raise ConfigError(
            f"{WHAT} 'covariance_file' = {str(path)!r}: not a finite symmetric matrix",
            fields=("covariance_file",),
        )
    idx = np.concatenate([i * n_d + np.flatnonzero(keep) for i in range(n_bins)])
    joint = joint[np.ix_(idx, idx)]
    p = int(np.count_nonzero(keep))
    n = config.covariance_samples
    return {
        "kind": "file",
        "file": str(path),
        "per_bin": _diagonal_blocks(joint, n_bins),
        "joint": joint,
        "hartlap_per_bin": hartlap_factor(n, p) if n else 1.0,
        "hartlap_joint": hartlap_factor(n, n_bins * p) if n else 1.0,
    }


def fit_amplitudes(xi, template, cov: dict, z_edges) -> dict:
    """fit.json's ``fit``: per bin and combined GLS amplitudes (module docstring);
    xi, template [n_bins, p] on the kept separations."""
    xi, t = np.asarray(xi, dtype=float), np.asarray(template, dtype=float)
    rows = []
    for i in range(len(xi)):
        psi = cov["hartlap_per_bin"] * np.linalg.inv(cov["per_bin"][i])
        rows.append({"z_lo": z_edges[i], "z_hi": z_edges[i + 1], **gls_amplitude(xi[i], t[i], psi)})
    psi = cov["hartlap_joint"] * np.linalg.inv(cov["joint"])
    return {"bins": rows, "combined": gls_amplitude(xi.ravel(), t.ravel(), psi)}
