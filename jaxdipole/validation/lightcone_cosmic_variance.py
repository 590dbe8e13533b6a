"""The cosmic-variance part of the footprint covariance, on the light cone's own lattice,
one assumption of the forecast at a time.

The forecast's Xi_1 (Gaussian cosmic variance, docs/physics.md section 2) with
``--footprint --footprint-xi1-window aligned-pair`` is the unbounded 1/V term times the
footprint's aligned-pair factor 1/K(d) (sky/window.py), as the slab's window is. Against
light-cone mocks (lightcone_covariance.py) the kappa_v part of the variance
disagreed with it: 1.6x above at d = 20 Mpc/h, 6x below at d = 160 in DES x DECaLS's lowest
bin. This script finds out why; what it found made 'volume' (no factor on Xi_1) the
footprint's default. It draws the mocks' fields
(lightcone.lightcone_fields: the same seeds, grid and spectra) and evaluates
the catalogue estimator (measure/estimator.py: D - alpha R against kappa, over alpha R K
mu^2) on the lattice itself, each cell a point weighted by its expected count: no Poisson
sampling and no kappa noise, so the variance over the realisations is the estimator's
cosmic variance alone (Xi_4, the counts' shot noise x kappa_v's correlation, is below 0.3%
of Xi_1 for the preset, and absent here). Five versions, on the same fields:

- ``mock``: as the mocks are: nbar(z) from the survey's dN/dz (about 1/r^2 within a bin),
  b, f, D, calH and A = 1 - 1/(calH r) at each cell's own z, the kappa sample clustered
  (weights nbar (1 + Delta)), alpha from the counts, the line of sight to each cell;
- ``uniform``: nbar constant within the bin and every amplitude at the bin's centre z,
  as the forecast has them (without ``--z-nodes``);
- ``plane-parallel``: as ``uniform`` with one line of sight, the footprint's mean
  direction, for the Kaiser term, kappa_v = a . V and the estimator's mu;
- ``fixed-alpha``: as ``plane-parallel`` with alpha = 1 (the true mean density) instead
  of the counts' own: no integral constraint;
- ``periodic``: as ``plane-parallel`` on the whole periodic cube (every cell, pairs
  across its faces): no footprint, the volume the forecast's unbounded 1/V term assumes.

So ``mock`` / ``uniform`` is the effect of the bin's evolution and n(z), ``uniform`` /
``plane-parallel`` the wide-angle one, ``plane-parallel`` / forecast the footprint's
window, and ``fixed-alpha`` / ``plane-parallel`` the integral constraint, while
``periodic`` over the forecast's unbounded Xi_1 (``--depth infinite``) at the cube's volume
checks that term itself on these fields. The forecast's Xi_1 is printed beside them with
the lattice's spectrum (W P: Delta smoothed by W = exp(-k^2 R^2 / 2), kappa_v not, the
fields read at cell centres): with the footprint (Xi_1 windows 'volume' and
'aligned-pair'), the slab at the footprint's area, and the slab with ``--z-nodes 8`` (the
bin's evolution).

Each realisation's numbers go to out/real_NNN.npz as it finishes (mock_runs.per_seed): a
killed run resumes and a longer one reuses them. About 7 s per DES x DECaLS realisation,
20 s per DESI x LSST stand-in one, on 2 cores. examples/lightcone_cosmic_variance.py
drives it; docs/physics.md section 13 quotes its output.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxdipole._io import holds_run_folder
from jaxdipole.cosmology import PLANCK18_PAPER, shell_volume_mpc3_h3
from jaxdipole.dipole.pipeline import forecast
from jaxdipole.power import linear_power_z0, load_power_emulator, make_power_table
from jaxdipole.sky.footprint import (
    FOOTPRINT_N_DEC,
    footprint_pixels,
    in_pixel_footprint,
    pixel_centres,
)
from jaxdipole.sky.geometry import at_redshift, sky_coordinates, unit_vectors
from jaxdipole.sky.grid import grid_pair_sums
from jaxdipole.validation.lightcone import check_lightcone_footprint, lightcone_fields
from jaxdipole.validation.lightcone_covariance import (
    D_MPC_H,
    WIDTH,
    Z_EDGES,
    forecast_survey,
    mock_inputs,
)
from jaxdipole.validation.mock_runs import check_count, check_length_mpc_h, per_seed

VARIANTS = ("mock", "uniform", "plane-parallel", "fixed-alpha", "periodic")


@dataclasses.dataclass(frozen=True)
class LightconeCosmicVarianceConfig:
    """The realisations of :func:`lightcone_cosmic_variance_check`.

    Parameters
    ----------
    footprint : str
        A name of sky.footprint.FOOTPRINTS.
    cell_mpc_h : float
        The light cone's lattice [Mpc/h] (each cell a point of the estimator).
    smoothing_mpc_h : float
        Delta's Gaussian smoothing R [Mpc/h].
    """

    footprint: str = "des-decals"
    cell_mpc_h: float = 8.0
    smoothing_mpc_h: float = 12.0

    def __post_init__(self):
        check_lightcone_footprint(self.footprint)
        for name in ("cell_mpc_h", "smoothing_mpc_h"):
            object.__setattr__(self, name, check_length_mpc_h(name, getattr(self, name)))

    def settings(self) -> dict:
        """What each realisation's numbers depend on, as stored with them.

        Returns
        -------
        dict
            footprint, cell, smoothing and the versions' names.
        """
        return dict(
            footprint=self.footprint,
            cell=self.cell_mpc_h,
            smoothing=self.smoothing_mpc_h,
            variants=VARIANTS,
        )


def footprint_axis(footprint: str) -> np.ndarray:
    """The unit vector of the footprint's mean direction (over its equal-area pixels)."""
    n = unit_vectors(*(c[footprint_pixels(footprint)] for c in pixel_centres(FOOTPRINT_N_DEC)))
    m = n.mean(axis=0)
    return m / np.linalg.norm(m)


