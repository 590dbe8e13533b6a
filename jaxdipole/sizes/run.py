"""`jaxdipole sizes`: the size-noise stage end to end, resumable and parallel.

1. Read the catalogue, drop bad rows (counted), apply the BGS Bright cut and the redshift
   range; sigma_kappa,intrinsic per bin from all selected galaxies (sizes/estimators/scatter.py).
2. Draw n galaxies at random (seeded) from the selection; galaxy i of the draw gets the
   noise seed seed_i = SeedSequence([seed, catalogue row]).generate_state(1)[0], so its
   stamp and its measurement depend on nothing else.
3. Simulate and measure them in chunks over worker processes, or a Dask cluster (each
   worker builds the PSF and the HSM table once); the parent writes each finished chunk atomically (temporary file, then
   rename) with the stamps if asked. On restart, rows already on disk are skipped, so a
   killed run loses at most the chunks in flight and never repeats a galaxy. Results do
   not depend on the number of workers or the chunk size (tested).
4. Per bin: sigma_kappa,measured, b_kappa, failures, sigma_kappa,total; written as
   ``sigma_kappa.json``, which ``jaxdipole forecast --sigma-kappa`` reads.
"""

from __future__ import annotations

import dataclasses
import json
import math
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from jaxdipole._io import (
    file_sha256,
    holds_run_folder,
    indices_on_disk,
    read_chunk,
    save_npy_atomic,
    write_atomic,
    write_manifest,
    write_text_atomic,
)
from jaxdipole._options import check_fields, choice, integer, number, switch
from jaxdipole._version import __version__
from jaxdipole.constants import SEED_MAX
from jaxdipole.errors import ConfigError, MissingDependencyError
from jaxdipole.galaxies.catalogue import (
    MAPPINGS,
    clean,
    cuts_applied,
    dropped_summary,
    read_catalogue,
)
from jaxdipole.sizes.estimators.response import selected_mask
from jaxdipole.sizes.estimators.scatter import intrinsic_scatter, measured_scatter
from jaxdipole.sizes.estimators.summary import RESPONSE_METHODS, estimator_summary
from jaxdipole.sizes.imaging.descriptions import (
    DEFAULT_IMAGING,
    check_published_depth,
    load_imaging,
)
from jaxdipole.sizes.imaging.stamps import (
    ImagingDescription,
    check_stamps_hold_psf,
    make_imaging,
    require_galsim,
    simulate_stamp,
)
from jaxdipole.sizes.measurers.methods import (
    GALIGHT_MODES,
    MEASURERS,
    hsm_calibration,
    measure_galight,
    measure_hsm,
    measure_jaxfit,
)

RESULT_FIELDS = ("row", "z", "mag_r", "r_true_arcsec", "r_meas_arcsec", "ok", "seed")


WHAT = "sizes option"


