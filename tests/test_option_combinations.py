"""Every forecast option combination the CLI accepts either refuses in one line or writes
finite numbers: generated combinations of the forecast's options, run
through `jaxdipole forecast`; every number in forecast.json, forecast.csv and
forecast.npz must be finite (None where a quantity is not defined). Each new set of
static options compiles the forecast again (~10 s), so the generated run is slow; the
combinations named in the issue run in the default suite."""

import csv
import json
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from jaxdipole.cli import main


def _numbers(value):
    if isinstance(value, dict):
        for v in value.values():
            yield from _numbers(v)
    elif isinstance(value, list):
        for v in value:
            yield from _numbers(v)
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        yield float(value)


def assert_outputs_finite(out):
    doc = json.loads((out / "forecast.json").read_text())
    assert all(math.isfinite(v) for v in _numbers(doc))
    with open(out / "forecast.csv") as fh:
        for row in csv.DictReader(line for line in fh if not line.startswith("#")):
            for key, text in row.items():
                if text not in ("", "None"):
                    try:
                        value = float(text)
                    except ValueError:
                        continue
                    assert math.isfinite(value), (key, text)
    with np.load(out / "forecast.npz") as f:
        for key in f.files:
            if f[key].dtype.kind == "f":
                assert np.all(np.isfinite(f[key])), key


def run_forecast(tmp_path, capsys, options):
    out = Path(tempfile.mkdtemp(dir=tmp_path)) / "out"  # one per generated example
    rc = main(["forecast", *options, "--no-figures", "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc in (0, 2), err
    if rc == 2:
        assert "Traceback" not in err and "\n" not in err, err
        return None
    assert_outputs_finite(out)
    return out


@pytest.mark.parametrize(
    "options",
    [
        ["--d-min", "1000"],  # above the largest separation: refused
        # a new fingers-of-god model compiles the forecast again (8 s)
        pytest.param(["--fog", "lorentzian", "--fog-sigma-v", "0"], marks=pytest.mark.slow),
        ["--shells", "paper", "--shell-width", "8"],
    ],
)
def test_the_issues_combinations_refuse_or_are_finite(tmp_path, capsys, options):
    run_forecast(tmp_path, capsys, options)


OPTION_VALUES = {
    "--noise": ["cell", "galaxy"],
    "--power": ["camb-emu", "eh"],
    "--sky": ["full", "flat"],
    "--shells": ["contiguous", "paper"],
    "--depth": ["slab", "infinite"],
    "--spectra": ["linear", "halofit", "bel2019", "jennings2012"],
    "--fog": ["gaussian", "lorentzian"],
    "--fog-sigma-v": ["0", "3.5", "50"],
    "--z-nodes": ["1", "2", "64"],
    "--d-min": ["10", "150", "310", "311"],
    "--shell-width": ["4", "10", "20"],
}
FLAGS = ["--kappa-shot", "--lensing"]


@pytest.mark.slow
@settings(
    max_examples=12,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    chosen=st.dictionaries(
        st.sampled_from(sorted(OPTION_VALUES)), st.just(None), min_size=1, max_size=5
    ),
    flags=st.lists(st.sampled_from(FLAGS), unique=True, max_size=2),
    data=st.data(),
)
def test_generated_option_combinations_refuse_or_are_finite(tmp_path, capsys, chosen, flags, data):
    options = []
    for option in chosen:
        options += [option, data.draw(st.sampled_from(OPTION_VALUES[option]))]
    run_forecast(tmp_path, capsys, options + flags)
