"""Per-galaxy kappa for a measurement: ``jaxdipole kappa`` (docs/sizes.md, "Per-galaxy
kappa from a catalogue").

Everything is learned from the catalogue itself: the estimator's calibration (for the
``learned`` estimator, its population model) on the observed, selected sample, and the
response by one-sided de-magnification of the same sample with that calibration held
fixed (sizes/estimators/calibration.py). Each selected galaxy's kappa_hat is divided by its bin's
response, so its mean over a region is that region's convergence to first order (less the
survey's mean, which every calibration absorbs; a dipole does not see it).

The run is resumable: the fitted population and each (step, chunk) block of kappa_hat are
written as they are made, under ``DIR/work``, and a rerun of the same command reads them;
a folder holding a run with other settings is refused (``DIR/kappa_run.json``).
"""

from __future__ import annotations

import dataclasses
import functools
import json
from pathlib import Path

import numpy as np

from jaxdipole._io import (
    _replacing,
    file_sha256,
    holds_run_folder,
    read_chunk,
    write_atomic,
    write_manifest,
    write_text_atomic,
)
from jaxdipole._options import check_fields, choice, integer, number
from jaxdipole._version import __version__
from jaxdipole.constants import SEED_MAX
from jaxdipole.cosmology import PLANCK18_PAPER
from jaxdipole.errors import ConfigError
from jaxdipole.galaxies.catalogue import (
    BGS_BRIGHT,
    MAPPINGS,
    Catalogue,
    bad_rows,
    cuts_applied,
    dropped_summary,
    read_catalogue,
)
from jaxdipole.galaxies.observation import placed_at
from jaxdipole.sizes.estimators.calibration import (
    DEFAULT_DEGREE,
    DEFAULT_STEPS,
    _check_steps,
    bin_scatter,
    known_model_estimator,
)
from jaxdipole.sizes.estimators.response import magnify, selected_mask
from jaxdipole.sizes.estimators.sigma_kappa_file import INFORMATIVE_SIGMA, is_informative
from jaxdipole.sizes.estimators.velocity import (
    DEFAULT_Z_STEPS,
    K_CORRECTIONS,
    _check_z_steps,
    at_original_redshift,
    responses_from_kappa_hats,
)

ESTIMATOR_NOTES = {
    "learned": "likelihood estimator, population a truncated Gaussian mixture fitted to this "
    "catalogue's selected sample (sizes/estimators/learned.py)",
    "paper": "R / <R>(m_r, z cell) - 1 (Ye et al. 2025, eq. 3.1; cells 0.1 mag x 0.01)",
    "invariant": "size at fixed surface brightness and colour (sizes/estimators/calibrated.py)",
    "optimal": "likelihood estimator with the built-in mock's galaxy model: the bound on the "
    "package's mock, biased on any other population (sizes/estimators/optimal.py)",
}
KAPPA_ESTIMATORS = tuple(ESTIMATOR_NOTES)
# kappa.csv's own columns; the catalogue's ra_deg and dec_deg follow them when it has them
# (so that the file is the kappa catalogue jaxdipole measure reads), then KappaConfig.carry
OWN_COLUMNS = ("kappa_hat", "selected", "bin", "z")
POSITIONS = ("ra_deg", "dec_deg")
# galaxies per evaluation: every block is padded to this length, so a compiled score is
# traced once whatever the catalogue's length (sizes/estimators/learned.py uses the same chunk)
CHUNK = 65536
WHAT = "kappa option"


