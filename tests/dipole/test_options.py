"""The forecast options and their groups (jaxdipole/dipole/options.py on
jaxdipole/_options.py): flat keys kept for the output files, the one checker's refusals by
key, every field documented."""

import dataclasses

import pytest

import jaxdipole as jd


def test_every_forecast_option_is_documented():
    """Each field of ForecastOptions and of its groups stands in its class's Parameters
    list (the API page's), so a new option cannot be left undocumented."""
    for cls in (jd.ForecastOptions, jd.Footprint, jd.Nonlinear):
        doc = cls.__doc__.split("Parameters\n    ----------\n", 1)[1]
        for f in dataclasses.fields(cls):
            assert f"\n    {f.name} : " in "\n" + doc, (cls.__name__, f.name)


def test_grouped_options_record_the_flat_keys_and_come_back_from_them():
    """as_dict() keeps the keys the options had before they were grouped (every output file
    records them) and from_flat() inverts it; a footprint's window without a footprint is
    refused by key."""
    opts = jd.ForecastOptions(
        footprint=jd.Footprint("des-decals", "aligned-pair", "aligned-pair"),
        nonlinear=jd.Nonlinear("halofit", "lorentzian", 4.0),
        shells="paper",
    )
    flat = opts.as_dict()
    assert flat["footprint"] == "des-decals" and flat["footprint_window"] == "aligned-pair"
    assert (flat["spectra"], flat["fog"], flat["fog_sigma_v_mpc_h"]) == (
        "halofit",
        "lorentzian",
        4.0,
    )
    assert jd.ForecastOptions.from_flat(flat) == opts
    assert jd.ForecastOptions.from_flat({"footprint": None}, base=opts).footprint is None
    assert jd.ForecastOptions.from_flat({"power": "eh"}, base=opts).footprint == opts.footprint
    # a group whole under its field's name, with flat keys of it applied over it
    got = jd.ForecastOptions.from_flat({"nonlinear": jd.Nonlinear("bel2019"), "fog": "lorentzian"})
    assert got.nonlinear == jd.Nonlinear("bel2019", "lorentzian")
    got = jd.ForecastOptions.from_flat(
        {"footprint": jd.Footprint("des"), "footprint_window": "aligned-pair"}
    )
    assert got.footprint == jd.Footprint("des", "aligned-pair")
    with pytest.raises(jd.ConfigError, match="'footprint' = 3: must be a Footprint or None"):
        jd.ForecastOptions.from_flat({"footprint": 3})
    with pytest.raises(jd.ConfigError, match="unknown option 'xi2_window'"):
        jd.ForecastOptions.from_flat({"xi2_window": "shells"})


def test_a_group_is_refused_by_its_field_when_it_is_not_one():
    """A group given as something else names the field: None is the footprint's 'none',
    never the small-scale model's."""
    for bad, rule in (
        (dict(nonlinear=None), "'nonlinear' = None: must be a Nonlinear"),
        (dict(nonlinear="bel2019"), "'nonlinear' = 'bel2019': must be a Nonlinear"),
        (dict(footprint=3), "'footprint' = 3: must be a Footprint or None"),
    ):
        with pytest.raises(jd.ConfigError, match=rule) as exc:
            jd.ForecastOptions(**bad)
        assert exc.value.fields == (next(iter(bad)),)
