import os
import sys
from pathlib import Path

import matplotlib
import pytest

sys.path.insert(0, str(Path(__file__).parent))

# Figures go to files in the tests (the package itself never sets a backend).
matplotlib.use("Agg")
# Compilations are shared by the test workers (pytest -n 2) through the package's own
# caches (JAX's compilation cache and the stored executables, jaxdipole/_stored.py) in a
# folder of the checkout (git-ignored): the suite runs the path a user's process takes,
# and a later run on the same checkout starts warm.
os.environ["JAXDIPOLE_CACHE_DIR"] = str(Path(__file__).resolve().parents[1] / ".jax_cache")
os.environ.pop("JAXDIPOLE_NO_CACHE", None)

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
