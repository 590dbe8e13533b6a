"""Size-noise stage: catalogue reading and cleaning, BGS cut, intrinsic and measured scatter."""

import math

import numpy as np
import pytest

from jaxdipole.galaxies.catalogue import (
    COLUMNS,
    COSMODC2,
    Catalogue,
    bgs_bright,
    clean,
    read_catalogue,
)
from jaxdipole.sizes.estimators.scatter import fine_curve, intrinsic_scatter, measured_scatter
from jaxdipole.survey import ConfigError


def _write_csv(path, names, rows):
    path.write_text(
        ",".join(names) + "\n" + "\n".join(",".join(str(v) for v in r) for r in rows) + "\n"
    )


def test_read_csv_with_cosmodc2_names_and_errors(tmp_path):
    rows = [[0.15, 19.8, 19.0, 18.5, 0.9], [0.32, 20.1, 19.3, 18.9, 0.5]]
    p = tmp_path / "dc2.csv"
    _write_csv(p, [COSMODC2[c] for c in COLUMNS], rows)
    cat = read_catalogue(p, "cosmodc2")
    assert (
        len(cat) == 2
        and cat.mag_r.tolist() == [19.0, 19.3]
        and cat.r_half_arcsec.tolist() == [0.9, 0.5]
    )
    with pytest.raises(ConfigError, match=r"column\(s\) \['z'"):
        read_catalogue(p)  # identity mapping: the file has cosmoDC2 names
    with pytest.raises(ConfigError, match="mapping 'dc3'"):
        read_catalogue(p, "dc3")
    with pytest.raises(ConfigError, match="unknown format '.txt'"):
        (tmp_path / "x.txt").write_text("z\n1\n")
        read_catalogue(tmp_path / "x.txt")
    with pytest.raises(ConfigError, match="no such file"):
        read_catalogue(tmp_path / "nope.csv")


def test_read_fits_and_hdf5_when_available(tmp_path):
    data = {c: np.array([0.2, 0.3]) if c == "z" else np.array([19.0, 19.2]) for c in COLUMNS}
    try:
        from astropy.table import Table

        Table(data).write(tmp_path / "c.fits")
        assert read_catalogue(tmp_path / "c.fits").z.tolist() == [0.2, 0.3]
    except ImportError:
        pass
    try:
        import h5py

        with h5py.File(tmp_path / "c.h5", "w") as f:
            for k, v in data.items():
                f[k] = v
        assert read_catalogue(tmp_path / "c.h5").mag_r.tolist() == [19.0, 19.2]
    except ImportError:
        pass


def test_clean_counts_every_dropped_row():
    z = np.array([0.1, np.nan, -0.1, 0.2, 0.3, 0.25, 0.3])
    r = np.array([1.0, 1.0, 1.0, 0.0, 1.0, 1.0, 1.0])
    mag = np.array([19.0, 19.0, 19.0, 19.0, 99.0, 18.0, 18.0])
    sv = np.array([np.nan, 200.0, 200.0, 200.0, 200.0, 180.0, -5.0])  # NaN: not measured
    cat = Catalogue(z=z, mag_g=mag, mag_r=mag, mag_z=mag, r_half_arcsec=r, sigma_v_km_s=sv)
    kept, dropped = clean(cat)
    assert len(kept) == 2 and kept.z.tolist() == [0.1, 0.25]
    assert kept.sigma_v_km_s[1] == 180.0 and np.isnan(kept.sigma_v_km_s[0])
    assert dropped == {
        "non-finite value": 1,
        "z <= 0": 1,
        "r_half_arcsec <= 0": 1,
        "r_half_arcsec > 120": 0,
        "sigma_v_km_s <= 0": 1,
        "magnitude outside (0, 40)": 1,
    }
    assert len(kept) + sum(dropped.values()) == len(cat)


def test_bgs_bright_cut():
    r = np.array([19.4, 19.6, 19.0, 19.0, 19.0])
    g = r + np.array([0.5, 0.5, 4.5, 0.5, 0.5])
    zz = r - np.array([0.3, 0.3, 0.3, -1.5, 0.3])
    cat = Catalogue(z=np.full(5, 0.2), mag_g=g, mag_r=r, mag_z=zz, r_half_arcsec=np.ones(5))
    assert bgs_bright(cat).tolist() == [True, False, False, False, True]


def _lognormal_catalogue(rng, n, s_by_mag):
    """Galaxies at z in (0.1, 0.3) with ln R ~ N(0, s^2), s set by the magnitude cell."""
    mags = rng.choice(list(s_by_mag), n)
    s = np.array([s_by_mag[m] for m in mags])
    r = np.exp(rng.normal(0.0, s))
    mag_r = mags + rng.uniform(0.0, 0.1, n)
    z = rng.uniform(0.1, 0.3, n)
    return Catalogue(z=z, mag_g=mag_r + 0.7, mag_r=mag_r, mag_z=mag_r - 0.4, r_half_arcsec=r)


