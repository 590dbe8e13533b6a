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
def _default_selection(argv) -> bool:
    """Whether this pytest command runs the default selection (the addopts' -m 'not slow')
    rather than a -m of its own that takes slow tests."""
    for i, arg in enumerate(argv):
        expr = argv[i + 1] if arg == "-m" and i + 1 < len(argv) else None
        expr = arg[2:] if arg.startswith("-m") and len(arg) > 2 else expr
        if expr is not None and "not slow" not in expr:
            return False
    return True


# The default run compiles far more than it computes: XLA's LLVM back end at -O0 takes
# its cold run from 3 min 53 s to 3 min 25 s on the 2-core machine (two runs each, empty
# .jax_cache). The HLO passes are the same at every level and none uses fast-math, so
# the arithmetic is IEEE's either way; the slow suite, which computes, keeps the default
# level (its own -m). The xdist workers inherit the variable from the controller.
if "XLA_FLAGS" not in os.environ and _default_selection(sys.argv):
    os.environ["XLA_FLAGS"] = "--xla_backend_optimization_level=0"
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
