import json
import runpy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import jaxdipole as jd
from jaxdipole.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_forecast_writes_everything(tmp_path, capsys):
    assert main(["forecast", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    meta = json.loads((tmp_path / "forecast.json").read_text())
    # the printed table is the computed forecast: every bin's S/N and the combination
    assert f"all bins combined: S/N = {meta['total_snr_combined']:.2f}" in out
    assert all(f"{b['total_snr']:9.2f}" in out for b in meta["bins"])
    assert meta["forecast_options"] == {
        "noise": "galaxy",
        "kappa_shot": False,
        "power": "camb-emu",
        "shells": "contiguous",
        "shell_width_mpc_h": 10.0,  # the preset's separation spacing
        "spectra": "linear",
        "fog": "gaussian",
        "fog_sigma_v_mpc_h": 0.0,
        "z_nodes": 1,
        "lensing": False,
        "depth": "slab",
        "sky": "full",
        "doppler_response": "magnification",
        "footprint": None,
        "footprint_window": "shells",
        "footprint_xi1_window": "volume",
    }
    assert meta["noise_model"] == "galaxy" and len(meta["bins"]) == 4  # the default
    # the preset's environment term is reported per bin (tests/dipole/test_environment.py
    # checks its numbers, slow): b_kappa = b x b_kappa/b, an S/N with its power no higher
    preset = jd.load_preset("desi-bgs-lsst-y1")
    for b, ratio in zip(meta["bins"], preset.b_kappa_over_b):
        assert abs(b["b_kappa"] - b["b"] * ratio) < 1e-12 * abs(b["b_kappa"]) + 1e-15
        assert b["total_snr_with_environment_power"] <= b["total_snr"] + 1e-12
    assert "kappa_hat's environment term" in out
    arrays = np.load(tmp_path / "forecast.npz")
    assert arrays["cov"].shape == (4, 31, 31) and arrays["xi1"].shape == (4, 31, 31)
    for name in (
        "signal.png",
        "snr.png",
        "covariance_bin0.png",
        "covariance_diagonals.png",
        "forecast.csv",
    ):
        assert (tmp_path / name).stat().st_size > 0
    snr = [b["total_snr"] for b in meta["bins"]]
    np.testing.assert_allclose(snr, arrays["snr_bins"], rtol=1e-12)


def test_galaxy_model_and_config(tmp_path, capsys):
    cfg = tmp_path / "s.toml"
    cfg.write_text('preset = "desi-bgs-lsst-y1"\narea_deg2 = 1475.0\n')
    assert (
        main(
            [
                "forecast",
                "--config",
                str(cfg),
                "--noise",
                "galaxy",
                "--out",
                str(tmp_path / "o"),
                "--no-figures",
            ]
        )
        == 0
    )
    quarter = json.loads((tmp_path / "o" / "forecast.json").read_text())["total_snr_combined"]
    assert (
        main(["forecast", "--noise", "galaxy", "--out", str(tmp_path / "p"), "--no-figures"]) == 0
    )
    full = json.loads((tmp_path / "p" / "forecast.json").read_text())["total_snr_combined"]
    assert abs(full / quarter - 2.0) < 1e-9


@pytest.mark.parametrize(
    "args,needle",
    [
        (["forecast", "--preset", "nope"], "unknown preset 'nope'"),
        (["forecast", "--config", "/no/such.toml"], "cannot read config file"),
        (["forecast", "--shell-width", "-3"], "--shell-width"),
    ],
)
def test_user_errors_have_no_traceback(args, needle, tmp_path, capsys):
    # in-process (the CLI's own error path); test_bad_toml_value_no_traceback runs the
    # entry point in a subprocess
    assert main([*args, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err and err.count("\n") == 1


def test_bad_toml_value_no_traceback(tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text('preset = "desi-bgs-lsst-y1"\nsigma_kappa = [0.4, 0.4, -1, 0.4]\n')
    proc = subprocess.run(
        [sys.executable, "-m", "jaxdipole.cli", "forecast", "--config", str(cfg)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and "sigma_kappa" in proc.stderr and "Traceback" not in proc.stderr


# slow: 12 s cold, a full default forecast with figures (test_forecast_writes_everything
# covers the CLI's outputs in the default run)
@pytest.mark.slow
def test_example_runs(tmp_path):
    mod = runpy.run_path(str(ROOT / "examples" / "forecast_desi_lsst.py"))
    result = mod["main"](str(tmp_path))
    # the example's result is the package's default forecast (the galaxy model)
    expected = jd.forecast(jd.load_preset("desi-bgs-lsst-y1")).snr_bins
    np.testing.assert_allclose(np.asarray(result.snr_bins), expected, rtol=1e-12)
    assert (tmp_path / "signal.png").exists()


@pytest.mark.slow
def test_validate_runs_resumes_and_reports(tmp_path, capsys):
    args = [
        "validate",
        "--n-side",
        "16",
        "--d-max",
        "30",
        "--realisations",
        "6",
        "--chunk",
        "4",
        "--shells",
        "paper",
        "--out",
        str(tmp_path),
        "--no-progress",
    ]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "Simulation check: 6 boxes" in out and "supported:" in out
    summary = json.loads((tmp_path / "validation.json").read_text())
    assert [c["bin"] for c in summary["cases"]] == [0, 2] and summary["d_mpc_h"] == [
        10.0,
        20.0,
        30.0,
    ]
    for name in (
        "validation_mean.png",
        "validation_variance.png",
        "validation_correlation.png",
        "validation_grid.png",
    ):
        assert (tmp_path / name).stat().st_size > 0
    files = sorted(p.name for p in (tmp_path / "case_0_bin0").iterdir())
    assert files == ["real_000000_000003.npz", "real_000004_000005.npz"]
    assert main(args + ["--no-figures"]) == 0  # nothing left to run: same table
    assert capsys.readouterr().out.splitlines()[:9] == out.splitlines()[:9]
    assert sorted(p.name for p in (tmp_path / "case_0_bin0").iterdir()) == files


@pytest.mark.parametrize(
    "extra,needle",
    [
        (["--bins", "0,x"], "option '--bins' = '0,x'"),
        (["--bins", "7"], "bin 7 does not exist"),
        (["--n-side", "15"], "'n_side' (--n-side) = 15"),
        (["--d-max", "40"], "'d_max_mpc_h' (--d-max) = 40.0: must be below half the box"),
        (["--realisations", "2"], "validation 'n_realisations' (--realisations) = 2"),
        (["--preset", "nope"], "option '--preset' = 'nope'"),
    ],
)
def test_validate_bad_input(tmp_path, capsys, extra, needle):
    assert (
        main(
            ["validate", "--n-side", "16", "--d-max", "20", "--out", str(tmp_path), "--no-progress"]
            + extra
        )
        == 2
    )
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


@pytest.mark.slow
def test_validate_refuses_to_mix_configs(tmp_path, capsys):
    base = [
        "validate",
        "--n-side",
        "16",
        "--d-max",
        "30",
        "--realisations",
        "4",
        "--shells",
        "paper",
        "--out",
        str(tmp_path),
        "--no-progress",
        "--no-figures",
        "--bins",
        "0",
    ]
    assert main(base) == 0
    assert main(base + ["--seed", "1"]) == 2
    assert "different settings (seed: 0 on disk, 1 now" in capsys.readouterr().err


@pytest.mark.slow
def test_fisher_command_writes_readable_matrices(tmp_path, capsys):
    assert main(["fisher", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "sigma(gamma)" in out and "dipole + clustering" in out
    assert "include the kappa response's calibration" in out
    arrays = np.load(tmp_path / "fisher.npz")
    names = list(arrays["f_both_names"])
    # the preset carries its response errors: an amplitude A_i per bin with the dipole
    assert names == [f"{p}_{i}" for p in "fbA" for i in range(4)]
    assert list(arrays["f_clustering_names"]) == [f"{p}_{i}" for p in "fb" for i in range(4)]
    f = arrays["f_both_fisher"]
    np.testing.assert_allclose(f, f.T, rtol=1e-12)
    assert (tmp_path / "fisher_gamma_both.paramnames").read_text().splitlines()[
        0
    ] == "gamma\t\\gamma"
    text = np.loadtxt(tmp_path / "fisher_f_dipole.txt")
    np.testing.assert_allclose(text, arrays["f_dipole_fisher"], rtol=1e-12)
    assert (tmp_path / "fisher_ellipses.png").stat().st_size > 0
    res = json.loads((tmp_path / "fisher.json").read_text())
    sig = res["sets"]["f_both"]["marginal"]
    assert all(s < 0.05 for s in sig[:4])


def test_fisher_bad_prior(tmp_path, capsys):
    assert main(["fisher", "--b-prior", "-1", "--out", str(tmp_path), "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert "'b_prior_frac' (--b-prior) = -1.0" in err and "Traceback" not in err


def test_interrupt_is_reported_without_traceback(monkeypatch, capsys):
    import jaxdipole.cli as cli
    from jaxdipole.cli import validate as command

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(command, "run", interrupted)
    assert cli.main(["validate", "--quick"]) == 130
    err = capsys.readouterr().err
    assert "interrupted" in err and "Traceback" not in err


@pytest.mark.parametrize(
    "args,needle",
    [
        (["fisher", "--b-prior", "1e-300", "--no-figures"], "'b_prior_frac' (--b-prior) = 1e-300"),
        (
            ["validate", "--quick", "--seed", "99999999999999999999"],
            "validation 'seed' (--seed) = 99999999999999999999",
        ),
        (["sizes", "--seed", "-1", "--no-progress"], "sizes option 'seed' (--seed) = -1"),
        (
            ["optimise", "--area-max", "1e9", "--no-figures"],
            "optimise option: field 'area_max_deg2' (--area-max) = 1000000000.0",
        ),
    ],
)
def test_out_of_range_options_are_refused_with_their_name(args, needle, tmp_path, capsys):
    assert main(args + ["--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("command", ["forecast", "fisher", "optimise", "validate", "sizes"])
def test_an_output_path_that_is_a_file_is_refused_before_any_work(command, tmp_path, capsys):
    target = tmp_path / "taken"
    target.write_text("not a folder")
    assert main([command, "--out", str(target)]) == 2
    assert "option '--out'" in capsys.readouterr().err and target.read_text() == "not a folder"


# slow: a CLI forecast and a dense solve (14 s cold)
@pytest.mark.slow
def test_d_min_is_the_sub_block_of_the_full_forecast(tmp_path, capsys):
    """`forecast --d-min 30 --shells paper` against an independent calculation: the S/N of
    the d >= 30 sub-block of the full forecast's xi and covariance by a dense NumPy solve
    (the covariance elements themselves are checked against scipy quad in
    tests/dipole/test_signal_covariance.py)."""
    assert (
        main(
            [
                "forecast",
                "--d-min",
                "30",
                "--shells",
                "paper",
                "--no-figures",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    meta = json.loads((tmp_path / "forecast.json").read_text())
    full = jd.forecast(jd.load_preset("desi-bgs-lsst-y1"), shells="paper")
    d = np.asarray(full.integ.d_mpc_h)
    keep = d >= 30
    xi, cov = np.asarray(full.result.xi)[:, keep], np.asarray(full.result.cov)[:, keep][:, :, keep]
    dense = [np.sqrt(x @ np.linalg.solve(c, x)) for x, c in zip(xi, cov)]
    np.testing.assert_allclose([b["total_snr"] for b in meta["bins"]], dense, rtol=1e-10)
    assert meta["d_min_mpc_h"] == 30.0
    assert main(["forecast", "--d-min", "305", "--out", str(tmp_path)]) == 2
    assert "'d_min_mpc_h' (--d-min) = 305: leaves 1" in capsys.readouterr().err


@pytest.mark.slow
def test_scale_cut_example_is_the_commands():
    """examples/scale_cuts.py (docs/results.md's table): its row is `forecast --d-min 30` and
    `run_fisher` with both probes cut at 30 Mpc/h."""
    mod = runpy.run_path(str(ROOT / "examples" / "scale_cuts.py"))
    (row,) = mod["run"]([30.0], setups=mod["SETUPS"][:1])
    survey = jd.load_preset("desi-bgs-lsst-y1")
    cut = survey.replace(separations_mpc_h=tuple(d for d in survey.separations_mpc_h if d >= 30))
    np.testing.assert_allclose(row["snr_bins"], jd.forecast(cut).snr_bins, rtol=1e-12)
    s = row["sigma_f_over_f"]
    assert all(b <= c for b, c in zip(s["both"], s["clustering"]))
