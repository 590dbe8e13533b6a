"""The smooth-node k-quadrature (dipole/quadrature.py): interpolating the smooth factor g(k)
from the smooth nodes and folding the Bessel factors onto them gives the same integrals as
the direct composite Gauss-Legendre rule on every node, for each spectrum model."""

import jax
import numpy as np
import pytest
import tolerances as tol

import jaxdipole as jd
from jaxdipole.dipole import kernels as K
from jaxdipole.dipole import prepare as P
from jaxdipole.dipole.quadrature import lagrange_weights, make_kgrid, on_grid, smooth_nodes
from jaxdipole.spectra import spectra_table


def test_lagrange_reproduces_quintics_per_segment():
    """Six-point Lagrange in each segment's coordinate is exact for polynomials of degree 5
    in that coordinate (and the weights of each node sum to 1)."""
    segments = smooth_nodes([1e-3, 0.05, 2.0], [0.3, 0.1], ["ln", "lin"], 6)
    nodes = np.concatenate([s for s, _ in segments])
    k = np.geomspace(1e-3, 2.0, 400)
    index, weight = lagrange_weights(k, segments, 6)
    np.testing.assert_allclose(weight.sum(axis=1), 1.0, rtol=0, atol=1e-12)
    for seg, scale in segments:
        x_of = np.log if scale == "ln" else (lambda v: v)
        sel = (k >= seg[0]) & (k <= seg[-1])
        poly = lambda x: 1.0 + x - 0.3 * x**2 + 0.05 * x**3 + 0.01 * x**5  # noqa: E731
        values = np.zeros(nodes.size)
        start = np.searchsorted(nodes, seg[0])
        values[start : start + seg.size] = poly(x_of(seg))
        got = np.sum(values[index[sel]] * weight[sel], axis=1)
        np.testing.assert_allclose(got, poly(x_of(k[sel])), rtol=1e-11)


def _direct(kern, cosmo, z_edges, power_table):
    """The integrals of kernels.py on all quadrature nodes, spectra evaluated there, in NumPy
    (no tail: the tail nodes are shared by both rules)."""
    kg = kern.kgrid
    k, w = np.asarray(kg.k_h_mpc), np.asarray(kg.w)
    z_mid = 0.5 * (z_edges[1:] + z_edges[:-1])
    spec = jax.jit(spectra_table, static_argnums=3)(
        cosmo, kg.k_h_mpc, z_mid, kern.spectra, power_table
    )
    parts = jax.jit(K._dipole_integrands)(kern, kg.k_h_mpc, spec)
    sig, xi1, xi2, xi4, oct_ = (np.asarray(x) for x in parts)
    j1, j3 = np.asarray(kern.j1), np.asarray(kern.j3)
    vel = lambda g, j: (w * k * g) @ j.T  # noqa: E731
    kk = lambda g: (j1 * (w * g)[..., None, :]) @ j1.T  # noqa: E731
    lens = vel(np.asarray(spec)[:, 0] / k, j1)
    return dict(
        i_nu=vel(sig, j1), i_pp=kk(xi1), i_k2p=kk(xi2), i_p=kk(xi4), i_oct=vel(oct_, j3), lens=lens
    )


def _smooth(kern):
    ks = kern.kgrid.k_smooth_h_mpc
    sig, xi1, xi2, xi4, oct_ = K._dipole_integrands(kern, ks, kern.spectra_mpc3_h3)
    no_tail = lambda g: np.zeros(g.shape[:-1] + kern.kgrid.k_tail_h_mpc.shape)  # noqa: E731
    kk = lambda g: K.kk_integral(kern, g, no_tail(g))  # noqa: E731
    return dict(
        i_nu=K.velocity_integral(kern, sig),
        i_pp=kk(xi1),
        i_k2p=kk(xi2),
        i_p=kk(xi4),
        i_oct=K.velocity_integral(kern, oct_, order=3),
        lens=K.velocity_integral(kern, kern.spectra_mpc3_h3[:, 0] / ks),
    )


def _check(options):
    survey, cosmo = jd.load_preset("desi-bgs-lsst-y1"), jd.PLANCK18_PAPER
    tables = P.make_tables(cosmo, P.resolve_shells(jd.ForecastOptions.from_flat(options), survey))
    z = np.asarray(survey.z_edges, dtype=float)
    seps = P.separations(tables, survey.separations_mpc_h)
    kern = jax.jit(P.kernels)(cosmo, z, seps, tables)
    ref, got = _direct(kern, cosmo, z, tables.power_table), jax.jit(_smooth)(kern)
    for name, r in ref.items():
        err = np.max(np.abs(np.asarray(got[name]) - r)) / np.max(np.abs(r))
        assert err < tol.SMOOTH_VS_DIRECT, (options, name, err)


def test_smooth_rule_matches_direct_rule_default():
    _check({})


# slow: one preparation per spectrum model (about 5 s each)
@pytest.mark.slow
@pytest.mark.parametrize(
    "options",
    [
        dict(spectra="halofit", fog_sigma_v_mpc_h=5.0),
        dict(spectra="bel2019"),
        dict(spectra="jennings2012"),
        dict(power="eh", shells="paper"),
    ],
    ids=["halofit-fog", "bel2019", "jennings2012", "eh-paper"],
)
def test_smooth_rule_matches_direct_rule(options):
    _check(options)


def test_on_grid_follows_the_spectrum():
    """P(k) interpolated from the smooth nodes to the quadrature nodes, BAO included, at
    every node on [1e-5, 10] h/Mpc: Eisenstein-Hu to 1e-4 (measured 3e-5), camb-emu to 3e-4
    (measured 1.2e-4, near 0.007 h/Mpc: its CAMB correction is a cubic spline on knots 0.067
    apart in ln k, with kinks in the third derivative the 6-point stencils see)."""
    kg = make_kgrid()
    z = np.asarray([0.15])
    spectra = jax.jit(spectra_table, static_argnums=3)
    # P is pointwise in k: both node sets in one call (one compilation per table)
    k = np.concatenate([kg.k_smooth_h_mpc, kg.k_h_mpc])
    n_smooth = len(kg.k_smooth_h_mpc)
    for table, bound in ((None, 1e-4), (jd.load_power_emulator(), 3e-4)):
        both = spectra(jd.PLANCK18_PAPER, k, z, "linear", table)
        coarse, fine = both[..., :n_smooth], both[..., n_smooth:]
        err = np.abs(np.asarray(on_grid(kg, coarse[0, 0])) / np.asarray(fine[0, 0]) - 1)
        assert err.max() < bound, (table is None, err.max())
