"""The simulation check: many Gaussian boxes per survey bin, measured with the estimator.

One *case* per chosen redshift bin of a survey: a box of n_side^3 cells of l_p with that
bin's b, f, calH, r, sigma_kappa and nbar. Each realisation i draws one Gaussian field
(key fold_in(seed, case, i)) and measures, on the same field,
- 'signal'                       : xi_hat of the noise-free Delta and kappa,
- 'cell', 'cell_noise'           : the cell model's data (simulate.cell_noise), and
                                   xi_hat(Delta_obs, kappa_noise), its kappa-noise part;
- 'galaxy_sum', 'galaxy_mean' and their '_noise' parts: Poisson galaxies, kappa gridded
  by sum or by cell mean (simulate.galaxy_noise), the same galaxies for both.
Because the estimator is linear in kappa, Var(xi_hat(Delta_obs, kappa_noise)) is exactly
the kappa-noise part of the covariance (Xi_2 + Xi_3): the quantity the two noise models
disagree on, measured without Xi_1's sample variance.

Runs write one file per chunk of realisations (atomically: temporary file, then rename),
so a killed run resumes from its last finished chunk; realisation i's draws depend only
on (seed, case, i), never on the chunking, so no realisation is lost or repeated.
:func:`run_validation` runs every case, then compares with theory (theory.py).
"""

from __future__ import annotations

import dataclasses
import json
from functools import partial
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from jaxdipole._io import (
    holds_run_folder,
    indices_on_disk,
    read_chunk,
    write_atomic,
    write_manifest,
    write_text_atomic,
)
from jaxdipole._options import check_fields, choice, integer
from jaxdipole._version import __version__
from jaxdipole.constants import SEED_MAX
from jaxdipole.cosmology import PLANCK18_PAPER
from jaxdipole.dipole.options import SHELLS, ForecastOptions
from jaxdipole.dipole.prepare import prepare
from jaxdipole.errors import ConfigError, RunStateError
from jaxdipole.ranges import is_integer
from jaxdipole.survey import load_preset
from jaxdipole.validation.estimator import bin_pair_sums, make_separation_bins
from jaxdipole.validation.simulate import (
    COUNTS,
    Box,
    FieldParams,
    cell_noise,
    galaxy_noise,
    gaussian_fields,
    make_lattice_power,
)
from jaxdipole.validation.theory import case_theory, compare_case, verdict_lines

MEASUREMENTS = (
    "signal",
    "cell",
    "cell_noise",
    "galaxy_sum",
    "galaxy_sum_noise",
    "galaxy_mean",
    "galaxy_mean_noise",
)


@dataclasses.dataclass(frozen=True)
class ValidationConfig:
    """What to simulate. Defaults: the paper's first and third bins (nbar l_p^3 = 1.2 and
    0.067 for the preset), a 512 Mpc/h box of 4 Mpc/h cells, d = 10..250 Mpc/h."""

    preset: str = "desi-bgs-lsst-y1"
    bins: tuple[int, ...] = (0, 2)
    n_side: int = 128
    l_p_mpc_h: float = 4.0
    d_min_mpc_h: float = 10.0
    d_max_mpc_h: float = 250.0
    d_step_mpc_h: float = 10.0
    # at least 3: the realisations estimate a covariance
    n_realisations: int = integer(200, 3, 10_000_000, "realisations")
    chunk: int = integer(10, 1, 1_000_000, "realisations per chunk")
    seed: int = integer(0, 0, SEED_MAX, "random seed")
    counts: str = choice("unclustered", COUNTS, "the number counts simulated")
    # separation bins: 'contiguous' (width d_step, the forecast's default) or 'paper' (width l_p)
    shells: str = choice("contiguous", SHELLS, "the separation bins")

    def __post_init__(self):
        def bad(field, why):
            raise ConfigError(
                f"validation '{field}' = {getattr(self, field)!r}: {why}", fields=(field,)
            )

        if not self.bins or any((not is_integer(b)) or b < 0 for b in self.bins):
            bad("bins", "must be a non-empty list of redshift-bin indices >= 0")
        if len(set(self.bins)) != len(self.bins):
            bad("bins", "repeats a bin")
        check_fields(self, "validation")
        if not self.d_step_mpc_h > 0:
            bad("d_step_mpc_h", "must be > 0")
        if not self.d_max_mpc_h >= self.d_min_mpc_h:
            bad("d_max_mpc_h", f"must be >= d_min_mpc_h = {self.d_min_mpc_h}")
        if not (is_integer(self.n_side) and self.n_side >= 4 and self.n_side % 2 == 0):
            bad("n_side", "must be an even integer >= 4")
        # NumPy integers as the ints they are: the manifest and outputs are JSON
        object.__setattr__(self, "n_side", int(self.n_side))
        object.__setattr__(self, "bins", tuple(int(b) for b in self.bins))
        half = 0.5 * self.n_side * self.l_p_mpc_h
        if not self.d_max_mpc_h < half:
            bad("d_max_mpc_h", f"must be below half the box, {half:g} Mpc/h (n_side x l_p / 2)")
        self.box  # validates n_side and l_p
        if (
            self.shells == "contiguous"
            and not self.l_p_mpc_h <= self.d_step_mpc_h <= 2 * self.d_min_mpc_h
        ):
            bad(
                "d_step_mpc_h",
                f"contiguous shells of this width need l_p <= width <= 2 d_min = {2 * self.d_min_mpc_h:g}",
            )
        self.bins_of_box()  # validates d against the box

    @property
    def shell_width_mpc_h(self) -> float | None:
        """The forecast option for these bins: the spacing (contiguous) or None (paper)."""
        return float(self.d_step_mpc_h) if self.shells == "contiguous" else None

    def forecast_options(self, noise: str = "cell"):
        """The forecast options whose separation shells are the estimator's bins (depth
        'infinite': a periodic box loses no pairs; sky 'flat': its line of sight is one
        axis; power 'eh': the P(k) the boxes are drawn from, simulate.make_lattice_power)."""
        return ForecastOptions(
            noise=noise,
            power="eh",
            shells=self.shells,
            shell_width_mpc_h=self.shell_width_mpc_h,
            depth="infinite",
            sky="flat",
        )

    def bins_of_box(self):
        """The estimator's separation bins (width d_step, or l_p for the paper's shells)."""
        return make_separation_bins(self.box, self.separations_mpc_h, self.shell_width_mpc_h)

    @property
    def box(self) -> Box:
        return Box(n_side=self.n_side, l_p_mpc_h=float(self.l_p_mpc_h))

    @property
    def separations_mpc_h(self) -> np.ndarray:
        n = int(round((self.d_max_mpc_h - self.d_min_mpc_h) / self.d_step_mpc_h)) + 1
        return self.d_min_mpc_h + self.d_step_mpc_h * np.arange(n)

    def as_dict(self) -> dict:
        return {
            k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self).items()
        }


