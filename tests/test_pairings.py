"""Survey pairings: imaging descriptions, spectroscopic samples, pairings, and
`jaxdipole compare`."""

import copy
import json
import tomllib
from importlib import resources

import numpy as np
import pytest

import jaxdipole as jd
from jaxdipole.cli import main
from jaxdipole.compare.pairings import (
    PAIRINGS,
    load_pairing,
    measured_noise,
    pairing_from_dict,
    shipped_noise_table,
)
from jaxdipole.compare.samples import SAMPLES, load_sample
from jaxdipole.errors import ConfigError
from jaxdipole.sizes.imaging.descriptions import IMAGING, imaging_from_dict, load_imaging
from tests.tolerances import DEPTH_VS_PUBLISHED_MAG

galsim = pytest.importorskip("galsim")


def _toml(path):
    return tomllib.loads(resources.files("jaxdipole").joinpath(path).read_text())


@pytest.mark.parametrize("name", IMAGING)
def test_description_reproduces_its_published_depth(name):
    from jaxdipole.sizes.imaging.descriptions import check_published_depth

    f = load_imaging(name)
    assert f.imaging.name == name
    m = check_published_depth(f)  # the stage's own check (0.5 mag), and tighter here
    assert abs(m - f.depth.mag) < DEPTH_VS_PUBLISHED_MAG, (name, m, f.depth.mag)


def test_depth_formula_limits():
    from jaxdipole.sizes.imaging.photometry import limiting_magnitude, n_eff_pixels
    from jaxdipole.sizes.imaging.stamps import ImagingDescription

    # a Gaussian PSF: n_eff = 4 pi sigma^2 / p^2 = 2.266 (FWHM/p)^2 (SMTN-002); integrated
    # over a pixel it is the Gaussian of variance sigma^2 + p^2/12 (to the profile's
    # non-Gaussianity, < 1e-3 here)
    g = ImagingDescription(psf_model="gaussian", optics="none", seeing_fwhm_arcsec=1.0)
    sig2 = (1.0 / (2 * np.sqrt(2 * np.log(2)))) ** 2 + 0.2**2 / 12
    assert n_eff_pixels(g) == pytest.approx(4 * np.pi * sig2 / 0.2**2, rel=1e-3)
    # sky-limited scaling: 4x the visits is 0.75 mag deeper (1.25 log10 4), exactly when the
    # source's own Poisson term is negligible; here it costs < 0.01 mag
    deep = limiting_magnitude(g, n_visits=400.0) - limiting_magnitude(g, n_visits=100.0)
    assert deep == pytest.approx(1.25 * np.log10(4.0), abs=0.01)
    # aperture photometry of the same source is shallower than PSF-weighted photometry
    assert limiting_magnitude(g, photometry="aperture", aperture_diameter_arcsec=2.0) < (
        limiting_magnitude(g)
    )


def test_lsst_y1_r_band_has_the_r_band_visits():
    assert 15 <= load_imaging("lsst-y1").imaging.n_visits <= 25
    assert load_imaging("lsst-y1-paper").imaging.n_visits == 82.5
    assert load_imaging("lsst-y10").imaging.n_visits == 184.0


def _bad_imaging(change, drop=None):
    cfg = _toml("data/imaging/lsst-y1.toml")
    cfg = copy.deepcopy(cfg)
    change(cfg)
    if drop:
        node, key = drop
        (cfg if node is None else cfg[node]).pop(key)
    return cfg


@pytest.mark.parametrize(
    "change, drop, match",
    [
        (lambda c: c["psf"].update(fwhm_arcsec=-0.7), None, r"psf.fwhm_arcsec' = -0.7"),
        (lambda c: None, ("sources", "read_noise_e"), r"field 'read_noise_e' has no source"),
        (lambda c: None, ("sources", "psf.fwhm_arcsec"), r"'psf.fwhm_arcsec' has no source"),
        (lambda c: c.update(pixel_scale=0.2), None, r"unknown key 'pixel_scale'"),
        (lambda c: c["depth"].update(photometry="aperture"), None, r"aperture_diameter_arcsec"),
        (lambda c: c.update(sky_adu_per_arcsec2=1.0), None, r"exactly one of 'sky_mag"),
        (lambda c: c.update(n_visits=0.5), None, r"field 'n_visits' = 0.5"),
        (lambda c: c["psf"].update(model="moffat"), None, r"'psf.model' = 'moffat'"),
        (lambda c: c.update(exposures_per_visit=2.5), None, r"exposures_per_visit' = 2.5"),
    ],
)
def test_bad_imaging_descriptions_are_named(change, drop, match):
    with pytest.raises(ConfigError, match=match):
        imaging_from_dict(_bad_imaging(change, drop), "test.toml")