@dataclasses.dataclass(frozen=True)
class SizesConfig:
    catalogue: str = "mock"  # a file, or "mock" for the built-in BGS-like mock (mock.py)
    columns: str = choice("identity", MAPPINGS, "the catalogue's column names")
    n_galaxies: int = integer(10_000, 1, 100_000_000, "galaxies to image")
    measurer: str = choice("jaxfit", MEASURERS, "the size measurer")
    z_edges: tuple[float, ...] = (0.1, 0.2, 0.3, 0.4, 0.5)
    seed: int = integer(0, 0, SEED_MAX - 1, "random seed")
    chunk: int = integer(50, 1, 1_000_000, "galaxies per chunk of work")
    sersic_n: float = 1.5
    keep_stamps: bool = switch("keep the stamps on disk", default=True)
    mag_cell: float = number(0.1, "the intrinsic scatter's magnitude cell [mag]", "MAG")
    z_cell: float = number(
        0.01, "the intrinsic scatter's redshift cell", "DZ", positive=True, unit="in z"
    )
    # fraction of the stamp side galight fits (measurers/methods.py); 1 = all of it
    galight_cutout: float = number(0.5, "fraction of the stamp side galight fits", "FRAC")
    # measure_galight's mode: 'polished' or 'paper' (galight as it comes)
    galight_mode: str = choice("polished", GALIGHT_MODES, "galight's mode")
    # how the estimators' response to kappa is obtained (sizes/estimators/summary.py): auto, data,
    # model, injection or none; post-processing only, so not part of the run's identity
    response: str = choice("auto", RESPONSE_METHODS, "how the response to kappa is obtained")
    # the imaging description the stamps are simulated with: a built-in name or a TOML file
    imaging: str = DEFAULT_IMAGING

    def __post_init__(self):
        check_fields(self, WHAT)
        z = np.asarray(self.z_edges, dtype=float)
        if z.ndim != 1 or len(z) < 2 or not np.all(np.diff(z) > 0) or z[0] < 0:
            raise ConfigError(
                f"{WHAT} 'z_edges' = {list(self.z_edges)}: must be increasing, >= 0, at least two",
                fields=("z_edges",),
            )
        # the rule that ties the cell to the bins: no wider than the narrowest
        narrowest = float(np.min(np.diff(z)))
        if not self.z_cell <= narrowest * (1 + 1e-9):
            raise ConfigError(
                f"{WHAT} 'z_cell' = {self.z_cell!r}: must be a number in (0, {narrowest:g}] (the "
                "narrowest redshift bin)",
                fields=("z_cell",),
            )
        self.description()  # a bad --imaging is refused before any work
        steps = (z - z[0]) / self.z_cell
        if not np.allclose(steps, np.round(steps), atol=1e-6):
            raise ConfigError(
                f"{WHAT} 'z_cell' = {self.z_cell!r}: the cells must tile the redshift bins "
                f"{list(self.z_edges)} (each edge a whole number of cells from the first)",
                fields=("z_cell",),
            )

    def description(self) -> ImagingDescription:
        """The imaging description, with the stamps' Sersic index."""
        return load_imaging(self.imaging).imaging.replace(sersic_n=self.sersic_n)

    def identity(self) -> dict:
        """What a resumed run must share with the run on disk (not chunk, not keep_stamps);
        the imaging by its numbers, so an edited description file is a different run."""
        d = dataclasses.asdict(self)
        d["imaging"] = {"name": self.imaging, "numbers": dataclasses.asdict(self.description())}
        d.pop("chunk")
        d.pop("keep_stamps")
        d.pop("response")
        if self.measurer != "galight":
            d.pop("galight_cutout")  # no effect on other measurers: older runs resume
            d.pop("galight_mode")
        d["z_edges"] = list(self.z_edges)
        return d


def load_clean(config: SizesConfig):
    """(the catalogue with bad rows removed, the counts of rows dropped per reason)."""
    if config.catalogue == "mock":
        from jaxdipole.galaxies.mock import bgs_mock

        return clean(bgs_mock(seed=config.seed))
    return clean(read_catalogue(config.catalogue, config.columns))


def select(config: SizesConfig, loaded=None):
    """(selected catalogue, dropped counts, number failing the cut, rows drawn for imaging,
    the cuts applied); ``loaded``: :func:`load_clean`'s result, if already read."""
    cat, dropped = load_clean(config) if loaded is None else loaded
    z = np.asarray(config.z_edges)
    mask = selected_mask(cat, z)
    sel = cat.take(mask)
    if len(sel) == 0:
        n_rows = len(cat) + sum(dropped.values())
        raise ConfigError(
            f"catalogue {config.catalogue}: no galaxy passes the BGS Bright cut in z "
            f"{z[0]}-{z[-1]}: {dropped_summary(n_rows, dropped)}, {len(cat)} left to select"
        )
    rng = np.random.default_rng(config.seed)
    n = min(config.n_galaxies, len(sel))
    rows = np.sort(rng.choice(len(sel), size=n, replace=False))
    return sel, dropped, int((~mask).sum()), rows, cuts_applied(cat)


def galaxy_seed(seed: int, row: int) -> int:
    return int(np.random.SeedSequence([int(seed), int(row)]).generate_state(1)[0])


