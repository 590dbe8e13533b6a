"""Light-cone mocks of a footprint measured with ``jaxdipole measure``'s estimator, against
the footprint's expected signal (docs/validation.md, "Light-cone mocks with a footprint").

    python examples/lightcone_check.py [--footprint des-decals] [--mocks 16] [--out DIR]

Each mock (validation/lightcone.py, seed = its index) is drawn, measured on a grid of
``--cell`` Mpc/h and written to DIR/mock_NNN.npz as it finishes (atomically), so a killed
run resumes; the expectation (measure/expectation.py: the full-sky correlation averaged
over the randoms' pairs, with the mock's smoothing and its cells' jitter) is computed once
from mock 0's randoms and multiplied by each bin's clipping factor (the mean over the
mocks). Prints, per redshift bin and separation, the mean of the mocks with its error, the
expectation and the pull, chi^2 over all (bin, d) with the errors of the mean, and per bin
the mocks' amplitude relative to the expectation (one least-squares amplitude per mock; its
error from their scatter, which holds the separations' correlations).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

import jaxdipole as jd
from jaxdipole._io import write_atomic, write_text_atomic
from jaxdipole.cosmology import PLANCK18_PAPER
from jaxdipole.measure.estimator import MeasureConfig, measure_dipole
from jaxdipole.measure.expectation import b0_bias, footprint_expectation
from jaxdipole.power import linear_power_z0, load_power_emulator
from jaxdipole.validation.lightcone import LightconeConfig, lightcone_mock


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--footprint", default="des-decals")
    ap.add_argument("--mocks", type=int, default=16)
    ap.add_argument("--z-edges", default="0.1,0.2,0.3")
    ap.add_argument("--d", default="20,40,60,80,100,120,140,160", help="separations, Mpc/h")
    ap.add_argument("--width", type=float, default=20.0)
    ap.add_argument("--mock-cell", type=float, default=8.0)
    ap.add_argument("--smoothing", type=float, default=12.0)
    ap.add_argument("--cell", type=float, default=4.0, help="the estimator's grid cell")
    ap.add_argument("--out", default="lightcone_check_out")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    z_edges = tuple(float(v) for v in args.z_edges.split(","))
    survey = jd.load_preset("desi-bgs-lsst-y1")
    cosmo = PLANCK18_PAPER
    emu = load_power_emulator()

    def power(k):
        return np.asarray(linear_power_z0(cosmo, np.asarray(k), emu))

    mc = MeasureConfig(
        z_edges=z_edges,
        d_mpc_h=tuple(float(v) for v in args.d.split(",")),
        width_mpc_h=args.width,
        cell_mpc_h=args.cell,
    )
    settings = {k: v for k, v in vars(args).items() if k not in ("mocks", "out")}
    xis, clips, first_randoms = [], [], None
    for seed in range(args.mocks):
        path = out / f"mock_{seed:03d}.npz"
        need_randoms = seed == 0 and not (out / "expectation.npz").exists()
        if path.exists() and not need_randoms:
            with np.load(path) as f:
                if json.loads(str(f["settings"])) != settings:
                    raise SystemExit(f"{path}: made with other settings; use another --out")
                xis.append(f["xi"])
                clips.append(f["clipping_factor"])
            continue
        cfg = LightconeConfig(
            footprint=args.footprint,
            z_min=z_edges[0],
            z_max=z_edges[-1],
            cell_mpc_h=args.mock_cell,
            smoothing_mpc_h=args.smoothing,
            seed=seed,
        )
        numbers, randoms, kappa, info = lightcone_mock(survey, cosmo, cfg, power)
        if seed == 0:
            first_randoms = randoms
        xi = np.array([r["xi"] for r in measure_dipole(numbers, randoms, kappa, cosmo, mc)])
        write_atomic(
            path,
            {
                "xi": xi,
                "clipping_factor": np.asarray(info["clipping_factor"]),
                "n_numbers": np.int64(len(numbers)),
                "settings": np.asarray(json.dumps(settings)),
            },
        )
        xis.append(xi)
        clips.append(np.asarray(info["clipping_factor"]))
        print(f"mock {seed}: {len(numbers)} galaxies, {len(randoms)} randoms", flush=True)
    exp_path = out / "expectation.npz"
    if exp_path.exists():
        with np.load(exp_path) as f:
            expectation = f["expectation"]
    else:
        # the jitter of a galaxy within its mock cell (uniform, variance c^2/12 per axis at
        # each end) smooths the pair correlation like a Gaussian of variance c^2/6
        r_eff = float(np.hypot(args.smoothing, args.mock_cell / np.sqrt(6.0)))
        expectation = footprint_expectation(
            first_randoms, cosmo, mc, b0_bias(survey.bias_b0, cosmo), power, smoothing_mpc_h=r_eff
        )
        write_atomic(exp_path, {"expectation": expectation, "r_eff_mpc_h": np.float64(r_eff)})
    xis, clips = np.asarray(xis), np.asarray(clips)
    n = len(xis)
    mean = xis.mean(axis=0)
    # one mock has no scatter: its errors (and pulls, chi^2) are NaN
    err = xis.std(axis=0, ddof=1) / np.sqrt(n) if n > 1 else np.full_like(mean, np.nan)
    model = expectation * clips.mean(axis=0)[:, None]
    pull = (mean - model) / err
    lines = [f"{n} mocks of the {args.footprint} footprint; xi_dip x 1e4"]
    for i in range(mc.n_bins):
        lines.append(
            f"z {z_edges[i]:.2f}-{z_edges[i + 1]:.2f} (clipping factor {clips.mean(0)[i]:.4f})"
        )
        for j, d in enumerate(mc.d_mpc_h):
            lines.append(
                f"  d = {d:5.0f}: mocks {1e4 * mean[i, j]:+8.3f} +- {1e4 * err[i, j]:.3f}, "
                f"expected {1e4 * model[i, j]:+8.3f}, pull {pull[i, j]:+.2f}"
            )
    chi2 = float(np.sum(pull**2))
    lines.append(f"chi^2 = {chi2:.1f} for {pull.size} points (errors of the mean, diagonal)")
    # one amplitude per mock and bin against the expectation: its scatter over the mocks
    # carries the separations' correlations, which the diagonal chi^2 ignores
    amp = (xis * model[None]).sum(axis=-1) / (model**2).sum(axis=-1)
    amp_mean = amp.mean(axis=0)
    amp_err = amp.std(axis=0, ddof=1) / np.sqrt(n) if n > 1 else np.full_like(amp_mean, np.nan)
    lines.append(
        "amplitude mocks / expected per bin: "
        + ", ".join(f"{a:.3f} +- {e:.3f}" for a, e in zip(amp_mean, amp_err))
    )
    text = "\n".join(lines)
    print(text)
    write_text_atomic(out / "summary.txt", text + "\n")
    summary = {
        "settings": settings,
        "mocks": n,
        "mean": mean.tolist(),
        "error_of_mean": err.tolist(),
        "expected": model.tolist(),
        "chi2": chi2,
        "points": int(pull.size),
        "amplitude": amp_mean.tolist(),
        "amplitude_error": amp_err.tolist(),
    }
    write_text_atomic(out / "summary.json", json.dumps(summary, indent=1))
    return summary


if __name__ == "__main__":
    main()
