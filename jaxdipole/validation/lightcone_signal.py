"""Light-cone mocks of a footprint measured with ``jaxdipole measure``'s estimator, against
the footprint's expected signal (docs/validation.md, "Light-cone mocks with a footprint").

Each mock (lightcone.py, seed = its index) is drawn, measured on a grid of ``cell_mpc_h``
and written to ``out/mock_NNN.npz`` as it finishes (mock_runs.per_seed), so a killed run
resumes; the expectation (measure/expectation.py: the full-sky correlation averaged over
the randoms' pairs, with the mock's smoothing and its cells' jitter) is computed once from
mock 0's randoms and multiplied by each bin's clipping factor (the mean over the mocks).
The report gives, per redshift bin and separation, the mean of the mocks with its error,
the expectation and the pull, chi^2 over all (bin, d) with the errors of the mean, and per
bin the mocks' amplitude relative to the expectation (one least-squares amplitude per
mock; its error from their scatter, which holds the separations' correlations).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from jaxdipole._io import holds_run_folder, write_atomic, write_text_atomic
from jaxdipole.cosmology import PLANCK18_PAPER
from jaxdipole.measure.estimator import MeasureConfig, measure_dipole
from jaxdipole.measure.expectation import b0_bias, footprint_expectation
from jaxdipole.power import linear_power_z0, load_power_emulator
from jaxdipole.survey import load_preset
from jaxdipole.validation.lightcone import (
    LightconeConfig,
    check_lightcone_footprint,
    lightcone_mock,
)
from jaxdipole.validation.mock_runs import check_count, check_length_mpc_h, per_seed


@dataclasses.dataclass(frozen=True)
class LightconeSignalConfig:
    """The mocks and the measurement of :func:`lightcone_signal_check`.

    Parameters
    ----------
    footprint : str
        A name of sky.footprint.FOOTPRINTS.
    z_edges : tuple of float
        Redshift bin edges of the measurement; the mocks span the first to the last.
    d_mpc_h : tuple of float
        Separations [Mpc/h].
    width_mpc_h : float
        Separation bin width [Mpc/h].
    mock_cell_mpc_h : float
        The light cone's grid cell [Mpc/h].
    smoothing_mpc_h : float
        Delta's Gaussian smoothing R [Mpc/h].
    cell_mpc_h : float
        The estimator's grid cell [Mpc/h].
    """

    footprint: str = "des-decals"
    z_edges: tuple = (0.1, 0.2, 0.3)
    d_mpc_h: tuple = (20.0, 40.0, 60.0, 80.0, 100.0, 120.0, 140.0, 160.0)
    width_mpc_h: float = 20.0
    mock_cell_mpc_h: float = 8.0
    smoothing_mpc_h: float = 12.0
    cell_mpc_h: float = 4.0

    def __post_init__(self):
        check_lightcone_footprint(self.footprint)
        for name in ("width_mpc_h", "mock_cell_mpc_h", "smoothing_mpc_h", "cell_mpc_h"):
            object.__setattr__(self, name, check_length_mpc_h(name, getattr(self, name)))
        # MeasureConfig checks the bins and separations, naming its fields
        self.measure_config()
        object.__setattr__(self, "z_edges", tuple(float(z) for z in self.z_edges))
        object.__setattr__(self, "d_mpc_h", tuple(float(d) for d in self.d_mpc_h))

    def measure_config(self) -> MeasureConfig:
        """The estimator's configuration.

        Returns
        -------
        MeasureConfig
            This check's bins, separations and grid cell.
        """
        return MeasureConfig(
            z_edges=tuple(self.z_edges),
            d_mpc_h=tuple(self.d_mpc_h),
            width_mpc_h=self.width_mpc_h,
            cell_mpc_h=self.cell_mpc_h,
        )

    def settings(self) -> dict:
        """What each mock's numbers depend on, as stored with them.

        Returns
        -------
        dict
            The fields, JSON-ready (tuples as lists).
        """
        return {k: list(v) if isinstance(v, tuple) else v for k, v in vars(self).items()}


def _power(cosmo):
    emu = load_power_emulator()
    return lambda k: np.asarray(linear_power_z0(cosmo, np.asarray(k), emu))


@holds_run_folder("light-cone signal check")
def lightcone_signal_check(
    n_mocks: int = 16, config: LightconeSignalConfig | None = None, out=None, progress=None
) -> dict:
    """The mocks' mean dipole against the footprint's expectation.

    Parameters
    ----------
    n_mocks : int
        Mocks, seeds 0 .. n_mocks - 1.
    config : LightconeSignalConfig, optional
        Default: LightconeSignalConfig().
    out : str or Path
        Folder for each mock's numbers, the expectation and the summary (summary.txt,
        summary.json); held for this process while it runs.
    progress : callable, optional
        Called with one line per mock drawn.

    Returns
    -------
    dict
        'settings', 'mocks', 'mean', 'error_of_mean', 'expected' [n_bins][n_d],
        'chi2', 'points', 'amplitude' and 'amplitude_error' [n_bins], and 'text' (the
        report, as :func:`signal_check_text` writes it).
    """
    n = check_count("n_mocks", n_mocks)
    config = LightconeSignalConfig() if config is None else config
    out = Path(out)
    survey, cosmo, power = load_preset("desi-bgs-lsst-y1"), PLANCK18_PAPER, _power(PLANCK18_PAPER)
    mc = config.measure_config()
    exp_path = out / "expectation.npz"
    first = {}

    def draw(seed):
        cfg = LightconeConfig(
            footprint=config.footprint,
            z_min=config.z_edges[0],
            z_max=config.z_edges[-1],
            cell_mpc_h=config.mock_cell_mpc_h,
            smoothing_mpc_h=config.smoothing_mpc_h,
            seed=seed,
        )
        numbers, randoms, kappa, info = lightcone_mock(survey, cosmo, cfg, power)
        if seed == 0:
            first["randoms"] = randoms
        xi = np.array([r["xi"] for r in measure_dipole(numbers, randoms, kappa, cosmo, mc)])
        return {
            "xi": xi,
            "clipping_factor": np.asarray(info["clipping_factor"]),
            "n_numbers": np.int64(len(numbers)),
            "n_randoms": np.int64(len(randoms)),
        }

    runs = per_seed(
        n,
        draw,
        config.settings(),
        out,
        "mock",
        lambda s, r: f"mock {s}: {int(r['n_numbers'])} galaxies, {int(r['n_randoms'])} randoms",
        progress,
    )
    if exp_path.exists():
        with np.load(exp_path) as f:
            expectation = f["expectation"]
    else:
        if "randoms" not in first:  # mock 0 was read back: its randoms are drawn again
            draw(0)
        # the jitter of a galaxy within its mock cell (uniform, variance c^2/12 per axis at
        # each end) smooths the pair correlation like a Gaussian of variance c^2/6
        r_eff = float(np.hypot(config.smoothing_mpc_h, config.mock_cell_mpc_h / np.sqrt(6.0)))
        expectation = footprint_expectation(
            first["randoms"],
            cosmo,
            mc,
            b0_bias(survey.bias_b0, cosmo),
            power,
            smoothing_mpc_h=r_eff,
        )
        write_atomic(exp_path, {"expectation": expectation, "r_eff_mpc_h": np.float64(r_eff)})
    summary = _summarise(
        config,
        np.asarray([r["xi"] for r in runs]),
        np.asarray([r["clipping_factor"] for r in runs]),
        expectation,
    )
    write_text_atomic(out / "summary.txt", summary["text"] + "\n")
    write_text_atomic(
        out / "summary.json",
        json.dumps({k: v for k, v in summary.items() if k != "text"}, indent=1),
    )
    return summary


def _summarise(config: LightconeSignalConfig, xis, clips, expectation) -> dict:
    n = len(xis)
    mean = xis.mean(axis=0)
    # one mock has no scatter: its errors (and pulls, chi^2) are NaN
    err = xis.std(axis=0, ddof=1) / np.sqrt(n) if n > 1 else np.full_like(mean, np.nan)
    model = expectation * clips.mean(axis=0)[:, None]
    pull = (mean - model) / err
    # one amplitude per mock and bin against the expectation: its scatter over the mocks
    # carries the separations' correlations, which the diagonal chi^2 ignores
    amp = (xis * model[None]).sum(axis=-1) / (model**2).sum(axis=-1)
    amp_mean = amp.mean(axis=0)
    amp_err = amp.std(axis=0, ddof=1) / np.sqrt(n) if n > 1 else np.full_like(amp_mean, np.nan)
    summary = {
        "settings": config.settings(),
        "mocks": n,
        "mean": mean.tolist(),
        "error_of_mean": err.tolist(),
        "expected": model.tolist(),
        "clipping_factor": clips.mean(axis=0).tolist(),
        "pull": pull.tolist(),
        "chi2": float(np.sum(pull**2)),
        "points": int(pull.size),
        "amplitude": amp_mean.tolist(),
        "amplitude_error": amp_err.tolist(),
    }
    summary["text"] = signal_check_text(summary)
    return summary


def signal_check_text(summary: dict) -> str:
    """The report of a :func:`lightcone_signal_check` summary: per bin and separation the mocks'
    mean and error, the expectation and the pull (xi_dip x 1e4), chi^2, the amplitudes."""
    cfg = summary["settings"]
    z_edges = cfg["z_edges"]
    mean, err, model = (np.asarray(summary[k]) for k in ("mean", "error_of_mean", "expected"))
    pull, clip = np.asarray(summary["pull"]), summary["clipping_factor"]
    lines = [f"{summary['mocks']} mocks of the {cfg['footprint']} footprint; xi_dip x 1e4"]
    for i in range(len(z_edges) - 1):
        lines.append(f"z {z_edges[i]:.2f}-{z_edges[i + 1]:.2f} (clipping factor {clip[i]:.4f})")
        for j, d in enumerate(cfg["d_mpc_h"]):
            lines.append(
                f"  d = {d:5.0f}: mocks {1e4 * mean[i, j]:+8.3f} +- {1e4 * err[i, j]:.3f}, "
                f"expected {1e4 * model[i, j]:+8.3f}, pull {pull[i, j]:+.2f}"
            )
    lines.append(
        f"chi^2 = {summary['chi2']:.1f} for {summary['points']} points (errors of the mean, "
        "diagonal)"
    )
    lines.append(
        "amplitude mocks / expected per bin: "
        + ", ".join(
            f"{a:.3f} +- {e:.3f}" for a, e in zip(summary["amplitude"], summary["amplitude_error"])
        )
    )
    return "\n".join(lines)
