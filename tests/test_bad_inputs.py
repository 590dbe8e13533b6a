"""Generated malformed inputs for every command (hypothesis): each must exit with status 2
and one line on stderr that names the offending field or option, never a traceback, NaN
or a result. The strategies only make values that are invalid for their field, so no
example runs a forecast; a value the ranges accept would be a bug in the strategy."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import jaxdipole as jd
from jaxdipole.cli import main
from jaxdipole.errors import ConfigError
from jaxdipole.ranges import RANGES

SETTINGS = settings(
    max_examples=25,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


def _toml(value) -> str:
    """A TOML literal for the generated values (floats incl. nan/inf, bools, strings,
    lists, inline tables)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        # JSON's escapes are TOML basic-string escapes; TOML also bars a raw DEL
        return json.dumps(value, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"
    raise TypeError(value)


def _outside(field):
    """Numbers outside RANGES[field], non-finite numbers, and values of the wrong type."""
    lo, hi, _ = RANGES[field]
    numbers = st.one_of(
        st.floats(max_value=lo, exclude_max=True, allow_nan=False, allow_infinity=False),
        st.floats(min_value=hi, exclude_min=True, allow_nan=False, allow_infinity=False),
        st.sampled_from([math.nan, math.inf, -math.inf]),
    )
    wrong_type = st.one_of(
        st.booleans(), st.text(max_size=6), st.lists(st.integers(0, 3), max_size=2)
    )
    return st.one_of(numbers, wrong_type)


SCALARS = ["area_deg2", "l_p_mpc_h", "bias_b0"]
LISTS = {"sigma_kappa": 4, "z_edges": 5}
COSMO = ["h", "Omega_c", "Omega_b", "sigma8", "n_s", "N_eff", "T_cmb_K"]


def _run(tmp_path, argv, capsys):
    rc = main(argv)
    err = capsys.readouterr().err.strip()
    return rc, err


def _assert_one_line_naming(rc, err, name):
    assert rc == 2, err
    assert "Traceback" not in err and "\n" not in err, err
    assert name in err, (name, err)


@SETTINGS
@given(data=st.data())
def test_generated_bad_survey_fields(tmp_path, capsys, data):
    kind = data.draw(st.sampled_from(["scalar", "list", "cosmo", "separations"]))
    if kind == "scalar":
        field = data.draw(st.sampled_from(SCALARS))
        value = data.draw(_outside(field))
        text = f'preset = "desi-bgs-lsst-y1"\n{field} = {_toml(value)}\n'
        if field == "bias_b0":
            text = text.replace("preset", "#") + _BASE_WITHOUT_BIAS
    elif kind == "list":
        field = data.draw(st.sampled_from(sorted(LISTS)))
        n = LISTS[field]
        bad = data.draw(_outside(field))
        pos = data.draw(st.integers(0, n - 1))
        good = [0.4] * n if field == "sigma_kappa" else [0.1, 0.2, 0.3, 0.4, 0.5]
        value = good[:pos] + [bad] + good[pos + 1 :]
        if data.draw(st.booleans()):
            value = value[: data.draw(st.integers(0, n - 1))]  # a wrong length instead
            value = value or [bad]
        text = f'preset = "desi-bgs-lsst-y1"\n{field} = {_toml(value)}\n'
    elif kind == "cosmo":
        field = data.draw(st.sampled_from(COSMO))
        text = f'preset = "desi-bgs-lsst-y1"\n[cosmology]\n{field} = {_toml(data.draw(_outside(field)))}\n'
    else:
        field = "separations_mpc_h"
        key = data.draw(st.sampled_from(["start", "stop", "step"]))
        table = {"start": 10.0, "stop": 100.0, "step": 10.0}
        table[key] = data.draw(
            st.one_of(
                st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -5.0, 1e-9]),
                st.booleans(),
                st.text(max_size=4),
            )
        )
        text = f'preset = "desi-bgs-lsst-y1"\n{field} = {_toml(table)}\n'
    path = tmp_path / "bad.toml"
    path.write_text(text)
    rc, err = _run(tmp_path, ["forecast", "--config", str(path), "--no-figures"], capsys)
    _assert_one_line_naming(rc, err, field)
    assert "bad.toml" in err


