import math

import numpy as np
import pytest

import jaxdipole as jd
from jaxdipole.survey import ConfigError, Survey, load_config, load_preset, nbar_from_dndz

GOOD = dict(
    name="t",
    z_edges=[0.1, 0.2, 0.3],
    b=[1.5, 1.6],
    nbar_h3_mpc3=[1e-2, 1e-3],
    sigma_kappa=[0.4, 0.4],
    area_deg2=1000.0,
    l_p_mpc_h=4.0,
    separations_mpc_h=[10.0, 20.0],
)


def test_preset_numbers(preset, cosmo):
    assert preset.z_edges == (0.1, 0.2, 0.3, 0.4, 0.5)
    assert preset.area_deg2 == 5900.0 and preset.l_p_mpc_h == 4.0
    assert len(preset.separations_mpc_h) == 31 and preset.separations_mpc_h[-1] == 310.0
    # nbar independently: counts per deg^2 over the shell volume per deg^2, with distances
    # from CAMB if present, else from this package's background.
    counts = np.array([3074, 1909, 732, 120]) * 0.1
    z = np.array(preset.z_edges)
    camb = pytest.importorskip("camb")
    from jaxdipole.power import camb_params

    r = camb.get_background(camb_params(cosmo)).comoving_radial_distance(z) * cosmo.h
    vol = (4 * np.pi / 3) * (r[1:] ** 3 - r[:-1] ** 3) / (4 * np.pi * (180 / np.pi) ** 2)
    np.testing.assert_allclose(preset.nbar_h3_mpc3, counts / vol, rtol=1e-6)
    # physics.md's rough values 1.9e-2, 4.8e-3, 1.0e-3, 1.2e-4
    np.testing.assert_allclose(preset.nbar_h3_mpc3, [1.9e-2, 4.8e-3, 1.0e-3, 1.2e-4], rtol=0.06)
    d = np.asarray(jd.growth_factor(cosmo, np.array([0.15, 0.25, 0.35, 0.45])))
    np.testing.assert_allclose(preset.b, 1.34 / d, rtol=1e-12)


# slow: jaxdipole kappa on 2,000 deg^2 of the mock (4.5 min)
@pytest.mark.slow
def test_preset_sigma_kappa_is_the_learned_estimators_and_ye2025_the_papers(tmp_path):
    """desi-bgs-lsst-y1 holds what data/make_kappa_noise.py makes: the learned estimator's
    sigma_kappa_effective, response error, environment bias and redshift response, to 2e-3 (the stored 4
    decimals, and a fit of 600 Adam steps whose last digits follow the machine's
    floating-point reductions; the bias's slope to 2e-2); it
    does not beat the known-model bound by more than the response's 2 sigma in any bin;
    ye2025 is the same survey with the paper's Table 2 and eta = 1."""
    from jaxdipole.data.make_kappa_noise import learned_kappa_noise, preset_sigma_kappa

    preset, paper = load_preset("desi-bgs-lsst-y1"), load_preset("ye2025")
    assert preset.kappa_estimator == "learned" and paper.kappa_estimator == "eta1"
    sigma, frac, summary = learned_kappa_noise(workdir=tmp_path)
    np.testing.assert_allclose(preset.sigma_kappa, sigma, atol=2e-3)
    env = summary["environment"]
    np.testing.assert_allclose(preset.b_kappa_over_b, env["b_kappa_over_b"], atol=2e-3)
    np.testing.assert_allclose(preset.db_kappa_over_b_dz, env["db_kappa_over_b_dz"], atol=2e-2)
    # printed to 3 decimals; the same fit's last digits as above, scaled by 1/eta_z's ~1
    eps = [b["redshift_response"] for b in summary["bins"]]
    np.testing.assert_allclose(preset.redshift_response, eps, atol=3e-3)
    bound = preset_sigma_kappa()
    known = load_preset("desi-bgs-lsst-y1-bound")
    assert known.kappa_estimator == "optimal"
    np.testing.assert_allclose(known.sigma_kappa, bound, atol=5e-5)
    assert (
        known.replace(
            name=preset.name,
            description=preset.description,
            sigma_kappa=preset.sigma_kappa,
            kappa_estimator="learned",
            response_error_frac=preset.response_error_frac,
            response_area_deg2=preset.response_area_deg2,
            response_floor_frac=preset.response_floor_frac,
            b_kappa_over_b=preset.b_kappa_over_b,
            db_kappa_over_b_dz=preset.db_kappa_over_b_dz,
            redshift_response=preset.redshift_response,
        )
        == preset
    )
    err = np.array([b["response_error"] / b["response"] for b in summary["bins"]])
    assert np.all(np.asarray(preset.sigma_kappa) > bound * (1 - 2 * err)), (sigma, bound)
    assert paper.sigma_kappa == (0.48, 0.44, 0.39, 0.40)
    assert preset.replace(
        sigma_kappa=paper.sigma_kappa,
        kappa_estimator="eta1",
        response_error_frac=None,
        response_area_deg2=None,
        response_floor_frac=None,
        b_kappa_over_b=None,
        db_kappa_over_b_dz=None,
        redshift_response=None,
    ) == paper.replace(name=preset.name, description=preset.description)