@dataclasses.dataclass(frozen=True)
class KappaConfig:
    """The settings of a ``jaxdipole kappa`` run; checked at construction."""

    catalogue: str
    columns: str = choice("identity", MAPPINGS, "the catalogue's column names")
    estimator: str = choice(
        "learned",
        KAPPA_ESTIMATORS,
        "kappa estimator (default learned: the likelihood estimator with its population "
        "fitted to the catalogue)",
    )
    z_edges: tuple[float, ...] = (0.1, 0.2, 0.3, 0.4, 0.5)
    r_max: float = number(
        BGS_BRIGHT["r_max"],
        f"the catalogue's r-band flux limit (default {BGS_BRIGHT['r_max']:g})",
        "MAG",
    )
    steps: tuple[float, ...] = DEFAULT_STEPS
    z_steps: tuple[float, ...] = DEFAULT_Z_STEPS
    degree: int = integer(
        DEFAULT_DEGREE,
        1,
        16,
        f"degree of the polynomial in the step extrapolated to 0 (default {DEFAULT_DEGREE})",
    )
    n_boot: int = integer(40, 2, 100_000, "bootstrap resamplings of the response (default 40)")
    seed: int = integer(0, 0, SEED_MAX - 1, "random seed (default 0)")
    carry: tuple[str, ...] = ()
    size_response: float = number(
        1.0,
        "the size measurer's response d ln R_measured / d ln R_true, which the "
        "de-magnification applies to the measured sizes (default 1: measured sizes are true)",
        "M",
    )
    size_response_error: float = number(
        0.0,
        "its error, propagated into the response's (default 0)",
        "ERR",
    )
    cuts: tuple[str, ...] = ()

    def __post_init__(self):
        check_fields(self, WHAT)
        z = np.asarray(self.z_edges, dtype=float)
        if z.ndim != 1 or len(z) < 2 or not np.all(np.isfinite(z)) or not np.all(np.diff(z) > 0):
            raise ConfigError(
                f"{WHAT} 'z_edges' = {list(self.z_edges)}: must be two or more "
                "increasing finite numbers",
                fields=("z_edges",),
            )
        if z[0] <= 0:
            raise ConfigError(
                f"{WHAT} 'z_edges' = {list(self.z_edges)}: must be > 0", fields=("z_edges",)
            )
        if not (
            isinstance(self.carry, tuple)
            and all(isinstance(c, str) and c.strip() == c and c for c in self.carry)
            and len(set(self.carry)) == len(self.carry)
        ):
            raise ConfigError(
                f"{WHAT} 'carry' = {self.carry!r}: distinct column names of the catalogue",
                fields=("carry",),
            )
        if self.carry and self.catalogue == "mock":
            raise ConfigError(
                f"{WHAT} 'carry' = {list(self.carry)}: columns are carried from a catalogue "
                "file; 'mock' is the built-in mock",
                fields=("carry",),
            )
        clash = sorted(set(self.carry) & set(OWN_COLUMNS))
        if clash:
            raise ConfigError(
                f"{WHAT} 'carry' = {list(self.carry)}: {clash} is a column kappa.csv writes itself",
                fields=("carry",),
            )
        from jaxdipole.galaxies.cuts import parse_cut

        if not isinstance(self.cuts, tuple):
            raise ConfigError(f"{WHAT} 'cuts' = {self.cuts!r}: a tuple of cuts", fields=("cuts",))
        object.__setattr__(self, "cuts", tuple(parse_cut(c).text() for c in self.cuts))
        for name, check in (("steps", _check_steps), ("z_steps", _check_z_steps)):
            try:
                check(getattr(self, name))
            except ConfigError as exc:
                raise ConfigError(f"{WHAT} '{name}': {exc}", fields=(name,)) from None
        # the one rule that ties fields: the polynomial is fitted through each set of steps
        for name in ("steps", "z_steps"):
            if not self.degree < len(getattr(self, name)):
                raise ConfigError(
                    f"{WHAT} 'degree' = {self.degree!r}: must be an integer in "
                    f"[1, {len(getattr(self, name)) - 1}] (fewer than the '{name}')",
                    fields=("degree", name),
                )

    def identity(self, data: Catalogue | None = None) -> dict:
        """What a resumed run must share with the run on disk; the catalogue by its file's
        bytes, or, for a catalogue ``data`` given in memory, by its values
        (:meth:`Catalogue.digest`: ``catalogue`` then only names it)."""
        d = dataclasses.asdict(self)
        d["z_edges"], d["steps"] = list(self.z_edges), list(self.steps)
        d["z_steps"], d["k_corrections"] = list(self.z_steps), K_CORRECTIONS
        d["carry"] = list(self.carry)
        # a measurer response at its default is left out, so that runs made before it
        # existed still resume
        d["cuts"] = list(self.cuts)
        for name, default in (("size_response", 1.0), ("size_response_error", 0.0), ("cuts", [])):
            if d[name] == default:
                del d[name]
        if data is not None:
            d["catalogue_data_sha256"] = data.digest()
        elif self.catalogue != "mock":
            d["catalogue_sha256"] = file_sha256(self.catalogue)
        return d