_WORKER = {}


def _stop_workers(pool) -> None:
    """Terminate a ProcessPoolExecutor's processes now (their chunks are not written; the
    rerun recomputes them)."""
    for proc in list(getattr(pool, "_processes", {}).values()):
        proc.terminate()
    pool.shutdown(wait=True, cancel_futures=True)


def _exit_with_parent(parent_pid: int, period_s: float = 1.0) -> None:
    """A daemon thread in each worker: exit when the parent is gone (killed, even by
    SIGKILL, which no handler sees), instead of running on as an orphan."""
    import threading
    import time

    def watch():
        while True:
            if os.getppid() != parent_pid:
                os._exit(1)
            time.sleep(period_s)

    threading.Thread(target=watch, daemon=True).start()


def _init_worker(
    desc: ImagingDescription,
    measurer: str,
    galight: tuple = (0.5, "polished"),
    parent_pid=None,
):
    if parent_pid is not None:
        _exit_with_parent(parent_pid)
    # one PSF (and one HSM table) per process, shared by every galaxy it handles
    imaging = make_imaging(desc)
    _WORKER.update(
        imaging=imaging,
        calib=hsm_calibration(imaging) if measurer in ("hsm", "jaxfit") else None,
        measurer=measurer,
        galight=galight,
        fit_tables={},
        key=(desc, measurer, galight),
    )


def _measure_chunk_dask(
    task, desc: ImagingDescription, measurer: str, galight: tuple = (0.5, "polished")
):
    """:func:`_measure_chunk` on a Dask worker, which has no initializer: set up once."""
    if _WORKER.get("key") != (desc, measurer, galight):
        _init_worker(desc, measurer, galight)
    return _measure_chunk(task)


def _measure_chunk(task):
    """Simulate and measure one chunk: task = (rows, z, mag_r, r_true, seeds, keep)."""
    rows, z, mag, r_true, seeds, keep = task
    imaging, calib, measurer = _WORKER["imaging"], _WORKER["calib"], _WORKER["measurer"]
    r_meas, ok, reasons, stamps = [], [], [], {}
    for row, m, r, s in zip(rows, mag, r_true, seeds):
        st = simulate_stamp(float(r), float(m), int(s), imaging)
        if measurer == "hsm":
            res = measure_hsm(st.image, imaging, calib)
        elif measurer == "jaxfit":
            res = measure_jaxfit(st.image, st.rms, imaging, calib, _WORKER["fit_tables"])
        else:
            np.random.seed(int(s) % 2**32)  # galight's PSO draws from NumPy's global generator
            cutout, mode = _WORKER["galight"]
            res = measure_galight(st.image, st.rms, imaging, cutout_frac=cutout, mode=mode)
        r_meas.append(res.r_half_arcsec)
        ok.append(res.ok)
        reasons.append(res.reason)
        if keep:
            stamps[f"image_{row}"] = st.image.astype(np.float32)
            stamps[f"rms_{row}"] = st.rms.astype(np.float32)
    return {
        "row": np.asarray(rows),
        "z": np.asarray(z),
        "mag_r": np.asarray(mag),
        "r_true_arcsec": np.asarray(r_true),
        "r_meas_arcsec": np.asarray(r_meas, dtype=float),
        "ok": np.asarray(ok, dtype=bool),
        "seed": np.asarray(seeds),
        "reason": np.asarray(reasons, dtype=str),
    }, stamps


def done_rows(folder: Path) -> set[int]:
    return indices_on_disk(folder, "galaxies_*.npz", "row", "galaxies")


def load_results(folder: Path) -> dict[str, np.ndarray]:
    parts = []
    for p in sorted(folder.glob("galaxies_*.npz")):
        parts.append(read_chunk(p, RESULT_FIELDS + ("reason",), "galaxies"))
    if not parts:
        return {k: np.array([]) for k in RESULT_FIELDS + ("reason",)}
    out = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    order = np.argsort(out["row"])
    return {k: v[order] for k, v in out.items()}