def test_samples_and_pairings_load():
    for name in SAMPLES:
        s = load_sample(name)
        assert s.name == name and len(s.dndz_per_deg2) == len(s.dndz_z_edges) - 1
    table = shipped_noise_table()
    for name in PAIRINGS:
        p = load_pairing(name)
        assert p.name == name
        for r in p.regions:
            meas, _ = measured_noise(table, r.imaging, p.sample.z_edges)
            assert np.all(np.isfinite(meas)) and np.all(meas > 0)
    # the required six pairings are all there
    for need in (
        "desi-bgs-x-lsst-y1",
        "desi-bgs-x-lsst-y10",
        "desi-bgs-x-legacy",
        "desi-bgs-x-des",
        "4most-bg-x-lsst-y1",
        "desi-lrg-x-lsst-y1",
    ):
        assert need in PAIRINGS


def test_shipped_noise_table_is_current():
    """The table was made with the descriptions as they are now: a changed file must be
    remeasured (python -m jaxdipole.data.make_imaging_noise)."""
    import dataclasses

    table = shipped_noise_table()
    assert set(table) == set(IMAGING)
    for name, row in table.items():
        desc = load_imaging(name).imaging.replace(sersic_n=1.5)
        assert row["imaging_numbers"] == json.loads(json.dumps(dataclasses.asdict(desc))), name
        assert f"--imaging {name}" in row["command"]


def test_worse_seeing_measures_sizes_worse_on_the_same_galaxies():
    """The size stage's sigma_kappa,measured (same mock galaxies, same noise seeds): every
    ground-based description with worse seeing than LSST is noisier in every bin."""
    table = shipped_noise_table()
    lsst = np.asarray(table["lsst-y1"]["sigma_kappa_measured"])
    for name in ("des-y6", "decals-dr10", "bass-mzls"):
        assert load_imaging(name).imaging.seeing_fwhm_arcsec > 0.73
        assert np.all(np.asarray(table[name]["sigma_kappa_measured"]) > lsst), name
    # more visits, same seeing: Y10 measures better than Y1
    assert np.all(np.asarray(table["lsst-y10"]["sigma_kappa_measured"]) < lsst)


def test_size_stage_measures_worse_in_worse_seeing_live():
    """The stage itself (stamps and the calibrated-moments measurer, no JAX fit to compile):
    the same 40 galaxies with the same noise seeds measure worse in BASS (1.5" seeing,
    0.454" pixels, 3 passes) than in LSST Y1. Measured: 0.003 against 0.018."""
    from jaxdipole.sizes.imaging.stamps import make_imaging, simulate_stamp
    from jaxdipole.sizes.measurers.methods import hsm_calibration, measure_hsm

    rng = np.random.default_rng(3)
    r_half = np.exp(rng.normal(np.log(1.2), 0.45, 40))  # the mock's median R, its scatter
    mag = rng.uniform(17.0, 19.5, 40)
    rms = {}
    for name in ("lsst-y1", "bass-mzls"):
        im = make_imaging(load_imaging(name).imaging)
        cal = hsm_calibration(im)
        frac = [
            measure_hsm(
                simulate_stamp(float(r), float(m), 100 + i, im).image, im, cal
            ).r_half_arcsec
            / r
            - 1
            for i, (r, m) in enumerate(zip(r_half, mag))
        ]
        rms[name] = float(np.sqrt(np.mean(np.square(frac))))
    assert rms["bass-mzls"] > 2 * rms["lsst-y1"], rms


def _pairing(**changes):
    cfg = _toml("data/pairings/desi-bgs-x-legacy.toml")
    cfg.update(changes)
    return cfg