def load(config: KappaConfig) -> Catalogue:
    """The catalogue as given (every row, in order): a file, or 'mock' (the built-in BGS-like
    mock drawn with the run's seed)."""
    if config.catalogue == "mock":
        from jaxdipole.galaxies.mock import bgs_mock

        return bgs_mock(seed=config.seed)
    return read_catalogue(config.catalogue, config.columns)


def estimator_of(config: KappaConfig):
    """The estimator object of ``config.estimator`` (the calibration protocol of
    sizes/estimators/calibration.py)."""
    if config.estimator == "learned":
        from jaxdipole.sizes.estimators.learned import learned_estimator

        return learned_estimator(m_lim=config.r_max, seed=config.seed)
    if config.estimator == "optimal":
        return known_model_estimator(m_lim=config.r_max)
    from jaxdipole.sizes.estimators.calibrated import ESTIMATORS

    return ESTIMATORS[config.estimator]


def _calibration(config, est, base, work: Path, note):
    """The estimator's calibration on the selected sample; the learned population is
    written once fitted and read back on a resumed run."""
    z_edges = np.asarray(config.z_edges)
    if config.estimator != "learned":
        return est.calibrate(base, z_edges), None
    from jaxdipole.sizes.estimators.learned import fit_population, load_population, save_population

    path = work / "population.npz"
    if path.exists():
        model = load_population(path)
    else:
        note(f"fitting the population model to {len(base)} selected galaxies")
        model = fit_population(base, m_lim=config.r_max, seed=config.seed)
        save_population(model, path)
    return est.calibrate(base, z_edges, model=model), model.identity()


def _block(est, calib, base: Catalogue, rows: np.ndarray, k: float, dz: float, m: float, select):
    """Raw kappa_hat of the galaxies ``rows`` of ``base`` de-magnified by ``k`` (their
    measured sizes by 1 - m k, ``m`` the size measurer's response) or moved to z + ``dz`` at
    rest (sizes/estimators/velocity.py), NaN where they leave the selection, evaluated as
    one block padded to CHUNK."""
    lensed = base.take(rows)
    if k:
        lensed = magnify(lensed, -k, m)
    keep = select(lensed)
    if dz:
        at_rest = lensed
        lensed = placed_at(_k_model(), at_rest, dz, PLANCK18_PAPER)
        if m != 1.0:  # the measured size follows the true one's change to the power m
            ratio = lensed.r_half_arcsec / at_rest.r_half_arcsec
            lensed = dataclasses.replace(lensed, r_half_arcsec=at_rest.r_half_arcsec * ratio**m)
        keep = select(at_original_redshift(lensed, at_rest))
    padded = lensed.take(np.concatenate([np.arange(len(rows)), np.zeros(CHUNK - len(rows), int)]))
    t = np.asarray(est.kappa_hat(padded, calib), dtype=float)[: len(rows)]
    return np.where(keep, t, np.nan)


@functools.lru_cache(maxsize=1)
def _k_model():
    """The galaxy model whose K-corrections move galaxies in redshift (K_CORRECTIONS)."""
    from jaxdipole.galaxies.mock import load_mock_params
    from jaxdipole.galaxies.selection import model_arrays

    return model_arrays(load_mock_params())


