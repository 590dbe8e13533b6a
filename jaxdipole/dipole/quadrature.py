"""The k-quadrature and the spherical-Bessel kernel tables, as explicit inputs.

Every k-integral of the forecast has the form int dk g(k) j1(k d) [j1(k d')], with g
smooth and j1 oscillating with period 2 pi / d in k. The rule here is composite
Gauss-Legendre: panels uniform in ln k below ``k_lin`` (where k d_max < ~3 and nothing
oscillates) and panels of fixed width ``dk_panel`` in k above it, so that every panel
holds at most about one period of j1(k d_max) and ``nodes_per_panel`` Gauss points
integrate it to ~1e-10. The range [k_min, k_max] = [1e-5, 10] h/Mpc loses < 3e-5 of
the signal integral and < 1e-6 of the Xi_1 and Xi_4 integrals.

One integral is ultraviolet-sensitive: the diagonal of Xi_2, int dk k^2 P j1(kd)^2,
whose integrand tends to P(k)/(2 d^2) (j1^2 -> cos^2(kd)/(kd)^2 averages to
1/(2 k^2 d^2)), so a cut at 10 h/Mpc loses 2e-3 of it. The grid therefore carries
``tail`` nodes, Gauss-Legendre in ln k on [k_max, k_tail_max], where the j1 j1 product
is replaced by that oscillation average delta_dd' / (2 k^2 d^2); the off-diagonal
remainder oscillates as cos(k (d - d')) and is below 1e-5. Tested against scipy
quad to k = 60 h/Mpc.

The smooth factor g is not evaluated on those 4192 nodes. It is interpolated from a few
hundred ``smooth`` nodes (:func:`smooth_nodes`, segments ``SMOOTH_SEGMENTS``: uniform in
ln k to 0.04 h/Mpc, uniform in k across the baryon wiggles to 0.7 h/Mpc, uniform in ln k
above; 330 nodes) by local Lagrange polynomials of ``smooth_order`` points, each inside
its segment:
g(k_i) = sum_m A_im g(kappa_m). Every integral is linear in g, so the Bessel factors and
the weights fold into tables on the smooth nodes once per separations
(:func:`make_separations`), e.g. int dk g j1 j1' = sum_m g(kappa_m) T_m(d, d') with
T_m = sum_i A_im w_i j1(k_i d) j1(k_i d'): a Filon-type rule (the oscillating kernel
integrated exactly on the fine nodes, the smooth factor interpolated). With 6 points the
default segments hold every k-integral of the forecast to < 1e-5 of the direct rule
(measured 5e-6; BAO, fingers of god and every spectrum model included;
tests/dipole/test_smooth_quadrature.py) and P(k) itself to 3e-5 (1.2e-4 for camb-emu,
whose CAMB correction is a cubic spline on knots 0.067 apart in ln k), at a cost of
[n_smooth] x [n_smooth, n_d^2] instead of [n_k] x [n_k, n_d^2] per integral.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxdipole._pytree import as_array, pytree_dataclass, static_field
from jaxdipole._stored import stored_jit
from jaxdipole.errors import ConfigError

# (scale, upper edge in h/Mpc (None: k_max), largest spacing): power laws below
# 0.01 h/Mpc, the turnover in ln k, the baryon wiggles (period ~0.06 h/Mpc) at 12 nodes a
# period while their amplitude matters, the falling tail in ln k
SMOOTH_SEGMENTS = (("ln", 0.01, 0.1), ("ln", 0.04, 0.04), ("lin", 0.7, 0.005), ("ln", None, 0.03))


@pytree_dataclass
class KGrid:
    """Quadrature nodes ``k_h_mpc`` and weights ``w`` for int dk (weights in h/Mpc) [n_k],
    the tail's [n_tail], and the smooth nodes ``k_smooth_h_mpc`` [n_smooth] with the
    interpolation from them to the nodes (module docstring): g(k_i) = sum_s
    smooth_weight[i, s] g(k_smooth[smooth_index[i, s]]), [n_k, smooth_order] each."""

    k_h_mpc: jax.Array
    w: jax.Array
    k_tail_h_mpc: jax.Array
    w_tail: jax.Array
    k_smooth_h_mpc: jax.Array
    smooth_index: jax.Array
    smooth_weight: jax.Array


def make_kgrid(
    k_min_h_mpc: float = 1e-5,
    k_max_h_mpc: float = 10.0,
    k_lin_h_mpc: float = 0.01,
    n_log_panels: int = 24,
    dk_panel_h_mpc: float = 0.02,
    nodes_per_panel: int = 8,
    k_tail_max_h_mpc: float = 1e3,
    n_tail: int = 48,
    smooth_segments: tuple = SMOOTH_SEGMENTS,
    smooth_order: int = 6,
) -> KGrid:
    """Composite Gauss-Legendre rule for int_{k_min}^{k_max} dk and its smooth nodes (see
    module docstring; ``smooth_segments``: (scale 'ln' or 'lin', upper edge in h/Mpc or
    None for k_max, the largest spacing in ln k or in k) from k_min upwards)."""
    if not 0 < k_min_h_mpc < k_lin_h_mpc < k_max_h_mpc:
        raise ConfigError(
            f"k-grid: need 0 < k_min ({k_min_h_mpc}) < k_lin ({k_lin_h_mpc}) < k_max ({k_max_h_mpc})"
        )
    x, wx = np.polynomial.legendre.leggauss(nodes_per_panel)
    ks, ws = [], []
    # Log panels: int dk g = int dlnk k g.
    edges = np.linspace(np.log(k_min_h_mpc), np.log(k_lin_h_mpc), n_log_panels + 1)
    for lo, hi in zip(edges[:-1], edges[1:]):
        lnk = 0.5 * (hi - lo) * (x + 1) + lo
        ks.append(np.exp(lnk))
        ws.append(0.5 * (hi - lo) * wx * np.exp(lnk))
    n_lin = int(np.ceil((k_max_h_mpc - k_lin_h_mpc) / dk_panel_h_mpc))
    edges = np.linspace(k_lin_h_mpc, k_max_h_mpc, n_lin + 1)
    for lo, hi in zip(edges[:-1], edges[1:]):
        ks.append(0.5 * (hi - lo) * (x + 1) + lo)
        ws.append(0.5 * (hi - lo) * wx)
    if not k_tail_max_h_mpc > k_max_h_mpc:
        raise ConfigError(f"k-grid: need k_tail_max ({k_tail_max_h_mpc}) > k_max ({k_max_h_mpc})")
    xt, wt = np.polynomial.legendre.leggauss(n_tail)
    lo, hi = np.log(k_max_h_mpc), np.log(k_tail_max_h_mpc)
    k_tail = np.exp(0.5 * (hi - lo) * (xt + 1) + lo)
    k = np.concatenate(ks)
    edges = [k_min_h_mpc] + [k_max_h_mpc if hi is None else hi for _, hi, _ in smooth_segments]
    if not (np.all(np.diff(edges) > 0) and edges[-1] == k_max_h_mpc):
        raise ConfigError(
            f"k-grid: smooth segment edges {edges[1:]} must increase from k_min ({k_min_h_mpc}) "
            f"and end at k_max ({k_max_h_mpc})"
        )
    segments = smooth_nodes(
        edges,
        [step for *_, step in smooth_segments],
        [sc for sc, *_ in smooth_segments],
        smooth_order,
    )
    index, weight = lagrange_weights(k, segments, smooth_order)
    return KGrid(
        k_h_mpc=as_array(k),
        w=as_array(np.concatenate(ws)),
        k_tail_h_mpc=as_array(k_tail),
        w_tail=as_array(0.5 * (hi - lo) * wt * k_tail),
        k_smooth_h_mpc=as_array(np.concatenate([seg for seg, _ in segments])),
        smooth_index=jax.device_put(index),
        smooth_weight=as_array(weight),
    )


def smooth_nodes(edges, spacings, scales, order: int):
    """The smooth nodes: for each segment [edges[j], edges[j + 1]] its nodes (uniform in
    ln k for scale 'ln', in k for 'lin', at most ``spacings[j]`` apart, at least ``order``
    of them, both ends included) and its scale, as a list of (k [n_j], scale).

    A segment's upper node sits just below its edge (the next float down), so that a
    spectrum switched on at an edge (spectra.py's Jennings fit at 0.01 h/Mpc) is held by
    each segment as its one-sided limit."""
    out = []
    last = len(edges) - 2
    for j, (lo, hi, step, scale) in enumerate(zip(edges[:-1], edges[1:], spacings, scales)):
        hi = hi if j == last else np.nextafter(hi, 0.0)
        a, b = (np.log(lo), np.log(hi)) if scale == "ln" else (lo, hi)
        n = max(order, int(np.ceil((b - a) / step)) + 1)
        x = np.linspace(a, b, n)
        out.append((np.exp(x) if scale == "ln" else x, scale))
    return out


def lagrange_weights(k, segments, order: int):
    """(index [n_k, order] int, weight [n_k, order]): the ``order``-point Lagrange
    interpolation at each k from the nodes of the segment holding it (in that segment's
    coordinate), the stencil centred on k and shifted inwards at the segment's ends;
    indices into the concatenated nodes of ``segments``."""
    index = np.zeros((k.shape[0], order), dtype=np.int32)
    weight = np.zeros((k.shape[0], order))
    offset = 0
    hi_edges = np.array([seg[-1] for seg, _ in segments])
    which = np.minimum(np.searchsorted(hi_edges, k), len(segments) - 1)
    for j, (nodes, scale) in enumerate(segments):
        sel = which == j
        to_x = np.log if scale == "ln" else (lambda v: v)
        x, xn = to_x(k[sel]), to_x(nodes)
        h = (xn[-1] - xn[0]) / (xn.shape[0] - 1)
        start = np.clip(
            np.floor((x - xn[0]) / h).astype(int) - (order // 2 - 1), 0, xn.shape[0] - order
        )
        stencil = start[:, None] + np.arange(order)[None, :]  # [n_sel, order]
        xs = xn[stencil]
        w = np.ones_like(xs)
        for a in range(order):
            for b in range(order):
                if a != b:
                    w[:, a] *= (x - xs[:, b]) / (xs[:, a] - xs[:, b])
        index[sel] = stencil + offset
        weight[sel] = w
        offset += nodes.shape[0]
    return index, weight


def on_grid(kgrid: KGrid, g_smooth):
    """g [..., n_smooth] on the smooth nodes -> [..., n_k] on the quadrature nodes."""
    return jnp.sum(g_smooth[..., kgrid.smooth_index] * kgrid.smooth_weight, axis=-1)


def interpolation_matrix(kgrid: KGrid):
    """A [n_k, n_smooth] with g(k_i) = sum_m A_im g(kappa_m) (module docstring), dense: for
    a kernel [..., n_k], kernel @ A is its weight on each smooth node, so that
    sum_i g(k_i) kernel[..., i] = sum_m g(kappa_m) (kernel @ A)[..., m]."""
    dense = jnp.zeros((kgrid.k_h_mpc.shape[0], kgrid.k_smooth_h_mpc.shape[0]))
    rows = jnp.arange(kgrid.k_h_mpc.shape[0])[:, None]
    return dense.at[rows, kgrid.smooth_index].add(kgrid.smooth_weight)


def spherical_j1(x):
    """j1(x) = sin x / x^2 - cos x / x, with its Taylor series below x = 1e-2."""
    small = jnp.abs(x) < 1e-2
    xs = jnp.where(small, 1.0, x)
    exact = jnp.sin(xs) / xs**2 - jnp.cos(xs) / xs
    x2 = x * x
    series = x / 3.0 * (1.0 - x2 / 10.0 * (1.0 - x2 / 28.0))
    return jnp.where(small, series, exact)


_SHELL_X, _SHELL_W = np.polynomial.legendre.leggauss(8)


def _shell_mean_j1(k, d_lo, d_hi):
    """<j1(k s)> over the shell d_lo < s < d_hi with weight s^2.

    Where the shell spans more than one radian (k (d_hi - d_lo) > 1) this uses
    int x^2 j1(x) dx = -x sin x - 2 cos x; narrower, that difference cancels
    catastrophically, and 8-point Gauss-Legendre over the shell is exact to ~1e-15.
    """
    prim = lambda x: -x * jnp.sin(x) - 2.0 * jnp.cos(x)  # noqa: E731
    vol = (d_hi**3 - d_lo**3) / 3.0
    wide = k * (d_hi - d_lo) > 1.0
    ks = jnp.where(wide, k, 1.0)
    exact = (prim(ks * d_hi) - prim(ks * d_lo)) / (ks**3 * vol)
    s_nodes = d_lo[..., None] + 0.5 * (d_hi - d_lo)[..., None] * (_SHELL_X + 1.0)  # [n_d, 1, 8]
    w_nodes = 0.5 * (d_hi - d_lo)[..., None] * _SHELL_W
    narrow = jnp.sum(w_nodes * s_nodes**2 * spherical_j1(k[..., None] * s_nodes), axis=-1) / vol
    return jnp.where(wide, exact, narrow)


def j1_table(k_h_mpc, d_mpc_h, shell_width_mpc_h=None):
    """Table j1(k d) shaped [n_d, n_k].

    With ``shell_width_mpc_h`` the kernel is averaged over each separation shell
    [d - w/2, d + w/2] with the pair-count weight s^2, which is what a binned estimator
    measures; without it j1 is taken at the bin centre (the paper's choice).
    """
    k = jnp.asarray(k_h_mpc, dtype=float)[None, :]
    d = jnp.asarray(d_mpc_h, dtype=float)[:, None]
    if shell_width_mpc_h is None:
        return spherical_j1(k * d)
    half = 0.5 * shell_width_mpc_h
    return _shell_mean_j1(k, d - half, d + half)


_SUB_SHELLS = 8


def shell_measure(d_mpc_h, width_mpc_h, contiguous: bool):
    """int s^2 ds over each separation shell [d - w/2, d + w/2], in (Mpc/h)^3: the exact
    (d_hi^3 - d_lo^3)/3 = d^2 w + w^3/12 for contiguous shells, d^2 w in the paper's
    convention (its Eq. cov3). The shot-noise terms (Xi_3, the multipoles') are
    (pi/2) / this times their coefficients: int dk k^2 <j1>_i <j1>_j = (pi/2) delta_ij / measure_i.
    """
    d = jnp.asarray(d_mpc_h, dtype=float)
    if not contiguous:
        return d**2 * width_mpc_h
    return d**2 * width_mpc_h + width_mpc_h**3 / 12.0


def shell_mean_jl(ell: int, k_h_mpc, d_mpc_h, shell_width_mpc_h):
    """<j_ell(k s)> over the shells [d - w/2, d + w/2] with weight s^2: [n_d, n_k].

    Each shell is cut into 8 sub-shells with 8 Gauss-Legendre nodes each; a sub-shell spans
    k w / 8 < 1.3 rad at k = 10 h/Mpc and w = 10 Mpc/h, where 8 nodes are exact to ~1e-10.
    (j1 has a closed form, :func:`j1_table`; the clustering multipoles use this.)
    """
    k = jnp.asarray(k_h_mpc, dtype=float)
    d = jnp.asarray(d_mpc_h, dtype=float)
    w = shell_width_mpc_h
    lo = d - 0.5 * w
    sub = w / _SUB_SHELLS
    edges = lo[:, None] + sub * np.arange(_SUB_SHELLS)[None, :]  # [n_d, n_sub]
    s = (edges[..., None] + 0.5 * sub * (_SHELL_X + 1.0)).reshape(d.shape[0], -1)  # [n_d, 64]
    ws = jnp.tile(0.5 * sub * _SHELL_W, _SUB_SHELLS) * s**2
    vol = ((d + 0.5 * w) ** 3 - lo**3) / 3.0
    # one separation at a time: [64, n_k] each, not [n_d, 64, n_k]
    rows = jax.lax.map(lambda a: a[1] @ spherical_jl(ell, a[0][:, None] * k[None, :]), (s, ws))
    return rows / vol[:, None]


def jl_table(ell: int, k_h_mpc, d_mpc_h, shell_width_mpc_h=None):
    """j_ell(k d) [n_d, n_k] at the separations (the paper's convention) or, with
    ``shell_width_mpc_h``, averaged over the separation shells (:func:`shell_mean_jl`)."""
    if shell_width_mpc_h is not None:
        return shell_mean_jl(ell, k_h_mpc, d_mpc_h, shell_width_mpc_h)
    k = jnp.asarray(k_h_mpc, dtype=float)
    d = jnp.asarray(d_mpc_h, dtype=float)
    return spherical_jl(ell, d[:, None] * k[None, :])


def _jl_series(ell: int, x, n_terms: int = 12):
    """j_ell(x) = x^ell / (2 ell + 1)!! sum_n (-x^2/2)^n / (n! prod_{m=1}^n (2 ell + 2m + 1))."""
    dfact = float(np.prod(np.arange(1, 2 * ell + 2, 2)))
    term = jnp.ones_like(x)
    total = term
    for n in range(1, n_terms):
        term = term * (-0.5 * x * x) / (n * (2 * ell + 2 * n + 1))
        total = total + term
    return x**ell / dfact * total


def _jl_closed(ell: int, x):
    s, c = jnp.sin(x), jnp.cos(x)
    if ell == 0:
        return s / x
    if ell == 1:
        return s / x**2 - c / x
    if ell == 2:
        return (3.0 / x**3 - 1.0 / x) * s - 3.0 * c / x**2
    if ell == 3:
        return (15.0 / x**4 - 6.0 / x**2) * s - (15.0 / x**3 - 1.0 / x) * c
    if ell == 4:
        return (105.0 / x**5 - 45.0 / x**3 + 1.0 / x) * s + (-105.0 / x**4 + 10.0 / x**2) * c
    raise ValueError(f"spherical Bessel order {ell}: only 0 to 4 are implemented")


def spherical_jl(ell: int, x):
    """Spherical Bessel j_ell(x) for ell in {0, 1, 2, 3, 4}.

    Closed form above x = 2 (ell = 3, 4; 1 for lower orders), where its cancellation costs
    < 1e-12; the 12-term Taylor series below, exact there to < 1e-15.
    """
    x = jnp.asarray(x, dtype=float)
    cut = 2.0 if ell >= 3 else 1.0
    small = jnp.abs(x) < cut
    xs = jnp.where(small, cut, x)
    return jnp.where(small, _jl_series(ell, jnp.where(small, x, 0.0)), _jl_closed(ell, xs))


@pytree_dataclass
class Separations:
    """The separations and their Bessel kernels on one k-grid: ``d_mpc_h`` [n_d] and
    j_ell(k d) [n_d, n_k] for ell = 0..3 (:func:`jl_table`; shell-averaged when the static
    ``shell_width_mpc_h`` is given), None for an order not built.

    They depend on neither the cosmology nor the survey numbers, and the shell averages
    are most of the cost of the kernels (8 x 8 Gauss nodes per shell), so
    :func:`make_separations` builds them once and the forecast takes them as an input in
    place of a bare array of separations (dipole/prepare.py keeps them per separations).

    With j1 (j3) built, the forecast's integrals folded onto the smooth nodes (module
    docstring), for g on ``kgrid.k_smooth_h_mpc``: ``jj1`` [n_smooth, n_d, n_d] with
    int dk g j1 j1' = g @ jj1, ``kj1`` (``kj3``) [n_smooth, n_d] with int dk g k j1 = g @ kj1.
    """

    d_mpc_h: jax.Array
    j0: jax.Array | None = None
    j1: jax.Array | None = None
    j2: jax.Array | None = None
    j3: jax.Array | None = None
    jj1: jax.Array | None = None
    kj1: jax.Array | None = None
    kj3: jax.Array | None = None
    shell_width_mpc_h: float | None = static_field(default=None)

    def table(self, ell: int) -> jax.Array:
        """j_ell [n_d, n_k]; a clear error where this order was not built."""
        value = getattr(self, f"j{ell}")
        if value is None:
            raise ConfigError(
                f"Separations: the j{ell} table was not built (make_separations(..., orders=...))"
            )
        return value


@stored_jit(static_argnames=("shell_width_mpc_h", "orders"))
def make_separations(
    kgrid: KGrid, d_mpc_h, shell_width_mpc_h: float | None = None, orders=(0, 1, 2, 3)
) -> Separations:
    """The :class:`Separations` of ``d_mpc_h`` on ``kgrid``: j_ell for ell in ``orders``."""
    k = kgrid.k_h_mpc
    d = jnp.asarray(d_mpc_h, dtype=float)
    tables = {
        f"j{ell}": (
            j1_table(k, d, shell_width_mpc_h)
            if ell == 1
            else jl_table(ell, k, d, shell_width_mpc_h)
        )
        for ell in orders
    }
    w = kgrid.w
    a = interpolation_matrix(kgrid) if 1 in orders or 3 in orders else None
    if 1 in orders:
        j1 = tables["j1"]
        n_d, n_k = j1.shape
        jj = (j1[:, None, :] * (w * j1)[None, :, :]).reshape(n_d * n_d, n_k)
        tables["jj1"] = (jj @ a).T.reshape(-1, n_d, n_d)
        tables["kj1"] = (w * k * j1 @ a).T
    if 3 in orders:
        tables["kj3"] = (w * k * tables["j3"] @ a).T
    return Separations(d_mpc_h=d, shell_width_mpc_h=shell_width_mpc_h, **tables)
