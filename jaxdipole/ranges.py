"""The physical ranges every input is checked against, in one place (docs/usage.md,
"Enforced ranges", lists them; tests/test_ranges.py checks it does).

Each entry: (low, high, why). Both bounds are inclusive; a value outside, NaN, inf, a
boolean or a string is refused with the field, the value and the range named. The ranges
are wide enough for any survey or cosmology this tool forecasts and narrow enough that a
typo (H0 typed for h, a bin edge at z = 2e4) cannot run to a silently wrong answer.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from jaxdipole.constants import FULL_SKY_DEG2
from jaxdipole.errors import ConfigError


def _is_number(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


def is_integer(v) -> bool:
    """An int or a NumPy integer (what a loop over np.arange gives), not a bool."""
    return isinstance(v, numbers.Integral) and not isinstance(v, (bool, np.bool_))


RANGES: dict[str, tuple[float, float, str]] = {
    # cosmology
    "Omega_c": (0.01, 0.99, "cold dark matter density today (Omega_c + Omega_b <= 1)"),
    "Omega_b": (0.001, 0.2, "baryon density today"),
    "h": (0.2, 1.5, "H0 / (100 km/s/Mpc): 0.677, not 67.7"),
    "sigma8": (0.1, 2.0, "rms linear fluctuation in 8 Mpc/h spheres"),
    "n_s": (0.5, 1.5, "scalar spectral index"),
    "N_eff": (0.0, 10.0, "effective number of massless neutrinos"),
    "T_cmb_K": (
        1e-4,
        5.0,
        "CMB temperature today [K]; near 1e-4 turns radiation off (0: CAMB divides by it)",
    ),
    # survey
    "z_edges": (0.0, 5.0, "redshift bin edges (beyond z = 5 this linear theory is untested)"),
    "b": (0.1, 20.0, "linear galaxy bias"),
    "nbar_h3_mpc3": (1e-9, 10.0, "galaxy number density [(h/Mpc)^3]"),
    "nbar_kappa_h3_mpc3": (1e-9, 10.0, "size-sample number density [(h/Mpc)^3]"),
    "sigma_kappa": (0.0, 1e6, "kappa noise per galaxy (1e6: a bin without kappa information)"),
    "sigma_kappa_measured": (0.0, 10.0, "image-measurement part of sigma_kappa"),
    "b_kappa_over_b": (
        -1.0,
        1.0,
        "the kappa estimator's environment bias over the tracer's, Cov(kappa_hat, b(x)/b)",
    ),
    "db_kappa_over_b_dz": (-5.0, 5.0, "d(b_kappa / b) / dz within each bin"),
    "redshift_response": (
        -20.0,
        20.0,
        "eta_z / eta: the kappa estimator's response to the observed redshift over its "
        "response to a magnification",
    ),
    "response_error_frac": (
        0.0,
        0.9,
        "fractional 1-sigma error of the kappa estimator's calibrated response",
    ),
    "response_floor_frac": (
        0.0,
        0.9,
        "fractional floor of the response's calibration that checks of the method verify",
    ),
    "response_area_deg2": (
        1e-4,
        FULL_SKY_DEG2,
        "area the response error was measured over [deg^2]",
    ),
    "l_p_mpc_h": (0.5, 50.0, "grid cell size [Mpc/h]"),
    "area_deg2": (1e-4, FULL_SKY_DEG2, "survey overlap [deg^2], at most the full sky"),
    "separations_mpc_h": (0.5, 2000.0, "dipole separations [Mpc/h]; at least l_p"),
    "bias_b0": (0.1, 20.0, "b(z) = b0 / D(z)"),
    # the optimiser's bounds
    "area_max_deg2": (1e-4, FULL_SKY_DEG2, "largest area the optimiser may choose [deg^2]"),
    "min_width": (1e-3, 1.0, "narrowest redshift bin the optimiser may make (in z)"),
    # forecast options
    "d_min_mpc_h": (
        0.5,
        2000.0,
        "smallest separation a probe uses [Mpc/h]",
    ),
    "fog_sigma_v_mpc_h": (0.0, 50.0, "fingers-of-god velocity dispersion [Mpc/h]"),
    # the fit's template
    "smoothing_mpc_h": (0.0, 100.0, "Gaussian smoothing of the number counts [Mpc/h]"),
    "dndz.per_deg2": (0.0, 1e7, "dN/dz per deg^2"),
    "r_max": (10.0, 30.0, "r-band flux limit of a spectroscopic sample [AB mag]"),
    # the size measurer's own response, d ln R_measured / d ln R_true (sizes/kappa_run.py)
    "size_response": (0.05, 3.0, "the size measurer's response d ln R_measured / d ln R_true"),
    "size_response_error": (0.0, 1.0, "the error of the size measurer's response"),
    # the size stage's cells and galight's cutout (sizes/run.py)
    "mag_cell": (1e-3, 5.0, "magnitude cell of the intrinsic size scatter [mag]"),
    "galight_cutout": (1e-3, 1.0, "fraction of the stamp side galight fits"),
    # imaging descriptions (data/imaging/*.toml, sizes/imaging/descriptions.py)
    "pixel_scale_arcsec": (0.01, 2.0, "imaging pixel side [arcsec]"),
    "zero_point_mag": (15.0, 35.0, "AB magnitude giving 1 e-/s"),
    "sky_mag_arcsec2": (15.0, 25.0, "sky brightness [AB mag/arcsec^2]"),
    "sky_adu_per_arcsec2": (1e-3, 1e8, "sky per visit [ADU/arcsec^2]"),
    "t_exp_s": (0.1, 1e5, "exposure time of one visit [s]"),
    "n_visits": (1.0, 1e4, "visits in the coadd (or in a depth's coadd)"),
    "gain_e_per_adu": (0.1, 100.0, "detector gain [e-/ADU]"),
    "read_noise_e": (0.0, 100.0, "read noise per exposure [e- rms]"),
    "footprint_area_deg2": (1e-4, FULL_SKY_DEG2, "imaging footprint [deg^2]"),
    "psf.fwhm_arcsec": (0.01, 5.0, "PSF FWHM of the description's profile [arcsec]"),
    "depth.mag": (15.0, 35.0, "published point-source depth [AB mag]"),
    "depth.n_sigma": (1.0, 100.0, "S/N of the published depth"),
    "depth.n_visits": (1.0, 1e4, "visits the published depth refers to"),
    "depth.aperture_diameter_arcsec": (0.05, 20.0, "aperture of the published depth [arcsec]"),
    "depth.galaxy_r_half_arcsec": (0.01, 10.0, "galaxy of a published galaxy depth [arcsec]"),
    "dndz.z_edges": (0.0, 5.0, "dN/dz slice edges"),
}
MAX_SEPARATIONS = 2000  # entries in a separation table: each costs a j1 table row per k


def bound_text(x: float) -> str:
    """A range bound as printed: short where that is exact, else every digit (41253 for
    the full sky's 41252.96 deg^2 would make a refused 41253 read as inside)."""
    short = f"{x:g}"
    return short if float(short) == x else repr(float(x))


def check_number(field: str, value, source: str = "", option: bool = False) -> float:
    """``value`` as a float within RANGES[field]; ConfigError naming field, value, range
    and ``source`` (a file) otherwise. ``option``: the value is an option a caller (the
    command line) may have set, so the error carries the field (errors.ConfigError)."""
    lo, hi, why = RANGES[field]
    where = f"{source}: " if source else ""
    fields = (field,) if option else ()
    if not _is_number(value):
        raise ConfigError(
            f"{where}field '{field}' = {value!r}: must be a number in "
            f"[{bound_text(lo)}, {bound_text(hi)}] ({why})",
            fields=fields,
        )
    v = float(value)
    if not (math.isfinite(v) and lo <= v <= hi):
        raise ConfigError(
            f"{where}field '{field}' = {value!r}: must be in [{bound_text(lo)}, {bound_text(hi)}] "
            f"({why})",
            fields=fields,
        )
    return v


def check_strings(config: dict, keys, source: str) -> None:
    """Each of ``keys`` present in ``config`` is a string; ConfigError naming the field,
    its value and ``source`` otherwise (TOML gives numbers, booleans and lists as such)."""
    for key in keys:
        if key in config and not isinstance(config[key], str):
            raise ConfigError(f"{source}: field {key!r} = {config[key]!r}: must be a string")


def check_numbers(field: str, values, source: str = "") -> tuple[float, ...]:
    """A non-empty list of numbers, each within RANGES[field]."""
    where = f"{source}: " if source else ""
    if hasattr(values, "dtype"):  # an array: numeric and one-dimensional
        arr = np.asarray(values)
        if arr.dtype.kind not in "iuf" or arr.ndim != 1:
            raise ConfigError(
                f"{where}field '{field}' = {arr.tolist()!r}: must be a non-empty list of numbers"
            )
        values = [float(v) for v in arr]
    if isinstance(values, (str, bytes, dict)) or not hasattr(values, "__len__") or len(values) == 0:
        raise ConfigError(
            f"{where}field '{field}' = {values!r}: must be a non-empty list of numbers"
        )
    lo, hi, why = RANGES[field]
    out = []
    for v in values:
        if not _is_number(v):
            raise ConfigError(
                f"{where}field '{field}' = {list(values)!r}: entry {v!r} is not a number "
                f"(each must be in [{bound_text(lo)}, {bound_text(hi)}], {why})"
            )
        out.append(float(v))
    bad = [v for v in out if not (math.isfinite(v) and lo <= v <= hi)]
    if bad:
        raise ConfigError(
            f"{where}field '{field}' = {list(values)!r}: {bad[0]!r} is outside "
            f"[{bound_text(lo)}, {bound_text(hi)}] ({why})"
        )
    return tuple(out)


def table_markdown() -> str:
    """The table of ranges docs/usage.md lists."""
    rows = ["| field | allowed | what |", "|---|---|---|"]
    rows += [f"| `{k}` | {lo:g} to {hi:g} | {why} |" for k, (lo, hi, why) in RANGES.items()]
    return "\n".join(rows)
