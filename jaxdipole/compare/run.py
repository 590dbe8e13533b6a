"""`jaxdipole compare`: the forecast and the dipole's Fisher errors for a list of pairings.

Per pairing, each region (compare/pairings.py) is prepared and forecast like any survey
(the same ForecastOptions for every pairing); regions are independent patches of sky, so

    (S/N_bin)^2 = sum_regions (S/N_bin,region)^2,    F = sum_regions F_region,

and the Fisher matrices of the 'f' set (f_i, b_i) and the 'gamma' set (gamma, b_i) of the
dipole alone are summed before the b prior (width b_prior_frac b_i, once) is added and
inverted. With ``footprint="own"`` (`compare --footprint own`) each region that names its
overlap's polygons (``footprint`` in its pairing file) is forecast through them, as
`forecast --footprint` does: their pair-count window in the covariance and their area in
place of the region's ``area_deg2``; regions without one keep the slab. Each finished pairing is written to ``out/pairings/NAME.json`` at once, with its
definition (sample, regions, areas); a rerun with the same settings
(``out/compare_config.json``) skips those whose definition is unchanged, so a killed run
loses at most the pairing in flight and never computes one twice.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np

from jaxdipole._io import holds_run_folder, write_manifest, write_text_atomic
from jaxdipole._options import group_flat
from jaxdipole._version import __version__
from jaxdipole.compare.pairings import Pairing, load_pairing, region_survey
from jaxdipole.compare.report import format_compare_table
from jaxdipole.cosmology import PLANCK18_PAPER
from jaxdipole.dipole.options import OWN, Footprint, ForecastOptions
from jaxdipole.dipole.pipeline import run_prepared
from jaxdipole.dipole.prepare import prepare
from jaxdipole.errors import ConfigError
from jaxdipole.fisher.matrix import add_priors, invert_fisher
from jaxdipole.fisher.run import check_b_prior, run_fisher
from jaxdipole.survey import cut_separations


@dataclasses.dataclass(frozen=True)
class CompareConfig:
    """What `jaxdipole compare` runs (module docstring), checked at construction.

    Parameters
    ----------
    pairings : tuple of str
        Built-in pairing names (PAIRINGS) or TOML files; their names must differ.
    estimator : {"optimal", "optimal-sigma-v"}
        The likelihood estimator whose intrinsic kappa noise each pairing's sample takes
        (compare/samples.py).
    d_min_mpc_h : float or None
        The dipole's scale cut in Mpc/h (None: every separation).
    b_prior_frac : float
        The Gaussian prior on each b_i, a fraction of b_i, added once to the summed
        Fisher matrices.
    options : ForecastOptions
        The same forecast options for every pairing (without a footprint of its own).
    footprint : Footprint or "own" or None
        ``Footprint("own", xi2_window, xi1_window)`` (or "own", the default windows): each
        region that names its overlap's polygons is forecast through them, with those
        windows of Xi_2 and Xi_1 (dipole/options.Footprint).
    """

    pairings: tuple[str, ...]
    estimator: str = "optimal"
    d_min_mpc_h: float | None = None
    b_prior_frac: float = 0.1
    options: ForecastOptions = ForecastOptions()
    footprint: Footprint | None = None

    def __post_init__(self):
        if isinstance(self.footprint, str):
            object.__setattr__(self, "footprint", Footprint(self.footprint))
        fp = self.footprint
        if fp is not None and not isinstance(fp, Footprint):
            raise ConfigError(
                f"compare option 'footprint' = {fp!r}: must be 'own' or a Footprint('own', ...)",
                fields=("footprint",),
            )
        if fp is not None and fp.name != OWN:
            raise ConfigError(
                f"compare option 'footprint' = {fp.name!r}: compare takes only 'own' "
                "(each pairing region's own footprint, where its file names one); forecast "
                "sees one survey through a footprint",
                fields=("footprint",),
            )
        if fp is not None and self.options.footprint is not None:
            raise ConfigError(
                f"compare: forecast option 'footprint' = {self.options.footprint.name!r}: one "
                "footprint for every pairing is not theirs; use footprint='own'"
            )

    def footprint_record(self) -> dict:
        """The footprint by its flat keys, as the output files record it.

        Returns
        -------
        dict
            ``footprint`` ("own" or None), ``footprint_window``, ``footprint_xi1_window``.
        """
        return group_flat(Footprint, self.footprint)

    def identity(self, table: dict) -> dict:
        """What a resumed run must share with the one on disk: every setting (not the
        list of pairings, which a rerun may extend) and the measured-noise table.

        Parameters
        ----------
        table : dict
            The measured-noise table the run uses (by its sha256).

        Returns
        -------
        dict
            JSON-ready settings, written as compare_config.json.
        """
        text = json.dumps(table, sort_keys=True).encode()
        return {
            "estimator": self.estimator,
            "d_min_mpc_h": self.d_min_mpc_h,
            "b_prior_frac": self.b_prior_frac,
            **self.footprint_record(),
            "forecast_options": self.options.as_dict(),
            "noise_table_sha256": hashlib.sha256(text).hexdigest(),
        }


def region_options(config: CompareConfig, pairing: Pairing, region) -> ForecastOptions:
    """The forecast options of one region: the run's, with the region's footprint under
    ``footprint="own"`` (refused, as for `forecast --footprint`, with depth 'infinite' or
    more than one z node)."""
    if config.footprint is not None and region.footprint is not None:
        try:
            return dataclasses.replace(
                config.options,
                footprint=dataclasses.replace(config.footprint, name=region.footprint),
            )
        except ConfigError as err:
            raise ConfigError(
                f"compare 'footprint' 'own': pairing {pairing.name!r} region "
                f"{region.imaging!r}: {err}",
                fields=("footprint", *err.fields),
            ) from None
    return config.options


def compare_pairing(pairing: Pairing, config: CompareConfig, table: dict, cosmo=PLANCK18_PAPER):
    """The result of one pairing (module docstring) as a JSON-ready dict."""
    regions, snr2, fisher = [], None, {}
    intrinsic = None
    for region in pairing.regions:
        survey, record = region_survey(pairing, region, config.estimator, cosmo, table, intrinsic)
        intrinsic = np.asarray(record["sigma_kappa_intrinsic"])  # the sample's, once
        options = region_options(config, pairing, region)
        prep = prepare(cut_separations(survey, config.d_min_mpc_h), cosmo, options)
        fc = run_prepared(prep)
        fi = run_fisher(prep, b_prior_frac=config.b_prior_frac, probes=("dipole",))
        snr_bins = np.asarray(fc.snr_bins)
        snr2 = snr_bins**2 if snr2 is None else snr2 + snr_bins**2
        for key, st in fi["sets"].items():
            per_bin = np.asarray(st["fisher_per_bin"])
            if key in fisher:
                fisher[key]["per_bin"] += per_bin
            else:
                fisher[key] = {
                    "per_bin": per_bin,
                    "names": st["names"],
                    "fiducial": st["fiducial"],
                    "priors": st["priors"],
                }
        record.update(
            footprint=None if options.footprint is None else options.footprint.name,
            area_deg2=float(prep.survey.area_deg2),  # the footprint's where one is used
            snr_bins=snr_bins.tolist(),
            snr_total=float(np.sqrt(np.sum(snr_bins**2))),
            nbar_h3_mpc3=list(survey.nbar_h3_mpc3),
            b=list(survey.b),
        )
        regions.append(record)
    errors = {}
    for key, st in fisher.items():
        total = add_priors(st["per_bin"].sum(0), st["names"], st["priors"])
        errors[key] = dict(
            zip(st["names"], invert_fisher(total, st["names"]).marginal.tolist(), strict=True)
        )
    f_names = [n for n in fisher["f_dipole"]["names"] if n.startswith("f_")]
    fid = dict(zip(fisher["f_dipole"]["names"], fisher["f_dipole"]["fiducial"], strict=True))
    s = pairing.sample
    return {
        "pairing": pairing.name,
        "description": pairing.description,
        "sample": s.name,
        "imaging": [r.imaging for r in pairing.regions],
        "area_deg2": float(sum(r["area_deg2"] for r in regions)),
        "z_edges": list(s.z_edges),
        "snr_bins": np.sqrt(snr2).tolist(),
        "snr_total": float(np.sqrt(np.sum(snr2))),
        "sigma_f_over_f": [errors["f_dipole"][n] / fid[n] for n in f_names],
        "sigma_gamma": errors["gamma_dipole"]["gamma"],
        "regions": regions,
        "estimator": config.estimator,
        "forecast_options": config.options.as_dict(),
        "footprint": config.footprint_record()["footprint"],
        "d_min_mpc_h": config.d_min_mpc_h,
        "b_prior_frac": config.b_prior_frac,
        "probe": "dipole (b prior on each b_i, once over the regions)",
    }


@holds_run_folder("compare run")
def run_compare(config: CompareConfig, out, table: dict, progress=None) -> dict:
    """Every pairing of ``config`` into folder ``out`` (resumable, module docstring).

    Parameters
    ----------
    config : CompareConfig
    out : str or pathlib.Path
        The output folder.
    table : dict
        The measured-noise table by imaging name (``compare.pairings.shipped_noise_table()``
        or one made by ``compare --run-sizes``).
    progress : callable or None
        Called with each pairing's result as it finishes.

    Returns
    -------
    dict
        The summary also written as ``out/compare.json`` (its table as ``compare.md``, the
        measured-noise table as ``noise_table.json``): per pairing the S/N per bin and
        combined, the dipole's sigma(f)/f and sigma(gamma), and the regions' definitions.
    """
    out = Path(out)
    check_b_prior(config.b_prior_frac)  # all errors before any work
    pairings = [load_pairing(p) for p in config.pairings]
    check_distinct_names(pairings, config.pairings)
    for pairing in pairings:
        for region in pairing.regions:
            region_options(config, pairing, region)
    identity = config.identity(table)
    write_manifest(
        out / "compare_config.json",
        identity,
        what="compare run",
        results=("pairings/*.json", "compare.json"),
    )
    folder = out / "pairings"
    folder.mkdir(parents=True, exist_ok=True)
    results = []
    for pairing in pairings:
        path = folder / f"{pairing.name}.json"
        # an edited pairing, sample or imaging file is recomputed, not read back
        definition = json.loads(json.dumps(dataclasses.asdict(pairing)))
        res = _read_result(path)
        if res is None or res.get("definition") != definition:
            res = compare_pairing(pairing, config, table)
            res["definition"] = definition
            res["jaxdipole_version"] = __version__
            write_text_atomic(path, json.dumps({**res, "sha256": _digest(res)}, indent=1))
        results.append(res)
        if progress is not None:
            progress(res)
    summary = {"jaxdipole_version": __version__, "settings": identity, "pairings": results}
    write_text_atomic(out / "compare.json", json.dumps(summary, indent=1))
    write_text_atomic(out / "compare.md", format_compare_table(summary) + "\n")
    write_text_atomic(out / "noise_table.json", json.dumps(table, indent=1))
    return summary


def check_distinct_names(pairings: list[Pairing], given) -> None:
    """Refuse two pairings whose result files would be one (``pairings/NAME.json``): the
    second would overwrite the first, and on a case-insensitive file system names that
    differ only in case collide too."""
    seen: dict[str, str] = {}
    for pairing, source in zip(pairings, given):
        key = pairing.name.casefold()
        if key in seen:
            raise ConfigError(
                f"pairings {seen[key]!r} and {str(source)!r} are both named "
                f"{pairing.name!r} (names are the result files pairings/NAME.json, compared "
                "ignoring case): give one of them another 'name'"
            )
        seen[key] = str(source)


def _digest(res: dict) -> str:
    return hashlib.sha256(json.dumps(res, sort_keys=True).encode()).hexdigest()


def _read_result(path: Path) -> dict | None:
    """A finished pairing's file, or None where there is none or it cannot be trusted: not
    JSON, or its content no longer the one its recorded sha256 was taken of (a key lost or
    a value edited). The run writes it whole or not at all; such a file is computed again."""
    try:
        res = json.loads(path.read_text())
    except (OSError, ValueError):  # absent, unreadable or not JSON
        return None
    if not isinstance(res, dict) or res.pop("sha256", None) != _digest(res):
        return None
    return res
