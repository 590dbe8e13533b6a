"""The peer code as the oracle: COFFE 3.0.1's Doppler-convergence dipole (tests/oracles/
coffe_dipole.py says how it is isolated) against this package's, at z = 0.15 and 0.35 and
d = 10-300 Mpc/h: flat sky with the same P(k) table, full sky (in COFFE's coordinates, by
wide_angle.pair_correlation) with the same table, and end to end (the default camb-emu P(k),
full sky) against COFFE with its own CLASS.

COFFE needs numpy < 2, so it runs in a venv of its own, made once at $JAXDIPOLE_COFFE_VENV
(default: jaxdipole-coffe-venv in the temp directory) with `pip install coffe==3.0.1`.

`python tests/dipole/test_coffe.py` prints the accuracy table of docs/results.md and docs/validation.md
(the same comparisons, and EH and a CAMB table against COFFE's CLASS).
"""

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

if __name__ == "__main__":  # run as a script: the tests' own modules
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from tolerances import COFFE_END_TO_END, COFFE_FLAT, COFFE_FULL, COFFE_OCTUPOLE  # noqa: E402

import jaxdipole as jd  # noqa: E402
from jaxdipole.dipole import wide_angle as wa  # noqa: E402
from jaxdipole.dipole.signal import xi_dipole  # noqa: E402

pytestmark = pytest.mark.slow

ORACLE = Path(__file__).resolve().parents[1] / "oracles" / "coffe_dipole.py"
Z_BINS = (0, 2)  # the preset's bins centred at z = 0.15 and 0.35
SEPARATIONS = (10.0, 20.0, 50.0, 100.0, 150.0, 200.0, 250.0, 300.0)
BIAS = 1.5


def coffe_venv_python() -> Path | None:
    """The COFFE venv's python, made on first use; None where pip cannot install it."""
    venv = Path(
        os.environ.get("JAXDIPOLE_COFFE_VENV", Path(tempfile.gettempdir()) / "jaxdipole-coffe-venv")
    )
    py = venv / "bin" / "python"
    if not (py.exists() and subprocess.run([py, "-c", "import coffe"]).returncode == 0):
        subprocess.run([sys.executable, "-m", "venv", "--clear", str(venv)], check=True)
        if subprocess.run([py, "-m", "pip", "install", "-q", "coffe==3.0.1"]).returncode != 0:
            return None
    return py


@pytest.fixture(scope="module")
def coffe_python():
    py = coffe_venv_python()
    if py is None:
        pytest.skip("coffe==3.0.1 could not be installed in a separate venv (no index?)")
    return py


def run_coffe(py, cosmo, flat: bool, table=None):
    z = [0.15, 0.35]
    inp = {
        "cosmology": {
            "Omega_c": cosmo.Omega_c,
            "Omega_b": cosmo.Omega_b,
            "h": cosmo.h,
            "n_s": cosmo.n_s,
            "sigma8": cosmo.sigma8,
            "T_cmb_K": cosmo.T_cmb_K,
            "N_eff": cosmo.N_eff,
            "Omega_r": float(cosmo.Omega_r),
        },
        "k_h_mpc": None if table is None else np.exp(np.asarray(table.ln_k)).tolist(),
        "p_mpc3_h3": None if table is None else np.exp(np.asarray(table.ln_p)).tolist(),
        "z_mean": z,
        "sep_mpc_h": list(SEPARATIONS),
        "bias": BIAS,
        "flat": flat,
    }
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "in.json").write_text(json.dumps(inp))
        subprocess.run([py, ORACLE, Path(tmp) / "in.json", Path(tmp) / "out.json"], check=True)
        return json.loads((Path(tmp) / "out.json").read_text())


@pytest.fixture(scope="module")
def table(cosmo):
    pytest.importorskip("camb")
    return jd.camb_power_table(cosmo, 1e-5, 50.0, 1200)


def prepared(cosmo, power_table=None, power="eh"):
    """The preset's bins with bias BIAS and the cosmology's f, j1 at the bin centre
    (shells 'paper'), no window, flat sky: the quantities COFFE computes."""
    sv = jd.load_preset("desi-bgs-lsst-y1", cosmo)
    z_mid = 0.5 * (np.asarray(sv.z_edges[1:]) + np.asarray(sv.z_edges[:-1]))
    sv = sv.replace(separations_mpc_h=SEPARATIONS, b=(BIAS,) * 4)  # f: the cosmology's
    opts = jd.ForecastOptions(shells="paper", depth="infinite", sky="flat", power=power)
    return jd.prepare(sv, cosmo, opts, power_table=power_table), z_mid