def _kappa_hats(config, est, calib, base, work: Path, progress) -> list[np.ndarray]:
    """Raw kappa_hat per step (0 first, then each de-magnification, then each redshift
    step, then, with a size_response_error, each de-magnification of the fluxes alone),
    every block read from ``work`` when a previous run wrote it, else computed and
    written."""
    z_edges = np.asarray(config.z_edges)

    def select(c):
        return selected_mask(c, z_edges, config.r_max, config.cuts)

    starts = range(0, len(base), CHUNK)
    # (k, dz) per evaluation: at rest, each de-magnification, each redshift step
    m = config.size_response
    shifts = [(0.0, 0.0, m)] + [(float(k), 0.0, m) for k in config.steps]
    shifts += [(0.0, float(dz), m) for dz in config.z_steps]
    if config.size_response_error:
        # the response is linear in m: its value at m = 0 gives d eta / d m
        shifts += [(float(k), 0.0, 0.0) for k in config.steps]
    todo = [(i, j) for i in range(len(shifts)) for j in starts]
    path = lambda i, j: work / f"step{i}_rows{j:09d}.npz"  # noqa: E731
    done = sum(min(CHUNK, len(base) - j) for i, j in todo if path(i, j).exists())
    update = progress(len(shifts) * len(base), done)
    out = [np.empty(len(base)) for _ in shifts]
    for i, j in todo:
        rows = np.arange(j, min(j + CHUNK, len(base)))
        if path(i, j).exists():
            out[i][rows] = read_chunk(path(i, j), ("kappa_hat",), "kappa_hat")["kappa_hat"]
            continue
        out[i][rows] = _block(est, calib, base, rows, *shifts[i], select)
        write_atomic(path(i, j), {"kappa_hat": out[i][rows]})
        if update:
            update(len(rows))
    return out


