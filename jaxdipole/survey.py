"""Survey descriptions: an immutable, validated container, presets and TOML files.

A :class:`Survey` holds concrete numbers (it is never traced). The forecast functions
take the traced part as a :class:`SurveyNumbers` pytree built by :func:`survey_numbers`,
so that b, f, sigma_kappa, nbar, area and l_p can be differentiated and vmapped.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from importlib import resources
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from jaxdipole._pytree import as_array, pytree_dataclass
from jaxdipole._stored import stored_jit
from jaxdipole.cosmology import PLANCK18_PAPER, Cosmology, growth, shell_volume_mpc3_h3
from jaxdipole.errors import ConfigError
from jaxdipole.ranges import MAX_SEPARATIONS, check_number, check_numbers

PRESETS = ("desi-bgs-lsst-y1", "ye2025", "desi-bgs-lsst-y1-bound")
# What a survey's sigma_kappa is: 'eta1', the estimator's scatter with its response to kappa
# assumed to be 1 (the paper's assumption); or an estimator of sizes/estimators/calibrated.py and
# sizes/estimators/optimal.py, whose sigma_kappa,effective = total scatter / abs(response) it holds.
KAPPA_ESTIMATORS = (
    "eta1",
    "paper",
    "redshift",
    "invariant",
    "fundamental-plane",
    "optimal",
    "optimal-sigma-v",
    "learned",
)


# the fields with one entry per redshift bin
PER_BIN_FIELDS = (
    "b",
    "nbar_h3_mpc3",
    "sigma_kappa",
    "nbar_kappa_h3_mpc3",
    "sigma_kappa_measured",
    "response_error_frac",
    "response_floor_frac",
    "b_kappa_over_b",
    "db_kappa_over_b_dz",
    "redshift_response",
)


# what a survey says of its sigma_kappa's estimator: a user's own sigma_kappa (a config over
# a preset, or a --sigma-kappa file) does not inherit them
ESTIMATOR_FIELDS = (
    "kappa_estimator",
    "sigma_kappa_measured",
    "response_error_frac",
    "response_area_deg2",
    "response_floor_frac",
    "b_kappa_over_b",
    "db_kappa_over_b_dz",
    "redshift_response",
)


def response_prior_frac(error_frac, error_area_deg2, floor_frac, area_deg2):
    """The fractional width of the kappa response's prior per bin for a survey of
    ``area_deg2``: the calibration's statistical error ``error_frac``, measured over
    ``error_area_deg2``, falls as 1 / sqrt(area) (a spread of means over galaxies), and the
    floor ``floor_frac`` (None: none) that checks of the method verify does not:

        sigma_A = sqrt((error_frac sqrt(error_area_deg2 / area_deg2))^2 + floor_frac^2).

    Pure jnp arithmetic, so the optimiser differentiates it through the area
    (docs/fisher.md, "The kappa response's calibration")."""
    import jax.numpy as jnp

    stat = jnp.asarray(error_frac) * jnp.sqrt(error_area_deg2 / area_deg2)
    if floor_frac is None:
        return stat
    return jnp.sqrt(stat**2 + jnp.asarray(floor_frac) ** 2)


def _bad(field, value, why):
    if isinstance(value, tuple):
        value = list(value)
    return ConfigError(f"survey field '{field}' = {value!r}: {why}")


@dataclasses.dataclass(frozen=True)
class Survey:
    """One survey: redshift bins and the per-bin tracer and noise numbers.

    Per-bin fields are tuples of one value per redshift bin; every field is checked at
    construction against the ranges table (jaxdipole/ranges.py), an error naming it.
    kappa_hat is divided by the measured response, so the response's error is a
    multiplicative error on the dipole, a nuisance amplitude in the Fisher matrices
    (fisher/matrix.py).

    Parameters
    ----------
    name : str
        The survey's name, recorded in every output.
    z_edges : tuple of float
        Redshift bin edges, [n_bins + 1], increasing.
    b : tuple of float
        Linear bias of the number-count tracer per bin.
    nbar_h3_mpc3 : tuple of float
        Number density of the number-count tracer per bin, in (h/Mpc)^3.
    sigma_kappa : tuple of float
        The kappa noise per galaxy per bin, what ``kappa_estimator`` says it is.
    area_deg2 : float
        The overlap's sky area in deg^2.
    l_p_mpc_h : float
        The paper's cell size in Mpc/h (the ``noise="cell"`` model, ``shells="paper"``).
    separations_mpc_h : tuple of float
        The separations d of the dipole in Mpc/h, increasing.
    nbar_kappa_h3_mpc3 : tuple of float or None
        Number density of the galaxies whose sizes give kappa, in (h/Mpc)^3 (None: the
        same galaxies as the number-count tracer).
    description : str
        Free text, recorded.
    kappa_estimator : str
        What ``sigma_kappa`` is: one of KAPPA_ESTIMATORS ("eta1": the paper's, response
        assumed 1; "learned", "optimal", ...: sigma_kappa,effective = scatter / response).
    sigma_kappa_measured : tuple of float or None
        The image-measurement part of ``sigma_kappa`` per bin (None: not given).
    response_error_frac : tuple of float or None
        Fractional 1-sigma statistical error of the estimator's response as the survey
        calibrates it, per bin (None: the response taken as exact).
    response_area_deg2 : float or None
        The area in deg^2 over which ``response_error_frac`` was measured (None: this
        survey's own); the error scales as 1/sqrt(area).
    response_floor_frac : tuple of float or None
        The floor per bin that checks of the method verify, added in quadrature (None:
        none); the prior at an area is :func:`response_prior_frac`.
    b_kappa_over_b, db_kappa_over_b_dz : tuple of float or None
        The estimator's environment bias in units of the tracer's and its slope in z, per
        bin (both or neither): the forecast reports the kappa power and the spurious dipole
        they cause (dipole/environment.py).
    redshift_response : tuple of float or None
        epsilon_z = eta_z / eta per bin: the kappa estimator's response to the observed
        redshift at fixed intrinsic properties over its response to a magnification
        (sizes/estimators/velocity.py), so that its response to the Doppler convergence is
        eta_v = eta (1 + epsilon_z (1 + z) / (1/(r calH) - 1)). Used by the forecast with
        the option doppler_response 'velocity' (None: not measured).
    bias_b0 : float or None
        b(z) = b0 / D(z), where b came from that law (config key ``bias_b0``): the
        redshift-integrated bins (dipole/zbins.py) follow it within each bin.
    dndz_z_edges, dndz_per_deg2 : tuple of float or None
        The step-function dN/dz (per deg^2 per unit z) nbar came from, where it did
        (config table ``[dndz]``); followed within each bin in the same way.
    """

    name: str
    z_edges: tuple[float, ...]
    b: tuple[float, ...]
    nbar_h3_mpc3: tuple[float, ...]
    sigma_kappa: tuple[float, ...]
    area_deg2: float
    l_p_mpc_h: float
    separations_mpc_h: tuple[float, ...]
    nbar_kappa_h3_mpc3: tuple[float, ...] | None = None
    description: str = ""
    kappa_estimator: str = "eta1"
    sigma_kappa_measured: tuple[float, ...] | None = None
    response_error_frac: tuple[float, ...] | None = None
    response_area_deg2: float | None = None
    response_floor_frac: tuple[float, ...] | None = None
    b_kappa_over_b: tuple[float, ...] | None = None
    db_kappa_over_b_dz: tuple[float, ...] | None = None
    redshift_response: tuple[float, ...] | None = None
    # the laws b and nbar came from, where they did (config keys bias_b0 and [dndz]): the
    # redshift-integrated bins (dipole/zbins.py) follow them within each bin
    bias_b0: float | None = None
    dndz_z_edges: tuple[float, ...] | None = None
    dndz_per_deg2: tuple[float, ...] | None = None

    def __post_init__(self):
        if self.kappa_estimator not in KAPPA_ESTIMATORS:
            raise _bad(
                "kappa_estimator",
                self.kappa_estimator,
                f"must be one of {', '.join(KAPPA_ESTIMATORS)}",
            )
        for name in (
            "z_edges",
            "b",
            "nbar_h3_mpc3",
            "sigma_kappa",
            "separations_mpc_h",
            "nbar_kappa_h3_mpc3",
            "sigma_kappa_measured",
            "response_error_frac",
            "response_floor_frac",
            "b_kappa_over_b",
            "db_kappa_over_b_dz",
            "redshift_response",
        ):
            value = getattr(self, name)
            if value is None:
                continue
            object.__setattr__(self, name, check_numbers(name, value, "survey"))
        if self.response_area_deg2 is not None:
            area = check_number("response_area_deg2", self.response_area_deg2, "survey")
            object.__setattr__(self, "response_area_deg2", area)
        for name in ("response_area_deg2", "response_floor_frac"):
            if getattr(self, name) is not None and self.response_error_frac is None:
                raise _bad(
                    name,
                    getattr(self, name),
                    "belongs to a response error: give response_error_frac too",
                )
        if len(self.separations_mpc_h) > MAX_SEPARATIONS:
            raise _bad(
                "separations_mpc_h",
                f"{len(self.separations_mpc_h)} entries",
                f"at most {MAX_SEPARATIONS} (each is a row of the j1 tables)",
            )
        for name in ("area_deg2", "l_p_mpc_h"):
            object.__setattr__(self, name, check_number(name, getattr(self, name), "survey"))
        if self.separations_mpc_h[0] < self.l_p_mpc_h:
            raise _bad(
                "separations_mpc_h",
                self.separations_mpc_h,
                f"the smallest separation must be >= l_p_mpc_h = {self.l_p_mpc_h:g} (a pair of "
                "cells closer than one cell is not a separation the grid resolves)",
            )

        z = np.asarray(self.z_edges)
        if z.size < 2:
            raise _bad("z_edges", self.z_edges, "need at least two edges")
        if np.any(np.diff(z) <= 0):
            raise _bad("z_edges", self.z_edges, "edges must be strictly increasing")
        n_bins = z.size - 1
        for name in PER_BIN_FIELDS:
            value = getattr(self, name)
            if value is not None and len(value) != n_bins:
                raise _bad(
                    name, value, f"has {len(value)} entries but z_edges defines {n_bins} bins"
                )
        if (self.b_kappa_over_b is None) != (self.db_kappa_over_b_dz is None):
            raise _bad(
                "b_kappa_over_b" if self.b_kappa_over_b is None else "db_kappa_over_b_dz",
                None,
                "b_kappa_over_b and db_kappa_over_b_dz come together (give both or neither)",
            )
        if self.sigma_kappa_measured is not None and any(
            not 0 <= m <= t for m, t in zip(self.sigma_kappa_measured, self.sigma_kappa)
        ):
            raise _bad(
                "sigma_kappa_measured",
                self.sigma_kappa_measured,
                "must be >= 0 and at most sigma_kappa in each bin",
            )
        d = np.asarray(self.separations_mpc_h)
        if np.any(np.diff(d) <= 0):
            raise _bad(
                "separations_mpc_h",
                self.separations_mpc_h,
                "separations must be strictly increasing",
            )

    @property
    def n_bins(self) -> int:
        """Number of redshift bins."""
        return len(self.z_edges) - 1

    def response_prior_at(self, area_deg2):
        """The fractional width of the response prior per bin for this survey's estimator
        over ``area_deg2`` (:func:`response_prior_frac`).

        Parameters
        ----------
        area_deg2 : float or jax.Array
            The area in deg^2 (traced for the optimiser's designs).

        Returns
        -------
        jax.Array or None
            [n_bins], or None where the response is taken as exact.
        """
        if self.response_error_frac is None:
            return None
        return response_prior_frac(
            np.asarray(self.response_error_frac),
            self.area_deg2 if self.response_area_deg2 is None else self.response_area_deg2,
            None if self.response_floor_frac is None else np.asarray(self.response_floor_frac),
            area_deg2,
        )

    @property
    def response_prior_bins(self) -> tuple[int, ...]:
        """The bins whose response prior is non-zero (an error or a floor there), which
        free an amplitude A_i; computed in NumPy, so the optimiser can ask under a trace."""
        if self.response_error_frac is None:
            return ()
        live = np.asarray(self.response_error_frac) > 0
        if self.response_floor_frac is not None:
            live |= np.asarray(self.response_floor_frac) > 0
        return tuple(int(i) for i in np.flatnonzero(live))

    @property
    def response_prior(self) -> np.ndarray | None:
        """:meth:`response_prior_at` this survey's own area."""
        prior = self.response_prior_at(self.area_deg2)
        return None if prior is None else np.asarray(prior)

    def response_prior_record(self) -> dict | None:
        """What the response prior is made of, for every output that uses it.

        Returns
        -------
        dict or None
            The error, its area, the floor, the survey's area, the prior per bin and the
            law; None where the response is taken as exact.
        """
        if self.response_error_frac is None:
            return None
        return {
            "response_error_frac": list(self.response_error_frac),
            "response_area_deg2": self.response_area_deg2,
            "response_floor_frac": None
            if self.response_floor_frac is None
            else list(self.response_floor_frac),
            "area_deg2": self.area_deg2,
            "prior_frac": [float(x) for x in self.response_prior],
            "law": "sqrt((response_error_frac * sqrt(response_area_deg2 / area_deg2))^2 + "
            "response_floor_frac^2) (survey.response_prior_frac)",
        }

    @property
    def z_mid(self) -> np.ndarray:
        """The bins' centres in redshift, [n_bins]."""
        z = np.asarray(self.z_edges)
        return 0.5 * (z[1:] + z[:-1])

    def replace(self, **changes) -> Survey:
        """A copy with some fields changed (validated again).

        Parameters
        ----------
        **changes
            Fields and their new values (an unknown field is refused, by name).

        Returns
        -------
        Survey
        """
        known = [f.name for f in dataclasses.fields(self)]
        unknown = sorted(set(changes) - set(known))
        if unknown:
            raise ConfigError(
                f"Survey.replace: unknown field {unknown[0]!r} (fields: {', '.join(known)})"
            )
        return dataclasses.replace(self, **changes)

    def bins(self, start: int, stop: int) -> Survey:
        """The survey of redshift bins start..stop-1 alone: every per-bin field sliced.

        Parameters
        ----------
        start, stop : int
            The bins kept, start..stop-1.

        Returns
        -------
        Survey
        """
        if not (0 <= start < stop <= self.n_bins):
            raise ConfigError(f"survey bins {start}:{stop}: must lie within 0:{self.n_bins}")
        per_bin = {
            name: None if getattr(self, name) is None else getattr(self, name)[start:stop]
            for name in PER_BIN_FIELDS
        }
        return self.replace(z_edges=self.z_edges[start : stop + 1], **per_bin)


@pytree_dataclass
class SurveyNumbers:
    """The traced survey inputs of the forecast, per redshift bin (area and l_p shared):
    the leaves autodiff differentiates (Fisher matrices, survey design).

    Parameters
    ----------
    b : jax.Array
        Tracer bias, [n_bins].
    f : jax.Array
        Growth rate, [n_bins].
    sigma_kappa : jax.Array
        kappa noise per galaxy, [n_bins].
    nbar_h3_mpc3 : jax.Array
        Number-count density in (h/Mpc)^3, [n_bins].
    nbar_kappa_h3_mpc3 : jax.Array
        Density of the kappa galaxies in (h/Mpc)^3, [n_bins].
    area_deg2 : jax.Array
        Sky area in deg^2, scalar.
    l_p_mpc_h : jax.Array
        The paper's cell size in Mpc/h, scalar.
    doppler_z_term : jax.Array
        epsilon_z (1 + z) per bin, [n_bins]: what the estimator's response to the observed
        redshift takes from the Doppler prefactor (dipole/signal.doppler_prefactor); 0
        where the response to a velocity is taken as the response to a magnification.
    """

    b: jax.Array
    f: jax.Array
    sigma_kappa: jax.Array
    nbar_h3_mpc3: jax.Array
    nbar_kappa_h3_mpc3: jax.Array
    area_deg2: jax.Array
    l_p_mpc_h: jax.Array
    doppler_z_term: jax.Array


def survey_numbers(survey: Survey, cosmo: Cosmology, velocity: bool = False) -> SurveyNumbers:
    """The survey's numbers as arrays, with f(z) at each bin centre from ``cosmo``;
    ``velocity``: take the survey's ``redshift_response`` into the Doppler prefactor (the
    forecast option doppler_response 'velocity'; the field must then be given)."""
    _, f = growth(cosmo, np.asarray(survey.z_mid, dtype=float))
    nbar = as_array(survey.nbar_h3_mpc3, float)
    nbar_k = (
        nbar if survey.nbar_kappa_h3_mpc3 is None else as_array(survey.nbar_kappa_h3_mpc3, float)
    )
    return SurveyNumbers(
        b=as_array(survey.b, float),
        f=f,
        sigma_kappa=as_array(survey.sigma_kappa, float),
        nbar_h3_mpc3=nbar,
        nbar_kappa_h3_mpc3=nbar_k,
        area_deg2=as_array(survey.area_deg2, float),
        l_p_mpc_h=as_array(survey.l_p_mpc_h, float),
        doppler_z_term=as_array(_doppler_z_term(survey, velocity), float),
    )


def _doppler_z_term(survey: Survey, velocity: bool) -> np.ndarray:
    if not velocity:
        return np.zeros(survey.n_bins)
    if survey.redshift_response is None:
        raise ConfigError(
            f"survey {survey.name!r}: forecast option 'doppler_response' = 'velocity' needs the "
            "survey field 'redshift_response' (epsilon_z = eta_z / eta per bin, as "
            "the kappa.json of jaxdipole kappa records it)",
            fields=("doppler_response",),
        )
    return np.asarray(survey.redshift_response) * (1.0 + np.asarray(survey.z_mid, dtype=float))


# ---------------------------------------------------------------- config files

_SURVEY_KEYS = {
    "name",
    "description",
    "preset",
    "z_edges",
    "area_deg2",
    "l_p_mpc_h",
    "sigma_kappa",
    "separations_mpc_h",
    "bias",
    "bias_b0",
    "nbar_h3_mpc3",
    "nbar_kappa_h3_mpc3",
    "dndz",
    "cosmology",
    "kappa_estimator",
    "sigma_kappa_measured",
    "response_error_frac",
    "response_area_deg2",
    "response_floor_frac",
    "b_kappa_over_b",
    "db_kappa_over_b_dz",
    "redshift_response",
}
_COSMO_KEYS = {"Omega_c", "Omega_b", "h", "sigma8", "n_s", "N_eff", "T_cmb_K"}


def _separations(value):
    if isinstance(value, dict):
        extra = set(value) - {"start", "stop", "step"}
        if extra or len(value) != 3:
            raise _bad(
                "separations_mpc_h", value, "a table needs exactly the keys start, stop, step"
            )
        start, stop, step = (value[k] for k in ("start", "stop", "step"))
        if not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in (start, stop, step)
        ):
            raise _bad("separations_mpc_h", value, "start, stop and step must be numbers")
        if not all(math.isfinite(v) for v in (start, stop, step)):
            raise _bad("separations_mpc_h", value, "start, stop and step must be finite")
        if step <= 0 or stop < start:
            raise _bad("separations_mpc_h", value, "need step > 0 and stop >= start")
        n = int(round((stop - start) / step)) + 1
        if n > MAX_SEPARATIONS:
            raise _bad(
                "separations_mpc_h",
                value,
                f"gives {n} separations; at most {MAX_SEPARATIONS} (each is a row of the j1 tables)",
            )
        return tuple(float(start + i * step) for i in range(n))
    return value


@stored_jit
def dndz_counts_per_deg2(z_edges, dndz_z_edges, dndz_per_deg2):
    """Counts per deg^2 in each bin of a dN/dz given as constant in slices: the integral of
    the piecewise-constant dN/dz over each bin. Pure JAX, so differentiable in z_edges."""
    ze, dn = jnp.asarray(dndz_z_edges), jnp.asarray(dndz_per_deg2)
    lo, hi = z_edges[:-1, None], z_edges[1:, None]
    overlap = jnp.clip(jnp.minimum(hi, ze[None, 1:]) - jnp.maximum(lo, ze[None, :-1]), 0.0, None)
    return jnp.sum(overlap * dn[None, :], axis=1)


def preset_dndz(name: str = PRESETS[0]) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(z_edges, per_deg2) of a preset's [dndz] table."""
    table = _preset_dict(name)["dndz"]
    return tuple(table["z_edges"]), tuple(table["per_deg2"])


def nbar_from_dndz(cosmo: Cosmology, z_edges, dndz_z_edges, dndz_per_deg2) -> np.ndarray:
    """nbar per bin in (h/Mpc)^3 from dN/dz per deg^2 given as constant in slices.

    Counts per deg^2 in each bin (the integral of the piecewise-constant dN/dz over the
    bin) divided by the bin's comoving volume per deg^2 in ``cosmo``.
    """
    ze = np.asarray(check_numbers("dndz.z_edges", dndz_z_edges, "survey"))
    dn = np.asarray(check_numbers("dndz.per_deg2", dndz_per_deg2, "survey"))
    if ze.ndim != 1 or dn.shape != (ze.size - 1,) or np.any(np.diff(ze) <= 0):
        raise _bad(
            "dndz",
            {"z_edges": list(ze), "per_deg2": list(dn)},
            "need increasing z_edges and one value per slice",
        )
    zb = np.asarray(z_edges, dtype=float)
    if zb[0] < ze[0] - 1e-12 or zb[-1] > ze[-1] + 1e-12:
        raise _bad("dndz.z_edges", list(ze), f"must cover the survey bins {list(zb)}")
    counts = np.asarray(dndz_counts_per_deg2(zb, ze, dn))
    vol = np.asarray(shell_volume_mpc3_h3(cosmo, zb[:-1], zb[1:], 1.0))
    nbar = counts / vol
    if np.any(nbar <= 0):
        raise _bad("dndz.per_deg2", list(dn), "gives zero galaxies in a survey bin")
    return nbar


def survey_from_dict(
    config: dict, cosmo: Cosmology = PLANCK18_PAPER, source: str = "config"
) -> Survey:
    """Build a :class:`Survey` from a parsed config; ``preset`` names a base to override.

    Parameters
    ----------
    config : dict
        The config's keys (docs/conventions.md), e.g. from ``tomllib``; b may be given as
        ``bias_b0`` and nbar as a ``[dndz]`` table, derived with ``cosmo``.
    cosmo : Cosmology
        The cosmology b(z) and nbar(z) are derived in.
    source : str
        What the config came from (a file name): every error names it.

    Returns
    -------
    Survey
    """
    try:
        return _survey_from_dict(config, cosmo, source)
    except ConfigError as exc:
        if str(exc).startswith(source):
            raise
        raise ConfigError(f"{source}: {exc}") from None


def _survey_from_dict(config: dict, cosmo: Cosmology, source: str) -> Survey:
    if not isinstance(config, dict):
        raise ConfigError(
            f"{source}: expected a table of survey fields, got {type(config).__name__}"
        )
    unknown = sorted(set(config) - _SURVEY_KEYS)
    if unknown:
        raise ConfigError(
            f"{source}: unknown key {unknown[0]!r} (known keys: {', '.join(sorted(_SURVEY_KEYS))})"
        )
    config = dict(config)
    if "preset" in config:
        base = _preset_dict(config.pop("preset"))
        if "sigma_kappa" in config:
            # the user's own sigma_kappa: what the preset says of its own no longer applies
            for name in ESTIMATOR_FIELDS:
                base.pop(name, None)
        base.update(config)
        config = base
    config.pop("cosmology", None)
    for key in ("z_edges", "area_deg2", "l_p_mpc_h", "sigma_kappa", "separations_mpc_h"):
        if key not in config:
            raise ConfigError(f"{source}: missing required key {key!r}")
    if ("bias" in config) == ("bias_b0" in config):
        raise ConfigError(
            f"{source}: give exactly one of 'bias' (per bin) or 'bias_b0' (b = b0/D(z))"
        )
    if ("nbar_h3_mpc3" in config) == ("dndz" in config):
        raise ConfigError(
            f"{source}: give exactly one of 'nbar_h3_mpc3' (per bin) or a [dndz] table"
        )

    z_edges = config["z_edges"]

    laws = {}
    if "bias_b0" in config:
        b0 = check_number("bias_b0", config["bias_b0"], source)
        zb = _edges_or_raise(z_edges)
        d, _ = growth(cosmo, 0.5 * (zb[1:] + zb[:-1]))
        bias = list(b0 / np.asarray(d))
        laws["bias_b0"] = b0
    else:
        bias = config["bias"]
    if "dndz" in config:
        table = config["dndz"]
        if not isinstance(table, dict) or set(table) != {"z_edges", "per_deg2"}:
            raise _bad("dndz", table, "must be a table with exactly the keys z_edges and per_deg2")
        nbar = list(
            nbar_from_dndz(cosmo, _edges_or_raise(z_edges), table["z_edges"], table["per_deg2"])
        )
        laws["dndz_z_edges"] = tuple(float(x) for x in table["z_edges"])
        laws["dndz_per_deg2"] = tuple(float(x) for x in table["per_deg2"])
    else:
        nbar = config["nbar_h3_mpc3"]
    return Survey(
        name=str(config.get("name", source)),
        description=str(config.get("description", "")),
        z_edges=z_edges,
        b=bias,
        nbar_h3_mpc3=nbar,
        nbar_kappa_h3_mpc3=config.get("nbar_kappa_h3_mpc3"),
        sigma_kappa=config["sigma_kappa"],
        kappa_estimator=config.get("kappa_estimator", "eta1"),
        sigma_kappa_measured=config.get("sigma_kappa_measured"),
        response_error_frac=config.get("response_error_frac"),
        response_area_deg2=config.get("response_area_deg2"),
        response_floor_frac=config.get("response_floor_frac"),
        b_kappa_over_b=config.get("b_kappa_over_b"),
        db_kappa_over_b_dz=config.get("db_kappa_over_b_dz"),
        redshift_response=config.get("redshift_response"),
        area_deg2=config["area_deg2"],
        l_p_mpc_h=config["l_p_mpc_h"],
        separations_mpc_h=_separations(config["separations_mpc_h"]),
        **laws,
    )


def _edges_or_raise(z_edges) -> np.ndarray:
    z = np.asarray(check_numbers("z_edges", z_edges, "survey"))
    if z.size < 2 or np.any(np.diff(z) <= 0):
        raise _bad("z_edges", z_edges, "need >= 2 finite, non-negative, strictly increasing edges")
    return z


def _preset_dict(name: str) -> dict:
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r} (available: {', '.join(PRESETS)})")
    text = resources.files("jaxdipole").joinpath(f"data/{name}.toml").read_text()
    return tomllib.loads(text)


