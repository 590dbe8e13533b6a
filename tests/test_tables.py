"""jaxdipole/_tables.py's CSV reader: the compiled fast path (np.loadtxt on the columns
asked for) reads every file as np.genfromtxt does, the general reader taking the layouts
the fast path leaves to it; a catalogue file is read once."""

import numpy as np
import pytest

from jaxdipole import _tables
from jaxdipole._tables import read_columns
from jaxdipole.sky.catalogues import read_sky_catalogue

CASES = {
    "plain": "ra_deg,dec_deg,z,weight\n10.5,-3.25,0.15,1.5\n20,4,0.25,2\n",
    "one row": "ra_deg,dec_deg,z\n10.5,-3.25,0.15\n",
    "header only": "ra_deg,dec_deg,z\n",
    "empty field (NaN)": "ra_deg,dec_deg,z\n10.5,,0.15\n20,4,0.25\n",
    "text in a number (NaN)": "ra_deg,dec_deg,z\n10.5,abc,0.15\n",
    "names genfromtxt rewrites": "ra deg, dec-deg ,z\n1,2,3\n",
    "comment header": "# ra_deg,dec_deg,z\n1,2,3\n",
    "inf and nan": "ra_deg,dec_deg,z\ninf,nan,-1e300\n",
    "CRLF": "ra_deg,dec_deg,z\r\n1,2,3\r\n4,5,6\r\n",
}


@pytest.mark.parametrize("text", CASES.values(), ids=CASES.keys())
def test_the_fast_csv_reader_reads_as_genfromtxt(tmp_path, text):
    path = tmp_path / "t.csv"
    path.write_text(text)
    ref = np.genfromtxt(path, delimiter=",", names=True, dtype=float, encoding="utf-8")
    names = list(ref.dtype.names)
    got = read_columns(path, names[:2], optional=(names[2], "absent"))
    assert list(got) == names[:3]
    for n in names[:3]:
        np.testing.assert_array_equal(got[n], np.atleast_1d(ref[n]))


def test_a_malformed_row_is_still_refused(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("ra_deg,dec_deg,z\n1,2,3\n4,5,6,7\n")
    with pytest.raises(Exception, match="not a CSV table numpy can read"):
        read_columns(path, ["ra_deg"])


def test_a_catalogue_file_is_parsed_once(tmp_path, monkeypatch):
    """Its coordinates, weight and (for a kappa.csv) selected column in one pass: the
    reader was called three times per file before."""
    path = tmp_path / "k.csv"
    path.write_text(
        "ra_deg,dec_deg,z,kappa_hat,weight,selected\n1,2,0.15,0.1,1,1\n3,4,0.2,nan,1,1\n"
    )
    calls = []
    real = _tables._csv_fast
    monkeypatch.setattr(_tables, "_csv_fast", lambda *a: calls.append(a) or real(*a))
    cat = read_sky_catalogue(path, "kappa")
    assert len(calls) == 1
    assert len(cat.z) == 1 and dict(cat.skipped)  # the row without a kappa_hat left out