def case_params(survey, numbers, integ, bin_index: int) -> FieldParams:
    """The FieldParams of one survey bin (integ from the continuum forecast)."""
    if bin_index >= survey.n_bins:
        raise ConfigError(
            f"validation bins: bin {bin_index} does not exist (the survey has {survey.n_bins})"
        )
    return FieldParams(
        b=jnp.asarray(numbers.b[bin_index]),
        f=jnp.asarray(numbers.f[bin_index]),
        calH_h_mpc=jnp.asarray(integ.calH_h_mpc[bin_index]),
        r_mpc_h=jnp.asarray(integ.r_mpc_h[bin_index]),
        sigma_kappa=jnp.asarray(numbers.sigma_kappa[bin_index]),
        nbar_h3_mpc3=jnp.asarray(numbers.nbar_h3_mpc3[bin_index]),
    )


def _cross(delta, kappas, bins):
    """xi_hat(Delta, kappa) for several kappa fields sharing one FFT of Delta."""
    dk = jnp.conj(jnp.fft.rfftn(delta))
    return [
        bin_pair_sums(jnp.fft.irfftn(dk * jnp.fft.rfftn(k), s=delta.shape), bins) for k in kappas
    ]


def measure_realisation(key, box, lp, params, bins, counts="unclustered"):
    """All MEASUREMENTS of one realisation, a dict of [n_d] arrays (pure, vmappable in key)."""
    k_field, k_cell, k_gal = jax.random.split(key, 3)
    delta, kappa = gaussian_fields(k_field, box, lp, params)
    out = {"signal": _cross(delta, [kappa], bins)[0]}
    d_c, k_c, n_c = cell_noise(k_cell, box, params, delta, kappa)
    out["cell"], out["cell_noise"] = _cross(d_c, [k_c, n_c], bins)
    for gridding in ("sum", "mean"):
        d_g, k_g, n_g = galaxy_noise(
            k_gal, box, params, delta, kappa, counts=counts, gridding=gridding
        )
        out[f"galaxy_{gridding}"], out[f"galaxy_{gridding}_noise"] = _cross(d_g, [k_g, n_g], bins)
    return out


@partial(jax.jit, static_argnames=("box", "counts"))
def _measure_one(key, box, lp, params, bins, counts):
    return measure_realisation(key, box, lp, params, bins, counts)


def _measure_chunk(keys, box, lp, params, bins, counts):
    """The realisations of ``keys`` [n, 2], one compiled call each: one box in memory at a
    time, and one executable whatever the chunk's length (a run's last, shorter chunk
    compiles nothing new), so chunking cannot change a result."""
    outs = [_measure_one(k, box, lp, params, bins, counts) for k in keys]
    return jax.tree.map(lambda *xs: jnp.stack(xs), *outs)


def case_key(seed: int, case: int, index):
    """Key of realisation ``index`` of case ``case``: depends on nothing else."""
    return jax.random.fold_in(jax.random.fold_in(jax.random.PRNGKey(seed), case), index)


def _chunk_path(folder: Path, start: int, stop: int) -> Path:
    return folder / f"real_{start:06d}_{stop:06d}.npz"


def done_indices(folder: Path) -> set[int]:
    """Realisation indices already on disk in ``folder`` (read from the files' contents)."""
    return indices_on_disk(folder, "real_*.npz", "index", "realisations")


