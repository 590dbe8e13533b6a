"""COFFE's Doppler-convergence dipole, for tests/dipole/test_coffe.py (the peer-code oracle).

    python coffe_dipole.py IN.json OUT.json      (in a venv with coffe==3.0.1; no jax needed)

COFFE 3.0.1 (Jelic-Cizmek et al., arXiv:1806.11090; `pip install coffe`) needs numpy < 2,
which this package's JAX does not allow, so the test runs this script in a separate venv.

COFFE gives the number-count correlation <Delta_1(z1) Delta_2(z2)> of two tracers, with the
pair at mean distance rbar, r_1,2 = rbar -+ d mu / 2 and multipoles in that mu. Its Doppler
term of tracer i is G_i V.n, G = calH'/calH^2 + (2 - 5 s)/(r calH) + 5 s - f_evo, so two
runs that differ only in tracer 2's magnification bias s_2 = 0.6 and 0.4 differ by
<Delta_1 (G(0.6) - G(0.4)) V.n> = <Delta_1 (1 - 1/(r calH)) V.n>: the Doppler convergence of
the kappa galaxy, everything else about tracer 2 cancelling. Tracer 1 is density + RSD only:
its G vanishes for s_1 = 0.4, f_evo = 2 + calH'/calH^2 (taken from COFFE's own background).
Lensing and the potential terms are off.

Three traps of COFFE 3.0.1 are handled here (the first two are probed, so that a later COFFE
that changes them fails the test loudly):
- its `omega_baryon` setter holds Omega_m fixed (it moves CDM), so Omega_b is set before
  Omega_m, and Omega_m, Omega_b are read back;
- setting `has_d1` (or any contribution flag) frees a user P(k) table and COFFE silently
  reverts to CLASS, so the table is set last and read back at z = 0;
- G_i is computed once, when the background is first built, from the bias splines set by
  then; a later set_evolution_bias or set_magnification_bias does not rebuild it, so every
  spline is set before anything evaluates the background (calH'/calH^2 for f_evo comes from
  a throwaway instance). Getting this wrong leaves G_1 != 0 and adds a velocity-velocity
  term that looks like a 1-4% wide-angle error at d = 300 Mpc/h.
COFFE's units are Mpc and 1/Mpc (no h); the input and output here are in Mpc/h.
"""

from __future__ import annotations

import json
import sys

import numpy as np


def cosmology(inp: dict):
    """A COFFE instance with the input's cosmology only (densities in the order that gives
    the cosmology meant: see the module docstring), read back."""
    import coffe

    c = inp["cosmology"]
    cc = coffe.Coffe()
    cc.h = c["h"]
    cc.omega_gamma = c["Omega_r"]
    cc.omega_baryon = c["Omega_b"]
    cc.omega_m = c["Omega_c"] + c["Omega_b"]
    cc.n_s = c["n_s"]
    cc.sigma8 = c["sigma8"]
    cc.T_cmb = c["T_cmb_K"]
    # COFFE hands CLASS one zero-mass ncdm species (N_ncdm 1, m_ncdm 0, worth N_eff 1.0132 at
    # CLASS's default T_ncdm) besides N_ur, so N_ur is the rest of N_eff; omega_gamma is
    # COFFE's own background's whole relativistic density (photons and neutrinos)
    if cc.m_ncdm != 0:
        raise RuntimeError(f"COFFE trap: m_ncdm = {cc.m_ncdm}, expected 0 (massless)")
    cc.N_ur = c["N_eff"] - 1.0132 * cc.N_ncdm
    for name, want in (("omega_m", c["Omega_c"] + c["Omega_b"]), ("omega_baryon", c["Omega_b"])):
        got = getattr(cc, name)
        if abs(got - want) > 1e-10:
            raise RuntimeError(f"COFFE trap: {name} reads {got}, set {want}")
    return cc


