"""Convergence of Xi_2's kept-shell footprint window (jaxdipole/sky/shell_window.py).

    python examples/shell_window_convergence.py      # about 1 min on 2 cores

DES x DECaLS, z 0.1-0.2, separations 20-160 Mpc/h in shells 20 wide, the linear camb-emu
P(k) with the preset's b = b0 / D and f at z = 0.15. Prints the diagonal of the footprint's
factor on the unbounded Xi_2, F = <X(y)> / (<k> <k> X_inf), with harmonics to l = 40 (the
module's) and 64, and for three seeds of the Sobol sequence of kappa objects y, beside the
aligned-pair factor 1 / <k> of the same y. docs/physics.md section 13 quotes its output.
"""

from __future__ import annotations

import numpy as np

from jaxdipole.cosmology import PLANCK18_PAPER
from jaxdipole.power import linear_power_z0, load_power_emulator
from jaxdipole.sky import N_DEC, at_redshift, background_table, footprint_mask
from jaxdipole.sky import shell_window as sw

D_MPC_H = np.arange(20.0, 161.0, 20.0)
WIDTH = 20.0


def factor(lmax: int, seed: int):
    """(F diagonal [n_d], <k> [n_d]) for the set-up of the module docstring."""
    cosmo = PLANCK18_PAPER
    bg = background_table(cosmo, 0.3)
    growth, f = (float(at_redshift(bg, key, 0.15)) for key in ("D", "f"))
    p = np.asarray(linear_power_z0(cosmo, sw.K_GRID, load_power_emulator()))
    kern = sw._kernel(
        lmax,
        sw.K_GRID,
        sw.kaiser_multipoles(p, 1.34 / growth, f),
        sw.shell_bessel(lmax, sw.K_GRID, D_MPC_H, WIDTH),
    )
    r_lo, r_hi = (float(np.interp(z, bg["z"], bg["r"])) for z in (0.1, 0.2))
    mask = footprint_mask("des-decals")
    ys = sw.sample_volume(mask, N_DEC, r_lo, r_hi, sw.N_Y, seed)
    lo, hi = D_MPC_H - WIDTH / 2, D_MPC_H + WIDTH / 2
    d_eff = 0.75 * (hi**4 - lo**4) / (hi**3 - lo**3)
    x_sum, k_sum = sw.kept_shell_sums(
        ys, lambda q: sw.in_volume(q, mask, N_DEC, r_lo, r_hi), d_eff, kern, lmax
    )
    kept = k_sum / len(ys)
    return np.diag(x_sum / len(ys) / np.outer(kept, kept) / sw.unbounded_x(kern)), kept


def main():
    print(f"d (Mpc/h): {' '.join(f'{d:6.0f}' for d in D_MPC_H)}")
    for lmax, seed in ((sw.LMAX, 0), (64, 0), (sw.LMAX, 1), (sw.LMAX, 2)):
        f_diag, kept = factor(lmax, seed)
        print(f"l <= {lmax}, seed {seed}: F " + " ".join(f"{v:6.3f}" for v in f_diag))
        if (lmax, seed) == (sw.LMAX, 0):
            aligned = 1 / kept
    print("aligned-pair 1/<k>, same y: " + " ".join(f"{v:6.3f}" for v in aligned))


if __name__ == "__main__":
    main()
