"""Survey pairings (data/pairings/NAME.toml): a spectroscopic sample, and one or more sky
regions each imaged by one description over an overlap area, every area with its source
and method. Regions are disjoint patches of sky, so their Fisher information (and S/N^2)
adds: the DESI footprint is DECaLS in the south and BASS in the north.

:func:`region_survey` turns a region into the forecast's :class:`~jaxdipole.survey.Survey`:
the sample's bins, b(z), dN/dz, the region's area, and per bin

    sigma_kappa = sqrt(sigma_intrinsic^2 + sigma_measured^2),

sigma_intrinsic the chosen likelihood estimator's (sizes/estimators/optimal.py: 1/sqrt(<F>) of the
galaxy model at the sample's r_max, or the sample's given values), sigma_measured the
imaging description's pixel noise from the shipped table (data/imaging_sigma_kappa.json,
made by ``jaxdipole sizes --imaging NAME``). Both estimators have unit response, so
sigma_kappa is the effective noise.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
from importlib import resources

import numpy as np

from jaxdipole.compare.samples import SAMPLE_ESTIMATORS, SAMPLES, Sample, load_sample
from jaxdipole.cosmology import Cosmology
from jaxdipole.errors import ConfigError
from jaxdipole.ranges import check_number, check_strings
from jaxdipole.sizes.imaging.descriptions import IMAGING, load_imaging
from jaxdipole.survey import Survey, read_builtin_or_file, survey_from_dict

PAIRINGS = (
    "desi-bgs-x-lsst-y1",
    "desi-bgs-x-lsst-y10",
    "desi-bgs-x-legacy",
    "desi-bgs-x-des",
    "desi-bgs-faint-x-lsst-y1",
    "desi-bgs-faint-x-legacy",
    "4most-bg-x-lsst-y1",
    "desi-lrg-x-lsst-y1",
    "4most-lrg-x-lsst-y1",
)
NOISE_TABLE = "data/imaging_sigma_kappa.json"
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}")
# analysis choices every pairing shares (the paper's grid and separations)
L_P_MPC_H = 4.0
SEPARATIONS = {"start": 10.0, "stop": 310.0, "step": 10.0}


@dataclasses.dataclass(frozen=True)
class Region:
    """One imaged patch of a pairing. ``footprint``: the overlap's polygons where the
    repository has them (a name of sky/footprint.FOOTPRINTS or a polygon file), which
    `compare --footprint own` sees the region through (docs/physics.md section 13)."""

    imaging: str
    area_deg2: float
    area_source: str
    footprint: str | None = None


@dataclasses.dataclass(frozen=True)
class Pairing:
    name: str
    description: str
    sample: Sample
    regions: tuple[Region, ...]

    @property
    def area_deg2(self) -> float:
        return sum(r.area_deg2 for r in self.regions)


def pairing_from_dict(config: dict, origin: str) -> Pairing:
    """Validate a parsed pairing: known sample and imaging, an area with a source for every
    region, each no larger than either footprint, and together no larger than the sample's."""
    where = f"pairing {origin}"
    unknown = sorted(set(config) - {"name", "description", "sample", "regions"})
    if unknown:
        raise ConfigError(
            f"{where}: unknown key {unknown[0]!r} (known: name, description, sample, regions)"
        )
    for key in ("name", "sample", "regions"):
        if key not in config:
            raise ConfigError(f"{where}: missing required key {key!r}")
    check_strings(config, ("name", "description", "sample"), where)
    if not _NAME.fullmatch(config["name"]):
        # the name is a file of the run folder (pairings/NAME.json)
        raise ConfigError(
            f"{where}: field 'name' = {config['name']!r}: use letters, digits, '.', '_' and "
            "'-' (at most 64, starting with a letter or digit)"
        )
    if config["sample"] not in SAMPLES:
        raise ConfigError(
            f"{where}: field 'sample' = {config['sample']!r}: not a built-in sample "
            f"({', '.join(SAMPLES)})"
        )
    sample = load_sample(config["sample"])
    regions = config["regions"]
    if not isinstance(regions, list) or not regions:
        raise ConfigError(f"{where}: 'regions' must be a non-empty list of [[regions]] tables")
    out, seen = [], set()
    for i, reg in enumerate(regions):
        here = f"{where} region {i}"
        required = {"imaging", "area_deg2", "area_source"}
        if not isinstance(reg, dict) or not required <= set(reg) <= required | {"footprint"}:
            raise ConfigError(
                f"{here}: needs exactly the keys imaging, area_deg2, area_source (and "
                "optionally footprint)"
            )
        polygons = reg.get("footprint")
        if polygons is not None:
            from jaxdipole.sky.window import check_footprint

            check_footprint(polygons, f"{here}: field 'footprint'", fields=())
        check_strings(reg, ("imaging",), here)
        if not (isinstance(reg["area_source"], str) and reg["area_source"].strip()):
            raise ConfigError(f"{here}: field 'area_deg2' has no source ('area_source')")
        if reg["imaging"] not in IMAGING and not reg["imaging"].endswith(".toml"):
            raise ConfigError(
                f"{here}: field 'imaging' = {reg['imaging']!r}: not a built-in description "
                f"({', '.join(IMAGING)}) nor a .toml file"
            )
        imaging = load_imaging(reg["imaging"])
        area = check_number("area_deg2", reg["area_deg2"], here)
        for what, footprint in (
            (f"sample {sample.name!r}", sample.footprint_area_deg2),
            (f"imaging {imaging.imaging.name!r}", imaging.imaging.footprint_area_deg2),
        ):
            if area > footprint * (1 + 1e-12):
                raise ConfigError(
                    f"{here}: field 'area_deg2' = {area:g}: larger than the footprint of "
                    f"{what} ({footprint:g} deg^2)"
                )
        if reg["imaging"] in seen:
            raise ConfigError(f"{here}: imaging {reg['imaging']!r} appears in two regions")
        seen.add(reg["imaging"])
        out.append(
            Region(
                imaging=str(reg["imaging"]),
                area_deg2=area,
                area_source=reg["area_source"],
                footprint=polygons,
            )
        )
    total = sum(r.area_deg2 for r in out)
    if total > sample.footprint_area_deg2 * (1 + 1e-12):
        raise ConfigError(
            f"{where}: the regions' areas add to {total:g} deg^2, more than the footprint of "
            f"sample {sample.name!r} ({sample.footprint_area_deg2:g} deg^2)"
        )
    return Pairing(
        name=str(config["name"]),
        description=str(config.get("description", "")),
        sample=sample,
        regions=tuple(out),
    )