@holds_run_folder("kappa run")
def run_kappa(config: KappaConfig, out, progress=None, note=None, catalogue=None) -> dict:
    """Run (or resume) ``jaxdipole kappa`` into folder ``out``: writes ``kappa.csv`` and
    ``kappa.json`` (module docstring) and returns the latter's content. ``progress(total,
    done)`` may return an update callable (a progress bar); ``note(text)`` reports a stage.
    ``catalogue``: a :class:`Catalogue` already in memory, used instead of reading
    ``config.catalogue`` (which then only names it)."""
    out = Path(out)
    work = out / "work"
    progress = progress or (lambda total, done: None)
    note = note or (lambda text: None)
    cat = load(config) if catalogue is None else catalogue
    if len(cat) == 0:
        raise ConfigError(f"catalogue {config.catalogue}: no rows")
    # read (and refused) before any work: a refusal leaves nothing behind
    carried = _carried(config, catalogue, len(cat))
    identity = config.identity(data=catalogue)
    write_manifest(
        out / "kappa_run.json",
        identity,
        what="kappa run",
        results=("work/**/*", "kappa.csv", "kappa.json"),
    )
    work.mkdir(parents=True, exist_ok=True)
    z_edges = np.asarray(config.z_edges, dtype=float)
    bad, why = bad_rows(cat)
    good_rows = np.flatnonzero(~bad)
    good = cat.take(good_rows)
    sel = selected_mask(good, z_edges, config.r_max, config.cuts)
    if not sel.any():
        counts = {w: len(r) for w, r in why.items()}
        raise ConfigError(
            f"catalogue {config.catalogue}: no galaxy passes the selection "
            f"(r < {config.r_max:g}, {z_edges[0]:g} <= z < {z_edges[-1]:g}"
            + "".join(f", {c}" for c in config.cuts)
            + "): "
            f"{dropped_summary(len(cat), counts)}, {len(good)} left to select"
        )
    base_rows, base = good_rows[sel], good.take(sel)

    est = estimator_of(config)
    calib, model_identity = _calibration(config, est, base, work, note)
    t = _kappa_hats(config, est, calib, base, work, progress)
    note("bootstrapping the response")
    n_mag, n_z = len(config.steps) + 1, len(config.z_steps)
    moved = t[n_mag : n_mag + n_z]
    args = (base.z, z_edges, config.steps, config.z_steps, config.degree, config.n_boot)
    central, boot, n = responses_from_kappa_hats(t[0], t[1:n_mag], moved, *args, config.seed)
    (eta, eta_z), (eta_err, eta_z_err) = central, np.std(boot, axis=0, ddof=1)
    measurer = _measurer_part(config, t, moved, eta, args)
    eta_err_boot = eta_err
    eta_err = np.hypot(eta_err, measurer["error"])
    with np.errstate(divide="ignore", invalid="ignore"):
        eps, eps_err = eta_z / eta, np.std(boot[:, 1] / boot[:, 0], axis=0, ddof=1)
    scatter = bin_scatter(t[0], base.z, z_edges)
    informative = is_informative(eta, eta_err)  # False where undefined

    b = np.clip(np.digitize(base.z, z_edges) - 1, 0, len(z_edges) - 2)
    kappa_hat = np.full(len(cat), np.nan)
    kappa_hat[base_rows] = np.where(informative[b], t[0] / eta[b], np.nan)
    selected = np.zeros(len(cat), dtype=int)
    selected[base_rows] = 1
    bins = np.full(len(cat), -1, dtype=int)
    bins[base_rows] = b
    _write_csv(out / "kappa.csv", kappa_hat, selected, bins, cat.z, carried)

    summary = {
        "catalogue": {
            "path": config.catalogue,
            "columns": config.columns,
            "rows": len(cat),
            "bad_rows": {
                w: {"count": len(r), "first_rows": [int(x) for x in r[:10]]}
                for w, r in why.items()
                if len(r)
            },
            "selected": int(len(base)),
            "selection": cuts_applied(good, config.r_max)
            + [f"{z_edges[0]:g} <= z < {z_edges[-1]:g}"]
            + list(config.cuts),
        },
        "estimator": config.estimator,
        "estimator_description": ESTIMATOR_NOTES[config.estimator],
        "population_model": model_identity,
        "response_method": {
            "method": "data",
            "description": "one-sided de-magnification of the selected sample by each step, "
            "the selection re-applied, the calibration made on the observed sample held "
            f"fixed; a degree-{config.degree} least-squares polynomial in the step through "
            f"the differences, at 0; {config.n_boot} bootstrap resamplings of the galaxies "
            "(docs/sizes.md, 'The response from the data')",
            "steps": list(config.steps),
            "degree": config.degree,
            "n_boot": config.n_boot,
        },
        "size_measurer_response": {
            "value": config.size_response,
            "error": config.size_response_error,
            "description": "d ln R_measured / d ln R_true of the catalogue's sizes: the "
            "de-magnification moves the measured sizes by 1 - value x step; response_error "
            "adds |response_size_part| x error to the bootstrap's in quadrature "
            "(docs/sizes.md, 'The size measurer's response')",
        },
        "redshift_response_method": {
            "description": "the selected sample moved from z to z + dz at rest by each "
            "redshift step (rest-frame properties held, K-corrections "
            f"{K_CORRECTIONS}), the selection re-applied, the calibration held fixed; "
            "eta_z = d<kappa_hat>/dz by the same polynomial at 0, and redshift_response = "
            "eta_z / response from the same bootstrap resamplings; kappa_hat's response to "
            "the Doppler convergence is response x (1 + redshift_response (1 + z) / "
            "(1/(r calH) - 1)) (docs/sizes.md, 'The response to a peculiar velocity')",
            "z_steps": list(config.z_steps),
            "k_corrections": K_CORRECTIONS,
        },
        "seed": config.seed,
        "z_edges": z_edges.tolist(),
        "bins": [
            {
                "z_min": float(z_edges[i]),
                "z_max": float(z_edges[i + 1]),
                "n_selected": int(n[i]),
                "response": _finite_or_none(eta[i]),
                "response_error": _finite_or_none(eta_err[i]),
                "response_error_bootstrap": _finite_or_none(eta_err_boot[i]),
                "response_error_size_measurer": _finite_or_none(measurer["error"][i]),
                **(
                    {
                        "response_size_part": _finite_or_none(measurer["eta_size"][i]),
                        "response_flux_part": _finite_or_none(measurer["eta_flux"][i]),
                    }
                    if measurer["eta_size"] is not None
                    else {}
                ),
                "eta_z": _finite_or_none(eta_z[i]),
                "eta_z_error": _finite_or_none(eta_z_err[i]),
                "redshift_response": _finite_or_none(eps[i]) if informative[i] else None,
                "redshift_response_error": _finite_or_none(eps_err[i]) if informative[i] else None,
                "scatter": _finite_or_none(scatter[i]),
                "sigma_kappa_effective": float(scatter[i] / abs(eta[i]))
                if informative[i]
                else None,
                "informative": bool(informative[i]),
            }
            for i in range(len(z_edges) - 1)
        ],
        "kappa_csv": "one row per input row, in input order: kappa_hat (the estimator's, "
        "divided by its bin's response; NaN where not selected or the bin is not "
        f"informative, |response| <= {INFORMATIVE_SIGMA:g} x its error), selected (0/1), "
        "bin (0-based; -1 where not selected), z (the catalogue's), then the catalogue's "
        "columns carried as they are: "
        + (", ".join(carried) if carried else "none")
        + " (jaxdipole measure reads the file as a kappa catalogue, and as a number-count "
        "one, its selected rows only: docs/sizes.md)",
    }
    summary["environment"] = _environment(base, kappa_hat[base_rows], z_edges)
    summary = {"jaxdipole_version": __version__, **summary}
    write_text_atomic(out / "kappa.json", json.dumps(summary, indent=1))
    return summary


