"""The survey-format conversions (jaxdipole/formats, docs/formats.md) on synthetic files in
the surveys' exact schemas (survey_fixtures.py): each conversion checked against what the
fixture planted and against an independent route (TARGETID by Python integers, AB
magnitudes by astropy.units, the radius from Tractor's own ellipse basis)."""

import json

import astropy.units as u
import numpy as np
import pytest
from survey_fixtures import objects, targetids, write_clustering, write_photometry

from jaxdipole._tables import read_columns
from jaxdipole.cli import main
from jaxdipole.errors import ConfigError
from jaxdipole.formats import (
    ab_magnitude,
    decode_targetid,
    encode_targetid,
    half_light_radius,
    join_on_targetid,
)
from jaxdipole.galaxies.catalogue import read_catalogue
from jaxdipole.sky.catalogues import read_sky_catalogue


def test_targetid_is_desitargets_bit_layout():
    rng = np.random.default_rng(1)
    rel, brick, obj = (
        rng.integers(0, 2**16, 50),
        rng.integers(0, 2**20, 50),
        rng.integers(0, 2**22, 50),
    )
    t = encode_targetid(rel, brick, obj)
    np.testing.assert_array_equal(t, targetids(rel, brick, obj))
    back = decode_targetid(t)
    for name, v in (("release", rel), ("brickid", brick), ("objid", obj)):
        np.testing.assert_array_equal(back[name], v)
    with pytest.raises(ConfigError, match="BRICKID = 1048576"):
        encode_targetid([9010], [2**20], [0])


def test_ab_magnitudes_are_astropys():
    """A nanomaggy is 1e-9 of the AB zero-point flux density (AB 22.5; astropy's
    ``ABflux``, about 3.631 microjansky); the magnitude is of FLUX / MW_TRANSMISSION
    (extinction-corrected). float64 arithmetic: agreement to 1e-9 mag."""
    rng = np.random.default_rng(2)
    flux, trans = rng.uniform(1.0, 1e4, 100), rng.uniform(0.5, 1.0, 100)
    want = ((flux / trans) * 1e-9 * u.ABflux).to(u.ABmag).value
    np.testing.assert_allclose(ab_magnitude(flux, trans), want, rtol=0, atol=1e-9)
    assert np.isnan(ab_magnitude([0.0, -1.0, 5.0], [1.0, 1.0, 0.0])).all()


def test_circularised_radius_is_the_tractor_ellipses_geometric_mean():
    """Tractor's EllipseE maps the unit circle by G = r [[cos/ab, sin], [-sin/ab, cos]],
    ab = (1 + e) / (1 - e): its semi-axes are G's singular values, and the circularised
    radius sqrt(a b) = sqrt|det G|; the major axis is r itself."""
    rng = np.random.default_rng(3)
    r, e1, e2 = rng.uniform(0.3, 8.0, 200), rng.uniform(-0.6, 0.6, 200), rng.uniform(-0.6, 0.6, 200)
    want_circ, want_major = [], []
    for ri, a, b in zip(r, e1, e2):
        e, theta = np.hypot(a, b), np.arctan2(b, a) / 2
        ab = (1 + e) / (1 - e)
        ct, st = np.cos(theta), np.sin(theta)
        g = ri * np.array([[ct / ab, st], [-st / ab, ct]])
        s = np.linalg.svd(g, compute_uv=False)
        want_major.append(s[0])
        want_circ.append(np.sqrt(s[0] * s[1]))
    np.testing.assert_allclose(half_light_radius(r, e1, e2), want_circ, rtol=1e-12)
    np.testing.assert_allclose(half_light_radius(r, e1, e2, "major"), want_major, rtol=1e-12)


