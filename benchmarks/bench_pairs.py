"""The exact pair count's cost: the cell list (sky/pairs.py) against the k-d tree count it
replaced (tests/oracles/kdtree_pairs.py), and the default measurement (hybrid) against the
grid alone, same catalogues, same run.

    python benchmarks/bench_pairs.py [--repeats 3]

Unclustered objects (jaxdipole.sky.uniform_box, seeded) on a 40 x 20 deg patch at z
0.1-0.2: 60,000 number-count objects (signed weights, as D - alpha R) and 20,000 kappa
objects, the preset's two exact bins (d = 10, 20 Mpc/h, width 4), order 1; then
``measure_dipole`` on 20,000 numbers, 60,000 randoms and 20,000 kappa objects at the
preset's separations up to 100 Mpc/h, hybrid against grid (4 Mpc/h cells). Medians of
``--repeats`` timed calls after one untimed call (the cell list's compilation is cached on
disk by numba). Writes results_pairs_cpu.json.
"""

import argparse
import json
import platform
import sys
from pathlib import Path

import numpy as np
from timing import median_time

from jaxdipole import PLANCK18_PAPER
from jaxdipole.measure import MeasureConfig, measure_dipole
from jaxdipole.sky import uniform_box
from jaxdipole.sky.geometry import distance_table, positions_mpc_h
from jaxdipole.sky.pairs import pair_sums

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from oracles import kdtree_pairs  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    box = dict(ra_deg=(150.0, 190.0), dec_deg=(0.0, 20.0))
    table = distance_table(PLANCK18_PAPER, 0.2)
    x, los = positions_mpc_h(uniform_box(rng, 60000, 0.1, 0.2, **box), table)
    y, _ = positions_mpc_h(uniform_box(rng, 20000, 0.1, 0.2, **box), table)
    w, v = rng.choice([1.0, -1.0 / 3.0], len(x)), rng.normal(0, 0.3, len(y))
    d = (10.0, 20.0)
    rows = {}
    for name, fn in (("cell list", pair_sums), ("k-d tree", kdtree_pairs.pair_sums)):
        rows[name] = median_time(lambda f=fn: f(x, los, w, y, v, d, 4.0, 1), args.repeats)
    numbers = uniform_box(rng, 20000, 0.1, 0.2, **box)
    randoms = uniform_box(rng, 60000, 0.1, 0.2, **box)
    kappa = uniform_box(rng, 20000, 0.1, 0.2, **box, kappa_hat=rng.normal(0, 0.3, 20000))
    kw = dict(z_edges=(0.1, 0.2), d_mpc_h=tuple(np.arange(10.0, 101.0, 10.0)), width_mpc_h=4.0)
    for method in ("grid", "hybrid"):
        config = MeasureConfig(**kw, method=method)
        rows[f"measure {method}"] = median_time(
            lambda c=config: measure_dipole(numbers, randoms, kappa, PLANCK18_PAPER, c),
            args.repeats,
        )
    ratios = {
        "k-d tree / cell list": rows["k-d tree"] / rows["cell list"],
        "hybrid / grid": rows["measure hybrid"] / rows["measure grid"],
    }
    for k, t in rows.items():
        print(f"{k:16s} {t:8.3f} s (median of {args.repeats})")
    for k, r in ratios.items():
        print(f"{k}: {r:.1f}")
    out = Path(__file__).with_name("results_pairs_cpu.json")
    out.write_text(
        json.dumps(
            {
                "machine": platform.processor() or platform.machine(),
                "repeats": args.repeats,
                "median_s": rows,
                "ratios": ratios,
            },
            indent=1,
        )
        + "\n"
    )


if __name__ == "__main__":
    main()