def load_pairing(name_or_path: str) -> Pairing:
    """A built-in pairing by name (PAIRINGS) or a TOML file by path (docs/pairings.md).

    Parameters
    ----------
    name_or_path : str or os.PathLike
        A name of ``PAIRINGS`` or a pairing TOML file.

    Returns
    -------
    Pairing
        Its name, description, spectroscopic sample and regions (each with its imaging,
        area and the area's source), validated.
    """
    if not isinstance(name_or_path, (str, os.PathLike)) or not str(name_or_path).strip():
        raise ConfigError(
            f"pairing {name_or_path!r}: must be a built-in pairing's name ({', '.join(PAIRINGS)}) "
            "or a TOML file's path"
        )
    config, origin = read_builtin_or_file(
        name_or_path,
        PAIRINGS,
        "pairings",
        f"pairing {name_or_path!r}: not a built-in pairing ({', '.join(PAIRINGS)}) nor a TOML file",
    )
    return pairing_from_dict(config, origin)


def shipped_noise_table() -> dict:
    """The shipped measurement-noise table (module docstring), by imaging name."""
    text = resources.files("jaxdipole").joinpath(NOISE_TABLE).read_text()
    return json.loads(text)["imaging"]


def measured_noise(table: dict, imaging: str, z_edges) -> tuple[np.ndarray, str]:
    """sigma_kappa,measured per bin of ``z_edges`` for one imaging description: the table's
    value in the table bin holding each bin's centre; bins beyond the table's last (the
    BGS-like mock ends at z = 0.5) take its last bin's value, said in the returned note."""
    if imaging not in table:
        raise ConfigError(
            f"imaging {imaging!r} has no measured noise in the table (has {', '.join(table)}); "
            "measure it with the size stage ('run_sizes') or python -m "
            "jaxdipole.data.make_imaging_noise",
            fields=("run_sizes",),
        )
    row = table[imaging]
    edges, meas = np.asarray(row["z_edges"]), np.asarray(row["sigma_kappa_measured"])
    z = np.asarray(z_edges)
    mid = 0.5 * (z[1:] + z[:-1])
    idx = np.clip(np.searchsorted(edges, mid) - 1, 0, len(meas) - 1)
    beyond = mid > edges[-1]
    note = row["command"]
    if beyond.any():
        note += f"; bins beyond z = {edges[-1]:g} take the z {edges[-2]:g}-{edges[-1]:g} value"
    return meas[idx], note


