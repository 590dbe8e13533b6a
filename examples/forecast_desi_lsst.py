"""The DESI BGS x LSST Y1 forecast through the Python API, as in a notebook.

    python examples/forecast_desi_lsst.py [OUTDIR]

Builds the paper's set-up (preset ``ye2025``: its sigma_kappa with eta = 1), runs both
kappa noise models and prints the per-bin S/N beside the paper's; then the default preset
(the likelihood kappa estimator's effective noise), and changes one survey number at fixed cosmology (the fast path: the prepared
integrals are reused, nothing retraces), and writes the same figures as
``jaxdipole forecast`` (galaxy model, the default since the simulation check of
``jaxdipole validate``).
"""

import dataclasses
import pathlib
import sys

import numpy as np

import jaxdipole as jd
from jaxdipole.dipole import PAPER_SNR, write_forecast_figures


def main(outdir="example_out"):
    published = jd.load_preset("ye2025")
    paper = PAPER_SNR[published.name]
    for noise in ("cell", "galaxy"):
        res = jd.forecast(published, noise=noise)
        print(
            f"{noise:>6}: S/N per bin",
            [round(float(s), 2) for s in res.snr_bins],
            "paper",
            list(paper),
        )
    survey = jd.load_preset("desi-bgs-lsst-y1")
    prep = jd.prepare(survey)  # the galaxy model, as jaxdipole forecast
    res = jd.run_prepared(prep)
    print(res)
    # Same cosmology, a survey twice the overlap area: only the numbers change.
    numbers = dataclasses.replace(prep.numbers, area_deg2=2 * prep.numbers.area_deg2)
    bigger = jd.forecast_from_integrals(numbers, prep.integ, noise=prep.options.noise)
    print("galaxy model, 2x area:", [round(float(s), 2) for s in bigger.snr_bins])
    pathlib.Path(outdir).mkdir(parents=True, exist_ok=True)
    paths = write_forecast_figures(outdir, np.asarray(prep.d_mpc_h), res.result, survey.z_edges)
    print("figures:", ", ".join(map(str, paths)))
    return res.result


if __name__ == "__main__":
    main(*sys.argv[1:2])