def _galight_options(config: SizesConfig) -> tuple:
    return (config.galight_cutout, config.galight_mode)


def galight_mode_of(out) -> str:
    """The galight mode of the run in folder ``out`` (runs made before modes existed: 'paper')."""
    return json.loads((Path(out) / "sizes_config.json").read_text()).get("galight_mode", "paper")


def _dask_results(scheduler: str, tasks, config: SizesConfig):
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise MissingDependencyError(
            "'scheduler' needs dask.distributed: pip install 'jaxdipole[dask]'",
            fields=("scheduler",),
        ) from None
    client = Client(scheduler)
    try:
        futures = client.map(
            _measure_chunk_dask,
            tasks,
            desc=config.description(),
            measurer=config.measurer,
            galight=_galight_options(config),
            pure=False,
        )
        for fut in as_completed(futures):  # written as they finish, in any order
            yield fut.result()
    finally:
        client.close()


@holds_run_folder("sizes run")
def run_sizes(
    config: SizesConfig,
    out,
    workers: int | None = None,
    progress_factory=None,
    scheduler: str | None = None,
    figures: bool = False,
) -> dict:
    """Run (or resume) the stage into folder ``out``; returns and writes the summary.

    Chunks run on ``workers`` local processes, or on the Dask cluster at ``scheduler``
    (an address such as tcp://host:8786) for catalogues too big for one machine.
    """
    require_galsim()  # before any work, and before workers are spawned
    # the stamps first: they bound the PSF in pixels, and so the depth's PSF image
    imaging = load_imaging(config.imaging)
    check_stamps_hold_psf(imaging.imaging, f"imaging {config.imaging}")
    check_published_depth(imaging)
    loaded = load_clean(config)
    sel, dropped, n_cut, rows, cuts = select(
        config, loaded
    )  # input errors before anything is written
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    identity = config.identity()
    if config.catalogue != "mock":
        # the content, not only the path: an edited catalogue must not reuse old measurements
        identity["catalogue_sha256"] = file_sha256(config.catalogue)
    write_manifest(
        out / "sizes_config.json",
        identity,
        what="sizes run",
        results=("galaxies_*.npz", "stamps_*.npz", "sigma_kappa.json"),
    )

    mag_edges = np.arange(
        np.floor(sel.mag_r.min() / config.mag_cell) * config.mag_cell,
        sel.mag_r.max() + config.mag_cell,
        config.mag_cell,
    )
    z_fine = np.round(np.arange(config.z_edges[0], config.z_edges[-1] + 1e-9, config.z_cell), 10)
    intrinsic = intrinsic_scatter(sel, config.z_edges, mag_edges=mag_edges, z_fine_edges=z_fine)
    done = done_rows(out)
    todo = np.array([r for r in rows if int(r) not in done], dtype=int)
    tasks = [
        (
            t,
            sel.z[t],
            sel.mag_r[t],
            sel.r_half_arcsec[t],
            [galaxy_seed(config.seed, r) for r in t],
            config.keep_stamps,
        )
        for t in (todo[i : i + config.chunk] for i in range(0, len(todo), config.chunk))
    ]
    step = None if progress_factory is None else progress_factory(len(rows), len(rows) - len(todo))
    workers = max(1, min(workers or os.cpu_count() or 1, max(1, len(tasks))))
    if tasks:
        if scheduler:
            results = _dask_results(scheduler, tasks, config)
            workers = 1  # nothing local to shut down
        elif workers == 1:
            _init_worker(config.description(), config.measurer, _galight_options(config))
            results = map(_measure_chunk, tasks)
        else:
            # spawn, not fork: the parent has started JAX's threads, which a forked child must not inherit
            pool = ProcessPoolExecutor(
                workers,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_init_worker,
                initargs=(
                    config.description(),
                    config.measurer,
                    _galight_options(config),
                    os.getpid(),
                ),
            )
            results = pool.map(_measure_chunk, tasks)
        try:
            for arrays, stamps in results:
                first, last = int(arrays["row"][0]), int(arrays["row"][-1])
                if stamps:
                    write_atomic(out / f"stamps_{first:08d}_{last:08d}.npz", stamps)
                write_atomic(out / f"galaxies_{first:08d}_{last:08d}.npz", arrays)
                if step is not None:
                    step(len(arrays["row"]))
        except BaseException:
            if workers > 1:
                _stop_workers(pool)  # an interrupt or SIGTERM: do not wait for their chunks
            raise
        finally:
            if workers > 1:
                pool.shutdown(cancel_futures=True)
    if config.keep_stamps and not (out / "psf.npy").exists():
        save_npy_atomic(out / "psf.npy", make_imaging(config.description()).psf_image)
    res = load_results(out)
    summary = summarise(config, res, intrinsic, dropped, n_cut, len(sel))
    summary["config"] = identity  # with the catalogue's hash
    summary["cuts_applied"] = cuts
    summary.update(_estimators(config, summary, loaded[0]))
    summary = {"jaxdipole_version": __version__, **summary}
    write_text_atomic(out / "sigma_kappa.json", json.dumps(summary, indent=1))
    if figures:
        from jaxdipole.sizes.plots import write_sizes_figures

        summary["figures"] = [
            str(p) for p in write_sizes_figures(out, sel, intrinsic, res, config.z_edges)
        ]
    return summary


