"""The jackknife variance against the mock-to-mock variance on clustered light-cone mocks
(docs/analysis.md).

    python examples/jackknife_lightcone.py [--mocks 8] [--regions 25]

Light-cone mocks of the DES x DECaLS footprint at z 0.1-0.2 (validation/lightcone.py:
Gaussian fields, the number counts' Delta with RSD, kappa_hat = kappa_v + sigma_kappa noise,
the cosmic variance included), each measured with the default grid and the jackknife
(``measure_dipole``, Mohammad-Percival weight) at d = 20, 40, 60 Mpc/h. Printed per d: the
variance of xi over the mocks, the mean jackknife variance, their ratio, and the ratio's
rough error from the mocks' number (a variance from n mocks is uncertain by sqrt(2 / (n -
1))). Each mock's numbers go to --out as it finishes, so a killed run resumes.
"""

import argparse
import json
from pathlib import Path

import numpy as np

import jaxdipole as jd
from jaxdipole.measure import MeasureConfig, measure_dipole
from jaxdipole.power import linear_power_z0, load_power_emulator
from jaxdipole.sky import jackknife_covariance
from jaxdipole.survey import load_preset
from jaxdipole.validation import LightconeConfig, lightcone_mock

D = (20.0, 40.0, 60.0)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--mocks", type=int, default=8)
    ap.add_argument("--regions", type=int, default=25)
    ap.add_argument("--out", default="jackknife_lightcone_out")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    survey, cosmo = load_preset("desi-bgs-lsst-y1"), jd.PLANCK18_PAPER
    emu = load_power_emulator()
    power = lambda k: np.asarray(linear_power_z0(cosmo, np.asarray(k), emu))  # noqa: E731
    config = MeasureConfig(z_edges=(0.1, 0.2), d_mpc_h=D, width_mpc_h=20.0, jackknife=args.regions)
    xis, jk_vars = [], []
    for seed in range(args.mocks):
        path = out / f"mock_{seed:03d}.json"
        if not path.exists():
            cfg = LightconeConfig(footprint="des-decals", z_min=0.1, z_max=0.2, seed=seed)
            numbers, randoms, kappa, _ = lightcone_mock(survey, cosmo, cfg, power)
            res = measure_dipole(numbers, randoms, kappa, cosmo, config)[0]
            var = np.diag(jackknife_covariance(res["xi_jackknife"]))
            tmp = path.with_suffix(".tmp")
            tmp.write_text(json.dumps({"xi": res["xi"].tolist(), "jackknife_var": var.tolist()}))
            tmp.replace(path)
        got = json.loads(path.read_text())
        xis.append(got["xi"])
        jk_vars.append(got["jackknife_var"])
        print(
            f"mock {seed}: xi x 1e4 = {np.round(np.asarray(got['xi']) * 1e4, 3).tolist()}",
            flush=True,
        )
    xis, jk_vars = np.asarray(xis), np.asarray(jk_vars)
    mock_var = xis.var(axis=0, ddof=1)
    rough = np.sqrt(2.0 / (len(xis) - 1))
    print(f"{args.mocks} mocks, {args.regions} regions, z 0.1-0.2; variances x 1e8")
    print(f"{'d':>5}  {'mocks':>8}  {'jackknife':>9}  {'ratio':>13}")
    for j, d in enumerate(D):
        ratio = jk_vars[:, j].mean() / mock_var[j]
        print(
            f"{d:5.0f}  {mock_var[j] * 1e8:8.3f}  {jk_vars[:, j].mean() * 1e8:9.3f}  "
            f"{ratio:5.2f} +- {ratio * rough:4.2f}"
        )


if __name__ == "__main__":
    main()
