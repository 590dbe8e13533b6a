"""The analysis chain on light-cone mocks with a known answer (docs/analysis.md).

    python examples/analysis_chain.py [--mocks 4] [--footprint des-decals]

Each mock (validation/lightcone.py: Gaussian fields seen from the observer, the number
counts' Delta with its RSD and the Doppler convergence kappa_v, kappa_hat = kappa_v +
sigma_kappa noise on the number-count galaxies, z 0.1-0.3) is written as three CSV
catalogues and run through the command line as a user would: `jaxdipole measure` (the
default grid, `--noise-errors`) and `jaxdipole fit --doppler-response magnification
--covariance noise --smoothing R_eff` (kappa_hat is kappa_v itself; the grid jackknife is
too slow for a mock of 600,000 galaxies: docs/analysis.md). R_eff = hypot(12, 8 / sqrt(6))
Mpc/h is the mocks' smoothing of Delta with the galaxies' jitter in their 8 Mpc/h cells,
and Delta is clipped at -1, which scales the dipole by the factor c of each bin: the known
answer is A_D = c. Printed per mock and bin: A_D +- its reported error; then per bin, as
A_D / c with the error of the mocks' mean from their scatter: the fit as run (each mock's
own noise covariance), the same template and data with one covariance for all mocks (their
mean), and unweighted least squares (the light-cone check's amplitude); and the scatter of
A_D over the mean reported error (above 1 by the cosmic variance the noise covariance
leaves out). Every draw is seeded; a mock's files and runs are kept in --out, so a killed
run resumes.
"""

import argparse
import contextlib
import io
import json
from pathlib import Path

import numpy as np

import jaxdipole as jd
from jaxdipole.cli import main as cli
from jaxdipole.measure import gls_amplitude
from jaxdipole.power import linear_power_z0, load_power_emulator
from jaxdipole.survey import load_preset
from jaxdipole.validation import LightconeConfig, lightcone_mock

Z_EDGES = "0.1,0.2,0.3"
SEPARATIONS = "20,40,60,80,100,120,140,160"
R_EFF = float(np.hypot(12.0, 8.0 / np.sqrt(6.0)))


def _write(path: Path, cat, kappa=False):
    names = ("ra_deg", "dec_deg", "z") + (("kappa_hat",) if kappa else ())
    cols = np.column_stack([getattr(cat, n) for n in names])
    np.savetxt(path, cols, delimiter=",", header=",".join(names), comments="", fmt="%.12g")


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli(argv)
    if code:
        raise SystemExit(f"{' '.join(argv)}: {err.getvalue()}")
    return out.getvalue()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--mocks", type=int, default=4)
    ap.add_argument("--footprint", default="des-decals")
    ap.add_argument("--out", default="analysis_chain_out")
    args = ap.parse_args(argv)
    out = Path(args.out)
    survey, cosmo = load_preset("desi-bgs-lsst-y1"), jd.PLANCK18_PAPER
    emu = load_power_emulator()
    power = lambda k: np.asarray(linear_power_z0(cosmo, np.asarray(k), emu))  # noqa: E731
    fits, clipping = [], []
    for seed in range(args.mocks):
        folder = out / f"mock_{seed:03d}"
        folder.mkdir(parents=True, exist_ok=True)
        info_path = folder / "info.json"
        if not info_path.exists():
            cfg = LightconeConfig(footprint=args.footprint, z_min=0.1, z_max=0.3, seed=seed)
            numbers, randoms, kappa, info = lightcone_mock(survey, cosmo, cfg, power)
            for kind, cat in (("numbers", numbers), ("randoms", randoms), ("kappa", kappa)):
                _write(folder / f"{kind}.csv", cat, kappa=kind == "kappa")
            info_path.write_text(json.dumps({"clipping_factor": info["clipping_factor"]}))
        clipping.append(json.loads(info_path.read_text())["clipping_factor"])
        m = folder / "measure"
        cat_args = sum(
            [[f"--{k}", str(folder / f"{k}.csv")] for k in ("numbers", "randoms", "kappa")], []
        )
        _run(
            [
                "measure",
                *cat_args,
                "--z-edges",
                Z_EDGES,
                "--separations",
                SEPARATIONS,
                "--width",
                "20",
                "--noise-errors",
                "--out",
                str(m),
                "--no-progress",
            ]
        )
        _run(
            [
                "fit",
                "--measurement",
                str(m),
                "--doppler-response",
                "magnification",
                "--covariance",
                "noise",
                "--smoothing",
                f"{R_EFF:.6f}",
            ]
        )
        fits.append(json.loads((m / "fit.json").read_text()))
        rows = fits[-1]["fit"]["bins"]
        print(
            f"mock {seed}: "
            + ", ".join(
                f"z {r['z_lo']:.1f}-{r['z_hi']:.1f} A_D = {r['A_D']:.3f} +- {r['A_D_error']:.3f}"
                for r in rows
            ),
            flush=True,
        )
    c = np.mean(clipping, axis=0)
    xi = np.array(
        [
            [
                b["xi"]
                for b in json.loads((Path(f["measurement"]) / "measure.json").read_text())["bins"]
            ]
            for f in fits
        ]
    )
    t = np.array([f["template"]["xi"] for f in fits])
    cov = np.array([f["covariance"]["per_bin"] for f in fits])
    print(f"{args.mocks} mocks of the {args.footprint} footprint, noise covariance; A_D / c")
    print(
        f"{'z bin':>7}  {'c':>6}  {'own covariance':>15}  {'mean covariance':>15}  "
        f"{'unweighted':>15}  {'scatter / reported':>18}"
    )
    for i, row in enumerate(fits[0]["fit"]["bins"]):
        own = np.array([f["fit"]["bins"][i]["A_D"] for f in fits])
        e = np.array([f["fit"]["bins"][i]["A_D_error"] for f in fits])
        psi = np.linalg.inv(cov[:, i].mean(axis=0))
        mean_cov = np.array([gls_amplitude(x, tt, psi)["A_D"] for x, tt in zip(xi[:, i], t[:, i])])
        plain = (xi[:, i] * t[:, i]).sum(axis=1) / (t[:, i] ** 2).sum(axis=1)
        cells = []
        for a in (own, mean_cov, plain):
            err = a.std(ddof=1) / np.sqrt(len(a)) if len(a) > 1 else float("nan")
            cells.append(f"{a.mean() / c[i]:6.3f} +- {err / c[i]:5.3f}")
        scatter = own.std(ddof=1) if len(own) > 1 else float("nan")
        print(
            f"{row['z_lo']:.1f}-{row['z_hi']:.1f}  {c[i]:6.3f}  {cells[0]:>15}  {cells[1]:>15}  "
            f"{cells[2]:>15}  {scatter / e.mean():18.2f}"
        )


if __name__ == "__main__":
    main()