_BASE_WITHOUT_BIAS = """
z_edges = [0.1, 0.2, 0.3, 0.4, 0.5]
area_deg2 = 5900.0
l_p_mpc_h = 4.0
sigma_kappa = [0.5, 0.5, 0.47, 0.46]
separations_mpc_h = { start = 10.0, stop = 310.0, step = 10.0 }
nbar_h3_mpc3 = [1e-2, 5e-3, 1e-3, 1e-4]
"""


@SETTINGS
@given(raw=st.binary(min_size=1, max_size=64))
def test_undecodable_or_truncated_config_files(tmp_path, capsys, raw):
    path = tmp_path / "raw.toml"
    path.write_bytes(b"\xff" + raw)  # never UTF-8
    rc, err = _run(tmp_path, ["forecast", "--config", str(path), "--no-figures"], capsys)
    _assert_one_line_naming(rc, err, "raw.toml")


OPTIONS = [
    (["forecast"], "--shell-width", ["abc", "nan", "inf", "-1", "0", "1e-9", "1e6"]),
    (["forecast"], "--depth", ["finite", "", "SLAB", "0"]),
    (["fisher"], "--depth", ["half"]),
    (["fisher"], "--b-prior", ["x", "nan", "inf", "-0.1", "1e-300", "0", "1e300", "1e4"]),
    # an explicit empty value is refused, not read as the option left out
    (["forecast"], "--config", ["", " "]),
    (["forecast"], "--pairing", [""]),
    (["forecast"], "--sigma-kappa", [""]),
    (["fisher"], "--config", [""]),
    (["optimise"], "--pairing", [""]),
    (["sizes"], "--imaging", [""]),
    (["sizes"], "--catalogue", [""]),
    (["kappa"], "--catalogue", [""]),
    (["optimise"], "--area-max", ["x", "nan", "inf", "-1", "1e9", "0"]),
    (["optimise"], "--steps", ["x", "0", "-3", "1.5"]),
    (["optimise"], "--lr", ["x", "nan", "-1", "0"]),
    (["validate"], "--seed", ["x", "-1", "99999999999999999999", "1.5"]),
    (["validate"], "--n-side", ["x", "3", "-8", "7"]),
    (["validate"], "--realisations", ["x", "0", "2", "-1"]),
    (["validate"], "--d-max", ["x", "nan", "-5", "1e9"]),
    (["sizes"], "--seed", ["x", "-1", "99999999999999999999"]),
    (["sizes"], "--mag-cell", ["x", "nan", "inf", "0", "-1", "100"]),
    (["sizes"], "--z-cell", ["x", "nan", "0", "100", "0.03"]),
    (["sizes"], "--n-galaxies", ["x", "0", "-5"]),
    (["sizes"], "--chunk", ["x", "0", "-1"]),
    (["kappa", "--catalogue", "mock"], "--estimator", ["x", "", "OPTIMAL"]),
    (["kappa", "--catalogue", "mock"], "--columns", ["x", ""]),
    (["kappa", "--catalogue", "mock"], "--z-edges", ["x", "0.5,0.1", "0,0.1", "nan,1", "0.1", ""]),
    (
        ["kappa", "--catalogue", "mock"],
        "--steps",
        ["x", "0.01", "0.3,0.1", "0.01,0.01", "-0.01,0.02"],
    ),
    (["kappa", "--catalogue", "mock"], "--degree", ["x", "0", "4", "1.5"]),
    (["kappa", "--catalogue", "mock"], "--n-boot", ["x", "1", "0", "-3"]),
    (["kappa", "--catalogue", "mock"], "--seed", ["x", "-1", "99999999999999999999"]),
    (["kappa", "--catalogue", "mock"], "--r-max", ["x", "nan", "inf", "5", "100"]),
]


