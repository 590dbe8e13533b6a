"""The jackknife's cost against the measurement without it, same catalogues, same run.

    python benchmarks/bench_jackknife.py [--repeats 3] [--regions 25,100] [--methods grid]

Unclustered number counts (20,000), randoms (60,000) and kappa (20,000) on a 40 x 20 deg
patch at z 0.1-0.2 (jaxdipole.sky.uniform_box, seeded), separations 20-100 Mpc/h in bins
of 20, one redshift bin. Per method (grid with 4 Mpc/h cells; pairs, which at this size
takes minutes per call, only if asked) and number of regions:
the median wall time of ``measure_dipole`` with ``jackknife=N`` over the median without,
both timed in this process, after one untimed call of each (compilation-free: the
measurement is NumPy and scipy). Writes results_jackknife_cpu.json.
"""

import argparse
import json
import platform
from pathlib import Path

import numpy as np
from timing import median_time

from jaxdipole import PLANCK18_PAPER
from jaxdipole.measure import MeasureConfig, measure_dipole
from jaxdipole.sky import uniform_box


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--regions", default="25,100")
    ap.add_argument("--methods", default="grid")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    box = dict(ra_deg=(150.0, 190.0), dec_deg=(0.0, 20.0))
    numbers = uniform_box(rng, 20000, 0.1, 0.2, **box)
    randoms = uniform_box(rng, 60000, 0.1, 0.2, **box)
    kappa = uniform_box(rng, 20000, 0.1, 0.2, **box, kappa_hat=rng.normal(0, 0.3, 20000))
    kw = dict(z_edges=(0.1, 0.2), d_mpc_h=(20.0, 40.0, 60.0, 80.0, 100.0), width_mpc_h=20.0)
    rows = []
    for method in args.methods.split(","):

        def run(n):
            config = MeasureConfig(**kw, method=method, jackknife=n)
            return lambda: measure_dipole(numbers, randoms, kappa, PLANCK18_PAPER, config)

        base = median_time(run(0), args.repeats)
        for n in (int(v) for v in args.regions.split(",")):
            t = median_time(run(n), args.repeats)
            rows.append(
                {
                    "method": method,
                    "regions": n,
                    "base_s": base,
                    "jackknife_s": t,
                    "ratio": t / base,
                }
            )
            print(
                f"{method:5s} N = {n:4d}: {base:7.2f} s without, {t:7.2f} s with, "
                f"ratio {t / base:5.1f}",
                flush=True,
            )
    out = Path(__file__).with_name("results_jackknife_cpu.json")
    out.write_text(
        json.dumps(
            {
                "machine": platform.processor() or platform.machine(),
                "repeats": args.repeats,
                "rows": rows,
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
