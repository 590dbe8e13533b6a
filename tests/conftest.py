import sys
from pathlib import Path

import jax
import matplotlib
import pytest

sys.path.insert(0, str(Path(__file__).parent))

# Figures go to files in the tests (the package itself never sets a backend).
matplotlib.use("Agg")
# XLA compilations are shared by the test workers (pytest -n 2) through an on-disk cache
# in the checkout (git-ignored); a later run on the same checkout starts warm.
jax.config.update(
    "jax_compilation_cache_dir", str(Path(__file__).resolve().parents[1] / ".jax_cache")
)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.2)

import jaxdipole as jd  # noqa: E402
from jaxdipole.dipole.pipeline import forecast  # noqa: E402
from jaxdipole.survey import load_preset  # noqa: E402


@pytest.fixture(scope="session")
def cosmo():
    return jd.PLANCK18_PAPER


@pytest.fixture(scope="session")
def preset(cosmo):
    return load_preset("desi-bgs-lsst-y1", cosmo)


@pytest.fixture(scope="session")
def preset_forecast(preset, cosmo):
    """(result, numbers, kernels) for the preset with the cell model, no depth window, flat
    sky and Eisenstein-Hu (the paper's formulas, which the quad references and exact laws
    check)."""
    fc = forecast(preset, cosmo, noise="cell", depth="infinite", sky="flat", power="eh")
    return fc.result, fc.numbers, fc.integ