def run_case(config: ValidationConfig, case: int, folder: Path, lp, params, bins, progress=None):
    """Simulate the realisations of one case that are not yet on disk; returns how many ran."""
    folder.mkdir(parents=True, exist_ok=True)
    done = done_indices(folder)
    todo = [i for i in range(config.n_realisations) if i not in done]
    for pos in range(0, len(todo), config.chunk):
        idx = np.array(todo[pos : pos + config.chunk])
        keys = jax.vmap(lambda i: case_key(config.seed, case, i))(jnp.asarray(idx))
        res = _measure_chunk(keys, config.box, lp, params, bins, config.counts)
        arrays = {name: np.asarray(res[name]) for name in MEASUREMENTS}
        write_atomic(_chunk_path(folder, int(idx[0]), int(idx[-1])), {"index": idx, **arrays})
        if progress is not None:
            progress(len(idx))
    return len(todo)


def load_case(folder: Path, n_realisations: int, names=MEASUREMENTS) -> dict[str, np.ndarray]:
    """Measurements ``names`` of a case, rows ordered by realisation index; checks
    completeness."""
    parts = []
    for p in sorted(folder.glob("real_*.npz")):
        parts.append(read_chunk(p, ("index",) + tuple(names), "realisations"))
    if not parts:
        raise RunStateError(f"{folder}: no realisations on disk")
    index = np.concatenate([p["index"] for p in parts])
    keep = np.flatnonzero(index < n_realisations)  # a longer run on disk serves a shorter request
    order = keep[np.argsort(index[keep])]
    if not np.array_equal(index[order], np.arange(n_realisations)):
        raise RunStateError(
            f"{folder}: realisations on disk do not include every one of 0..{n_realisations - 1}"
        )
    return {name: np.concatenate([p[name] for p in parts])[order] for name in names}


def survey_of(config, cosmo):
    """The preset a validation config simulates, its bins checked against the config's."""
    survey = load_preset(config.preset, cosmo)
    for b in config.bins:
        if b >= survey.n_bins:
            raise ConfigError(
                f"validation bins: bin {b} does not exist (preset {config.preset!r} has {survey.n_bins})"
            )
    return survey


@holds_run_folder("validate run")
def run_validation(config, out, cosmo=None, progress_factory=None) -> dict:
    """Run (or resume) every case of ``config`` into folder ``out``, then compare with theory.

    Returns {"config", "cases": [row per case], "verdict": [lines]} and writes it to
    out/validation.json. ``progress_factory(total, done, label)`` returns a callable that
    advances a progress display by n realisations (or None for no display).
    """
    cosmo = PLANCK18_PAPER if cosmo is None else cosmo
    out = Path(out)
    survey = survey_of(config, cosmo)
    # chunking never changes a result (realisation i depends only on seed, case, i)
    write_manifest(
        out / "config.json",
        config.as_dict(),
        ignore=("n_realisations", "chunk"),
        what="validation run",
        results=("case_*/real_*.npz", "validation.json"),
    )
    sv = survey.replace(separations_mpc_h=tuple(float(x) for x in config.separations_mpc_h))
    # both noise models are compared; the integrals do not depend on it
    prep = prepare(sv, cosmo, config.forecast_options())
    numbers, integ = prep.numbers, prep.integ
    box = config.box
    bins = config.bins_of_box()
    rows = []
    for case, b in enumerate(config.bins):
        z_mid = float(survey.z_mid[b])
        params = case_params(survey, numbers, integ, b)
        lp = make_lattice_power(cosmo, box, z_mid)
        folder = out / f"case_{case}_bin{b}"
        folder.mkdir(parents=True, exist_ok=True)
        n_done = len([i for i in done_indices(folder) if i < config.n_realisations])
        step = (
            None
            if progress_factory is None
            else progress_factory(config.n_realisations, n_done, f"z={z_mid:.2f}")
        )
        run_case(config, case, folder, lp, params, bins, progress=step)
        sims = load_case(folder, config.n_realisations)
        theory = case_theory(prep, b, box, lp, params, bins)
        rows.append(
            {
                "bin": b,
                "z_mid": z_mid,
                "b": float(params.b),
                "f": float(params.f),
                "sigma_kappa": float(params.sigma_kappa),
                "nbar_h3_mpc3": float(params.nbar_h3_mpc3),
                "nbar_lp3": float(params.nbar_h3_mpc3) * box.l_p_mpc_h**3,
                "result": compare_case(sims, theory),
                "theory": {k: np.asarray(v).tolist() for k, v in theory.items()},
                "sim_mean": {k: v.mean(axis=0).tolist() for k, v in sims.items()},
                "sim_cov": {k: np.cov(v, rowvar=False).tolist() for k, v in sims.items()},
            }
        )
    summary = {
        "jaxdipole_version": __version__,
        "config": config.as_dict(),
        "d_mpc_h": config.separations_mpc_h.tolist(),
        "cases": rows,
        "verdict": verdict_lines(rows, config.counts),
    }
    write_text_atomic(out / "validation.json", json.dumps(summary))
    return summary
