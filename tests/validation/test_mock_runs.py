"""The light-cone checks' resumable runs (validation/mock_runs.py) and their inputs: a
killed run resumes without recomputing a finished seed, a folder of other settings is
refused, and bad options are refused naming their field."""

import numpy as np
import pytest

import jaxdipole as jd
from jaxdipole.errors import ConfigError
from jaxdipole.validation.mock_runs import per_seed


def test_per_seed_resumes_after_a_kill_without_repeating_a_seed(tmp_path):
    calls = []

    def compute(seed):
        calls.append(seed)
        if seed == 2 and len(calls) == 3:
            raise KeyboardInterrupt  # killed while seed 2 runs
        return {"x": np.full(3, float(seed))}

    with pytest.raises(KeyboardInterrupt):
        per_seed(4, compute, {"a": 1}, tmp_path)
    assert sorted(p.name for p in tmp_path.glob("*.npz")) == ["mock_000.npz", "mock_001.npz"]
    lines = []
    runs = per_seed(
        4, compute, {"a": 1}, tmp_path, describe=lambda s, r: f"{s}", progress=lines.append
    )
    assert calls == [0, 1, 2, 2, 3]  # 0 and 1 read back, 2 redone once
    assert lines == ["2", "3"]
    np.testing.assert_array_equal([r["x"][0] for r in runs], [0.0, 1.0, 2.0, 3.0])
    assert per_seed(4, compute, {"a": 1}, tmp_path)[3]["x"][0] == 3.0 and len(calls) == 5


def test_per_seed_refuses_a_folder_of_other_settings(tmp_path):
    per_seed(1, lambda s: {"x": np.zeros(1)}, {"a": 1}, tmp_path)
    with pytest.raises(ConfigError, match="other settings") as err:
        per_seed(1, lambda s: {"x": np.zeros(1)}, {"a": 2}, tmp_path)
    assert err.value.fields == ("out",)


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: jd.LightconeSignalConfig(footprint="nowhere"), "footprint"),
        (lambda: jd.LightconeSignalConfig(cell_mpc_h=0.0), "cell_mpc_h"),
        (lambda: jd.LightconeCovarianceConfig(smoothing_mpc_h=float("nan")), "smoothing_mpc_h"),
        (lambda: jd.LightconeCovarianceConfig(k_min_h_mpc=-0.1), "k_min_h_mpc"),
        (lambda: jd.LightconeCovarianceConfig(unclustered="yes"), "unclustered"),
        (lambda: jd.LightconeCosmicVarianceConfig(footprint="desi"), "footprint"),
        (lambda: jd.LightconeCosmicVarianceConfig(cell_mpc_h="8"), "cell_mpc_h"),
    ],
)
def test_bad_light_cone_options_name_their_field(make, field):
    with pytest.raises(ConfigError) as err:
        make()
    assert err.value.fields == (field,) and field in str(err.value)


def test_bad_counts_are_refused_before_anything_is_drawn(tmp_path):
    with pytest.raises(ConfigError, match="n_realisations = 1"):
        jd.lightcone_cosmic_variance_check(1, out=tmp_path / "a")
    with pytest.raises(ConfigError, match="n_mocks = 0"):
        jd.lightcone_signal_check(0, out=tmp_path / "b")
    with pytest.raises(ConfigError, match="n_mocks = 2.5"):
        jd.lightcone_covariance_check(2.5, out=tmp_path / "c")
    # a refused run leaves no folder it did not find
    assert not any(tmp_path.iterdir())
