"""Survey sweeps by vmap and across (forced) CPU devices by jax.sharding."""

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from jaxdipole.dipole.pipeline import forecast_from_integrals
from jaxdipole.fisher.sweep import snr_sweep, stack_numbers


def test_vmap_sweep_equals_single_calls(preset_forecast):
    _, numbers, integ = preset_forecast
    areas = np.linspace(1000.0, 14000.0, 7)
    sig = np.linspace(0.2, 0.6, 7)
    batch = stack_numbers(numbers, 7, area_deg2=areas, sigma_kappa=sig)
    snr_all, snr_bins = snr_sweep(batch, integ)
    import dataclasses

    for i in range(7):
        one = dataclasses.replace(numbers, area_deg2=areas[i], sigma_kappa=np.full(4, sig[i]))
        ref = forecast_from_integrals(one, integ, noise="galaxy")
        np.testing.assert_allclose(float(snr_all[i]), float(ref.snr_all), rtol=1e-12)
        np.testing.assert_allclose(np.asarray(snr_bins[i]), np.asarray(ref.snr_bins), rtol=1e-12)


def test_stack_numbers_checks_lengths(preset_forecast):
    _, numbers, _ = preset_forecast
    with pytest.raises(ValueError, match="sweep field 'area_deg2': leading length 3, expected 4"):
        stack_numbers(numbers, 4, area_deg2=[1.0, 2.0, 3.0])


@pytest.mark.slow
def test_sharded_sweep_on_two_cpu_devices():
    """Run in a fresh process: XLA_FLAGS must be set before JAX starts."""
    code = textwrap.dedent(
        """
        import numpy as np, jax
        import jaxdipole as jd
        from jaxdipole.dipole.pipeline import forecast
        from jaxdipole.survey import load_preset
        from jaxdipole.fisher.sweep import sharded_snr_sweep, snr_sweep, stack_numbers
        assert len(jax.devices()) == 2, jax.devices()
        cosmo = jd.PLANCK18_PAPER
        _fc = forecast(load_preset("desi-bgs-lsst-y1", cosmo), cosmo)
        _, numbers, integ = _fc.result, _fc.numbers, _fc.integ
        batch = stack_numbers(numbers, 5, area_deg2=np.linspace(1e3, 1e4, 5))
        a, b = sharded_snr_sweep(batch, integ)
        ref_a, ref_b = snr_sweep(batch, integ)
        np.testing.assert_allclose(np.asarray(a), np.asarray(ref_a), rtol=1e-12)
        np.testing.assert_allclose(np.asarray(b), np.asarray(ref_b), rtol=1e-12)
        assert a.shape == (5,)
        from jax.sharding import Mesh, NamedSharding, PartitionSpec
        mesh = Mesh(np.array(jax.devices()), ("configs",))
        even = stack_numbers(numbers, 4, area_deg2=np.linspace(1e3, 1e4, 4))
        placed = jax.device_put(even, NamedSharding(mesh, PartitionSpec("configs")))
        out = snr_sweep(placed, integ)[0]
        assert len(out.sharding.device_set) == 2, out.sharding  # the work is split
        print("OK", len(jax.devices()))
        """
    )
    env = dict(
        os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_PLATFORMS="cpu"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert "OK 2" in out.stdout
