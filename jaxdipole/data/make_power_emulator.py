"""Fit the CAMB correction to Eisenstein-Hu that ``power="camb-emu"`` applies (power.py).

    python -m jaxdipole.data.make_power_emulator [--train 128] [--check 24]   (needs camb, scipy)

The correction is ln R(k; theta) = ln [P_CAMB(k) / P_EH(k)] at z = 0, both normalised to the
same sigma_8 (so R does not depend on sigma_8), fitted at every k node by a quadratic
polynomial in u = (theta - theta_0) / half_width over theta = (Omega_c, Omega_b, h, n_s).
The training cosmologies are a scrambled Sobol sequence (seed 0) in the box of
``HALF_WIDTH`` about the package's fiducial (PLANCK18_PAPER) plus the fiducial itself; the
check cosmologies are a second Sobol sequence (seed 1) in the same box and in the box of half
its width (+-5 sigma of Planck 2018), never used in the fit. CAMB: massless neutrinos with
N_eff and T_cmb of the fiducial (power.camb_params), linear, k_per_logint 30, default
accuracy otherwise. Writes data/power_emulator.json with the fit, the settings and the check's
maximum errors over k = 1e-3 - 1 h/Mpc, which tests/test_power_emulator.py holds.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np

# Planck 2018 TT,TE,EE+lowE+lensing (Planck 2018 VI, Table 2): sigma(Omega_m) = 0.0073,
# sigma(h) = 0.0054, sigma(n_s) = 0.0042; sigma(Omega_b) = 0.00085 from
# Omega_b h^2 = 0.02237 +- 0.00015 and h. The box is +-10 sigma in each parameter
# independently, which holds every Fisher step and optimiser move this package makes.
PLANCK18_SIGMA = {"Omega_c": 0.0073, "Omega_b": 0.00085, "h": 0.0054, "n_s": 0.0042}
N_SIGMA_BOX = 10.0
PARAMS = ("Omega_c", "Omega_b", "h", "n_s")
K_MIN_H_MPC, K_MAX_H_MPC = 1e-4, 60.0


def k_nodes() -> np.ndarray:
    """ln-spaced below 0.04 and above 1.2 h/Mpc, spaced 0.004 h/Mpc between, where the
    residual BAO wiggles of R (period 2 pi / r_s ~ 0.043 h/Mpc) need ten nodes a period."""
    low = np.exp(np.linspace(np.log(K_MIN_H_MPC), np.log(0.04), 90, endpoint=False))
    mid = np.arange(0.04, 1.2, 0.004)
    high = np.exp(np.linspace(np.log(1.2), np.log(K_MAX_H_MPC), 60))
    return np.concatenate([low, mid, high])


def camb_power(cosmo, k_h_mpc, k_max_h_mpc: float = K_MAX_H_MPC):
    """CAMB's linear z = 0 P(k) at ``k_h_mpc`` (<= k_max_h_mpc), normalised to cosmo.sigma8."""
    import camb

    from jaxdipole.power import camb_params

    pars = camb_params(cosmo, k_max_h_mpc)
    pars.set_matter_power(redshifts=[0.0], kmax=k_max_h_mpc * float(cosmo.h) * 1.2, k_per_logint=30)
    res = camb.get_results(pars)
    interp = res.get_matter_power_interpolator(
        nonlinear=False, hubble_units=True, k_hunit=True, extrap_kmax=k_max_h_mpc * 2
    )
    p = interp.P(0.0, k_h_mpc)
    return p * (float(cosmo.sigma8) / res.get_sigma8_0()) ** 2


def design(n: int, seed: int, scale: float) -> np.ndarray:
    from scipy.stats import qmc

    return scale * (2.0 * qmc.Sobol(len(PARAMS), scramble=True, seed=seed).random(n) - 1.0)


def main(argv=None) -> None:
    import jax

    jax.config.update("jax_enable_x64", True)
    from importlib.metadata import version

    from jaxdipole.cosmology import PLANCK18_PAPER, linear_power_eh
    from jaxdipole.power import basis_terms

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--train", type=int, default=128, help="Sobol training cosmologies")
    ap.add_argument("--check", type=int, default=24, help="check cosmologies per box")
    ap.add_argument("--out", default=str(Path(__file__).with_name("power_emulator.json")))
    args = ap.parse_args(argv)
    import camb

    fid = PLANCK18_PAPER
    half = np.array([N_SIGMA_BOX * PLANCK18_SIGMA[p] for p in PARAMS])
    centre = np.array([float(getattr(fid, p)) for p in PARAMS])
    k = k_nodes()

    def ln_ratio(u):
        cosmo = dataclasses.replace(fid, **dict(zip(PARAMS, centre + half * u)))
        p_eh = np.asarray(linear_power_eh(cosmo, k, 0.0, with_growth=False))
        return np.log(camb_power(cosmo, k) / p_eh)

    t0 = time.time()
    u_train = np.vstack([np.zeros(len(PARAMS)), design(args.train, 0, 1.0)])
    y = np.array([ln_ratio(u) for u in u_train])
    basis = np.asarray(basis_terms(u_train))
    coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
    print(f"fitted {len(u_train)} CAMB runs in {time.time() - t0:.0f} s")

    band = (k >= 1e-3) & (k <= 1.0)
    checks = {}
    for label, scale in (("box", 1.0), ("half_box_5_sigma", 0.5)):
        u_chk = design(args.check, 1, scale)
        errs = []
        for u in u_chk:
            model = np.asarray(basis_terms(u[None, :]))[0] @ coef
            errs.append(np.max(np.abs(np.expm1(model - ln_ratio(u))[band])))
        checks[label] = {"n": len(u_chk), "max_rel_error_k_1e-3_1": float(np.max(errs))}
        print(f"check {label}: max |P_emu / P_CAMB - 1| (k 1e-3-1 h/Mpc) = {np.max(errs):.2e}")
    fit_rms = float(np.sqrt(np.mean((basis @ coef - y)[:, band] ** 2)))
    out = {
        "what": "ln(P_CAMB / P_EH) at z = 0, quadratic in u = (theta - centre) / half_width",
        "made_by": "python -m jaxdipole.data.make_power_emulator "
        f"--train {args.train} --check {args.check}",
        "jaxdipole_version": version("jaxdipole"),
        "camb_version": camb.__version__,
        "camb_settings": "massless neutrinos, linear, k_per_logint 30, default accuracy",
        "params": list(PARAMS),
        "centre": centre.tolist(),
        "half_width": half.tolist(),
        "planck18_sigma": [PLANCK18_SIGMA[p] for p in PARAMS],
        "N_eff": fid.N_eff,
        "T_cmb_K": fid.T_cmb_K,
        "ln_k_h_mpc": np.log(k).tolist(),
        "coefficients": [[float(f"{c:.9e}") for c in row] for row in coef.T],
        "fit_rms_ln_ratio": fit_rms,
        "checks": checks,
    }
    Path(args.out).write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
