"""Light-cone mocks of a footprint measured with ``jaxdipole measure``'s estimator, against
the footprint's expected signal (docs/validation.md, "Light-cone mocks with a footprint";
the run: jaxdipole/validation/lightcone_signal.py).

    python examples/lightcone_check.py [--footprint des-decals] [--mocks 16] [--out DIR]

Each mock goes to DIR/mock_NNN.npz as it finishes, so a killed run resumes; prints, per
redshift bin and separation, the mocks' mean with its error, the expectation and the pull,
chi^2, and per bin the mocks' amplitude relative to the expectation.
"""

import argparse

import jaxdipole as jd


def floats(text):
    return tuple(float(v) for v in text.split(","))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--footprint", default="des-decals")
    ap.add_argument("--mocks", type=int, default=16)
    ap.add_argument("--z-edges", type=floats, default="0.1,0.2,0.3")
    ap.add_argument("--d", type=floats, default="20,40,60,80,100,120,140,160", help="Mpc/h")
    ap.add_argument("--width", type=float, default=20.0)
    ap.add_argument("--mock-cell", type=float, default=8.0)
    ap.add_argument("--smoothing", type=float, default=12.0)
    ap.add_argument("--cell", type=float, default=4.0, help="the estimator's grid cell")
    ap.add_argument("--out", default="lightcone_check_out")
    args = ap.parse_args(argv)
    try:
        config = jd.LightconeSignalConfig(
            footprint=args.footprint,
            z_edges=args.z_edges,
            d_mpc_h=args.d,
            width_mpc_h=args.width,
            mock_cell_mpc_h=args.mock_cell,
            smoothing_mpc_h=args.smoothing,
            cell_mpc_h=args.cell,
        )
        summary = jd.lightcone_signal_check(
            args.mocks, config, args.out, progress=lambda line: print(line, flush=True)
        )
    except jd.JaxdipoleError as err:
        raise SystemExit(str(err)) from None
    print(summary["text"])
    return summary


if __name__ == "__main__":
    main()
