"""The default P(k), power="camb-emu" (power.py): Eisenstein-Hu times a CAMB correction
quadratic in (Omega_c, Omega_b, h, n_s), against CAMB itself at the fiducial and at shifted
cosmologies, its gradient against finite differences, and its refusals."""

import dataclasses
import json
from importlib import resources

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from tolerances import (
    EMULATOR_VS_CAMB_5_SIGMA,
    EMULATOR_VS_CAMB_BOX,
    EMULATOR_VS_CAMB_FIDUCIAL,
    GRAD_VS_FD,
)

import jaxdipole as jd
from jaxdipole.errors import ConfigError
from jaxdipole.power import EMULATOR_PARAMS, check_emulator_range, linear_power, load_power_emulator

K_BAND = np.geomspace(1e-3, 1.0, 400)  # the required band, h/Mpc


@jax.jit
def emulated(cosmo, emu):
    """P(k_band, z = 0), compiled once (op by op, EH's sigma_8 integral takes seconds)."""
    return linear_power(cosmo, K_BAND, 0.0, emu)


def camb_p(cosmo):
    pytest.importorskip("camb")
    from jaxdipole.data.make_power_emulator import camb_power

    # CAMB run to k = 2 h/Mpc (the fit's runs went to 60): 3x faster, the same P below 1 h/Mpc
    return camb_power(cosmo, K_BAND, k_max_h_mpc=2.0)


def test_fiducial_within_half_a_percent_of_camb(cosmo):
    got = np.asarray(emulated(cosmo, load_power_emulator()))
    assert np.max(np.abs(got / camb_p(cosmo) - 1)) < EMULATOR_VS_CAMB_FIDUCIAL


@pytest.mark.slow
@pytest.mark.parametrize("name", EMULATOR_PARAMS)
@pytest.mark.parametrize("n_sigma", [-5.0, 5.0])
def test_shifted_cosmologies_against_camb(cosmo, name, n_sigma):
    """+-5 sigma (Planck 2018) in each parameter: within 1% (the requirement)."""
    from jaxdipole.data.make_power_emulator import PLANCK18_SIGMA

    shifted = dataclasses.replace(
        cosmo, **{name: getattr(cosmo, name) + n_sigma * PLANCK18_SIGMA[name]}
    )
    got = np.asarray(emulated(shifted, load_power_emulator()))
    assert np.max(np.abs(got / camb_p(shifted) - 1)) < EMULATOR_VS_CAMB_5_SIGMA


def test_the_file_describes_the_parameters_the_package_reads():
    data = json.loads(resources.files("jaxdipole").joinpath("data/power_emulator.json").read_text())
    assert data["params"] == list(EMULATOR_PARAMS)


@pytest.mark.slow  # 12 CAMB runs, about 1 min
@pytest.mark.parametrize(
    "n_sigma, tolerance", [(5.0, EMULATOR_VS_CAMB_5_SIGMA), (10.0, EMULATOR_VS_CAMB_BOX)]
)
def test_fresh_camb_runs_at_cosmologies_the_fit_never_saw(cosmo, n_sigma, tolerance):
    """Six cosmologies drawn uniformly (seed 2026; the generator's training and check sets
    are Sobol sequences of seeds 0 and 1) within +-n_sigma of Planck 2018 in every
    parameter at once, each against a CAMB run made here: the emulator is tested on new
    CAMB output, not on the numbers its generator recorded."""
    from jaxdipole.data.make_power_emulator import PLANCK18_SIGMA

    rng = np.random.default_rng(2026)
    emu = load_power_emulator()
    worst = 0.0
    for u in rng.uniform(-1.0, 1.0, size=(6, len(EMULATOR_PARAMS))):
        shifted = dataclasses.replace(
            cosmo,
            **{
                n: getattr(cosmo, n) + x * n_sigma * PLANCK18_SIGMA[n]
                for n, x in zip(EMULATOR_PARAMS, u)
            },
        )
        got = np.asarray(emulated(shifted, emu))
        worst = max(worst, float(np.max(np.abs(got / camb_p(shifted) - 1))))
    assert worst < tolerance, worst


@pytest.mark.slow  # 10-30 s of compilation on 2 cores (default run <= 4 min)
def test_gradient_matches_finite_differences(cosmo):
    """d P / d theta for theta = (Omega_c, Omega_b, h, n_s, sigma8) in one jacfwd."""
    emu = load_power_emulator()
    k = jnp.array([0.003, 0.05, 0.1, 0.25])
    names = EMULATOR_PARAMS + ("sigma8",)

    @jax.jit
    def p_of(x):
        c = dataclasses.replace(cosmo, **{n: x[i] for i, n in enumerate(names)})
        return linear_power(c, k, 0.2, emu)

    x0 = jnp.array([float(getattr(cosmo, n)) for n in names])
    ad = np.asarray(jax.jacfwd(p_of)(x0))
    for i in range(len(names)):
        step = jnp.zeros(len(names)).at[i].set(1e-4 * x0[i])
        fd = (np.asarray(p_of(x0 + step)) - np.asarray(p_of(x0 - step))) / (2 * float(step[i]))
        np.testing.assert_allclose(ad[:, i], fd, rtol=GRAD_VS_FD, err_msg=names[i])


def test_outside_the_box_is_refused_with_the_field_named(cosmo):
    emu = load_power_emulator()
    with pytest.raises(ConfigError, match="Omega_c.*camb-emu"):
        check_emulator_range(dataclasses.replace(cosmo, Omega_c=0.40), emu)
    with pytest.raises(ConfigError, match="N_eff"):
        check_emulator_range(dataclasses.replace(cosmo, N_eff=4.0), emu)
    # prepare refuses it too, before compiling anything (--power eh or camb stay open)
    with pytest.raises(ConfigError, match="field 'h' = 0.8.*'power' 'camb'.*'eh'"):
        jd.prepare(jd.load_preset("desi-bgs-lsst-y1"), dataclasses.replace(cosmo, h=0.8))