def test_intrinsic_scatter_lognormal_law():
    """ln R ~ N(0, s^2): std(ln R) -> s and std(R)/mean(R) -> sqrt(exp(s^2) - 1), to the
    sampling error of ~2e5 galaxies spread over 20 z cells (relative ~1e-2 per cell, ~3e-3
    per bin)."""
    rng = np.random.default_rng(4)
    s = 0.2 * math.log(10)  # 0.2 dex
    cat = _lognormal_catalogue(rng, 200_000, {18.0: s})
    res = intrinsic_scatter(cat, [0.1, 0.2, 0.3], mag_edges=[18.0, 18.1])
    np.testing.assert_allclose(res.sigma_lnr, s, rtol=0.01)
    np.testing.assert_allclose(res.sigma_ratio, math.sqrt(math.exp(s**2) - 1), rtol=0.02)
    assert res.n_galaxies.sum() == len(cat)
    zf, curve = fine_curve(res)
    assert len(zf) == 20 and np.all(np.abs(curve / math.sqrt(math.exp(s**2) - 1) - 1) < 0.06)


def test_intrinsic_scatter_is_count_weighted_over_cells():
    rng = np.random.default_rng(5)
    s1, s2 = 0.3, 0.6
    cat = _lognormal_catalogue(rng, 120_000, {18.0: s1, 19.0: s2})
    res = intrinsic_scatter(cat, [0.1, 0.3], mag_edges=[18.0, 18.1, 19.0, 19.1])
    n1 = np.sum(cat.mag_r < 18.5)
    n2 = len(cat) - n1
    expect = math.sqrt((n1 * s1**2 + n2 * s2**2) / (n1 + n2))
    assert res.sigma_lnr[0] == pytest.approx(expect, rel=0.01)


def test_measured_scatter_definitions():
    z = np.array([0.15, 0.15, 0.15, 0.25])
    r_true = np.array([1.0, 2.0, 1.0, 0.5])
    r_meas = np.array([1.1, 1.8, np.nan, 0.5])
    ok = np.isfinite(r_meas)
    rows = measured_scatter(z, r_true, r_meas, ok, [0.1, 0.2, 0.3])
    n, failed, sig, bias = rows[0]
    assert (n, failed) == (3, 1)
    assert sig == pytest.approx(math.sqrt((0.1**2 + 0.1**2) / 2))
    assert bias == pytest.approx((0.1 - 0.2) / 2)
    assert rows[1][2] == 0.0 and rows[1][1] == 0


def test_lf_counts_example_is_consistent():
    """The example's cited K-correction is -2.5 log10(1 + z0) at its reference z0 = 0.1 (the
    0.1r convention), and its count integral is positive and finite in every bin."""
    import runpy
    from pathlib import Path

    mod = runpy.run_path(
        str(Path(__file__).resolve().parents[2] / "examples" / "bgs_counts_from_lf.py")
    )
    assert mod["k_correction"](0.1) == pytest.approx(-2.5 * math.log10(1.1), abs=1e-6)
    c = mod["counts_per_deg2_per_dz"](mod["LFS"]["Blanton+03"], n_z=400)
    assert c.shape == (5,) and np.all(np.isfinite(c) & (c > 0))


@pytest.fixture(scope="module")
def mock():
    from jaxdipole.galaxies.mock import bgs_mock

    return bgs_mock(seed=1, area_deg2=60.0)


# slow: the mock draw costs 13 s cold
@pytest.mark.slow
def test_mock_counts_follow_its_luminosity_function(mock):
    """Galaxies drawn per z bin against the LF integral: within 4 Poisson sigma."""
    from jaxdipole.galaxies.mock import counts_per_deg2

    edges = (0.1, 0.2, 0.3, 0.4, 0.5)
    expect = counts_per_deg2(z_edges=edges) * 0.1 * 60.0
    got = np.histogram(mock.z, bins=edges)[0]
    assert np.all(np.abs(got - expect) < 4 * np.sqrt(expect))
    assert np.all(mock.mag_r < 19.5) and mock.has("mag_z") and mock.has("mag_g")


