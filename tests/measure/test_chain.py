"""One chain: the kappa.csv of ``jaxdipole kappa`` is the kappa catalogue, and the
number-count one, that ``jaxdipole measure`` reads as it is (issue: the analysis chain).

The catalogue carries positions and a 64-bit id; kappa.csv must carry them exactly, and
measure, given kappa.csv as its number counts and its kappa, must read the selected rows
(with a kappa_hat, for the kappa end) and give the same xi, to the bit, as the same rows
written as two separate catalogues by hand, with the rows it skipped counted.
"""

import json

import numpy as np
import pytest

from jaxdipole.cli import main
from jaxdipole.cosmology import PLANCK18_PAPER
from jaxdipole.galaxies import selection as sel
from jaxdipole.galaxies.mock import load_mock_params
from jaxdipole.galaxies.observation import Intrinsic, observe

ID0 = 39627700000000000  # a DESI-like TARGETID, beyond float64's 2^53
Z = "0.1,0.2"
SKY = ["--separations", "10,20,30", "--width", "10", "--z-edges", Z, "--no-progress"]


def _quiet(argv):
    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()) as e:
        rc = main(argv)
    return rc, e.getvalue()


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("chain")
    rng = np.random.default_rng(0)
    # sizes independent of luminosity: the paper's cell estimator then has response 1, so
    # its one bin is informative with a few thousand galaxies (drawing the mock costs 8 s)
    n = 4000
    params = load_mock_params()
    cat = observe(
        sel.model_arrays(params),
        params["r_z"],
        Intrinsic(
            z=rng.uniform(0.08, 0.22, n),
            m_abs=rng.uniform(-23.0, -19.5, n),
            colour=rng.uniform(0.3, 1.0, n),
            r_kpc=np.exp(rng.normal(1.2, 0.3, n)),
            rz_noise=rng.standard_normal(n),
            sigma_v_km_s=np.full(n, np.nan),
        ),
        PLANCK18_PAPER,
    )
    ra = rng.uniform(10.0, 20.0, n)
    dec = np.degrees(np.arcsin(rng.uniform(0.0, np.sin(np.radians(10.0)), n)))
    tid = ID0 + 7 * np.arange(n, dtype=np.int64)
    path = tmp / "cat.csv"
    with open(path, "w") as fh:
        fh.write("z,mag_g,mag_r,mag_z,r_half_arcsec,ra_deg,dec_deg,TARGETID\n")
        for row in zip(cat.z, cat.mag_g, cat.mag_r, cat.mag_z, cat.r_half_arcsec, ra, dec, tid):
            fh.write(",".join(repr(float(x)) for x in row[:-1]) + f",{int(row[-1])}\n")
    out = tmp / "k"
    argv = ["kappa", "--catalogue", str(path), "--estimator", "paper", "--n-boot", "4"]
    assert _quiet(argv + ["--z-edges", Z, "--carry", "TARGETID", "--out", str(out)])[0] == 0
    in_bin = (cat.z >= 0.1) & (cat.z < 0.2)
    randoms = tmp / "randoms.csv"
    m = 20 * int(in_bin.sum())
    np.savetxt(
        randoms,
        np.column_stack(
            [
                rng.uniform(10.0, 20.0, m),
                np.degrees(np.arcsin(rng.uniform(0.0, np.sin(np.radians(10.0)), m))),
                rng.choice(cat.z[in_bin], m),
            ]
        ),
        delimiter=",",
        header="ra_deg,dec_deg,z",
        comments="",
    )
    return tmp, path, out, randoms, (ra, dec, tid)


def test_kappa_csv_carries_positions_and_ids_exactly(chain):
    _, _, out, _, (ra, dec, tid) = chain
    d = np.genfromtxt(out / "kappa.csv", delimiter=",", names=True, dtype=None)
    assert d.dtype.names == ("kappa_hat", "selected", "bin", "z", "ra_deg", "dec_deg", "TARGETID")
    assert d["TARGETID"].dtype == np.int64 and np.array_equal(d["TARGETID"], tid)
    assert np.array_equal(d["ra_deg"], ra) and np.array_equal(d["dec_deg"], dec)
    s = json.loads((out / "kappa.json").read_text())
    assert "ra_deg, dec_deg, TARGETID" in s["kappa_csv"]


def test_measure_reads_kappa_csv_as_both_catalogues(chain, tmp_path):
    """measure on kappa.csv (numbers and kappa) equals measure on the same rows written by
    hand as two catalogues, bit for bit; measure.json counts the rows it skipped."""
    _, _, out, randoms, _ = chain
    k = str(out / "kappa.csv")
    a = tmp_path / "a"
    rc, err = _quiet(
        ["measure", "--numbers", k, "--randoms", str(randoms), "--kappa", k]
        + SKY
        + ["--out", str(a)]
    )
    assert rc == 0, err
    d = np.genfromtxt(out / "kappa.csv", delimiter=",", names=True, dtype=None)
    sel = d["selected"] == 1
    has = sel & np.isfinite(d["kappa_hat"])
    cols = ("ra_deg", "dec_deg", "z")
    num, kap = tmp_path / "numbers.csv", tmp_path / "kappa_hand.csv"
    np.savetxt(
        num,
        np.column_stack([d[c][sel] for c in cols]),
        delimiter=",",
        header="ra_deg,dec_deg,z",
        comments="",
        fmt="%.17g",
    )
    np.savetxt(
        kap,
        np.column_stack([d[c][has] for c in cols + ("kappa_hat",)]),
        delimiter=",",
        header="ra_deg,dec_deg,z,kappa_hat",
        comments="",
        fmt="%.17g",
    )
    b = tmp_path / "b"
    rc, err = _quiet(
        ["measure", "--numbers", str(num), "--randoms", str(randoms), "--kappa", str(kap)]
        + SKY
        + ["--out", str(b)]
    )
    assert rc == 0, err
    ja, jb = (json.loads((p / "measure.json").read_text()) for p in (a, b))
    assert [x["xi"] for x in ja["bins"]] == [x["xi"] for x in jb["bins"]]
    assert ja["bins"][0]["n_numbers"] == int(sel.sum()) and ja["bins"][0]["n_kappa"] == int(
        has.sum()
    )
    skipped = ja["rows_skipped"]
    assert skipped["numbers"] == {"not selected by jaxdipole kappa": int((~sel).sum())}
    assert skipped["kappa"]["not selected by jaxdipole kappa"] == int((~sel).sum())
    assert jb["rows_skipped"] == {}


def test_carry_refusals_name_the_option(chain, tmp_path):
    _, path, _, _, _ = chain
    argv = ["kappa", "--catalogue", str(path), "--estimator", "paper", "--n-boot", "2"]
    rc, err = _quiet(argv + ["--carry", "NOPE", "--out", str(tmp_path / "x")])
    assert rc == 2 and "'carry'" in err and "NOPE" in err and "Traceback" not in err
    rc, err = _quiet(argv + ["--carry", "bin", "--out", str(tmp_path / "y")])
    assert rc == 2 and "a column kappa.csv writes itself" in err
    rc, err = _quiet(
        ["kappa", "--catalogue", "mock", "--carry", "RA", "--out", str(tmp_path / "z")]
    )
    assert rc == 2 and "the built-in mock" in err
