"""The ranges table (jaxdipole/ranges.py) is the one docs/usage.md lists, and its checks."""

import math
from pathlib import Path

import numpy as np
import pytest

from jaxdipole.errors import ConfigError
from jaxdipole.ranges import RANGES, check_number, check_numbers, table_markdown


def test_the_usage_page_lists_the_enforced_ranges():
    page = (Path(__file__).resolve().parents[1] / "docs" / "usage.md").read_text()
    assert table_markdown() in page


@pytest.mark.parametrize("field", list(RANGES))
def test_each_range_refuses_its_edges_out_and_accepts_inside(field):
    lo, hi, _ = RANGES[field]
    assert check_number(field, lo) == lo and check_number(field, hi) == hi
    for bad in (math.nan, math.inf, True, "1", hi * 1.01 + 1e-9, lo - abs(lo) * 0.01 - 1e-9):
        with pytest.raises(ConfigError, match=field):
            check_number(field, bad)
    assert check_numbers(field, np.array([lo, hi])) == (lo, hi)
    with pytest.raises(ConfigError, match=f"{field}.*entry True"):
        check_numbers(field, [lo, True])


def test_a_bound_is_printed_with_the_digits_that_decide():
    """The full sky is 41252.96 deg^2: a refused 41253 must not read as inside [.., 41253]."""
    with pytest.raises(ConfigError, match=r"\[0\.0001, 41252\.96\d*\]"):
        check_number("area_deg2", 41253.0)
    with pytest.raises(ConfigError, match=r"T_cmb_K.*\[0\.0001, 5\]"):
        check_number("T_cmb_K", 0.0)