def _survey(tmp_path, n=400):
    """Photometry in a Tractor and a sweep file, a clustering catalogue in two caps holding
    two thirds of the objects plus ten targets the photometry does not have."""
    truth = objects(n, seed=4)
    rows = np.arange(n)
    phot = [
        write_photometry(tmp_path / "tractor-1550p025.fits", truth, rows[: n // 2], upper=False),
        write_photometry(tmp_path / "sweep-150p000-160p005.fits", truth, rows[n // 2 :], upper=True),
    ]  # fmt: skip
    tid = targetids(truth["release"], truth["brickid"], truth["objid"])
    rng = np.random.default_rng(5)
    spec_rows = rng.permutation(n)[: 2 * n // 3]
    orphans = targetids([9012] * 10, np.arange(10) + 1, np.arange(10))
    ids = np.concatenate([tid[spec_rows], orphans])
    z = rng.uniform(0.05, 0.5, len(ids))
    ra, dec = rng.uniform(150, 160, len(ids)), rng.uniform(0, 5, len(ids))
    half = len(ids) // 2
    spec = [
        write_clustering(tmp_path / "BGS_BRIGHT_NGC_clustering.dat.fits", ids[:half], z[:half], ra[:half], dec[:half], 6),
        write_clustering(tmp_path / "BGS_BRIGHT_SGC_clustering.dat.fits", ids[half:], z[half:], ra[half:], dec[half:], 7),
    ]  # fmt: skip
    return truth, tid, spec_rows, ids, z, phot, spec


def test_desi_legacy_conversion_is_what_was_planted(tmp_path, capsys):
    truth, tid, spec_rows, ids, z, phot, spec = _survey(tmp_path)
    out = tmp_path / "galaxies.fits"
    argv = ["convert", "--from", "desi-legacy", "--clustering", *map(str, spec)]
    assert main([*argv, "--photometry", *map(str, phot), "--out", str(out)]) == 0
    # the expected survivors, cut by cut, from the truth
    frac_m, frac_f = truth["fracmasked"].max(axis=0), truth["fracflux"].max(axis=0)
    good = np.isin(truth["type"], ["REX", "EXP", "DEV", "SER"])
    masked = (truth["maskbits"].astype(int) & ((1 << 1) | (1 << 12) | (1 << 13))) != 0
    keep = good & ~masked & (frac_m < 0.4) & (frac_f < 5.0)
    expect = spec_rows[keep[spec_rows]]  # in the clustering catalogue's order
    cat = read_catalogue(out)
    assert len(cat) == len(expect)
    got_ids = read_columns(out, ["targetid"], dtype=None)["targetid"]
    np.testing.assert_array_equal(got_ids, tid[expect])
    np.testing.assert_array_equal(cat.z, z[: len(spec_rows)][keep[spec_rows]])
    for b in "grz":  # float32 fluxes: 1e-5 mag
        np.testing.assert_allclose(getattr(cat, f"mag_{b}"), truth["mag"][b][expect], atol=1e-5)
    e = np.hypot(truth["e1"], truth["e2"]).astype(float)[expect]
    r_circ = truth["shape_r"].astype(float)[expect] * np.sqrt((1 - e) / (1 + e))
    np.testing.assert_allclose(cat.r_half_arcsec, r_circ, rtol=1e-6)
    record = json.loads(out.with_name("galaxies.fits.json").read_text())
    dropped = record["dropped"]
    assert dropped["photometry: type PSF or DUP"] == int((~good).sum())
    assert dropped["photometry: MASKBITS 1,12,13"] == int((good & masked).sum())
    assert dropped["clustering: TARGETID not among the kept photometric galaxies"] == len(
        ids
    ) - len(expect)
    assert [len(x["sha256"]) for x in record["inputs"]["photometry"]] == [64, 64]
    assert record["options"]["radius"] == "circularised"
    assert "dropped" in capsys.readouterr().out


def test_fkp_weights_from_nx_are_one_over_one_plus_nx_p0(tmp_path):
    """--fkp-p0 P0: WEIGHT x 1 / (1 + NX P0) from each file's NX, whatever its WEIGHT_FKP
    column (the fixture's was made with P0 = 7000, so 7000 reproduces it)."""
    *_, spec = _survey(tmp_path)
    from astropy.io import fits

    with fits.open(spec[0]) as h:
        d = h["LSS"].data
        w, nx, fkp = (np.asarray(d[k], dtype=float) for k in ("WEIGHT", "NX", "WEIGHT_FKP"))
    for p0, want in ((7000.0, w * fkp), (2500.0, w / (1 + nx * 2500.0))):
        out = tmp_path / f"n{p0:g}.fits"
        argv = ["convert", "--from", "desi-lss", "--files", str(spec[0]), "--out", str(out)]
        assert main([*argv, "--fkp-p0", str(p0)]) == 0
        np.testing.assert_allclose(read_sky_catalogue(out, "numbers").weight, want, rtol=1e-14)
    record = json.loads((tmp_path / "n2500.fits.json").read_text())
    assert record["options"]["fkp_p0"] == 2500.0 and "NX 2500" in record["weight"]


@pytest.mark.parametrize("suffix", [".fits", ".csv"])
def test_desi_lss_conversion_is_the_caps_with_their_weights(tmp_path, suffix):
    """The caps concatenated in the order given, weight WEIGHT x WEIGHT_FKP, a TARGETID
    above 2^53 exact in either format; the result is a catalogue measure reads."""
    *_, spec = _survey(tmp_path)
    out = tmp_path / f"numbers{suffix}"
    assert (
        main(["convert", "--from", "desi-lss", "--files", *map(str, spec), "--out", str(out)]) == 0
    )
    want = {k: [] for k in ("TARGETID", "Z", "WEIGHT", "WEIGHT_FKP")}
    from astropy.io import fits

    for p in spec:
        with fits.open(p) as h:
            for k in want:
                want[k].append(np.asarray(h["LSS"].data[k]))
    want = {k: np.concatenate(v) for k, v in want.items()}
    cat = read_sky_catalogue(out, "numbers")
    np.testing.assert_allclose(cat.weight, want["WEIGHT"] * want["WEIGHT_FKP"], rtol=1e-15)
    np.testing.assert_array_equal(cat.z, want["Z"])
    ids = read_columns(out, ["targetid"], dtype=None)["targetid"]
    assert ids.max() > 2**53
    np.testing.assert_array_equal(ids, want["TARGETID"])


def test_conversion_refusals_name_what_is_wrong(tmp_path, capsys):
    truth, tid, spec_rows, ids, z, phot, spec = _survey(tmp_path, n=60)
    no_fkp = write_clustering(tmp_path / "BGS_BRIGHT_NGC_0_clustering.ran.fits", ids[:5], z[:5], z[:5], z[:5], 8, fkp=False)  # fmt: skip
    cases = [
        (["--from", "desi-lss", "--files", str(no_fkp), "--out", "r.fits"],
         "no WEIGHT_FKP column for 'weighting' (--weighting) = 'fkp'"),
        (["--from", "desi-lss", "--files", str(spec[0]), "--out", "r.txt"], "a .fits or .csv file"),
        (["--from", "desi-legacy", "--files", str(spec[0]), "--out", "g.fits"], "'files' (--files) is not read"),
        (["--from", "desi-lss", "--files", str(spec[0]), "--radius", "major", "--out", "r.fits"],
         "'radius' (--radius) is not read"),
        (["--from", "desi-lss", "--files", str(spec[0]), "--fkp-p0", "-1", "--out", "r.fits"],
         "'fkp_p0' (--fkp-p0) = -1.0: a positive P0"),
        (["--from", "desi-legacy", "--clustering", str(spec[0]), "--photometry", str(spec[0]), "--out", "g.fits"],
         "column(s) ['RELEASE'"),
        (["--from", "desi-legacy", "--clustering", str(spec[0]), str(spec[0]), "--photometry", *map(str, phot),
          "--out", "g.fits"], "repeated TARGETIDs"),
        (["--from", "desi-legacy", "--clustering", str(spec[0]), "--photometry", *map(str, phot),
          "--maskbits", "1,x", "--out", "g.fits"], "'maskbits' (--maskbits) = '1,x'"),
    ]  # fmt: skip
    for argv, words in cases:
        assert main(["convert", *argv]) == 2, argv
        err = capsys.readouterr().err
        assert words in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err


def test_join_keeps_the_left_order_and_only_common_ids():
    left, right = np.array([5, 3, 9, 1]), np.array([1, 2, 3, 4, 5])
    i, j = join_on_targetid(left, right, ("left", "right"))
    np.testing.assert_array_equal(i, [0, 1, 3])
    np.testing.assert_array_equal(right[j], left[i])


def test_nanojansky_magnitudes_are_astropys():
    """31.4 - 2.5 log10(f / nJy) against astropy's AB magnitude of f nJy: astropy's zero
    point is 10^(-48.6 / 2.5) erg/s/cm^2/Hz (3630.8 Jy), 31.4 rounds 3631 Jy's; they agree to
    1e-4 mag."""
    from jaxdipole.formats import nanojansky_magnitude

    f = np.geomspace(1e2, 1e7, 50)
    want = (f * u.nJy).to(u.ABmag).value
    np.testing.assert_allclose(nanojansky_magnitude(f), want, rtol=0, atol=1e-4)
    assert np.isnan(nanojansky_magnitude([0.0, -3.0])).all()


def test_moments_radius_of_a_galsim_gaussian_through_its_psf():
    """GalSim draws a sheared Gaussian galaxy (circularised half-light radius R) convolved
    with a Gaussian PSF, and the PSF alone, on 0.2" pixels; their second moments from the
    images (for Gaussians the adaptive moments are the moments) give R back to 1e-3 (the
    pixelisation), and a galaxy smaller than nothing is refused as unresolved."""
    import galsim

    from jaxdipole.formats import moments_radius

    scale = 0.2

    def moments(prof):
        img = prof.drawImage(nx=160, ny=160, scale=scale).array
        y, x = np.mgrid[: img.shape[0], : img.shape[1]]
        w = img / img.sum()
        mx, my = (w * x).sum(), (w * y).sum()
        return (
            (w * (x - mx) ** 2).sum(),
            (w * (y - my) ** 2).sum(),
            (w * (x - mx) * (y - my)).sum(),
        )

    psf = galsim.Gaussian(fwhm=0.8)
    for r, g1, g2 in ((0.6, 0.0, 0.0), (1.2, 0.2, -0.1), (2.0, -0.3, 0.25)):
        gal = galsim.Gaussian(half_light_radius=r).shear(g1=g1, g2=g2)
        got = moments_radius(*moments(galsim.Convolve(gal, psf)), *moments(psf), scale)
        assert got == pytest.approx(r, rel=1e-3), (r, got)
    assert np.isnan(moments_radius(1.0, 1.0, 0.0, 1.2, 1.2, 0.0, scale))


def test_sky_match_takes_the_nearest_within_the_radius_and_drops_shared_objects():
    from jaxdipole.formats import match_on_sky

    arc = 1 / 3600
    ra1 = np.array([10.0, 20.0, 30.0, 30.0 + 0.4 * arc, 40.0])
    dec1 = np.zeros(5)
    ra2 = np.array([40.0 + 0.8 * arc, 10.0 + 0.3 * arc, 20.0 + 2.0 * arc, 30.0 + 0.2 * arc])
    i, j, shared = match_on_sky(ra1, dec1, ra2, np.zeros(4), 1.0)
    # 10 -> 0.3"; 20: nothing within 1"; the two at 30 share one object; 40 -> 0.8"
    np.testing.assert_array_equal(i, [0, 4])
    np.testing.assert_array_equal(j, [1, 0])
    assert shared == 2


def test_desi_lsst_conversion_is_what_was_planted(tmp_path, capsys):
    """Targets matched to LSST objects 0.3" away, magnitudes corrected by the R_b given,
    radii from the moments; point sources and unmatched targets dropped and counted; no
    --extinction is refused (the package ships no R_b for LSST)."""
    from survey_fixtures import write_lsst_objects

    rng = np.random.default_rng(9)
    n = 120
    ra, dec = rng.uniform(150, 151, n), rng.uniform(0, 1, n)
    z = rng.uniform(0.1, 0.4, n)
    spec = write_clustering(
        tmp_path / "BGS_BRIGHT_NGC_clustering.dat.fits", np.arange(n) + 5, z, ra, dec, 1
    )
    mag = {b: rng.uniform(16, 19.5, n) for b in "grz"}
    r_half = rng.uniform(0.5, 3.0, n)
    ebv = rng.uniform(0.01, 0.1, n)
    extended = np.where(np.arange(n) % 10 == 0, 0.0, 1.0)  # every tenth a star
    far = np.arange(n) % 7 == 3  # these objects 5" from their targets
    offset = np.where(far, 5.0, 0.3) / 3600
    objs = write_lsst_objects(tmp_path / "object.fits", ra + offset / np.cos(np.radians(dec)),
                              dec, mag, r_half, 3.0, ebv, 2, extended)  # fmt: skip
    out = tmp_path / "galaxies.fits"
    argv = ["convert", "--from", "desi-lsst", "--clustering", str(spec), "--objects", str(objs)]
    assert main([*argv, "--out", str(out)]) == 2
    assert "'extinction' (--extinction) is needed" in capsys.readouterr().err
    assert main([*argv, "--extinction", "g=3,r=3,z=3", "--out", str(out)]) == 0
    keep = (extended == 1) & ~far
    cat = read_catalogue(out)
    assert len(cat) == keep.sum()
    np.testing.assert_allclose(cat.z, z[keep])
    for b in "grz":
        np.testing.assert_allclose(getattr(cat, f"mag_{b}"), mag[b][keep], atol=1e-9)
    np.testing.assert_allclose(cat.r_half_arcsec, r_half[keep], rtol=1e-12)
    dropped = json.loads(out.with_name("galaxies.fits.json").read_text())["dropped"]
    assert dropped["objects: point-like (refExtendedness < 0.5)"] == int((extended == 0).sum())
    assert dropped["clustering: no kept LSST object within 1 arcsec"] == n - keep.sum()
    assert main([*argv, "--extinction", "none", "--radius", "major", "--out", str(out)]) == 2
    assert "'radius' (--radius) is not read" in capsys.readouterr().err
