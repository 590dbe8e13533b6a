"""The DESI BGS x LSST Y1 forecast through the Python API, as in a notebook.

    python examples/forecast_desi_lsst.py [OUTDIR]

Builds the preset survey, runs both kappa noise models, prints the per-bin S/N beside
the paper's, changes one survey number at fixed cosmology (the fast path), and writes
the same figures as ``jaxdipole forecast`` (galaxy model, the default since the
simulation check of ``jaxdipole validate``).
"""

import dataclasses
import pathlib
import sys

import numpy as np

import jaxdipole as jd
from jaxdipole.dipole.pipeline import forecast, forecast_from_integrals
from jaxdipole.dipole.plots import write_forecast_figures
from jaxdipole.dipole.report import PAPER_SNR
from jaxdipole.survey import load_preset


def main(outdir="example_out"):
    cosmo = jd.PLANCK18_PAPER
    survey = load_preset("desi-bgs-lsst-y1", cosmo)
    paper = PAPER_SNR[survey.name]
    for noise in ("cell", "galaxy"):
        _fc = forecast(survey, cosmo, noise=noise)
        result, numbers, integ = _fc.result, _fc.numbers, _fc.integ
        print(
            f"{noise:>6}: S/N per bin",
            [round(float(s), 2) for s in result.snr_bins],
            "paper",
            list(paper),
        )
    # Same cosmology, a survey twice the overlap area: only the numbers change, no retrace.
    bigger = forecast_from_integrals(
        dataclasses.replace(numbers, area_deg2=2 * numbers.area_deg2), integ, noise="galaxy"
    )
    print("galaxy model, 2x area:", [round(float(s), 2) for s in bigger.snr_bins])
    _fc = forecast(survey, cosmo)  # the galaxy model, as jaxdipole forecast
    result, numbers, integ = _fc.result, _fc.numbers, _fc.integ
    pathlib.Path(outdir).mkdir(parents=True, exist_ok=True)
    paths = write_forecast_figures(outdir, np.asarray(integ.d_mpc_h), result, survey.z_edges)
    print("figures:", ", ".join(map(str, paths)))
    return result


if __name__ == "__main__":
    main(*sys.argv[1:2])