def test_preset_response_prior_is_the_tables():
    """desi-bgs-lsst-y1's response prior is data/response_prior.json's: the whole
    calibration's spread at the area it was measured over, and the floor the planted
    checks verify (the larger of the two mock families' in each bin)."""
    from jaxdipole.data.make_response_prior import stored_table

    preset, t = load_preset("desi-bgs-lsst-y1"), stored_table()
    assert preset.response_area_deg2 == t["spread"]["area_deg2"]
    assert list(preset.response_error_frac) == t["spread"]["response_error_frac"]
    assert list(preset.response_floor_frac) == t["response_floor_frac"]
    r = np.asarray(t["spread"]["responses"])
    np.testing.assert_allclose(
        t["spread"]["response_error_frac"],
        r.std(axis=0, ddof=1) / np.abs(r.mean(axis=0)),
        atol=5e-5,
    )
    floors = np.array([c["floor_frac"] for c in t["checks"]])
    assert {c["family"] for c in t["checks"]} == {"bgs-mock", "independent-blanton-shen"}
    np.testing.assert_allclose(t["response_floor_frac"], floors.max(axis=0), atol=5e-5)


# slow: one of the table's draws and one family's planted check, rerun (3-5 min)
@pytest.mark.slow
def test_the_response_prior_table_is_reproduced(tmp_path):
    """data/make_response_prior.py reproduces its table: the first draw's responses and the
    independent mock's planted check (to 2e-3: a fit of 600 Adam steps whose last digits
    follow the machine's floating-point reductions)."""
    from jaxdipole.data import make_response_prior as m

    t = m.stored_table()
    first = m.spread_draw(t["spread"]["seeds"][0], t["spread"]["area_deg2"], tmp_path)
    np.testing.assert_allclose(first, t["spread"]["responses"][0], atol=2e-3)
    stored = next(c for c in t["checks"] if c["family"] == "independent-blanton-shen")
    got = m.planted_check(stored["family"], stored["seed"], stored["area_deg2"])
    for key in ("data_response", "injected_response", "difference_error", "floor_frac"):
        np.testing.assert_allclose(got[key], stored[key], atol=2e-3, err_msg=key)


def test_nbar_from_dndz_partial_overlap(cosmo):
    # A bin straddling two slices gets the integral of the step function.
    got = nbar_from_dndz(cosmo, [0.15, 0.25], [0.1, 0.2, 0.3], [1000.0, 2000.0])
    vol = float(jd.shell_volume_mpc3_h3(cosmo, 0.15, 0.25, 1.0))
    assert math.isclose(got[0], (0.05 * 1000 + 0.05 * 2000) / vol, rel_tol=1e-12)


