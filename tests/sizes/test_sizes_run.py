"""`jaxdipole sizes`: the stage end to end on a small catalogue; kill and resume."""

import json

import numpy as np
import pytest

pytest.importorskip("galsim")

from jaxdipole.cli import main  # noqa: E402
from jaxdipole.sizes.run import SizesConfig, load_results, run_sizes  # noqa: E402


@pytest.fixture(scope="module")
def catalogue(tmp_path_factory):
    """60 galaxies (a test input, not a model): z in 0.1-0.5, BGS-bright magnitudes, sizes
    0.3-1.5 arcsec; two rows are broken on purpose and one fails the colour cut."""
    rng = np.random.default_rng(3)
    n = 60
    z = rng.uniform(0.1, 0.5, n)
    r = rng.uniform(16.5, 19.4, n)
    rows = np.column_stack(
        [z, r + 0.8, r, r - 0.4, np.exp(rng.uniform(np.log(0.3), np.log(1.5), n))]
    )
    rows[5, 4] = np.nan
    rows[9, 0] = -1.0
    rows[12, 1] = rows[12, 2] + 5.0  # g - r = 5: not BGS Bright
    path = tmp_path_factory.mktemp("cat") / "cat.csv"
    np.savetxt(path, rows, delimiter=",", header="z,mag_g,mag_r,mag_z,r_half_arcsec", comments="")
    return path


def _config(catalogue, **kw):
    # cells of 5 mag x 0.1 in z: a 60-galaxy catalogue has too few per 0.1 mag x 0.01 cell
    # HSM: the runner's logic is the same for every measurer, and HSM compiles nothing
    base = dict(
        catalogue=str(catalogue),
        n_galaxies=14,
        chunk=4,
        seed=2,
        mag_cell=5.0,
        z_cell=0.1,
        measurer="hsm",
    )
    base.update(kw)
    return SizesConfig(**base)


# slow: two stamp runs (23 s); the chunk bookkeeping is tested in the default run by the validation resume test
@pytest.mark.slow
def test_kill_and_resume_gives_every_galaxy_once_and_identical_results(catalogue, tmp_path):
    cfg = _config(catalogue)
    calls = []

    def stop_after_two(total, done):
        def step(k):
            calls.append(k)
            if len(calls) == 2:
                raise KeyboardInterrupt  # killed between chunk files

        return step

    with pytest.raises(KeyboardInterrupt):
        run_sizes(cfg, tmp_path / "killed", workers=1, progress_factory=stop_after_two)
    assert len(list((tmp_path / "killed").glob("galaxies_*.npz"))) == 2
    (tmp_path / "killed" / ".partial_galaxies_x.npz").write_bytes(b"cut short")
    resumed = run_sizes(cfg, tmp_path / "killed", workers=1)
    straight = run_sizes(cfg, tmp_path / "straight", workers=1)
    parallel = run_sizes(_config(catalogue, chunk=3), tmp_path / "parallel", workers=2)
    a, b, c = (load_results(tmp_path / d) for d in ("killed", "straight", "parallel"))
    assert len(a["row"]) == 14 and len(set(a["row"].tolist())) == 14
    for key in ("row", "seed", "r_true_arcsec", "r_meas_arcsec", "ok"):
        np.testing.assert_array_equal(a[key], b[key])
        np.testing.assert_array_equal(c[key], b[key])
    assert (
        json.dumps(resumed["bins"]) == json.dumps(straight["bins"]) == json.dumps(parallel["bins"])
    )
    assert all(np.isfinite(bn["sigma_kappa_intrinsic"]) for bn in straight["bins"])
    assert (
        straight["dropped_rows"]["non-finite value"] == 1
        and straight["dropped_rows"]["z <= 0"] == 1
    )
    assert straight["failed_bgs_cut_or_z"] == 1 and straight["n_selected"] == 57
    # the measured size noise of bright, resolved galaxies is small, the stamps are kept
    assert all(bn["sigma_kappa_measured"] < 0.05 for bn in straight["bins"] if bn["n_obj"] > 0)
    with np.load(next((tmp_path / "straight").glob("stamps_*.npz"))) as f:
        assert any(k.startswith("image_") for k in f) and any(k.startswith("rms_") for k in f)
    assert (tmp_path / "straight" / "psf.npy").exists()