def _measurer_part(config: KappaConfig, t, moved, eta, args) -> dict:
    """The size measurer's share of the response (docs/sizes.md, "The size measurer's
    response"): eta is linear in the measurer's response m, eta(m) = eta_F + m eta_S, so
    eta_S = (eta(m) - eta(0)) / m from a de-magnification of the fluxes alone, and m's
    error moves eta by eta_S sigma_m; zeros without a size_response_error."""
    n_bins = len(eta)
    if not config.size_response_error:
        return {"eta_size": None, "error": np.zeros(n_bins)}
    n_mag = len(config.steps) + 1
    flux_only = t[n_mag + len(config.z_steps) :]
    (eta_flux, _), _, _ = responses_from_kappa_hats(t[0], flux_only, moved, *args, config.seed)
    eta_size = (eta - eta_flux) / config.size_response
    return {
        "eta_size": eta_size,
        "eta_flux": eta_flux,
        "error": np.abs(eta_size) * config.size_response_error,
    }


def _environment(base: Catalogue, kappa_hat, z_edges) -> dict:
    """The estimator's environment bias b_kappa / b per bin (sizes/estimators/environment.py)."""
    from jaxdipole.sizes.estimators.environment import (
        BIAS_MODEL,
        RED_OVER_BLUE,
        SIZE_SLOPE,
        bias_weights,
        environment_bias,
    )

    value, error, slope, slope_error = environment_bias(
        kappa_hat, bias_weights(base), base.z, z_edges
    )
    return {
        "b_kappa_over_b": [_finite_or_none(x) for x in value],
        "b_kappa_over_b_error": [_finite_or_none(x) for x in error],
        "db_kappa_over_b_dz": [_finite_or_none(x) for x in slope],
        "db_kappa_over_b_dz_error": [_finite_or_none(x) for x in slope_error],
        "bias_model": BIAS_MODEL,
        "red_over_blue": RED_OVER_BLUE,
        "size_slope": SIZE_SLOPE,
    }