def load_preset(name: str, cosmo: Cosmology = PLANCK18_PAPER) -> Survey:
    """A built-in survey; b(z) and nbar(z) are derived with ``cosmo``.

    Parameters
    ----------
    name : str
        A name of ``PRESETS`` (e.g. "desi-bgs-lsst-y1", the default survey).
    cosmo : Cosmology

    Returns
    -------
    Survey
    """
    return survey_from_dict(_preset_dict(name), cosmo, source=f"preset {name!r}")


def read_toml(path) -> dict:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot read config file {str(path)!r}: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"config file {str(path)!r} is not UTF-8 text (byte {exc.start}: {exc.reason})"
        ) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"malformed TOML in {str(path)!r}: {exc}") from None


def read_builtin_or_file(
    name_or_path: str, builtins, folder: str, unknown: str, fields=()
) -> tuple[dict, str]:
    """(parsed TOML, origin) of a built-in file ``data/FOLDER/NAME.toml`` when
    ``name_or_path`` is one of ``builtins``, else of the file at that path; a name that is
    neither is refused with ``unknown`` (the caller's wording, naming the field ``fields``)."""
    if name_or_path in builtins:
        text = resources.files("jaxdipole").joinpath(f"data/{folder}/{name_or_path}.toml")
        return tomllib.loads(text.read_text()), repr(name_or_path)
    path = Path(name_or_path)
    if path.suffix != ".toml" and not path.exists():
        raise ConfigError(unknown, fields=fields)
    return read_toml(path), str(path)