def full_sky_multipoles(cosmo, prep, z_mid):
    """l = 1, 3 in COFFE's coordinates (wide_angle.mean_distance_multipoles), with the J_l
    of the prepared integrals."""
    integ = prep.integ
    out = [
        wa.mean_distance_multipoles(
            cosmo, BIAS, z_mid[i], SEPARATIONS, integ.i_nu[i, 0], integ.i_oct[i, 1] / 0.4
        )
        for i in Z_BINS
    ]
    return {ell: np.array([np.asarray(o[k]) for o in out]) for k, ell in enumerate((1, 3))}


def test_traps_are_as_recorded(coffe_python, cosmo, table):
    """COFFE 3.0.1's omega_baryon setter holds Omega_m, and its flags free a P(k) table: if
    a later COFFE changes either, the oracle's setting order must be revisited."""
    got = run_coffe(coffe_python, cosmo, flat=True, table=table)["traps"]
    assert got == {"omega_baryon_holds_omega_m": True, "flags_free_the_table": True}


def test_flat_sky_same_table(coffe_python, cosmo, table):
    prep, _ = prepared(cosmo, table, power="table")
    ours = np.asarray(xi_dipole(prep.numbers, prep.integ))[list(Z_BINS)]
    theirs = np.asarray(run_coffe(coffe_python, cosmo, flat=True, table=table)["l1"])
    np.testing.assert_allclose(ours, theirs, rtol=COFFE_FLAT)


def test_full_sky_same_table(coffe_python, cosmo, table):
    prep, z_mid = prepared(cosmo, table, power="table")
    ours = full_sky_multipoles(cosmo, prep, z_mid)
    theirs = run_coffe(coffe_python, cosmo, flat=False, table=table)
    np.testing.assert_allclose(ours[1], np.asarray(theirs["l1"]), rtol=COFFE_FULL)
    l3 = np.asarray(theirs["l3"])
    assert np.all(np.abs(ours[3] - l3) < COFFE_OCTUPOLE * np.abs(np.asarray(theirs["l1"])))


def test_end_to_end_default_power_against_coffe_with_class(coffe_python, cosmo):
    emu = jd.load_power_emulator()
    prep, z_mid = prepared(cosmo, emu, power="camb-emu")
    ours = full_sky_multipoles(cosmo, prep, z_mid)
    theirs = np.asarray(run_coffe(coffe_python, cosmo, flat=False)["l1"])
    np.testing.assert_allclose(ours[1], theirs, rtol=COFFE_END_TO_END)


def accuracy_table() -> None:
    """max |ours / COFFE - 1| over d = 10-300 Mpc/h, per redshift, for each comparison."""
    cosmo = jd.PLANCK18_PAPER
    py = coffe_venv_python()
    tab = jd.camb_power_table(cosmo, 1e-5, 50.0, 1200)
    flat_c = np.asarray(run_coffe(py, cosmo, flat=True, table=tab)["l1"])
    full_c = np.asarray(run_coffe(py, cosmo, flat=False, table=tab)["l1"])
    class_c = np.asarray(run_coffe(py, cosmo, flat=False)["l1"])
    rows = []
    prep, z_mid = prepared(cosmo, tab, power="table")
    rows.append(
        (
            "flat sky, same CAMB table",
            "COFFE flat",
            np.asarray(xi_dipole(prep.numbers, prep.integ))[list(Z_BINS)],
            flat_c,
        )
    )
    rows.append(
        (
            "full sky, same CAMB table",
            "COFFE full",
            full_sky_multipoles(cosmo, prep, z_mid)[1],
            full_c,
        )
    )
    rows.append(
        (
            "flat sky, same CAMB table",
            "COFFE full",
            np.asarray(xi_dipole(prep.numbers, prep.integ))[list(Z_BINS)],
            full_c,
        )
    )
    for label, table, power in (
        ("full sky, --power eh", None, "eh"),
        ("full sky, --power camb-emu", jd.load_power_emulator(), "camb-emu"),
        ("full sky, --power camb", tab, "table"),
    ):
        prep, z_mid = prepared(cosmo, table, power=power)
        rows.append((label, "COFFE + CLASS", full_sky_multipoles(cosmo, prep, z_mid)[1], class_c))
    print(
        "package                      | against        | z = 0.15 | z = 0.35  (max |ratio - 1|, d = 10-300 Mpc/h)"
    )
    for label, ref, ours, theirs in rows:
        err = np.max(np.abs(ours / theirs - 1), axis=1)
        print(f"{label:28s} | {ref:14s} | {err[0]:.1e}  | {err[1]:.1e}")


if __name__ == "__main__":
    accuracy_table()