def setup(inp: dict, s2: float):
    # calH'/calH^2 from a throwaway instance: COFFE computes G_i when its background is first
    # built, from the bias splines set by then, and later set_*_bias calls do not rebuild it
    # (a third trap), so every spline must be set before anything touches the background
    z = np.linspace(0.0, 1.5, 301)
    probe = cosmology(inp)
    ratio = np.array(
        [
            probe.hubble_rate_conformal_derivative(zz) / probe.hubble_rate_conformal(zz) ** 2
            for zz in z
        ]
    )
    cc = cosmology(inp)
    cc.has_density = True
    cc.has_rsd = True
    cc.has_d1 = True
    cc.has_lensing = False
    cc.has_flatsky_local = bool(inp["flat"])
    cc.set_galaxy_bias1(z, np.full_like(z, inp["bias"]))
    cc.set_galaxy_bias2(z, np.full_like(z, inp["bias"]))
    cc.set_magnification_bias1(z, np.full_like(z, 0.4))
    cc.set_magnification_bias2(z, np.full_like(z, s2))
    cc.set_evolution_bias1(z, 2.0 + ratio)  # G_1 = 0: tracer 1 is density + RSD
    cc.set_evolution_bias2(z, 2.0 + ratio)
    cc.z_mean = inp["z_mean"]
    cc.deltaz = [0.1] * len(inp["z_mean"])
    h = inp["cosmology"]["h"]
    cc.sep = [s / h for s in inp["sep_mpc_h"]]
    cc.l = [1, 3]
    if inp.get("k_h_mpc") is not None:
        k = np.asarray(inp["k_h_mpc"]) * h
        p = np.asarray(inp["p_mpc3_h3"]) / h**3
        cc.set_power_spectrum_linear(k, p)  # last: the flags above would free it
        i = len(k) // 2
        got = cc.power_spectrum(k[i], 0.0)
        if abs(got / p[i] - 1) > 1e-6:
            raise RuntimeError(f"COFFE trap: P(k) reads {got} at k = {k[i]}/Mpc, set {p[i]}")
    return cc


def probe_traps() -> dict:
    """Whether COFFE 3.0.1's two traps still behave as this script assumes: the test fails
    if they change, so that the ordering above is revisited rather than silently wrong."""
    import coffe

    cc = coffe.Coffe()
    cc.omega_m = 0.31
    cc.omega_baryon = 0.06
    baryon_holds_m = abs(cc.omega_m - 0.31) < 1e-12
    k = np.geomspace(1e-4, 10.0, 200)
    p = 1e4 * (k / 0.02) / (1 + (k / 0.02) ** 3)
    cc.set_power_spectrum_linear(k, p)
    cc.has_d1 = not cc.has_d1
    cc.z_mean = [0.3]
    cc.deltaz = [0.1]
    cc.sep = [50.0]
    cc.l = [1]
    cc.has_density = True
    table_freed = abs(cc.power_spectrum(k[100], 0.0) / p[100] - 1) > 1e-3
    return {
        "omega_baryon_holds_omega_m": bool(baryon_holds_m),
        "flags_free_the_table": bool(table_freed),
    }


def run(inp: dict) -> dict:
    """l = 1 and l = 3 of C(s_2 = 0.6) - C(s_2 = 0.4), [n_z][n_sep], and COFFE's f(z)."""
    h = inp["cosmology"]["h"]
    z_mean = np.asarray(inp["z_mean"])
    sep = np.asarray(inp["sep_mpc_h"]) / h
    table = {1: np.zeros((len(z_mean), len(sep))), 3: np.zeros((len(z_mean), len(sep)))}
    for s2, sign in ((0.6, 1.0), (0.4, -1.0)):
        cc = setup(inp, s2)
        for m in cc.compute_multipoles_bulk():
            iz = int(np.argmin(np.abs(z_mean - m.z)))
            isep = int(np.argmin(np.abs(sep - m.r)))
            table[m.l][iz, isep] += sign * m.value
    return {
        "l1": table[1].tolist(),
        "l3": table[3].tolist(),
        "growth_rate": [float(cc.growth_rate(z)) for z in z_mean],
        "traps": probe_traps(),
    }


if __name__ == "__main__":
    with open(sys.argv[1]) as fh:
        inp = json.load(fh)
    result = run(inp)
    with open(sys.argv[2], "w") as fh:
        json.dump(result, fh)