def _finite_or_none(x):
    """A number for JSON; None where undefined (a bin with too few galaxies)."""
    return float(x) if np.isfinite(x) else None


def _carried(config: KappaConfig, catalogue, n_rows: int) -> dict:
    """The catalogue file's columns kappa.csv carries: ra_deg and dec_deg where it has
    both, then ``config.carry``, each as the file holds it (an integer id stays exact)."""
    if config.catalogue == "mock" or catalogue is not None:
        if config.carry:  # the mock is refused at construction
            raise ConfigError(
                f"{WHAT} 'carry' = {list(config.carry)}: columns are carried from a catalogue "
                f"file; {config.catalogue!r} is a catalogue given in memory",
                fields=("carry",),
            )
        return {}
    from jaxdipole._tables import read_columns

    path = Path(config.catalogue)
    try:
        out = read_columns(path, list(POSITIONS), dtype=float)
    except ConfigError:
        out = {}
    names = [c for c in config.carry if c not in out]
    try:
        out.update(read_columns(path, names, dtype=None) if names else {})
    except ConfigError as exc:
        raise ConfigError(f"{WHAT} 'carry': {exc}", fields=("carry",)) from None
    for name, v in out.items():
        if v.dtype.kind not in "biuf" or len(v) != n_rows:
            raise ConfigError(
                f"{WHAT} 'carry': column {name!r} of {path} holds "
                + (f"{v.dtype} values" if len(v) == n_rows else f"{len(v)} rows, not {n_rows}")
                + "; only numeric columns of the catalogue's own rows are carried",
                fields=("carry",),
            )
    return out


def _write_csv(path: Path, kappa_hat, selected, bins, z, carried: dict) -> None:
    cols = [kappa_hat, selected, bins, z] + list(carried.values())
    # a float's 17 significant digits are its exact value; integers (ids) are written whole
    fmt = ["%.8g", "%d", "%d", "%.17g"] + [
        "%d" if v.dtype.kind in "biu" else "%.17g" for v in carried.values()
    ]
    with _replacing(path) as tmp, open(tmp, "w") as fh:
        # a plain header: genfromtxt(names=True) would take a comment line for the names;
        # the version is in kappa.json, which describes this file
        fh.write(",".join(OWN_COLUMNS + tuple(carried)) + "\n")
        table = np.empty((len(z), len(cols)), dtype=object)
        for j, c in enumerate(cols):
            table[:, j] = c
        np.savetxt(fh, table, fmt=fmt, delimiter=",")


def format_kappa_table(summary: dict, out) -> str:
    """The per-bin table the command prints."""
    c = summary["catalogue"]
    lines = [
        f"{c['rows']} rows, {sum(b['count'] for b in c['bad_rows'].values())} bad, "
        f"{c['selected']} selected ({', '.join(c['selection'])}); estimator {summary['estimator']}",
    ]
    for w, b in c["bad_rows"].items():
        lines.append(f"  dropped {b['count']} row(s): {w} (first, 0-based: {b['first_rows']})")
    lines += [
        "  z bin      galaxies  response        scatter  sigma_kappa_eff  redshift_response",
    ]
    for b in summary["bins"]:
        f = lambda key, fmt: "-" if b[key] is None else format(b[key], fmt)  # noqa: E731
        lines.append(
            f"  {b['z_min']:.2f}-{b['z_max']:.2f}  {b['n_selected']:9d}  "
            f"{f('response', '+.3f')} +- {f('response_error', '.3f')}  {f('scatter', '.3f')}"
            f"    {f('sigma_kappa_effective', '.3f')}"
            + (
                "            -"
                if b["redshift_response"] is None
                else f"            {b['redshift_response']:+.2f} +- "
                f"{f('redshift_response_error', '.2f')}"
            )
        )
    lines.append(f"wrote {Path(out) / 'kappa.csv'} and {Path(out) / 'kappa.json'}")
    return "\n".join(lines)
