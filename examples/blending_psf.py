"""Blending and PSF-model errors for BGS Bright galaxies under LSST Y1 and the Legacy
Surveys (docs/sizes.md, "Blending and PSF-model errors").

    python examples/blending_psf.py [--n 300] [--seed 0] [--out blending_out]

1. Blending: for ``--n`` BGS Bright galaxies of the package mock (r < 19.5, their sizes and
   magnitudes), a GalSim scene with Poisson neighbours from deep counts
   (sizes/measurers/blending.py NeighbourCounts) is fitted with the stage's jaxfit, as is, and with
   sep's detected neighbours masked; beside it the galaxy alone. Printed per imaging: the
   fraction whose ln R the neighbours move by more than 0.01, the mean and rms shift, and
   the kappa response d ln R_meas / d kappa of the whole scene magnified (+-0.02). The
   neighbours' sizes are then halved and doubled (LSST Y1) to show what the assumed
   size-magnitude relation does.
2. PSF: alpha(R) = d ln R_meas / d (dT/T) from the same fit; per redshift bin the mean
   <w alpha> for a size-only estimator (w = 1) and for the known-model `optimal` estimator
   (w = d kappa_hat / d ln R, by differencing its kappa_hat with the sizes alone moved); and
   the PSF residual rms that would add 10% to the forecast's white kappa noise for
   correlation lengths 0.1, 1 and 3.5 deg (the LSST focal plane).

Every scene is seeded by (seed, galaxy index); results are written per block of 50
galaxies under OUT/work and a rerun resumes from them. OUT/blending_psf.json holds the
summaries and every setting.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path

import jax
import numpy as np

jax.config.update("jax_enable_x64", True)

from jaxdipole.galaxies import (
    Catalogue,
    bgs_mock,
    load_mock_params,
)
from jaxdipole.sizes import (
    hsm_calibration,
    load_imaging,
    make_imaging,
)
from jaxdipole.sizes.measurers import blending as bl
from jaxdipole.sizes.measurers import psf_error as pe
from jaxdipole.survey import load_preset

IMAGING = ("lsst-y1", "decals-dr10")
Z_EDGES = np.array([0.1, 0.2, 0.3, 0.4, 0.5])
KAPPA_STEP = 0.02
BLOCK = 50


def run_blending(name, counts, sample, seed, out: Path, tag: str):
    imaging = make_imaging(load_imaging(name).imaging)
    calib, tables = hsm_calibration(imaging), {}
    ped = bl.background_pedestal(imaging, counts)
    work = out / "work" / f"{name}-{tag}"
    work.mkdir(parents=True, exist_ok=True)
    manifest = {
        "imaging": name,
        "seed": seed,
        "counts": dataclasses.asdict(counts),
        "kappa_step": KAPPA_STEP,
        "block": BLOCK,
    }
    path = work / "manifest.json"
    if path.exists() and json.loads(path.read_text()) != manifest:
        raise SystemExit(f"{work} holds a run with other settings: use another --out")
    path.write_text(json.dumps(manifest, indent=1))
    n = len(sample["r"])
    blocks = []
    for b0 in range(0, n, BLOCK):
        f = work / f"block-{b0:06d}-{min(b0 + BLOCK, n):06d}.npy"
        if not f.exists():
            rows = []
            for i in range(b0, min(b0 + BLOCK, n)):
                rng = np.random.default_rng([seed, i])
                nb = bl.draw_neighbours(sample["r"][i], imaging, counts, rng)
                rows.append(
                    bl.scene_log_sizes(
                        sample["r"][i], sample["m"][i], nb, imaging, calib, tables, ped, KAPPA_STEP
                    )
                )
            tmp = f.with_suffix(".tmp.npy")
            np.save(tmp, np.array(rows))
            tmp.replace(f)  # a block is there whole or not at all
        blocks.append(np.load(f))
    summary = bl.summarise(np.concatenate(blocks), KAPPA_STEP)
    summary["pedestal_adu_arcsec2"] = ped
    return summary


def size_weight(est, calib, cat: Catalogue, eps: float = 0.01) -> np.ndarray:
    """w_i = d kappa_hat_i / d ln R with the calibration fixed (sizes alone moved)."""
    up = dataclasses.replace(cat, r_half_arcsec=cat.r_half_arcsec * math.exp(eps))
    dn = dataclasses.replace(cat, r_half_arcsec=cat.r_half_arcsec * math.exp(-eps))
    return (np.asarray(est.kappa_hat(up, calib)) - np.asarray(est.kappa_hat(dn, calib))) / (2 * eps)


def run_psf(cat: Catalogue, area_deg2: float):
    from jaxdipole.sizes import known_model_estimator

    preset = load_preset("desi-bgs-lsst-y1")
    sigma_eff = np.asarray(preset.sigma_kappa, dtype=float)
    est = known_model_estimator()
    calib = est.calibrate(cat, Z_EDGES)
    w_opt = size_weight(est, calib, cat)
    bins = np.digitize(cat.z, Z_EDGES) - 1
    n_sr = np.array([(bins == b).sum() for b in range(4)]) / (area_deg2 * (math.pi / 180) ** 2)
    r_grid = np.geomspace(0.1, 12.0, 40)
    out = {"sigma_eff": sigma_eff.tolist(), "n_per_sr": n_sr.tolist(), "imaging": {}}
    for name in IMAGING:
        imaging = make_imaging(load_imaging(name).imaging)
        alpha_grid = pe.leakage_table(r_grid, imaging, hsm_calibration(imaging), {})
        alpha = np.interp(np.log(cat.r_half_arcsec), np.log(r_grid), alpha_grid)
        rows = {}
        for label, w in (("size-only", np.ones_like(alpha)), ("optimal", w_opt)):
            wa = np.array([np.nanmean((w * alpha)[bins == b]) for b in range(4)])
            rows[label] = {
                "mean_w": [float(np.nanmean(w[bins == b])) for b in range(4)],
                "w_alpha": wa.tolist(),
                "ratio_at_t_rms_1e-3_theta_1deg": pe.psf_power_over_white(
                    wa, sigma_eff, n_sr, 1e-3, 1.0
                ).tolist(),
                "t_rms_for_10pc": {
                    str(th): pe.t_rms_for_ratio(wa, sigma_eff, n_sr, th).tolist()
                    for th in (0.1, 1.0, 3.5)
                },
            }
        out["imaging"][name] = {
            "alpha_at_r_arcsec": dict(
                zip(
                    ["0.5", "1", "2", "4"],
                    np.interp(np.log([0.5, 1, 2, 4]), np.log(r_grid), alpha_grid).tolist(),
                )
            ),
            "estimators": rows,
        }
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("blending_out"))
    args = ap.parse_args(argv)
    if args.n < 2:
        ap.error(f"--n {args.n}: need at least 2 galaxies")
    t0 = time.time()
    args.out.mkdir(parents=True, exist_ok=True)
    cat = bgs_mock(seed=args.seed)
    area = float(load_mock_params()["sample"]["area_deg2"])
    sel = (cat.mag_r < 19.5) & (cat.z >= Z_EDGES[0]) & (cat.z < Z_EDGES[-1])
    # a permutation's first n: galaxy i is the same for every --n, so a larger run resumes
    idx = np.random.default_rng(args.seed).permutation(np.flatnonzero(sel))[: args.n]
    sample = {"r": cat.r_half_arcsec[idx], "m": cat.mag_r[idx]}
    counts = bl.NeighbourCounts()
    result = {
        "command": "python examples/blending_psf.py "
        + f"--n {args.n} --seed {args.seed} --out {args.out}",
        "counts": dataclasses.asdict(counts) | {"middle_slope": counts.middle_slope},
        "detection": {
            "sigma": bl.DETECT_SIGMA,
            "min_area_px": bl.DETECT_MIN_AREA,
            "deblend_nthresh": bl.DEBLEND_NTHRESH,
            "deblend_cont": bl.DEBLEND_CONT,
            "mask_dilate_px": bl.MASK_DILATE_PX,
        },
        "kappa_step": KAPPA_STEP,
        "blending": {},
    }
    print(f"{args.n} BGS Bright galaxies of the package mock (seed {args.seed})")
    print(
        "imaging      neighbours   config    failed  moved>1% or failed  mean dlnR  rms dlnR  response"
    )
    runs = [(name, counts, "nominal") for name in IMAGING] + [
        ("lsst-y1", dataclasses.replace(counts, size_factor=f), tag)
        for f, tag in ((0.5, "sizes-x0.5"), (2.0, "sizes-x2"))
    ]
    for name, c, tag in runs:
        s = run_blending(name, c, sample, args.seed, args.out, tag)
        result["blending"][f"{name}/{tag}"] = s
        for cfg in bl.CONFIGURATIONS:
            r = s[cfg]
            print(
                f"{name:12s} {tag:12s} {cfg:9s} {r['n_failed']:6d}  "
                f"{r['fraction_moved_or_failed']:18.3f} "
                f"{r['mean_shift_ln_r']:+10.5f} {r['rms_shift_ln_r']:9.5f} "
                f"{r['response']:.4f} +- {r['response_error']:.4f}"
            )
    result["psf"] = run_psf(cat, area)
    psf = result["psf"]
    print("\nPSF size residual: alpha = d ln R_meas / d(dT/T) at R = 0.5, 1, 2, 4 arcsec")
    for name, v in psf["imaging"].items():
        print(f"  {name:12s}", "  ".join(f"{a:.3f}" for a in v["alpha_at_r_arcsec"].values()))
    print("per bin z = 0.1-0.5: <w alpha>; C_psf/N at dT/T rms 1e-3 over 1 deg; rms for 10%")
    for name, v in psf["imaging"].items():
        for label, r in v["estimators"].items():
            print(f"  {name:12s} {label:10s} <w>      ", " ".join(f"{x:.3f}" for x in r["mean_w"]))
            print(f"  {'':23s} <w alpha>", " ".join(f"{x:.3f}" for x in r["w_alpha"]))
            print(
                f"  {'':23s} ratio     ",
                " ".join(f"{x:.1e}" for x in r["ratio_at_t_rms_1e-3_theta_1deg"]),
            )
            for th, t in r["t_rms_for_10pc"].items():
                print(f"  {'':23s} rms@{th:>4s}deg", " ".join(f"{x:.3f}" for x in t))
    result["seconds"] = time.time() - t0
    (args.out / "blending_psf.json").write_text(json.dumps(result, indent=1))
    print(f"\nwritten {args.out / 'blending_psf.json'} ({result['seconds']:.0f} s)")


if __name__ == "__main__":
    main()
