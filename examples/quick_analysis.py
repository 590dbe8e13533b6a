"""The analysis of a small light-cone mock in one command: catalogues -> measure -> fit,
A_D +- its error (the README's third quick-start command).

    python examples/quick_analysis.py [--mocks 1] [--shuffles 0] [--out quick_analysis_out]

Each mock (validation/lightcone.py, seeded: Gaussian fields seen from the observer over the
DES x DECaLS footprint, z 0.1-0.2, the number counts' Delta with its RSD, kappa_hat =
kappa_v + sigma_kappa noise on the number-count galaxies) is written as three CSV catalogues
and run through the command line as a user runs it:

    jaxdipole measure --numbers numbers.csv --randoms randoms.csv --kappa kappa.csv \\
        --z-edges 0.1,0.2 --separations 20,40,...,160 --width 20 --noise-errors
    jaxdipole fit --measurement M --doppler-response magnification --covariance noise \\
        --smoothing R_eff

(kappa_hat is kappa_v itself, so the magnification response; R_eff = hypot(12, 8 / sqrt(6))
Mpc/h, the mock's smoothing of Delta with the galaxies' jitter in their 8 Mpc/h cells). The
covariance is the exact kappa-noise part for the mock's own catalogues: it leaves out the
cosmic variance, and on 16 such mocks it biased A_D low by 12-19% (docs/analysis.md, "The
chain on light-cone mocks with a known answer"). Delta is clipped at -1, which scales the
dipole by the factor c: the known answer is A_D = c.
With --mocks N > 1 it also prints per bin the mean of A_D / c with the error of the mean
from the mocks' scatter, and that scatter over the mean reported error. With --shuffles S
it runs `jaxdipole nulls --measurement M --shuffles S` on each mock (the number counts'
redshifts shuffled: chi^2 against zero with the exact noise covariance, p-values). Files and runs
are kept in --out, so a second run (or a killed one) resumes.
"""

import argparse
import contextlib
import io
import json
from pathlib import Path

import numpy as np

import jaxdipole as jd
from jaxdipole.cli import main as cli
from jaxdipole.power import linear_power_z0, load_power_emulator
from jaxdipole.validation import LightconeConfig, lightcone_mock

R_EFF = float(np.hypot(12.0, 8.0 / np.sqrt(6.0)))


def _write(path: Path, cat, kappa=False):
    names = ("ra_deg", "dec_deg", "z") + (("kappa_hat",) if kappa else ())
    cols = np.column_stack([getattr(cat, n) for n in names])
    tmp = path.with_suffix(".tmp")
    np.savetxt(tmp, cols, delimiter=",", header=",".join(names), comments="", fmt="%.12g")
    tmp.replace(path)


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli(argv)
    if code:
        raise SystemExit(f"jaxdipole {' '.join(argv)}: {err.getvalue()}")
    return out.getvalue()


def analyse(seed: int, out: Path, survey, cosmo, power, shuffles=0) -> tuple[dict, list]:
    """(fit.json, clipping factors per bin) of mock ``seed``, resumed from ``out``."""
    folder = out / f"mock_{seed:03d}"
    folder.mkdir(parents=True, exist_ok=True)
    info = folder / "info.json"
    if not info.exists():
        cfg = LightconeConfig(footprint="des-decals", z_min=0.1, z_max=0.2, seed=seed)
        numbers, randoms, kappa, extra = lightcone_mock(survey, cosmo, cfg, power)
        for kind, cat in (("numbers", numbers), ("randoms", randoms), ("kappa", kappa)):
            _write(folder / f"{kind}.csv", cat, kappa=kind == "kappa")
        info.write_text(json.dumps({"clipping_factor": extra["clipping_factor"]}))
    m = folder / "measure"
    cats = sum([[f"--{k}", str(folder / f"{k}.csv")] for k in ("numbers", "randoms", "kappa")], [])
    _run(
        ["measure", *cats, "--z-edges", "0.1,0.2"]
        + ["--separations", "20,40,60,80,100,120,140,160", "--width", "20", "--noise-errors"]
        + ["--out", str(m), "--no-progress"]
    )
    _run(
        ["fit", "--measurement", str(m), "--doppler-response", "magnification"]
        + ["--covariance", "noise", "--smoothing", f"{R_EFF:.6f}"]
    )
    if shuffles:
        print(_run(["nulls", "--measurement", str(m), "--shuffles", str(shuffles)]), end="")
    return json.loads((m / "fit.json").read_text()), json.loads(info.read_text())["clipping_factor"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--mocks", type=int, default=1)
    ap.add_argument("--shuffles", type=int, default=0)
    ap.add_argument("--out", default="quick_analysis_out")
    args = ap.parse_args(argv)
    survey, cosmo = jd.load_preset("desi-bgs-lsst-y1"), jd.PLANCK18_PAPER
    emu = load_power_emulator()
    power = lambda k: np.asarray(linear_power_z0(cosmo, np.asarray(k), emu))  # noqa: E731
    fits, clipping = [], []
    for seed in range(args.mocks):
        fit, clip = analyse(seed, Path(args.out), survey, cosmo, power, args.shuffles)
        fits.append(fit)
        clipping.append(clip)
        for r, c in zip(fit["fit"]["bins"], clip):
            print(
                f"mock {seed}, z {r['z_lo']:.1f}-{r['z_hi']:.1f}: A_D = {r['A_D']:.3f} +- "
                f"{r['A_D_error']:.3f} (known answer c = {c:.3f}; chi^2 {r['chi2']:.1f} for "
                f"{r['dof']} dof)"
            )
    if args.mocks > 1:
        c = np.mean(clipping, axis=0)
        print(f"{args.mocks} mocks, each with its own noise covariance: A_D / c")
        for i, row in enumerate(fits[0]["fit"]["bins"]):
            a = np.array([f["fit"]["bins"][i]["A_D"] for f in fits]) / c[i]
            e = np.array([f["fit"]["bins"][i]["A_D_error"] for f in fits]) / c[i]
            err = a.std(ddof=1) / np.sqrt(len(a))
            print(
                f"z {row['z_lo']:.1f}-{row['z_hi']:.1f}: {a.mean():.3f} +- {err:.3f}, "
                f"scatter / reported error {a.std(ddof=1) / e.mean():.2f}"
            )


if __name__ == "__main__":
    main()
