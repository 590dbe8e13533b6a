"""``jaxdipole kappa`` (sizes/kappa.py): per-galaxy kappa_hat of a catalogue whose galaxies
carry hidden injected convergences, its response measured from the catalogue alone.

The catalogue is a deep draw (r < 19.8) of which a random half is seen through
kappa = +0.02 and the other half through -0.02; the command is not told which. Divided by
the response it reports, the mean kappa_hat of the two halves must differ by 0.04: the
truth, measured from galaxies whose kappa the command did not know."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from jaxdipole.cli import main
from tests.tolerances import RESPONSE_VS_INJECTION_SIGMA

_path = Path(__file__).resolve().parents[2] / "examples" / "kappa_measurement.py"
_spec = importlib.util.spec_from_file_location("kappa_measurement", _path)
example = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(example)
KAPPA = example.KAPPA


@pytest.fixture(scope="module")
def mock_halves(tmp_path_factory):
    from jaxdipole.galaxies.mock import bgs_mock, load_mock_params

    params = load_mock_params()
    params["sample"] = {**params["sample"], "r_max": 19.8, "area_deg2": 60.0}
    deep = bgs_mock(seed=2, params=params)
    path = tmp_path_factory.mktemp("kappa") / "halves.csv"
    plus = example.halves_catalogue(deep, path, seed=102, bad_rows=(5, 17))
    return path, plus, len(deep)


# slow: 18 s (a full kappa run and its checks); the resume test keeps the kappa CLI in the
# default run
@pytest.mark.slow
def test_kappa_separates_hidden_halves(mock_halves, tmp_path, capsys):
    """The known-model estimator on the package mock (fast; the learned one on a population
    the package has not seen is the slow test below). The two halves' mean kappa_hat, over
    the three informative bins, differ by 0.04 within 3 sigma, and by more than 5 sigma from
    0; every input row is in kappa.csv, in order, the bad ones named by row."""
    path, plus, n_rows = mock_halves
    out = tmp_path / "out"
    argv = ["kappa", "--catalogue", str(path), "--estimator", "optimal", "--out", str(out)]
    assert main(argv + ["--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "r_half_arcsec <= 0 (first, 0-based: [5, 17])" in printed
    d, s = example.read_output(out)
    assert len(d) == n_rows
    assert s["catalogue"]["bad_rows"] == {"r_half_arcsec <= 0": {"count": 2, "first_rows": [5, 17]}}
    assert d["selected"][[5, 17]].tolist() == [0, 0] and d["bin"][5] == -1
    assert s["response_method"]["method"] == "data" and s["estimator"] == "optimal"
    # the selection is the lensed catalogue's own r < 19.5 and z range
    cat = np.genfromtxt(path, delimiter=",", names=True)
    expect = (cat["mag_r"] < 19.5) & (cat["z"] >= 0.1) & (cat["z"] < 0.5)
    expect[[5, 17]] = False
    np.testing.assert_array_equal(d["selected"] == 1, expect)
    np.testing.assert_array_equal(
        d["bin"][expect], np.digitize(cat["z"][expect], [0.1, 0.2, 0.3, 0.4, 0.5]) - 1
    )
    m = np.isin(d["bin"], [0, 1, 2]) & np.isfinite(d["kappa_hat"])
    kp, km = d["kappa_hat"][m & plus], d["kappa_hat"][m & ~plus]
    diff, err = kp.mean() - km.mean(), np.sqrt(kp.var() / len(kp) + km.var() / len(km))
    assert diff > 5 * err
    assert abs(diff - 2 * KAPPA) < RESPONSE_VS_INJECTION_SIGMA * err, (diff, err)
    for i in (0, 1, 2):
        true, dt = example.halves_truth(d, s, plus, i)
        rep, dr = s["bins"][i]["response"], s["bins"][i]["response_error"]
        assert abs(true - rep) < RESPONSE_VS_INJECTION_SIGMA * np.hypot(dt, dr), (i, true, rep)

    # other settings are refused (a rerun that reads the blocks back is the next test's)
    capsys.readouterr()
    assert main(argv[:-2] + ["--n-boot", "10", "--out", str(out), "--no-progress"]) == 2
    assert "n_boot: 40 on disk, 10 now" in capsys.readouterr().err


@pytest.mark.slow  # 10-30 s of compilation on 2 cores (default run <= 4 min)
def test_a_killed_run_resumes_to_the_same_result(mock_halves, tmp_path):
    """Blocks of a finished run removed (as a kill mid-run leaves them) are recomputed,
    the others read: the result is the uninterrupted run's, byte for byte."""
    path, _, _ = mock_halves
    a, b = tmp_path / "a", tmp_path / "b"
    argv = ["kappa", "--catalogue", str(path), "--estimator", "paper", "--no-progress"]
    assert main(argv + ["--out", str(a)]) == 0
    b.mkdir()
    (b / "kappa_run.json").write_text((a / "kappa_run.json").read_text())
    (b / "work").mkdir()
    blocks = sorted((a / "work").glob("step*.npz"))
    assert len(blocks) == 5
    for p in blocks[::2]:
        (b / "work" / p.name).write_bytes(p.read_bytes())
    (b / "work" / ".partial_step1_rows000000000.npz").write_bytes(b"half-written")
    assert main(argv + ["--out", str(b)]) == 0
    assert (a / "kappa.csv").read_bytes() == (b / "kappa.csv").read_bytes()
    assert (a / "kappa.json").read_text() == (b / "kappa.json").read_text()


@pytest.mark.slow
def test_learned_estimator_on_a_population_it_has_never_seen(tmp_path):
    """The required acceptance, by examples/kappa_measurement.py: on the independent mock
    (not the package's generator), the learned estimator's reported response matches the
    true one from the hidden halves within 3 times the combined error plus 0.02 in every
    informative bin, and its sigma_kappa_effective is within 25% of that population's
    true-model bound (its exact score) in the two lowest bins."""
    result = example.main("blanton-shen", area=300.0, seed=3, workdir=tmp_path)
    s, rows = result["summary"], result["rows"]
    assert s["estimator"] == "learned" and s["population_model"]["n_components"] >= 1
    informative = [i for i, b in enumerate(s["bins"]) if b["informative"]]
    assert informative[:2] == [0, 1]
    for i in informative:
        assert rows[i]["diff_over_allowance"] < 1.0, (i, rows[i])
    for i in (0, 1):
        ratio = rows[i]["sigma_kappa_effective"] / rows[i]["bound"]
        assert 1.0 / 1.25 < ratio < 1.25, (i, ratio)