@pytest.mark.parametrize(
    "field,value,match",
    [
        ("z_edges", [0.3, 0.2, 0.1], "z_edges"),
        ("z_edges", [-0.1, 0.2, 0.3], "z_edges"),
        ("area_deg2", 0.0, "area_deg2"),
        ("area_deg2", 50000.0, "area_deg2"),
        ("area_deg2", float("nan"), "area_deg2"),
        ("nbar_h3_mpc3", [1e-2, -1.0], "nbar_h3_mpc3"),
        ("nbar_h3_mpc3", [1e-2, float("nan")], "nbar_h3_mpc3"),
        ("sigma_kappa", [0.4, -0.1], "sigma_kappa"),
        ("sigma_kappa", [0.4], "sigma_kappa"),
        ("l_p_mpc_h", -4.0, "l_p_mpc_h"),
        ("separations_mpc_h", [0.0, 10.0], "separations_mpc_h"),
        ("separations_mpc_h", [20.0, 10.0], "separations_mpc_h"),
        ("b", [1.0, 1.0, 1.0], "'b'"),
        ("nbar_kappa_h3_mpc3", [0.0, 1.0], "nbar_kappa"),
        ("kappa_estimator", "best", "kappa_estimator"),
        ("sigma_kappa_measured", [0.5, 0.01], "sigma_kappa_measured"),
    ],
)
def test_bad_fields_are_named(field, value, match):
    with pytest.raises(ConfigError, match=match) as err:
        Survey(**{**GOOD, field: value})
    assert repr(value)[:4] in str(err.value) or "nan" in str(err.value)


def _write(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


def test_toml_overrides_preset(tmp_path):
    s, c = load_config(
        _write(tmp_path, 'preset = "desi-bgs-lsst-y1"\narea_deg2 = 1000.0\n[cosmology]\nh = 0.7\n')
    )
    assert s.area_deg2 == 1000.0 and c.h == 0.7 and s.n_bins == 4


def test_toml_full_file(tmp_path):
    s, _ = load_config(
        _write(
            tmp_path,
            """
z_edges = [0.1, 0.3]
bias = [1.5]
nbar_h3_mpc3 = [1e-3]
sigma_kappa = [0.3]
area_deg2 = 100
l_p_mpc_h = 5
separations_mpc_h = [10, 20, 40]
""",
        )
    )
    assert s.b == (1.5,) and s.l_p_mpc_h == 5.0


@pytest.mark.parametrize(
    "text,match",
    [
        ('preset = "nope"', "unknown preset 'nope'"),
        ('preset = "desi-bgs-lsst-y1"\nareaa = 3', "unknown key 'areaa'"),
        ("z_edges = [0.1, ", "malformed TOML"),
        ('preset = "desi-bgs-lsst-y1"\narea_deg2 = "big"', "area_deg2"),
        ('preset = "desi-bgs-lsst-y1"\n[cosmology]\nh = -1.0', "'h'"),
        ('preset = "desi-bgs-lsst-y1"\n[cosmology]\nomega = 1.0', "unknown cosmology key 'omega'"),
        ('preset = "desi-bgs-lsst-y1"\nbias = [1, 2, 3, 4]', "exactly one of 'bias'"),
        (
            'preset = "desi-bgs-lsst-y1"\nseparations_mpc_h = {start = 10, stop = 5, step = 1}',
            "separations_mpc_h",
        ),
    ],
)
def test_bad_toml(tmp_path, text, match):
    with pytest.raises(ConfigError, match=match):
        load_config(_write(tmp_path, text))


def test_missing_file():
    with pytest.raises(ConfigError, match="cannot read config file"):
        load_config("/nonexistent/x.toml")


def test_unknown_preset():
    with pytest.raises(ConfigError, match="unknown preset"):
        load_preset("desi")