def realisation(seed: int, footprint: str, cell: float, smoothing: float) -> dict:
    """xi [n_variants, n_bins, n_d] of the five versions (module docstring) for one seed."""
    survey, cosmo, cfg, power_z0 = mock_inputs(seed, footprint, cell, smoothing)
    axis = footprint_axis(footprint)
    f = lightcone_fields(survey, cosmo, cfg, power_z0, axis)
    flat = {key: f[key].ravel() for key in ("Delta", "kappa_v", "r", "z", "nbar")}
    flat.update({key: f[key].ravel() for key in ("delta_w", "nnt", "nu", "aat", "au")})
    in_range = np.flatnonzero((flat["r"] >= f["r_lo"]) & (flat["r"] < f["r_hi"]))
    idx = np.column_stack(np.unravel_index(in_range, f["shape"]))
    x = f["origin"] + cell * (idx + 0.5)
    _, ra, dec = sky_coordinates(x)
    keep = in_pixel_footprint(footprint, ra, dec)
    cells, x = in_range[keep], x[keep]
    bg = f["bg"]
    out = np.zeros((len(VARIANTS), 2, len(D_MPC_H)))
    for i, (lo, hi) in enumerate(zip(Z_EDGES[:-1], Z_EDGES[1:])):
        in_bin = (flat["z"][cells] >= lo) & (flat["z"][cells] < hi)
        c, xb = cells[in_bin], x[in_bin]
        n_loc = xb / np.linalg.norm(xb, axis=1, keepdims=True)
        n_pp = np.broadcast_to(axis, xb.shape)
        ones = np.ones(len(c))

        def xi(los, counts, mean_counts, kappa_weight, kappa, s2=None):
            """(the estimator (measure/estimator.py) on cells with expected counts, its
            random-pair sum S_2, which a version with the same weights and lines of sight
            passes back in instead of summing it again)."""
            alpha = counts.sum() / mean_counts.sum() if mean_counts is not None else 1.0
            base = ones if mean_counts is None else mean_counts
            s1 = grid_pair_sums(
                xb, los, counts - alpha * base, xb, kappa_weight * kappa, D_MPC_H, WIDTH, 1, cell
            )
            if s2 is None:
                s2 = grid_pair_sums(xb, los, base, xb, kappa_weight, D_MPC_H, WIDTH, 2, cell)
            return s1 / (alpha * s2), s2

        w = flat["nbar"][c]
        w_d = w * (1.0 + flat["Delta"][c])
        out[0, i] = xi(n_loc, w_d, w, w_d, flat["kappa_v"][c])[0]
        z_mid = 0.5 * (lo + hi)
        d_m, f_m, calh = (float(at_redshift(bg, k, z_mid)) for k in ("D", "f", "calH"))
        r_m, b_m = float(at_redshift(bg, "r", z_mid)), survey.bias_b0 / d_m
        amp_v = -(1.0 - 1.0 / (calh * r_m)) * f_m * calh * d_m
        big_u = d_m * (b_m * flat["delta_w"][c] - f_m * flat["nnt"][c])
        out[1, i] = xi(n_loc, 1.0 + big_u, ones, ones, amp_v * flat["nu"][c])[0]
        big_p = d_m * (b_m * flat["delta_w"][c] - f_m * flat["aat"][c])
        out[2, i], s2_pp = xi(n_pp, 1.0 + big_p, ones, ones, amp_v * flat["au"][c])
        # fixed alpha: the same random pairs (unit weights, one line of sight) as above
        out[3, i] = xi(n_pp, 1.0 + big_p, None, ones, amp_v * flat["au"][c], s2_pp)[0]
        whole = d_m * (b_m * f["delta_w"] - f_m * f["aat"])
        out[4, i] = periodic_xi(whole, amp_v * f["au"], axis, cell)
    return {"xi": out, "cube_volume": np.float64(cell**3 * np.prod(f["shape"]))}


