import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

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
    """(result, numbers, kernels) for the preset with the cell model."""
    fc = forecast(preset, cosmo, noise="cell")
    return fc.result, fc.numbers, fc.integ
