"""The footprint covariance against light-cone mocks, term by term (the derivation and the
run: jaxdipole/validation/lightcone_covariance.py; docs/physics.md section 13 quotes it).

    python examples/lightcone_covariance_check.py [--mocks 8] [--footprint des-decals]

Per redshift bin and model (the footprint with its default windows, the aligned-pair
factor on every term, the slab at the footprint's area): the mocks' variance over the
forecast's, for the kappa-noise part, the kappa_v part, their sum and xi itself; then the
S/N per bin with each covariance and with the mocks' own. Each mock goes to
OUT/mock_NNN.npz as it finishes, so a killed run resumes.
"""

import argparse

import jaxdipole as jd


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--footprint", default="des-decals")
    p.add_argument("--mocks", type=int, default=8)
    p.add_argument("--cell", type=float, default=8.0, help="the estimator's grid cell")
    p.add_argument("--smoothing", type=float, default=12.0)
    p.add_argument("--mock-cell", type=float, default=8.0)
    p.add_argument("--k-min", type=float, default=0.0, help="drop the forecast's k below [h/Mpc]")
    p.add_argument("--out", default="lightcone_covariance_out")
    p.add_argument("--unclustered", action="store_true", help="also kappa_v at randoms")
    args = p.parse_args(argv)
    try:
        config = jd.LightconeCovarianceConfig(
            footprint=args.footprint,
            cell_mpc_h=args.cell,
            smoothing_mpc_h=args.smoothing,
            mock_cell_mpc_h=args.mock_cell,
            k_min_h_mpc=args.k_min,
            unclustered=args.unclustered,
        )
        res = jd.lightcone_covariance_check(
            args.mocks, config, args.out, progress=lambda line: print(line, flush=True)
        )
    except jd.JaxdipoleError as err:
        raise SystemExit(str(err)) from None
    print(res["text"])
    return res


if __name__ == "__main__":
    main()