@SETTINGS
@given(data=st.data())
def test_generated_bad_options(tmp_path, capsys, data):
    command, option, values = data.draw(st.sampled_from(OPTIONS))
    value = data.draw(st.sampled_from(values))
    argv = command + [option, value, "--out", str(tmp_path / "out")]
    try:
        rc, err = _run(tmp_path, argv, capsys)
    except SystemExit as exc:  # argparse: a value of the wrong type
        rc, err = exc.code, capsys.readouterr().err.strip()
    name = option.lstrip("-").replace("-", "_")
    assert rc == 2 and "Traceback" not in err and "\n" not in err, err
    assert option in err or name in err, (option, err)


@pytest.mark.slow
def test_sigterm_and_sigkill_take_the_workers_with_them(tmp_path):
    """`jaxdipole sizes` on two spawned workers, signalled while they measure: after
    SIGTERM the parent reports it in one line and exits 143; after either signal no worker
    (nor the resource tracker) is left running."""
    import signal
    import time

    rng = np.random.default_rng(1)
    n = 40
    z, r = rng.uniform(0.1, 0.5, n), rng.uniform(16.5, 19.4, n)
    cat = tmp_path / "cat.csv"
    np.savetxt(
        cat,
        np.column_stack([z, r + 0.8, r, r - 0.4, rng.uniform(0.4, 1.5, n)]),
        delimiter=",",
        header="z,mag_g,mag_r,mag_z,r_half_arcsec",
        comments="",
    )
    for sig in (signal.SIGTERM, signal.SIGKILL):
        out = tmp_path / f"out_{sig}"
        proc = subprocess.Popen(
            [sys.executable, "-m", "jaxdipole.cli", "sizes", "--catalogue", str(cat)]
            + ["--n-galaxies", "40", "--chunk", "2", "--workers", "2", "--no-progress"]
            + ["--response", "none", "--out", str(out)],
            stderr=subprocess.PIPE,
            text=True,
        )
        children = []
        for _ in range(240):
            time.sleep(0.5)
            children = _children(proc.pid)
            if len(children) >= 2 and list(out.glob("galaxies_*.npz")):
                break
        assert len(children) >= 2, "the workers never started"
        proc.send_signal(sig)
        proc.wait(timeout=60)
        err = proc.stderr.read()
        if sig == signal.SIGTERM:
            assert proc.returncode == 143 and "terminated" in err and "Traceback" not in err
        deadline = time.time() + 15
        while time.time() < deadline and any(_alive(c) for c in children):
            time.sleep(0.5)
        assert not any(_alive(c) for c in children), (sig, children)


def _children(pid):
    try:
        out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout
    except FileNotFoundError:
        pytest.skip("pgrep not available")
    return [int(x) for x in out.split()]


def _alive(pid):
    import os

    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie (exited, not yet reaped by init) is not running
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except OSError:
        return False