def test_bad_pairings_are_named():
    big = _pairing()
    big["regions"][1]["area_deg2"] = 6000.0  # BASS covers 5,400
    with pytest.raises(
        ConfigError, match=r"'area_deg2' = 6000: larger than the footprint of imaging 'bass-mzls'"
    ):
        pairing_from_dict(big, "t.toml")
    wide = _pairing()
    wide["regions"][0]["area_deg2"] = 15000.0
    with pytest.raises(ConfigError, match=r"larger than the footprint of sample 'desi-bgs-bright'"):
        pairing_from_dict(wide, "t.toml")
    both = _pairing()
    both["regions"][0]["area_deg2"] = 9000.0
    both["regions"][1]["area_deg2"] = 5400.0
    with pytest.raises(ConfigError, match=r"add to 14400 deg\^2, more than the footprint"):
        pairing_from_dict(both, "t.toml")
    nosrc = _pairing()
    nosrc["regions"][0]["area_source"] = " "
    with pytest.raises(ConfigError, match=r"'area_deg2' has no source"):
        pairing_from_dict(nosrc, "t.toml")
    with pytest.raises(ConfigError, match=r"t.toml: field 'sample' = 'desi-elg': not a built-in"):
        pairing_from_dict(_pairing(sample="desi-elg"), "t.toml")
    unknown = _pairing()
    unknown["regions"][0]["imaging"] = "sdss"
    with pytest.raises(ConfigError, match=r"t.toml region 0: field 'imaging' = 'sdss'"):
        pairing_from_dict(unknown, "t.toml")
    nowhere = _pairing()
    nowhere["regions"][0]["footprint"] = "decals-north"
    with pytest.raises(ConfigError, match=r"region 0: field 'footprint' = 'decals-north': neither"):
        pairing_from_dict(nowhere, "t.toml")
    extra = _pairing()
    extra["regions"][1]["mask"] = "bass.txt"
    with pytest.raises(ConfigError, match=r"region 1: needs exactly the keys .* optionally footpr"):
        pairing_from_dict(extra, "t.toml")


