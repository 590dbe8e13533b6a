"""S/N and sigma(f)/f of the default preset against the smallest separation used, for
linear and nonlinear spectra: the "Nonlinear scales, scale cuts and thick bins" tables of docs/results.md.

    python examples/scale_cuts.py [--d-min 10,20,30,40] [--out scale_cuts.json]

For each spectra set-up and each cut d_min (applied to the dipole and to the clustering
multipoles alike) it runs the forecast and the Fisher forecast (f_i and b_i free, a 10%
prior on b for the dipole alone) and prints S/N per bin, sigma(f)/f per bin for the
dipole, the clustering multipoles and both, and what the dipole adds to the clustering
(1 - sigma_both / sigma_clustering). Contiguous separation shells (the default).
"""

from __future__ import annotations

import argparse
import json

import numpy as np

import jaxdipole as jd
from jaxdipole.survey import cut_separations

# (label, Nonlinear fields: the spectra and the fingers of god). sigma_v = 3 Mpc/h: a one-dimensional galaxy velocity
# dispersion of ~250 km/s at z ~ 0.15, u = v (1 + z) / (100 E(z)) Mpc/h; an assumption
# made to show the size of the damping, not a measured BGS number.
SETUPS = (
    ("linear", {}),
    ("bel2019", {"spectra": "bel2019"}),
    ("jennings2012", {"spectra": "jennings2012"}),
    ("bel2019 + FoG 3", {"spectra": "bel2019", "fog_sigma_v_mpc_h": 3.0}),
)


def run(d_mins, setups=SETUPS, preset="desi-bgs-lsst-y1"):
    survey = jd.load_preset(preset)
    rows = []
    for label, fields in setups:
        prep_all = jd.prepare(survey, options=jd.ForecastOptions(nonlinear=jd.Nonlinear(**fields)))
        for d_min in d_mins:
            cut = cut_separations(survey, d_min)
            snr = jd.run_prepared(prep_all.with_survey(cut)).snr_bins
            res = jd.run_fisher(
                prep_all,
                growths=("f",),
                d_min_dipole_mpc_h=d_min,
                d_min_clustering_mpc_h=d_min,
            )
            f = np.asarray(res["sets"]["f_dipole"]["fiducial"][: survey.n_bins])

            def sig(probe, f=f, res=res):
                return np.asarray(res["sets"][f"f_{probe}"]["marginal"][: survey.n_bins]) / f

            rows.append(
                {
                    "spectra": label,
                    "options": prep_all.options.as_dict(),
                    "d_min_mpc_h": d_min,
                    "snr_bins": snr.tolist(),
                    "snr_combined": float(np.sqrt(np.sum(snr**2))),
                    "sigma_f_over_f": {
                        p: sig(p).tolist() for p in ("dipole", "clustering", "both")
                    },
                }
            )
            print(_line(rows[-1]), flush=True)
    return rows


def _line(r):
    s = r["sigma_f_over_f"]
    gain = 1 - np.asarray(s["both"]) / np.asarray(s["clustering"])
    fmt = lambda xs, p=3: ", ".join(f"{x:.{p}f}" for x in xs)  # noqa: E731
    return (
        f"| {r['spectra']} | {r['d_min_mpc_h']:g} | {fmt(r['snr_bins'], 2)} ({r['snr_combined']:.2f}) "
        f"| {fmt(s['dipole'])} | {fmt(s['clustering'])} | {fmt(s['both'])} | {fmt(100 * gain, 1)} |"
    )


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--d-min", default="10,20,30,40")
    p.add_argument("--out", default="scale_cuts.json")
    a = p.parse_args(argv)
    print(
        "| spectra | d_min | S/N per bin (combined) | sigma(f)/f dipole + b prior | clustering "
        "| both | dipole's gain over clustering [%] |"
    )
    print("|---|---|---|---|---|---|---|")
    rows = run([float(x) for x in a.d_min.split(",")])
    with open(a.out, "w") as fh:
        json.dump(rows, fh, indent=1)
    return rows


if __name__ == "__main__":
    main()
