"""The cosmic-variance part of the footprint covariance, on the light cone's own lattice,
one assumption of the forecast at a time (the five versions and the run:
jaxdipole/validation/lightcone_cosmic_variance.py; docs/physics.md section 13 quotes it).

    python examples/lightcone_cosmic_variance.py [--realisations 64] [--footprint des-decals]

Per redshift bin: each version's variance over the forecast's Xi_1 + Xi_4 (with the
footprint, its aligned-pair Xi_1, the slab, the slab with the bin's evolution, the
unbounded term at the cube's volume), and the versions' ratios. Each realisation goes to
OUT/real_NNN.npz as it finishes, so a killed run resumes.
"""

import argparse

import jaxdipole as jd


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--footprint", default="des-decals")
    p.add_argument("--realisations", type=int, default=16)
    p.add_argument("--cell", type=float, default=8.0, help="the light cone's lattice (Mpc/h)")
    p.add_argument("--smoothing", type=float, default=12.0, help="Delta's Gaussian R (Mpc/h)")
    p.add_argument("--out", default="lightcone_cosmic_variance_out")
    args = p.parse_args(argv)
    try:
        config = jd.LightconeCosmicVarianceConfig(
            footprint=args.footprint, cell_mpc_h=args.cell, smoothing_mpc_h=args.smoothing
        )
        res = jd.lightcone_cosmic_variance_check(
            args.realisations, config, args.out, progress=lambda line: print(line, flush=True)
        )
    except jd.JaxdipoleError as err:
        raise SystemExit(str(err)) from None
    print(res["text"])
    return res


if __name__ == "__main__":
    main()