def periodic_xi(delta, kappa, axis, cell: float) -> np.ndarray:
    """The estimator over a whole periodic cube [n_d]: every cell pair at separations in
    each bin, mu = l . axis / |l| for the lag l from the Delta cell to the kappa cell."""
    from scipy import fft

    shape = delta.shape
    corr = fft.irfftn(
        np.conj(fft.rfftn(delta, workers=-1)) * fft.rfftn(kappa, workers=-1),
        s=shape,
        workers=-1,
    )  # sum over x of delta(x) kappa(x + l)
    reach = int(np.ceil((D_MPC_H.max() + 0.5 * WIDTH) / cell))
    steps = np.arange(-reach, reach + 1)
    block = corr[np.ix_(*(steps % n for n in shape))]
    lag = cell * np.stack(np.meshgrid(steps, steps, steps, indexing="ij"), axis=-1)
    dist = np.linalg.norm(lag, axis=-1)
    mu = np.divide(lag @ axis, dist, out=np.zeros_like(dist), where=dist > 0)
    out = np.zeros(len(D_MPC_H))
    for j, d in enumerate(D_MPC_H):
        shell = (dist >= d - 0.5 * WIDTH) & (dist < d + 0.5 * WIDTH)
        out[j] = np.sum(mu[shell] * block[shell]) / (delta.size * np.sum(mu[shell] ** 2))
    return out


def forecast_xi1(footprint: str, smoothing: float, cube_volume: float) -> dict:
    """{'footprint' | 'footprint, aligned-pair Xi_1' | 'slab' | 'slab z-nodes 8' |
    "unbounded at the cube's volume": diag Xi_1 + Xi_4 [2, n_d]} with the lattice's
    spectrum W P (module docstring): with the footprint (its default Xi_1 window, 'volume',
    and 'aligned-pair'), the slab at the footprint's area, the unbounded term (``--depth infinite``) scaled to the volume
    ``cube_volume`` ((Mpc/h)^3) of the periodic version."""
    cosmo = PLANCK18_PAPER
    emu = load_power_emulator()
    k = np.geomspace(1e-5, 50.0, 4000)
    p = np.asarray(linear_power_z0(cosmo, k, emu)) * np.exp(-0.5 * k**2 * smoothing**2)
    table = make_power_table(k, np.maximum(p, 1e-300))
    survey = forecast_survey(footprint, cosmo)
    out = {}
    for name, opts in (
        ("footprint", dict(footprint=footprint)),
        (
            "footprint, aligned-pair Xi_1",
            dict(footprint=footprint, footprint_xi1_window="aligned-pair"),
        ),
        ("slab", {}),
        ("slab z-nodes 8", dict(z_nodes=8)),
        ("unbounded", dict(depth="infinite")),
    ):
        t = forecast(survey, cosmo, power_table=table, **opts).result.terms
        out[name] = np.einsum("bii->bi", np.asarray(t.xi1) + np.asarray(t.xi4))[:2]
    # the unbounded term at the cube's volume instead of the bin's (Xi_1 ~ 1/V)
    v_bin = np.asarray(
        [
            shell_volume_mpc3_h3(cosmo, lo, hi, survey.area_deg2)
            for lo, hi in zip(Z_EDGES, Z_EDGES[1:])
        ]
    )
    out["unbounded at the cube's volume"] = out.pop("unbounded") * (v_bin / cube_volume)[:, None]
    return out