def intrinsic_noise(sample: Sample, estimator: str, cosmo: Cosmology) -> np.ndarray:
    """sigma_intrinsic per bin of the likelihood ``estimator`` for ``sample`` (module doc)."""
    if estimator not in SAMPLE_ESTIMATORS:
        raise ConfigError(
            f"'estimator' = {estimator!r}: the intrinsic noise of every sample is known for "
            f"{', '.join(SAMPLE_ESTIMATORS)}",
            fields=("estimator",),
        )
    if sample.kappa_model == "given":
        return np.asarray(sample.given[estimator])
    from jaxdipole.galaxies import selection as sel
    from jaxdipole.galaxies.mock import load_mock_params
    from jaxdipole.sizes.estimators.optimal import effective_sigma_kappa

    p = sel.model_arrays(load_mock_params())
    zero = np.zeros(sample.n_bins)
    return np.asarray(
        effective_sigma_kappa(
            p,
            cosmo,
            np.asarray(sample.z_edges),
            sample.r_max,
            zero,
            with_sigma_v=estimator == "optimal-sigma-v",
        )
    )


def region_survey(
    pairing: Pairing,
    region: Region,
    estimator: str,
    cosmo: Cosmology,
    table: dict,
    intrinsic: np.ndarray | None = None,
) -> tuple[Survey, dict]:
    """The forecast survey of one region (module docstring) and a record of its kappa noise."""
    s = pairing.sample
    sig_int = intrinsic_noise(s, estimator, cosmo) if intrinsic is None else intrinsic
    meas, note = measured_noise(table, region.imaging, s.z_edges)
    sigma = np.sqrt(sig_int**2 + meas**2)
    config = {
        "name": f"{pairing.name}:{region.imaging}",
        "description": f"{s.description} x {region.imaging} over {region.area_deg2:g} deg^2",
        "z_edges": list(s.z_edges),
        "bias_b0": s.bias_b0,
        "dndz": {"z_edges": list(s.dndz_z_edges), "per_deg2": list(s.dndz_per_deg2)},
        "area_deg2": region.area_deg2,
        "l_p_mpc_h": L_P_MPC_H,
        "separations_mpc_h": dict(SEPARATIONS),
        "sigma_kappa": [float(x) for x in sigma],
        "sigma_kappa_measured": [float(x) for x in meas],
        "kappa_estimator": estimator,
    }
    survey = survey_from_dict(config, cosmo, source=f"pairing {pairing.name!r}")
    record = {
        "imaging": region.imaging,
        "area_deg2": region.area_deg2,
        "area_source": region.area_source,
        "sigma_kappa_intrinsic": [float(x) for x in sig_int],
        "sigma_kappa_measured": [float(x) for x in meas],
        "sigma_kappa": [float(x) for x in sigma],
        "measured_noise_from": note,
    }
    return survey, record