def test_imaging_from_a_file_and_bad_imaging_option(tmp_path, capsys):
    src = resources.files("jaxdipole").joinpath("data/imaging/lsst-y1.toml").read_text()
    path = tmp_path / "my-lsst.toml"
    path.write_text(
        src.replace('name = "lsst-y1"', 'name = "my-lsst"').replace(
            "n_visits = 18.4", "n_visits = 36.8"
        )
    )
    mine = load_imaging(str(path))
    assert mine.imaging.name == "my-lsst" and mine.imaging.n_visits == 36.8
    assert mine.origin == str(path)
    assert main(["sizes", "--imaging", "sdss", "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert "'imaging' (--imaging) = 'sdss'" in err and "Traceback" not in err
    path.write_text(src.replace("[psf]", "[psf]\nfwhm = 0.7"))
    assert main(["sizes", "--imaging", str(path), "--out", str(tmp_path / "s")]) == 2
    assert "unknown key 'psf.fwhm'" in capsys.readouterr().err
    # a published depth the description's own numbers do not give (here 10 mag off)
    depth = src.split("[depth]")[1].split("mag = ")[1].split("\n")[0]
    path.write_text(src.replace(f"mag = {depth}", f"mag = {float(depth) + 10}", 1))
    assert main(["sizes", "--imaging", str(path), "--out", str(tmp_path / "d")]) == 2
    err = capsys.readouterr().err
    assert f"field 'depth.mag' = {float(depth) + 10!r}" in err and "mag away" in err, err
    assert "Traceback" not in err and not (tmp_path / "d" / "sizes_config.json").exists()


def test_cli_pairing_errors_are_one_line(capsys, tmp_path):
    assert main(["compare", "desi-bgs-x-nowhere", "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err
    assert "desi-bgs-x-nowhere" in err and "Traceback" not in err
    assert main(["forecast", "--pairing", "desi-bgs-x-legacy", "--out", str(tmp_path / "f")]) == 2
    assert "has 2 regions" in capsys.readouterr().err
    assert main(["compare", "--z-nodes", "4", "--out", str(tmp_path / "z")]) == 2
    assert "compare" in capsys.readouterr().err
    # compare's --footprint is each region's own, never one for all
    assert main(["compare", "--footprint", "des-decals", "--out", str(tmp_path / "p")]) == 2
    err = capsys.readouterr().err
    assert "--footprint own" in err and "Traceback" not in err
    # refused before any pairing is computed (the window needs the slab's depth)
    out = tmp_path / "own"
    assert main(["compare", "--footprint", "own", "--depth", "infinite", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "pairing 'desi-bgs-x-lsst-y1' region 'lsst-y1'" in err and "Traceback" not in err
    assert "'desi-lsst-proxy' with depth 'infinite'" in err
    assert not (out / "pairings").exists()
    assert main(["optimise", "--pairing", "desi-lrg-x-lsst-y1", "--out", str(tmp_path / "o")]) == 2
    assert "galaxy model" in capsys.readouterr().err
    # the footprint's windows belong to the regions seen through their own footprint
    xi1 = ["--footprint-xi1-window", "aligned-pair"]
    assert main(["compare", *xi1, "--out", str(tmp_path / "w")]) == 2
    err = capsys.readouterr().err
    assert "'footprint_xi1_window' (--footprint-xi1-window)" in err and "own" in err
    # a user file named like a built-in (or two pairings named alike) would share one
    # result file pairings/NAME.json: refused before the run folder is touched
    mine = tmp_path / "mine.toml"
    mine.write_text(
        resources.files("jaxdipole").joinpath("data/pairings/desi-bgs-x-des.toml").read_text()
    )
    out = tmp_path / "same"
    assert main(["compare", "desi-bgs-x-des", str(mine), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "both named 'desi-bgs-x-des'" in err and str(mine) in err and "Traceback" not in err
    assert not out.exists()


def test_compare_own_hands_its_windows_to_the_regions_with_a_footprint():
    """region_options: a region that names a footprint gets it with the run's windows of
    Xi_2 and Xi_1; a region without one keeps the run's options (no footprint)."""
    from jaxdipole.compare.run import CompareConfig, region_options

    config = CompareConfig(
        pairings=("desi-bgs-x-des",),
        footprint=jd.Footprint("own", xi2_window="aligned-pair", xi1_window="aligned-pair"),
    )
    des = load_pairing("desi-bgs-x-des")
    opts = region_options(config, des, des.regions[0])
    assert opts.footprint == jd.Footprint("des-decals", "aligned-pair", "aligned-pair")
    legacy = load_pairing("desi-bgs-x-legacy")
    assert region_options(config, legacy, legacy.regions[0]) == config.options
    assert config.identity({})["footprint_xi1_window"] == "aligned-pair"
    with pytest.raises(ConfigError, match=r"'footprint_window' = 'x'") as exc:
        CompareConfig(pairings=("desi-bgs-x-des",), footprint=jd.Footprint("own", "x"))
    assert exc.value.fields == ("footprint_window",)


@pytest.mark.slow
def test_compare_equals_the_forecasts_one_by_one(tmp_path, monkeypatch):
    """compare on two pairings (one of two regions) = forecast/fisher of each region's
    survey run on its own, combined by hand; a rerun reads the pairings from disk."""
    import jaxdipole.compare.run as crun
    from jaxdipole.compare.pairings import region_survey
    from jaxdipole.cosmology import PLANCK18_PAPER
    from jaxdipole.dipole.pipeline import forecast
    from jaxdipole.dipole.prepare import prepare
    from jaxdipole.fisher.matrix import add_priors, invert_fisher
    from jaxdipole.fisher.run import run_fisher

    out = tmp_path / "cmp"
    names = ["desi-bgs-x-lsst-y1", "desi-bgs-x-legacy"]
    assert main(["compare", *names, "--out", str(out), "--no-figures"]) == 0
    got = {r["pairing"]: r for r in json.loads((out / "compare.json").read_text())["pairings"]}
    table = shipped_noise_table()
    for name in names:
        p = load_pairing(name)
        snr2, fisher = 0.0, None
        for reg in p.regions:
            survey, _ = region_survey(p, reg, "optimal", PLANCK18_PAPER, table)
            snr2 = snr2 + forecast(survey).snr_bins ** 2
            st = run_fisher(prepare(survey), probes=("dipole",), growths=("gamma",))["sets"]
            st = st["gamma_dipole"]
            per = np.asarray(st["fisher_per_bin"]).sum(0)
            fisher = per if fisher is None else fisher + per
        sig_g = invert_fisher(add_priors(fisher, st["names"], st["priors"]), st["names"])
        np.testing.assert_allclose(got[name]["snr_bins"], np.sqrt(snr2), rtol=1e-10)
        assert got[name]["sigma_gamma"] == pytest.approx(sig_g.marginal[0], rel=1e-10)
    # the one-region pairing is what `forecast --pairing` runs
    assert (
        main(["forecast", "--pairing", names[0], "--no-figures", "--out", str(tmp_path / "f")]) == 0
    )
    fc = json.loads((tmp_path / "f" / "forecast.json").read_text())
    assert fc["total_snr_combined"] == pytest.approx(got[names[0]]["snr_total"], rel=1e-10)
    # resume: nothing is recomputed
    monkeypatch.setattr(crun, "compare_pairing", lambda *a, **k: pytest.fail("recomputed"))
    assert main(["compare", *names, "--out", str(out), "--no-figures"]) == 0
    # other settings in the same folder are refused, naming the setting
    assert main(["compare", *names, "--out", str(out), "--estimator", "optimal-sigma-v"]) == 2
    # an edited pairing of the same name is recomputed: half the area, S/N / sqrt(2)
    monkeypatch.undo()
    text = resources.files("jaxdipole").joinpath(f"data/pairings/{names[0]}.toml").read_text()
    edited = tmp_path / "edited.toml"
    edited.write_text(text.replace("area_deg2 = 5900.0", "area_deg2 = 2950.0"))
    assert main(["compare", str(edited), "--out", str(out), "--no-figures"]) == 0
    half = json.loads((out / "pairings" / f"{names[0]}.json").read_text())
    assert half["snr_total"] == pytest.approx(got[names[0]]["snr_total"] / np.sqrt(2), rel=1e-10)
    # a result file that lost a key (or had a value edited) is computed again, not a KeyError
    damaged = out / "pairings" / f"{names[1]}.json"
    whole = json.loads(damaged.read_text())
    damaged.write_text(json.dumps({k: v for k, v in whole.items() if k != "snr_total"}))
    assert main(["compare", *names, "--out", str(out), "--no-figures"]) == 0
    assert json.loads(damaged.read_text()) == whole


# slow: four region forecasts with Fisher matrices, two through a footprint (50 s)
@pytest.mark.slow
def test_compare_own_footprint_is_the_regions_forecast_through_it(tmp_path):
    """`compare --footprint own`: a region whose file names a footprint is the forecast of
    its survey with that footprint (its area, its window), to 1e-10; a pairing whose regions
    name none is the slab's, unchanged; both recorded."""
    from jaxdipole.compare.pairings import region_survey
    from jaxdipole.cosmology import PLANCK18_PAPER
    from jaxdipole.dipole.pipeline import forecast

    names = ["desi-bgs-x-des", "desi-bgs-x-legacy"]
    runs = {}
    for mode in ("own", None):
        out = tmp_path / str(mode)
        extra = ["--footprint", mode] if mode else []
        assert main(["compare", *names, *extra, "--out", str(out), "--no-figures"]) == 0
        summary = json.loads((out / "compare.json").read_text())
        assert summary["settings"]["footprint"] == mode
        runs[mode] = {r["pairing"]: r for r in summary["pairings"]}
    des = runs["own"]["desi-bgs-x-des"]
    p = load_pairing("desi-bgs-x-des")
    survey, _ = region_survey(p, p.regions[0], "optimal", PLANCK18_PAPER, shipped_noise_table())
    fc = forecast(survey, footprint="des-decals")
    np.testing.assert_allclose(des["snr_bins"], fc.snr_bins, rtol=1e-10)
    assert des["regions"][0]["footprint"] == "des-decals"
    assert des["area_deg2"] == pytest.approx(1171.76, abs=0.01)  # the footprint's, not 1176
    assert des["snr_total"] < runs[None]["desi-bgs-x-des"]["snr_total"]
    legacy = runs["own"]["desi-bgs-x-legacy"]
    assert [r["footprint"] for r in legacy["regions"]] == [None, None]
    np.testing.assert_allclose(
        legacy["snr_bins"], runs[None]["desi-bgs-x-legacy"]["snr_bins"], rtol=1e-12
    )


@pytest.mark.slow
def test_computed_sample_numbers_are_the_scripts():
    from jaxdipole.data import make_samples

    d, b = make_samples.rescaled(make_samples.FAINT_R_MAX)
    s = load_sample("desi-bgs-bright-faint")
    np.testing.assert_allclose(s.dndz_per_deg2, d, atol=0.051)
    assert s.bias_b0 == pytest.approx(b, abs=5e-5)
    d, b = make_samples.crs_bg()
    s = load_sample("4most-crs-bg")
    np.testing.assert_allclose(s.dndz_per_deg2, d, atol=0.051)
    assert s.bias_b0 == pytest.approx(b, abs=5e-4)


@pytest.mark.slow
def test_des_overlap_is_the_footprint_monte_carlo():
    """The DESI x DES area is the DES n DECaLS Monte Carlo of data/make_overlaps.py (rerun
    with a tenth of the points: error ~11 deg^2), and DES's own polygon gives about its
    published 5,000 deg^2."""
    from jaxdipole.data.make_overlaps import overlaps

    got = overlaps(400_000, seed=1)
    area, err = got["des_and_decals"]
    assert abs(load_pairing("desi-bgs-x-des").area_deg2 - area) < 4 * err
    assert got["des"][0] == pytest.approx(5000.0, rel=0.05)