@holds_run_folder("light-cone cosmic-variance check")
def lightcone_cosmic_variance_check(
    n_realisations: int = 16,
    config: LightconeCosmicVarianceConfig | None = None,
    out=None,
    progress=None,
) -> dict:
    """The estimator's cosmic variance on the light cone's lattice, five versions, against
    the forecast's Xi_1 + Xi_4.

    Parameters
    ----------
    n_realisations : int
        Realisations, seeds 0 .. n_realisations - 1 (at least 2: a variance).
    config : LightconeCosmicVarianceConfig, optional
        Default: LightconeCosmicVarianceConfig().
    out : str or Path
        Folder for each realisation's numbers (real_NNN.npz); held for this process while
        it runs.
    progress : callable, optional
        Called with one line per realisation drawn.

    Returns
    -------
    dict
        'xi' [n, n_variants, n_bins, n_d], 'variance' [n_variants, n_bins, n_d], 'models'
        (:func:`forecast_xi1`), 'cube_volume_mpc3_h3' and 'text' (the report).
    """
    n = check_count("n_realisations", n_realisations, 2, "the check compares variances")
    c = LightconeCosmicVarianceConfig() if config is None else config
    runs = per_seed(
        n,
        lambda seed: realisation(seed, c.footprint, c.cell_mpc_h, c.smoothing_mpc_h),
        c.settings(),
        out,
        "real",
        lambda seed, _: f"  realisation {seed} done",
        progress,
    )
    xi = np.array([r["xi"] for r in runs])
    volume = float(runs[-1]["cube_volume"])
    var = xi.var(axis=0, ddof=1)
    models = forecast_xi1(c.footprint, c.smoothing_mpc_h, volume)
    text = cosmic_variance_text(c, var, models, len(xi))
    return {
        "xi": xi,
        "variance": var,
        "models": models,
        "cube_volume_mpc3_h3": volume,
        "text": text,
    }


def cosmic_variance_text(config: LightconeCosmicVarianceConfig, var, models: dict, n: int):
    """The report: per bin, each version's variance over each model of the forecast, and
    the versions' ratios to one another."""
    rel = np.sqrt(2.0 / (n - 1))
    lines = [
        f"{n} realisations of {config.footprint} on {config.cell_mpc_h:g} Mpc/h cells",
        f"variance over the forecast's Xi_1 + Xi_4 (each +- {rel:.3f} relative)",
    ]
    for i in range(2):
        lines.append(f"z {Z_EDGES[i]}-{Z_EDGES[i + 1]}")
        for name, model in models.items():
            lines.append(f"  over {name}:")
            for j, variant in enumerate(VARIANTS):
                if (variant == "periodic") == name.endswith("cube's volume"):
                    ratio = var[j, i] / model[i]
                    lines.append(f"    {variant:>14}: " + " ".join(f"{v:.3f}" for v in ratio))
        lines.append("  ratios of the versions:")
        for a, b in ((0, 1), (1, 2), (3, 2), (2, 4)):
            ratio = var[a, i] / var[b, i]
            lines.append(
                f"    {VARIANTS[a]} / {VARIANTS[b]}: " + " ".join(f"{v:.3f}" for v in ratio)
            )
    lines.append(f"d (Mpc/h): {' '.join(f'{d:.0f}' for d in D_MPC_H)}")
    return "\n".join(lines)
