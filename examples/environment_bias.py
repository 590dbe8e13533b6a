"""The learned estimator's environment bias on the default preset's run, its sensitivity to
the colour- and size-dependent bias, and the cost of projecting it out (docs/physics.md
section 10).

    python examples/environment_bias.py [--workdir DIR] [--red-over-blue 1,1.24,1.5]
                                        [--size-slope -0.2,0.2]

Runs (or resumes, in DIR) `jaxdipole kappa` on 2,000 deg^2 of the built-in mock as
`python -m jaxdipole.data.make_kappa_noise` does (4.5 min the first time), then prints per
bin b_kappa / b for each red/blue bias ratio at fixed luminosity (no size term), for each
size slope beta_R at the default ratio 1.24, and, for the default bias model, the
projected estimator's c, eta_u and sigma_kappa,effective before and after (5-11 min more
on the 2 cores).
"""

import argparse
import tempfile
from pathlib import Path

import numpy as np

from jaxdipole.data.make_kappa_noise import LEARNED_AREA_DEG2, LEARNED_SEED, learned_kappa_noise
from jaxdipole.galaxies import bgs_mock
from jaxdipole.sizes import (
    RED_OVER_BLUE,
    bias_weights,
    environment_bias,
    projected,
)

Z_EDGES = [0.1, 0.2, 0.3, 0.4, 0.5]


def _print(label, value, error, slope, slope_error):
    print(
        f"{label}: b_kappa/b "
        + ", ".join(f"{v:+.4f} +- {e:.4f}" for v, e in zip(value, error))
        + "; slope d(b_kappa/b)/dz "
        + ", ".join(f"{s:+.3f} +- {e:.3f}" for s, e in zip(slope, slope_error))
    )


def main(workdir=None, ratios=(1.0, RED_OVER_BLUE, 1.5), size_slopes=(-0.2, 0.2)):
    workdir = Path(workdir or tempfile.mkdtemp(prefix="environment_bias_"))
    learned_kappa_noise(workdir=workdir)
    cat = bgs_mock(seed=LEARNED_SEED, area_deg2=LEARNED_AREA_DEG2)
    d = np.loadtxt(workdir / "kappa.csv", delimiter=",", skiprows=1)
    sel = d[:, 1] == 1
    base, kappa_hat = cat.take(sel), d[sel, 0]
    out = {}
    for ratio in ratios:
        value, error, slope, slope_error = environment_bias(
            kappa_hat, bias_weights(base, ratio), base.z, Z_EDGES
        )
        out[ratio] = value
        _print(f"red/blue bias {ratio:g}", value, error, slope, slope_error)
    for beta in size_slopes:
        value, error, slope, slope_error = environment_bias(
            kappa_hat, bias_weights(base, size_slope=beta), base.z, Z_EDGES
        )
        out[("size", beta)] = value
        _print(
            f"size slope {beta:+g} (red/blue {RED_OVER_BLUE:g})", value, error, slope, slope_error
        )
    p = projected(kappa_hat, base, Z_EDGES)
    for key in ("c", "eta_u", "scatter_before", "sigma_effective_after"):
        print(f"projected (default bias model): {key} " + ", ".join(f"{x:.3f}" for x in p[key]))
    return out, p


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--workdir", default=None)
    ap.add_argument("--red-over-blue", default=f"1,{RED_OVER_BLUE:g},1.5")
    ap.add_argument("--size-slope", default="-0.2,0.2")
    a = ap.parse_args()
    main(
        a.workdir,
        tuple(float(x) for x in a.red_over_blue.split(",")),
        tuple(float(x) for x in a.size_slope.split(",")),
    )
