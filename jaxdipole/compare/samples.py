"""Spectroscopic samples (data/samples/NAME.toml): the redshift bins, b0 of b = b0 / D(z),
dN/dz, the footprint and how the kappa estimators' intrinsic noise is known, every entry
with its source.

``[kappa]``: ``model = "galaxy-model"`` with ``r_max``: the likelihood estimators' noise
of the built-in galaxy model at r < r_max (sizes/estimators/optimal.py; the model is fitted to
0.1 < z < 0.5); or ``model = "given"`` with one list per estimator (``optimal``,
``optimal-sigma-v``) per bin, for samples the model does not describe (the file says why).
"""

from __future__ import annotations

import dataclasses
import tomllib
from importlib import resources

from jaxdipole.errors import ConfigError
from jaxdipole.ranges import check_number, check_numbers

SAMPLES = (
    "desi-bgs-bright",
    "desi-bgs-bright-faint",
    "desi-lrg",
    "4most-crs-bg",
    "4most-crs-lrg",
)
# the estimators whose intrinsic noise a sample can state for any imaging (compare --estimator)
SAMPLE_ESTIMATORS = ("optimal", "optimal-sigma-v")
_KEYS = {"name", "description", "z_edges", "bias_b0", "footprint_area_deg2", "dndz", "kappa"}
_KEYS |= {"sources"}


@dataclasses.dataclass(frozen=True)
class Sample:
    """One spectroscopic sample as read (module docstring)."""

    name: str
    description: str
    z_edges: tuple[float, ...]
    bias_b0: float
    footprint_area_deg2: float
    dndz_z_edges: tuple[float, ...]
    dndz_per_deg2: tuple[float, ...]
    kappa_model: str
    r_max: float | None
    given: dict
    sources: dict

    @property
    def n_bins(self) -> int:
        return len(self.z_edges) - 1


def sample_from_dict(config: dict, origin: str) -> Sample:
    where = f"sample {origin}"
    unknown = sorted(set(config) - _KEYS)
    if unknown:
        raise ConfigError(
            f"{where}: unknown key {unknown[0]!r} (known: {', '.join(sorted(_KEYS))})"
        )
    for key in sorted(_KEYS - {"description"}):
        if key not in config:
            raise ConfigError(f"{where}: missing required key {key!r}")
    sources = config["sources"]
    needed = sorted(_KEYS - {"name", "description", "sources"})
    for key in needed:
        if not (isinstance(sources.get(key), str) and sources[key].strip()):
            raise ConfigError(f"{where}: field '{key}' has no source (add it to [sources])")
    z = check_numbers("z_edges", config["z_edges"], where)
    dndz = config["dndz"]
    if not isinstance(dndz, dict) or set(dndz) != {"z_edges", "per_deg2"}:
        raise ConfigError(f"{where}: [dndz] needs exactly the keys z_edges and per_deg2")
    kappa = config["kappa"]
    if not isinstance(kappa, dict) or kappa.get("model") not in ("galaxy-model", "given"):
        raise ConfigError(
            f"{where}: field 'kappa.model' = {kappa.get('model') if isinstance(kappa, dict) else kappa!r}: "
            "must be 'galaxy-model' or 'given'"
        )
    r_max, given = None, {}
    if kappa["model"] == "galaxy-model":
        if set(kappa) != {"model", "r_max"}:
            raise ConfigError(f"{where}: [kappa] with model 'galaxy-model' takes exactly r_max")
        r_max = check_number("r_max", kappa["r_max"], where)
    else:
        if set(kappa) != {"model", *SAMPLE_ESTIMATORS}:
            raise ConfigError(
                f"{where}: [kappa] with model 'given' takes exactly {', '.join(SAMPLE_ESTIMATORS)}"
            )
        for est in SAMPLE_ESTIMATORS:
            vals = check_numbers("sigma_kappa", kappa[est], where)
            if len(vals) != len(z) - 1:
                raise ConfigError(
                    f"{where}: field 'kappa.{est}' has {len(vals)} entries for {len(z) - 1} bins"
                )
            given[est] = vals
    return Sample(
        name=str(config["name"]),
        description=str(config.get("description", "")),
        z_edges=z,
        bias_b0=check_number("bias_b0", config["bias_b0"], where),
        footprint_area_deg2=check_number(
            "footprint_area_deg2", config["footprint_area_deg2"], where
        ),
        dndz_z_edges=check_numbers("dndz.z_edges", dndz["z_edges"], where),
        dndz_per_deg2=check_numbers("dndz.per_deg2", dndz["per_deg2"], where),
        kappa_model=kappa["model"],
        r_max=r_max,
        given=given,
        sources=dict(sources),
    )


def load_sample(name: str) -> Sample:
    """A built-in sample by name (SAMPLES)."""
    if name not in SAMPLES:
        raise ConfigError(f"unknown sample {name!r} (built in: {', '.join(SAMPLES)})")
    text = resources.files("jaxdipole").joinpath(f"data/samples/{name}.toml").read_text()
    return sample_from_dict(tomllib.loads(text), repr(name))