def deep_catalogue(config: SizesConfig, clean_catalogue):
    """The catalogue the response is injected into: for the mock, a second draw (seed + 1)
    to r < 19.8, past the flux limit; for a file, ``clean_catalogue``, its clean rows
    before the BGS cut."""
    if config.catalogue == "mock":
        from jaxdipole.galaxies.mock import bgs_mock_past_limit

        return bgs_mock_past_limit(seed=config.seed + 1)
    return clean_catalogue


def _estimators(config: SizesConfig, summary, clean_catalogue) -> dict:
    is_mock = config.catalogue == "mock"
    # the injection-measured estimators need a catalogue past the flux limit whenever the
    # response is measured at all (for the mock, a second, deeper draw); the data response
    # only the observed catalogue itself
    if config.response == "none":
        deep = None
    elif config.response == "data":
        deep = clean_catalogue
    else:
        deep = deep_catalogue(config, clean_catalogue)
    total = [b["sigma_kappa_total"] for b in summary["bins"]]
    measured = [b["sigma_kappa_measured"] for b in summary["bins"]]
    est = estimator_summary(
        config.z_edges,
        total,
        measured,
        config.response,
        is_mock,
        deep_catalogue=deep,
        seed=config.seed,
    )
    return {
        "response_method": est["method"],
        "kappa_injected": est["kappa_injected"],
        "default_estimator": est["default_estimator"],
        "estimators": est["estimators"],
    }


def summarise(config, res, intrinsic, dropped, n_cut, n_selected) -> dict:
    rows = measured_scatter(
        res["z"], res["r_true_arcsec"], res["r_meas_arcsec"], res["ok"].astype(bool), config.z_edges
    )
    bins = []
    for i, (n, failed, sig_m, bias) in enumerate(rows):
        sig_i = float(intrinsic.sigma_ratio[i])
        bins.append(
            {
                "z_lo": config.z_edges[i],
                "z_hi": config.z_edges[i + 1],
                "n_obj": n,
                "n_failed": failed,
                "sigma_kappa_measured": sig_m,
                "sigma_kappa_intrinsic": sig_i,
                "sigma_kappa_intrinsic_lnR": float(intrinsic.sigma_lnr[i]),
                "sigma_kappa_total": math.sqrt(sig_i**2 + sig_m**2)
                if math.isfinite(sig_m)
                else float("nan"),
                "b_kappa_arcsec": bias,
                "n_intrinsic": int(intrinsic.n_galaxies[i]),
            }
        )
    return {
        "config": config.identity(),
        "dropped_rows": dropped,
        "failed_bgs_cut_or_z": n_cut,
        "n_selected": n_selected,
        "n_measured": int(len(res["row"])),
        "z_edges": list(config.z_edges),
        "bins": bins,
    }