# slow: 7 s cold
@pytest.mark.slow
def test_mock_counts_within_20pct_of_fdr_and_the_stored_calibration_is_the_fit():
    """The required check: r < 19.5 counts within 20% of the DESI FDR dN/dz in each paper
    bin. With Loveday et al.'s own phi* and Q the model misses it above z = 0.3; the data
    file's (phi*, Q) must be what fit_to_fdr() returns (to the 4 decimals stored)."""
    from jaxdipole.galaxies.mock import (
        counts_vs_fdr,
        fit_to_fdr,
        load_mock_params,
        with_published_lf,
    )

    params = load_mock_params()
    _, _, ratio = counts_vs_fdr(params)
    assert np.all(np.abs(ratio - 1) < 0.2), ratio
    _, _, published = counts_vs_fdr(with_published_lf(params))
    assert published[3] > 1.5  # the reason for the calibration (docs/sizes.md)
    log_phi, q = fit_to_fdr(params)
    lf = params["luminosity_function"]
    assert abs(log_phi - lf["log10_phi_star_h3_mpc3"]) < 1e-4 and abs(q - lf["Q"]) < 1e-4


# slow: the mock draw costs 13 s cold
@pytest.mark.slow
def test_mock_intrinsic_scatter_and_cuts(mock):
    """std(R)/mean(R) in the mock's (m_r, z) cells against the model's analytic red/blue
    log-normal mixture (selection.py): within 0.04, since the cells hold red and blue
    galaxies at one apparent m_r (absolute M differing by their K-corrections) while the
    model mixes them at one M; within 0.3-0.6 as the issue asks; std(ln R) below it, as
    for any log-normal mixture of this width."""
    from jaxdipole.cosmology import PLANCK18_PAPER
    from jaxdipole.galaxies import selection
    from jaxdipole.galaxies.catalogue import bgs_bright, cuts_applied
    from jaxdipole.galaxies.mock import load_mock_params

    edges = [0.1, 0.2, 0.3, 0.4, 0.5]
    sel = mock.take(bgs_bright(mock) & (mock.z >= 0.1) & (mock.z < 0.5))
    res = intrinsic_scatter(sel, edges)
    model = selection.bin_statistics(
        selection.model_arrays(load_mock_params()), PLANCK18_PAPER, np.asarray(edges), 19.5
    )
    assert np.all((res.sigma_ratio > 0.3) & (res.sigma_ratio < 0.6))
    np.testing.assert_allclose(res.sigma_ratio, np.asarray(model.sigma_kappa_intrinsic), atol=0.04)
    assert np.all(res.sigma_lnr < res.sigma_ratio)
    assert cuts_applied(sel) == ["r < 19.5", "-1 < g-r < 4", "-1 < r-z < 4"]


# slow: the mock draw costs 13 s cold
@pytest.mark.slow
def test_mock_r_z_follows_its_table_and_the_colour_cuts_remove_nothing(mock):
    """The mock's r - z about the [r_z] relation: mean residual within 4 sigma of 0 and rms
    within 10% of the table's scatter per 0.1 in z. The BGS colour cuts exist to remove
    artefacts: they keep every mock galaxy (the [r_z] library spans r - z = -0.01 to 2.05)."""
    from jaxdipole.galaxies.catalogue import bgs_bright
    from jaxdipole.galaxies.mock import load_mock_params

    t = load_mock_params()["r_z"]
    g_r, r_z = mock.mag_g - mock.mag_r, mock.mag_r - mock.mag_z
    resid = (
        r_z
        - np.interp(mock.z, t["z"], t["intercept"])
        - np.interp(mock.z, t["z"], t["slope"]) * g_r
    )
    for lo in (0.1, 0.2, 0.3, 0.4):
        m = (mock.z >= lo) & (mock.z < lo + 0.1)
        want = np.sqrt(np.mean(np.interp(mock.z[m], t["z"], t["scatter"]) ** 2))
        assert abs(resid[m].mean()) < 4 * want / np.sqrt(m.sum())
        assert abs(resid[m].std() / want - 1) < 0.1
    assert np.all(bgs_bright(mock) == (mock.mag_r < 19.5))
    assert -1 < r_z.min() and r_z.max() < 4


@pytest.mark.slow
def test_r_z_table_is_what_its_script_makes(capsys):
    """Rerun jaxdipole/data/make_rz_colour.py (needs kcorrect and astropy, not dependencies)
    and compare with the stored [r_z] table to its 4 printed decimals."""
    pytest.importorskip("kcorrect")
    import importlib.util
    import tomllib
    from pathlib import Path

    from jaxdipole.galaxies.mock import load_mock_params

    path = Path(__file__).resolve().parents[2] / "jaxdipole" / "data" / "make_rz_colour.py"
    spec = importlib.util.spec_from_file_location("make_rz_colour", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mod.main()
    made = tomllib.loads(
        "\n".join(ln for ln in capsys.readouterr().out.splitlines() if not ln.startswith("#"))
    )["r_z"]
    stored = load_mock_params()["r_z"]
    for key in ("z", "intercept", "slope", "scatter"):
        np.testing.assert_allclose(made[key], stored[key], atol=1e-4)
