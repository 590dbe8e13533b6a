"""Generated malformed imaging descriptions and pairing files (hypothesis): each mutation
of a shipped file that makes it invalid (a number outside its range or
of the wrong type, NaN/inf, a string where a number belongs and back, an unknown or a
missing key, an unknown choice, a missing source, an empty or duplicated region, an area
beyond a footprint, a name that is not a file name) must end `jaxdipole sizes --imaging
FILE` or `jaxdipole compare FILE` with status 2 and one line that names the file, before
any galaxy is measured or any forecast runs. The strategies only make invalid files; one
the loaders accepted would be a bug in the strategy or a hole in the loader."""

import copy
import json
import math
import tomllib
from importlib import resources

import pytest
from hypothesis import given
from hypothesis import strategies as st
from test_bad_inputs import SETTINGS, _outside, _run, _toml

from jaxdipole.compare.samples import SAMPLES
from jaxdipole.sizes.imaging.descriptions import IMAGING, OPTICS, PHOTOMETRY, PSF_MODELS


def _dump(doc: dict) -> str:
    """TOML for a dict of scalars, lists and one level of tables (every key quoted)."""
    lines, tables = [], []
    for key, value in doc.items():
        if isinstance(value, dict):
            tables.append((key, value))
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            tables.append((key, value))
        else:
            lines.append(f"{json.dumps(key)} = {_toml(value)}")
    for key, value in tables:
        for table in value if isinstance(value, list) else [value]:
            lines.append(f"[[{json.dumps(key)}]]" if isinstance(value, list) else f"[{key}]")
            lines += [f"{json.dumps(k)} = {_toml(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def _shipped(folder: str, name: str) -> dict:
    text = resources.files("jaxdipole").joinpath(f"data/{folder}/{name}.toml").read_text()
    return tomllib.loads(text)


WRONG_TYPE = st.one_of(
    st.booleans(),
    st.integers(-3, 3),
    st.floats(allow_nan=True),
    st.lists(st.integers(0, 3), max_size=2),
    st.fixed_dictionaries({"x": st.integers(0, 3)}),
)
NOT_A_CHOICE = st.one_of(WRONG_TYPE, st.text(max_size=8))
IMAGING_NUMBERS = [
    "pixel_scale_arcsec",
    "zero_point_mag",
    "t_exp_s",
    "gain_e_per_adu",
    "read_noise_e",
    "n_visits",
    "footprint_area_deg2",
]
TABLE_NUMBERS = ["psf.fwhm_arcsec", "depth.mag", "depth.n_sigma", "depth.n_visits"]
CHOICES = {"psf.model": PSF_MODELS, "psf.optics": OPTICS, "depth.photometry": PHOTOMETRY}
REQUIRED = ["name", "band", *IMAGING_NUMBERS, "psf", "depth", "sources"]
REQUIRED += ["psf.model", "psf.fwhm_arcsec", "depth.mag", "depth.n_sigma", "depth.n_visits"]


def _set(doc: dict, field: str, value) -> None:
    table, _, key = field.rpartition(".")
    (doc[table] if table else doc)[key] = value


def _drop(doc: dict, field: str) -> None:
    table, _, key = field.rpartition(".")
    (doc[table] if table else doc).pop(key)


@st.composite
def bad_imaging(draw) -> dict:
    doc = copy.deepcopy(_shipped("imaging", draw(st.sampled_from(IMAGING))))
    kind = draw(st.sampled_from(["number", "choice", "string", "unknown", "missing", "source"]))
    if kind == "number":
        field = draw(st.sampled_from(IMAGING_NUMBERS + TABLE_NUMBERS))
        _set(doc, field, draw(_outside(field)))
    elif kind == "choice":
        field = draw(st.sampled_from(sorted(CHOICES)))
        value = draw(NOT_A_CHOICE.filter(lambda v: v not in CHOICES[field]))
        _set(doc, field, value)
    elif kind == "string":
        _set(doc, draw(st.sampled_from(["name", "band", "description"])), draw(WRONG_TYPE))
    elif kind == "unknown":
        table = draw(st.sampled_from(["", "psf", "depth"]))
        _set(doc, f"{table}.pixel_scale" if table else "pixel_scale", 0.2)
    elif kind == "missing":
        _drop(doc, draw(st.sampled_from(REQUIRED)))
    else:  # a number without a source, or a source of no field
        if draw(st.booleans()):
            doc["sources"].pop(draw(st.sampled_from(sorted(doc["sources"]))))
        else:
            doc["sources"]["psf.seeing"] = "a paper"
    return doc


@SETTINGS
@given(doc=bad_imaging())
def test_generated_bad_imaging_files(tmp_path, capsys, doc):
    pytest.importorskip("galsim")
    path = tmp_path / "bad-imaging.toml"
    path.write_text(_dump(doc))
    argv = ["sizes", "--imaging", str(path), "--n-galaxies", "2", "--no-stamps"]
    rc, err = _run(tmp_path, argv + ["--out", str(tmp_path / "o")], capsys)
    assert rc == 2 and "Traceback" not in err and "\n" not in err, err
    assert "bad-imaging.toml" in err, err
    assert not (tmp_path / "o").exists()  # refused before the run folder is made


BAD_NAMES = st.sampled_from(["", "../escape", "a/b", " lead", "x" * 65, ".hidden", "a b", "é"])


@st.composite
def bad_pairing(draw) -> dict:
    doc = copy.deepcopy(_shipped("pairings", "desi-bgs-x-legacy"))
    kind = draw(
        st.sampled_from(
            ["unknown", "missing", "name", "string", "sample", "regions", "region", "area"]
        )
    )
    regions = doc["regions"]
    if kind == "unknown":
        doc["area_deg2"] = 1.0
    elif kind == "missing":
        doc.pop(draw(st.sampled_from(["name", "sample", "regions"])))
    elif kind == "name":
        doc["name"] = draw(st.one_of(BAD_NAMES, WRONG_TYPE))
    elif kind == "string":
        doc[draw(st.sampled_from(["description", "sample"]))] = draw(WRONG_TYPE)
    elif kind == "sample":
        doc["sample"] = draw(st.text(max_size=10).filter(lambda s: s not in SAMPLES))
    elif kind == "regions":
        doc["regions"] = draw(st.one_of(st.just([]), WRONG_TYPE, st.text(max_size=4)))
    elif kind == "region":
        i = draw(st.integers(0, len(regions) - 1))
        change = draw(st.sampled_from(["drop", "extra", "imaging", "source", "twice", "scalar"]))
        if change == "drop":
            regions[i].pop(draw(st.sampled_from(sorted(regions[i]))))
        elif change == "extra":
            regions[i]["band"] = "r"
        elif change == "imaging":
            regions[i]["imaging"] = draw(
                st.one_of(WRONG_TYPE, st.text(max_size=8).filter(lambda s: s not in IMAGING))
            )
        elif change == "source":
            regions[i]["area_source"] = draw(st.one_of(st.sampled_from(["", "  "]), WRONG_TYPE))
        elif change == "twice":
            regions[1 - i]["imaging"] = regions[i]["imaging"]
        else:
            regions[i] = draw(st.one_of(st.integers(), st.text(max_size=4)))
    else:  # an area outside its range, or beyond a footprint (DECaLS 9000 of 14000)
        i = draw(st.integers(0, len(regions) - 1))
        regions[i]["area_deg2"] = draw(
            st.one_of(_outside("area_deg2"), st.floats(9500.0, 41000.0), st.just(math.nan))
        )
    return doc


@SETTINGS
@given(doc=bad_pairing())
def test_generated_bad_pairing_files(tmp_path, capsys, doc):
    path = tmp_path / "bad-pairing.toml"
    path.write_text(_dump(doc))
    argv = ["compare", str(path), "--no-figures", "--out", str(tmp_path / "o")]
    rc, err = _run(tmp_path, argv, capsys)
    assert rc == 2 and "Traceback" not in err and "\n" not in err, err
    assert "bad-pairing.toml" in err, err
    assert not (tmp_path / "o").exists()  # refused before the run folder is made
