"""``jaxdipole measure``: the CLI on small CSV catalogues, resuming, and bad catalogues
refused in one line."""

import json

import numpy as np
import pytest

from jaxdipole.cli import main
from jaxdipole.errors import ConfigError
from jaxdipole.sky.catalogues import SkyCatalogue, read_sky_catalogue

Z_EDGES = "0.1,0.15,0.2"
COMMON = ["--z-edges", Z_EDGES, "--separations", "15,30", "--width", "15", "--no-progress"]


def _write(path, columns: dict):
    names = list(columns)
    rows = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])
    np.savetxt(path, rows, delimiter=",", header=",".join(names), comments="")
    return str(path)


def _sky(rng, n):
    return {
        "ra_deg": rng.uniform(180.0, 186.0, n),
        "dec_deg": np.degrees(np.arcsin(rng.uniform(0.0, np.sin(np.radians(6.0)), n))),
        "z": rng.uniform(0.1, 0.2, n),
    }


@pytest.fixture
def catalogues(tmp_path):
    rng = np.random.default_rng(0)
    numbers = _write(tmp_path / "numbers.csv", {**_sky(rng, 400), "weight": np.ones(400)})
    randoms = _write(tmp_path / "randoms.csv", _sky(rng, 4000))  # no weight column: 1
    k = _sky(rng, 400)
    kappa = _write(
        tmp_path / "kappa.csv",
        {"RA": k["ra_deg"], "DEC": k["dec_deg"], "Z": k["z"], "KAP": rng.normal(size=400)},
    )
    return numbers, randoms, kappa


def _argv(catalogues, out, *extra):
    numbers, randoms, kappa = catalogues
    return [
        "measure",
        "--numbers",
        numbers,
        "--randoms",
        randoms,
        "--kappa",
        kappa,
        "--kappa-columns",
        "ra_deg=RA,dec_deg=DEC,z=Z,kappa_hat=KAP",
        "--out",
        str(out),
        *COMMON,
        *extra,
    ]


def test_measure_writes_and_resumes(catalogues, tmp_path, capsys):
    out = tmp_path / "m"
    assert main(_argv(catalogues, out, "--method", "pairs")) == 0
    printed = capsys.readouterr().out
    summary = json.loads((out / "measure.json").read_text())
    assert (
        summary["config"]["method"] == "pairs" and summary["config"]["line_of_sight"] == "end-point"
    )
    assert summary["columns"]["kappa"]["kappa_hat"] == "KAP" and "jaxdipole_version" in summary
    assert len(summary["bins"]) == 2 and all(len(b["xi"]) == 2 for b in summary["bins"])
    table = np.genfromtxt(out / "measure.csv", delimiter=",", names=True)
    assert np.allclose(table["xi"], np.ravel([b["xi"] for b in summary["bins"]]), rtol=1e-9)
    assert "xi_dip(d) per redshift bin" in printed
    # a rerun reads the finished bins (their files untouched) and writes the same numbers
    stamps = {p: p.stat().st_mtime_ns for p in (out / "bins").glob("*.npz")}
    assert len(stamps) == 2
    assert main(_argv(catalogues, out, "--method", "pairs")) == 0
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
    assert json.loads((out / "measure.json").read_text())["bins"] == summary["bins"]
    # other settings on the same folder: refused, naming what differs
    assert main(_argv(catalogues, out, "--method", "grid")) == 2
    assert "method" in capsys.readouterr().err


def test_measure_noise_errors_are_written_and_resumed(catalogues, tmp_path, capsys):
    out = tmp_path / "n"
    assert main(_argv(catalogues, out, "--noise-errors")) == 0
    summary = json.loads((out / "measure.json").read_text())
    assert summary["config"]["noise_errors"] is True
    table = np.genfromtxt(out / "measure.csv", delimiter=",", names=True)
    err = np.ravel([b["xi_noise_err"] for b in summary["bins"]])
    assert np.all(err > 0) and np.allclose(table["xi_noise_err"], err, rtol=1e-9)
    for b in summary["bins"]:
        np.testing.assert_allclose(np.sqrt(np.diag(b["noise_cov"])), b["xi_noise_err"])
    assert main(_argv(catalogues, out, "--noise-errors")) == 0  # resumed from the bins
    assert json.loads((out / "measure.json").read_text())["bins"] == summary["bins"]


def test_measure_help():
    with pytest.raises(SystemExit) as exc:
        main(["measure", "--help"])
    assert exc.value.code == 0


@pytest.mark.parametrize(
    "edit, words",
    [
        ({"drop": "z"}, "column(s) ['z'] not found"),
        ({"nan": "weight"}, "column 'weight' has 1 NaN/inf rows"),
        ({"set": ("weight", -1.0)}, "1 rows with a weight <= 0"),
        ({"set": ("z", 0.35)}, "z outside the bins [0.1, 0.2)"),
        ({"set": ("ra_deg", 20.0)}, "outside the randoms' footprint"),
    ],
)
def test_bad_numbers_catalogue_is_one_line(catalogues, tmp_path, capsys, edit, words):
    rng = np.random.default_rng(1)
    cols = {**_sky(rng, 300), "weight": np.ones(300)}
    if "drop" in edit:
        cols.pop(edit["drop"])
    if "nan" in edit:
        cols[edit["nan"]][7] = np.nan
    if "set" in edit:
        name, value = edit["set"]
        cols[name][3] = value
    bad = _write(tmp_path / "bad.csv", cols)
    argv = _argv((bad, *catalogues[1:]), tmp_path / "out")
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err and "numbers catalogue" in err, err
    assert not (tmp_path / "out").exists()  # refused input leaves no folder


def test_catalogue_checks_name_the_column():
    ones = np.ones(3)
    with pytest.raises(ConfigError, match="column 'dec_deg': 1 rows with Dec outside"):
        SkyCatalogue(ra_deg=ones, dec_deg=np.array([0.0, 95.0, 0.0]), z=ones / 5, weight=ones)
    with pytest.raises(ConfigError, match="equal length"):
        SkyCatalogue(ra_deg=ones, dec_deg=ones[:2], z=ones, weight=ones)


def test_unknown_mapping_key(tmp_path):
    path = _write(tmp_path / "a.csv", {"ra_deg": [1.0], "dec_deg": [1.0], "z": [0.1]})
    with pytest.raises(ConfigError, match="unknown column"):
        read_sky_catalogue(path, "numbers", {"redshift": "z"})
    cat = read_sky_catalogue(path, "numbers")
    assert cat.weight.tolist() == [1.0]