def cosmology_from_dict(config: dict, source: str = "config") -> Cosmology:
    """The ``[cosmology]`` table of a config (absent: the paper's cosmology)."""
    table = config.get("cosmology", {})
    if not isinstance(table, dict):
        raise ConfigError(f"{source}: 'cosmology' must be a table")
    unknown = sorted(set(table) - _COSMO_KEYS)
    if unknown:
        raise ConfigError(
            f"{source}: unknown cosmology key {unknown[0]!r} (known: {', '.join(sorted(_COSMO_KEYS))})"
        )
    for key, value in table.items():
        check_number(key, value, f"{source} [cosmology]")
    try:
        return Cosmology(**{k: float(v) for k, v in table.items()})
    except ValueError as exc:
        raise ConfigError(str(exc)) from None


def load_config(path: str | Path) -> tuple[Survey, Cosmology]:
    """Survey and cosmology from a TOML file (see docs/conventions.md for the keys).

    Parameters
    ----------
    path : str or pathlib.Path
        The TOML file.

    Returns
    -------
    survey : Survey
    cosmo : Cosmology
        The file's ``[cosmology]`` (the paper's where it gives none).
    """
    config = read_toml(path)
    cosmo = cosmology_from_dict(config, source=str(path))
    return survey_from_dict(config, cosmo, source=str(path)), cosmo


def cut_separations(survey, d_min, field: str = "d_min_mpc_h", keep_below: bool = False) -> Survey:
    """The survey with separations below ``d_min`` dropped (None: unchanged); refused if
    fewer than two would be left. ``field``: the option's name in errors (a probe's own cut,
    e.g. "d_min_clustering_mpc_h"). ``keep_below``: only check, drop nothing (a caller that
    masks instead, as the Fisher matrix does for its two probes)."""
    if d_min is None:
        return survey
    try:
        d_min = check_number("d_min_mpc_h", d_min)
    except ConfigError as exc:
        raise ConfigError(f"'{field}': {exc}", fields=(field,)) from None
    kept = tuple(d for d in survey.separations_mpc_h if d >= d_min - 1e-9)
    if len(kept) < 2:
        raise ConfigError(
            f"'{field}' = {d_min:g}: leaves {len(kept)} of the survey's separations "
            f"({survey.separations_mpc_h[0]:g} to {survey.separations_mpc_h[-1]:g} Mpc/h); "
            "need at least two",
            fields=(field,),
        )
    return survey if keep_below else survey.replace(separations_mpc_h=kept)