JSON_VALUES = st.recursive(
    st.one_of(st.none(), st.booleans(), st.floats(), st.text(max_size=5), st.integers()),
    lambda inner: st.one_of(
        st.lists(inner, max_size=5), st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=12,
)


@SETTINGS
@given(
    doc=st.one_of(
        JSON_VALUES,
        st.fixed_dictionaries({"z_edges": JSON_VALUES, "bins": JSON_VALUES}),
        st.fixed_dictionaries(
            {
                "z_edges": st.just([0.1, 0.2, 0.3, 0.4, 0.5]),
                "default_estimator": JSON_VALUES,
                "estimators": JSON_VALUES.filter(lambda v: v is not None),  # None: old format
                "bins": st.just([{"sigma_kappa_total": 0.5}] * 4),
            }
        ),
    )
)
def test_generated_bad_sigma_kappa_files(tmp_path, capsys, doc):
    path = tmp_path / "sk.json"
    path.write_text(json.dumps(doc))
    rc, err = _run(tmp_path, ["forecast", "--sigma-kappa", str(path), "--no-figures"], capsys)
    _assert_one_line_naming(rc, err, "--sigma-kappa")


def _good_sigma_kappa_file() -> dict:
    """A consistent sigma_kappa.json of two estimators over the preset's four bins."""
    row = lambda e: {  # noqa: E731
        "response": e,
        "response_error": 0.01,
        "sigma_kappa_total": 0.5,
        "sigma_kappa_effective": 0.5 / e,
        "informative": True,
        "response_from": "test",
    }
    return {
        "z_edges": [0.1, 0.2, 0.3, 0.4, 0.5],
        "bins": [{"sigma_kappa_total": 0.5}] * 4,
        "default_estimator": "paper",
        "estimators": {"paper": [row(0.5)] * 4, "optimal": [row(1.0)] * 4},
    }


# each damage makes a consistent file contradict itself: a number as a string, a table a
# bin short, a row made another way, an estimator given and listed as not measured
_DAMAGE = st.one_of(
    st.tuples(
        st.just("string"),
        st.sampled_from(["paper", "optimal"]),
        st.integers(0, 3),
        st.sampled_from(
            ["response", "response_error", "sigma_kappa_total", "sigma_kappa_effective"]
        ),
        st.floats(0.01, 10).map(repr),
    ),
    st.tuples(st.just("short"), st.sampled_from(["paper", "optimal"]), st.integers(0, 3)),
    st.tuples(st.just("made"), st.sampled_from(["paper", "optimal"]), st.integers(1, 3)),
    st.tuples(st.just("both"), st.sampled_from(["paper", "optimal"])),
)


@SETTINGS
@given(damage=_DAMAGE, asked=st.sampled_from([None, "paper", "optimal"]))
def test_generated_self_contradicting_sigma_kappa_files(tmp_path, capsys, damage, asked):
    doc = _good_sigma_kappa_file()
    kind, name = damage[:2]
    rows = [dict(r) for r in doc["estimators"][name]]
    if kind == "string":
        rows[damage[2]][damage[3]] = damage[4]
    elif kind == "short":
        del rows[damage[2]]
    elif kind == "made":
        rows[damage[2]]["response_from"] = "another estimator's"
    else:
        doc["not_measured"] = {name: "a reason"}
    doc["estimators"][name] = rows
    path = tmp_path / "sk.json"
    path.write_text(json.dumps(doc))
    argv = ["forecast", "--sigma-kappa", str(path), "--no-figures", "--out", str(tmp_path / "o")]
    rc, err = _run(tmp_path, argv + (["--estimator", asked] if asked else []), capsys)
    _assert_one_line_naming(rc, err, "--sigma-kappa")


GOOD_CSV = b"z,mag_g,mag_r,mag_z,r_half_arcsec\n0.2,18.5,18.0,17.6,0.9\n0.3,19.0,18.4,18.0,0.7\n"


@SETTINGS
@given(cut=st.integers(0, len(GOOD_CSV) - 40), junk=st.binary(max_size=12))
def test_generated_truncated_catalogues(tmp_path, capsys, cut, junk):
    """A catalogue cut short inside its header, or with bytes that are not UTF-8 or not
    numbers, is refused naming the file; no galaxy is measured."""
    pytest.importorskip("galsim")
    path = tmp_path / "cat.csv"
    path.write_bytes(GOOD_CSV[:cut] + b"\xff" + junk)
    argv = ["sizes", "--catalogue", str(path), "--no-progress", "--out", str(tmp_path / "o")]
    rc, err = _run(tmp_path, argv, capsys)
    _assert_one_line_naming(rc, err, "cat.csv")


@pytest.mark.parametrize(
    "content, words",
    [
        (b"", "empty file"),
        (b"  \n\n", "empty file"),
        (GOOD_CSV.split(b"\n")[0] + b"\n", "no rows (a header line only)"),
        (
            GOOD_CSV.split(b"\n")[0] + b"\n0.2,18.5,18.0,17.6,1e5\n0.3,19.0,18.4,18.0,1e5\n",
            "2 dropped (2 with r_half_arcsec > 120), 0 left to select",
        ),
    ],
)
@pytest.mark.parametrize("command", ["sizes", "kappa"])
def test_empty_and_all_dropped_catalogues_say_why(tmp_path, capsys, content, words, command):
    """The two catalogue cases: an empty file, or one with a header only, is one line naming
    it; a catalogue whose every row is dropped says which rows were dropped and why."""
    pytest.importorskip("galsim")
    path = tmp_path / "cat.csv"
    path.write_bytes(content)
    argv = [command, "--catalogue", str(path), "--no-progress", "--out", str(tmp_path / "o")]
    rc, err = _run(tmp_path, argv, capsys)
    _assert_one_line_naming(rc, err, "cat.csv")
    assert words in err, err


def test_the_python_api_names_a_wrong_argument_type_before_any_tracing():
    """jd.forecast / jd.prepare / jd.run_fisher given the wrong
    kind of object raise a ConfigError naming the argument (not an AttributeError from
    deep inside)."""
    preset = jd.load_preset("desi-bgs-lsst-y1")
    cases = [
        ("survey", lambda: jd.forecast("desi-bgs-lsst-y1")),
        ("cosmo", lambda: jd.forecast(preset, "planck18")),
        ("options", lambda: jd.prepare(preset, jd.PLANCK18_PAPER, {"noise": "cell"})),
        ("prep", lambda: jd.run_fisher(preset)),
    ]
    for name, call in cases:
        with pytest.raises(ConfigError, match=f"argument '{name}'"):
            call()


def _sizes_with_lsst_changed(tmp_path, capsys, name, changes):
    """(exit status, stderr) of `jaxdipole sizes` on lsst-y1's description with its lines
    ``changes`` replaced, written as NAME.toml."""
    from pathlib import Path

    import jaxdipole

    text = (Path(jaxdipole.__file__).parent / "data" / "imaging" / "lsst-y1.toml").read_text()
    for old, new in changes.items():
        text = text.replace(old, new)
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    argv = ["sizes", "--imaging", str(path), "--n-galaxies", "2", "--no-stamps"]
    return _run(tmp_path, argv + ["--out", str(tmp_path / "o")], capsys)


def test_an_imaging_file_whose_pixels_under_sample_its_psf_is_refused(tmp_path, capsys):
    """A description with 2 arcsec pixels under a 0.73 arcsec PSF
    was a RuntimeError from HSM; it is one line naming the file and the field."""
    pytest.importorskip("galsim")
    rc, err = _sizes_with_lsst_changed(
        tmp_path, capsys, "coarse", {"pixel_scale_arcsec = 0.2": "pixel_scale_arcsec = 2.0"}
    )
    _assert_one_line_naming(rc, err, "coarse.toml")
    assert "psf.fwhm_arcsec" in err and "1.5 pixels" in err


def test_pixels_so_fine_that_the_stamps_cut_the_psf_are_refused(tmp_path, capsys):
    """0.01 arcsec pixels under a 5 arcsec PSF, both in range: the 41 px stamps hold a
    point source's core only and HSM's calibration renders failed with a RuntimeError. One
    line naming the file and the fields, before the depth check (whose PSF image would be
    12,000 px wide)."""
    pytest.importorskip("galsim")
    changes = {"pixel_scale_arcsec = 0.2": "pixel_scale_arcsec = 0.01"}
    changes["fwhm_arcsec = 0.73"] = "fwhm_arcsec = 5.0"
    rc, err = _sizes_with_lsst_changed(tmp_path, capsys, "fine", changes)
    _assert_one_line_naming(rc, err, "fine.toml")
    assert "smallest stamp (41 px of pixel_scale_arcsec = 0.01" in err and "fwhm 5.0" in err


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda p: p.replace(foo=1), r"Survey.replace: unknown field 'foo'"),
        (lambda p: p.replace(area_deg2=math.nan), r"field 'area_deg2' = nan"),
        (lambda p: p.replace(b=("x",) * 4), r"field 'b'"),
        (lambda p: jd.Cosmology(h="0.7"), r"field 'h' = '0.7': must be a number"),
        (lambda p: jd.Cosmology(sigma8=[0.8]), r"field 'sigma8' = \[0.8\]"),
        (lambda p: jd.forecast(p, jd.Cosmology(h=math.inf)), r"field 'h' = inf"),
        (lambda p: jd.forecast(p, nois="cell"), r"unknown option 'nois'"),
        (lambda p: jd.forecast(p, options="paper"), r"argument 'options' = 'paper'"),
        (lambda p: _load_pairing(None), r"pairing None: must be a built-in pairing's name"),
        (lambda p: _invert_fisher(np.ones((2, 3)), ("a", "b")), r"shape \(2, 3\): must be square"),
        (lambda p: jd.load_preset(3), r"unknown preset 3"),
    ],
)
def test_the_python_api_names_bad_values_before_any_tracing(call, match):
    """Wrong names, types, shapes, NaN and out-of-range values through the Python API are
    the package's own error (ConfigError, FisherError) naming the argument or field (no
    JAX, NumPy or os traceback)."""
    from jaxdipole.errors import JaxdipoleError

    preset = jd.load_preset("desi-bgs-lsst-y1")
    with pytest.raises(JaxdipoleError, match=match):
        call(preset)