def test_an_edited_catalogue_is_refused_by_its_run_folder(catalogue, tmp_path):
    """The manifest holds the catalogue's SHA-256: editing the file in place and rerunning
    into the same folder is refused (the old measurements are not reused)."""
    from jaxdipole.errors import RunStateError

    cat = tmp_path / "cat.csv"
    cat.write_bytes(catalogue.read_bytes())
    cfg = _config(cat, n_galaxies=2, chunk=2)
    run_sizes(cfg, tmp_path / "run", workers=1)
    lines = cat.read_text().splitlines()
    lines[3] = lines[3].replace(lines[3].split(",")[-1], "0.77")
    cat.write_text("\n".join(lines) + "\n")
    with pytest.raises(RunStateError, match="catalogue_sha256"):
        run_sizes(cfg, tmp_path / "run", workers=1)


@pytest.mark.slow
def test_cli_sizes_and_forecast_with_its_sigma_kappa(catalogue, tmp_path, capsys):
    out = tmp_path / "s"
    assert (
        main(
            [
                "sizes",
                "--catalogue",
                str(catalogue),
                "--n-galaxies",
                "8",
                "--workers",
                "1",
                "--mag-cell",
                "5",
                "--z-cell",
                "0.1",
                "--response",
                "none",  # eta = 1: the forecast then reads sigma_kappa_total (the default,
                # the data response, is tests/sizes/test_estimators.py's)
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "sig_meas" in text and "sigma_kappa.json" in text and "5 figures" in text
    for name in (
        "sizes_distributions.png",
        "sizes_intrinsic_map.png",
        "sizes_intrinsic_z.png",
        "sizes_measured.png",
        "sizes_stamps.png",
    ):
        assert (out / name).stat().st_size > 0
    data = json.loads((out / "sigma_kappa.json").read_text())
    sig = [b["sigma_kappa_total"] for b in data["bins"]]
    assert (
        main(
            [
                "forecast",
                "--sigma-kappa",
                str(out / "sigma_kappa.json"),
                "--no-figures",
                "--out",
                str(tmp_path / "f"),
            ]
        )
        == 0
    )
    meta = json.loads((tmp_path / "f" / "forecast.json").read_text())
    np.testing.assert_allclose([b["sigma_kappa"] for b in meta["bins"]], sig, rtol=1e-12)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**data, "z_edges": [0.0, 0.1, 0.2, 0.3, 0.4]}))
    assert (
        main(["forecast", "--sigma-kappa", str(bad), "--no-figures", "--out", str(tmp_path / "g")])
        == 2
    )
    assert "has z_edges" in capsys.readouterr().err
    assert (
        main(
            [
                "sizes",
                "--catalogue",
                str(tmp_path / "none.csv"),
                "--out",
                str(tmp_path / "n"),
                "--no-progress",
            ]
        )
        == 2
    )
    assert "no such file" in capsys.readouterr().err and not (tmp_path / "n").exists()
    assert (
        main(
            [
                "sizes",
                "--catalogue",
                str(catalogue),
                "--n-galaxies",
                "9",
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 2
    )
    assert "n_galaxies: 8 on disk, 9 now" in capsys.readouterr().err


def test_dask_cluster_gives_the_same_results(catalogue, tmp_path):
    distributed = pytest.importorskip("distributed")
    cfg = _config(catalogue, n_galaxies=8)
    local = run_sizes(cfg, tmp_path / "local", workers=1)
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        remote = run_sizes(cfg, tmp_path / "dask", scheduler=cluster.scheduler_address)
    a, b = load_results(tmp_path / "local"), load_results(tmp_path / "dask")
    for key in ("row", "seed", "r_meas_arcsec", "ok"):
        np.testing.assert_array_equal(a[key], b[key])
    assert json.dumps(local["bins"]) == json.dumps(remote["bins"])


def test_missing_galsim_is_a_clear_error(monkeypatch, tmp_path, capsys):
    import sys

    monkeypatch.setitem(sys.modules, "galsim", None)  # what an install without '.[sizes]' sees
    assert main(["sizes", "--n-galaxies", "2", "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "pip install -e '.[sizes]'" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_galight_settings_are_checked_and_belong_to_the_run_identity(catalogue):
    """A bad galight mode or cutout names itself; both are part of what a resumed galight
    run must share (a 'paper' run cannot be resumed as 'polished'), and neither is for HSM."""
    with pytest.raises(ValueError, match="'galight_mode' = 'fast'"):
        _config(catalogue, galight_mode="fast")
    with pytest.raises(ValueError, match="'galight_cutout' = 1.5"):
        _config(catalogue, galight_cutout=1.5)
    polished, paper = (
        _config(catalogue, measurer="galight"),
        _config(catalogue, measurer="galight", galight_mode="paper"),
    )
    assert (
        polished.identity() != paper.identity()
        and polished.identity()["galight_mode"] == "polished"
    )
    assert _config(catalogue).identity() == _config(catalogue, galight_mode="paper").identity()