def test_numpy_integers_are_taken_as_the_integers_they_are():
    """A count or seed from NumPy (np.int64 from an arange, np.int32) is accepted and kept as
    an int (manifests are JSON); a bool is still refused."""
    import json

    import numpy as np

    from jaxdipole.design.optimise import OptimiseConfig
    from jaxdipole.dipole.options import ForecastOptions
    from jaxdipole.errors import ConfigError
    from jaxdipole.sizes.kappa_run import KappaConfig

    k = KappaConfig(catalogue="mock", n_boot=np.int64(5), seed=np.int32(3), degree=np.int64(1))
    assert (k.n_boot, k.seed, k.degree) == (5, 3, 1) and type(k.seed) is int
    json.dumps(k.identity())
    o = ForecastOptions(z_nodes=np.int64(2))
    assert o.z_nodes == 2 and type(o.z_nodes) is int
    assert OptimiseConfig(steps=np.int64(3)).steps == 3
    with pytest.raises(ConfigError, match="z_nodes"):
        ForecastOptions(z_nodes=True)
    from jaxdipole.sizes.run import SizesConfig
    from jaxdipole.validation.run import ValidationConfig
    from jaxdipole.validation.simulate import Box

    sz = SizesConfig(n_galaxies=np.int64(20), chunk=np.int32(5), seed=np.int64(7))
    assert all(type(v) is int for v in (sz.n_galaxies, sz.chunk, sz.seed))
    json.dumps(sz.identity())
    v = ValidationConfig(
        bins=(np.int64(0),), seed=np.int64(1), n_realisations=np.int64(4), chunk=np.int32(2)
    )
    assert all(type(x) is int for x in (*v.bins, v.seed, v.n_realisations, v.chunk, v.n_side))
    json.dumps(v.as_dict())
    assert type(Box(n_side=np.int64(8), l_p_mpc_h=4.0).n_side) is int
    with pytest.raises(ConfigError, match="validation 'seed'"):
        ValidationConfig(seed=True)


def _load_pairing(name):
    from jaxdipole.compare.pairings import load_pairing

    return load_pairing(name)


def _invert_fisher(f, names):
    from jaxdipole.fisher.matrix import invert_fisher

    return invert_fisher(f, names)


def test_a_bug_inside_the_options_is_not_reported_as_an_unknown_option(monkeypatch):
    """forecast(**options) names an unknown keyword; a TypeError raised while the options
    are built (a bug, not the caller's) keeps its own traceback instead of an IndexError
    from the unknown-option report (as a stale module mixed with a new one once showed)."""
    import jaxdipole as jd
    from jaxdipole.dipole.options import ForecastOptions

    def broken(self):
        raise TypeError("a bug in the options")

    monkeypatch.setattr(ForecastOptions, "__post_init__", broken)
    with pytest.raises(TypeError, match="a bug in the options"):
        jd.forecast(jd.load_preset("desi-bgs-lsst-y1"), noise="cell")
