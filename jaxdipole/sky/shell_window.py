"""The footprint's window of Xi_2, from each kappa object's kept shell (docs/physics.md
section 13, "The window of Xi_2").

Xi_2 is the kappa noise (white, at each kappa object y) times the number counts'
clustering summed over y's separation shell: with uniform densities in the bin's volume V
(the forecast's), the counted estimator's

    N_b N_b' C2_bb' = sigma^2 n_k n^2 int_V dy X_bb'(y),
    X_bb'(y) = int int ds ds' mu mu' 1_b(s) 1_b'(s') W(y - s) W(y - s') xi_g(s - s'),

W the indicator of V, N_b = n_k n int_V dy S_b(y), S_b(y) = int ds mu^2 1_b W(y - s). In an
unbounded volume X is X_inf and S is S_inf, the same for every y, so the footprint's factor
on the unbounded Xi_2 is

    F_bb' = <e_bb'(y)> / (<k_b(y)> <k_b'(y)>),   e = X(y) / X_inf,  k = S(y) / S_inf,

averages over y uniform in V. The aligned-pair factor K(max) / (K K) of sky/window.py
takes e_bb' = k_max(b, b'), which holds where xi_g is short-ranged against the shell (each
kept pair adds its own variance) and overstates the variance where xi_g is coherent across
the shell: a shell cut to a fraction k keeps a fraction ~k^2 of a coherent sum's square.

X(y) exactly (plane-parallel about y, line of sight n_y; a shell of radius d_eff for the
mask): with g_b(s_hat) = mu W(y - d_b s_hat) on the sphere and its harmonic coefficients
g_blm (frame with pole n_y), the plane-wave expansion and xi_g = sum_L xi_L L_L gives

    X_bb'(y) = (2 / pi) sum_m sum_{l l'} i^(l' - l) g_blm conj(g_b'l'm) T^L_mll' I^L_bb'll',
    T^L_mll' = int dOmega Y_lm Y_l'm L_L(cos theta),
    I^L_bb'll' = int k^2 dk P_L(k) J_bl(k) J_b'l'(k),

J_bl the shell-averaged j_l(k s) (weight s^2 over [d - w/2, d + w/2], or j_l(k d) for the
paper's shells), P_L the Kaiser multipoles of the bin's galaxies, P_0 = (b^2 + 2bf/3 + f^2/5)
P, P_2 = (4bf/3 + 4f^2/7) P, P_4 = 8f^2/35 P (linear P of the forecast's cosmology: the
ratio e needs only its shape). The unbounded shell has g = cos theta: X_inf = (4 pi / 3)
(2 / pi) sum_L T^L_011 I^L_bb'11. Harmonics to :data:`LMAX` by Gauss-Legendre nodes in
cos theta and an FFT in phi; y :data:`N_Y` points of a scrambled Sobol sequence in V
(seed 0: the same points for every forecast; seeds differ by up to 1.3% in F,
examples/shell_window_convergence.py).

F is ill-defined where X_inf_bb' crosses zero (shells far apart), so the forecast takes the
footprint's Xi_2 as the aligned-pair one plus the rest, in units of the unbounded
diagonal (:func:`xi2_window_correction`); the rest is zero where xi_g is short-ranged.
"""

from __future__ import annotations

import functools

import numpy as np
from scipy.special import eval_legendre, roots_legendre, sph_harm_y, spherical_jn

from jaxdipole.sky.footprint import pixel_index
from jaxdipole.sky.geometry import sky_coordinates, unit_vectors

LMAX = 40
N_Y = 512
N_RADIAL = 6  # Gauss-Legendre nodes of the shell average of j_l
# midpoint rule in k (h/Mpc): 0.001 resolves j_l(k d) to d = 600 Mpc/h, and P above
# k = 2 adds nothing at l <= LMAX for the shells the forecast takes (d >= 10 Mpc/h)
K_GRID = np.arange(0.0005, 2.0, 0.001)


@functools.lru_cache(maxsize=2)
def _harmonics(lmax: int):
    """(x, w, y [l, m, j] = Y_lm(theta_j, 0), T {L: [m, l, l']}) on Gauss-Legendre nodes
    exact for the couplings (degree <= 2 lmax + 4)."""
    x, w = roots_legendre(lmax + 4)
    theta = np.arccos(x)
    y = np.zeros((lmax + 1, lmax + 1, len(x)))
    for ell in range(lmax + 1):
        for m in range(ell + 1):
            y[ell, m] = sph_harm_y(ell, m, theta, 0.0).real
    t = {
        L: 2 * np.pi * np.einsum("lmj,kmj,j->mlk", y, y, w * eval_legendre(L, x)) for L in (0, 2, 4)
    }
    return x, w, y, t


def shell_bessel(lmax: int, k, d_mpc_h, width_mpc_h) -> np.ndarray:
    """J [n_d, l, n_k]: j_l(k s) averaged over each shell (weight s^2; thin at d for
    ``width_mpc_h`` None)."""
    d = np.asarray(d_mpc_h, dtype=float)
    out = np.zeros((len(d), lmax + 1, len(k)))
    xs, ws = roots_legendre(N_RADIAL)
    for b, db in enumerate(d):
        if width_mpc_h is None:
            s, wt = np.array([db]), np.array([1.0])
        else:
            lo, hi = max(db - 0.5 * width_mpc_h, 0.0), db + 0.5 * width_mpc_h
            s = 0.5 * (hi - lo) * xs + 0.5 * (hi + lo)
            wt = ws * s**2 / np.sum(ws * s**2)
        for ell in range(lmax + 1):
            out[b, ell] = wt @ spherical_jn(ell, np.outer(s, k))
    return out


def kaiser_multipoles(p_k, b: float, f: float) -> dict:
    """{L: P_L(k)} of (b + f mu^2)^2 P(k)."""
    return {
        0: (b * b + 2 * b * f / 3 + f * f / 5) * p_k,
        2: (4 * b * f / 3 + 4 * f * f / 7) * p_k,
        4: (8 * f * f / 35) * p_k,
    }


DELTAS = (-4, -2, 0, 2, 4)  # l' - l coupled by L <= 4


def _kernel(lmax, k, p_ell, bessel):
    """K[m, l, delta, b, c] = i^delta sum_L T^L_m,l,l+delta I^L_bc,l,l+delta for l' = l + delta
    of :data:`DELTAS` (zero outside 0..lmax; module docstring, without the common 2 / pi)."""
    _, _, _, t = _harmonics(lmax)
    dk = np.gradient(k)
    n_l = lmax + 1
    out = np.zeros((n_l, n_l, len(DELTAS), bessel.shape[0], bessel.shape[0]))
    for L, p_l in p_ell.items():
        weighted = bessel * (k**2 * dk * p_l)
        for j, delta in enumerate(DELTAS):
            lo, hi = max(0, -delta), min(n_l, n_l - delta)  # l with l + delta in range
            ells = np.arange(lo, hi)
            # I[l, b, c] = sum_k weighted[b, l, k] bessel[c, l + delta, k]
            i_l = np.matmul(
                weighted[:, ells].transpose(1, 0, 2), bessel[:, ells + delta].transpose(1, 2, 0)
            )
            out[:, ells, j] += t[L][:, ells, ells + delta][..., None, None] * i_l[None]
    phase = np.real(1j ** np.asarray(DELTAS, dtype=float))
    return out * phase[None, None, :, None, None]


def sample_volume(mask, n_dec: int, r_lo: float, r_hi: float, n: int, seed: int):
    """Points [n, 3] uniform in V (mask pixels x [r_lo, r_hi)): a scrambled Sobol sequence
    in (occupied pixel, RA and sin Dec within it, r^3); the pixels have equal areas, so no
    point is rejected whatever the footprint's size."""
    from scipy.stats import qmc

    pixels = np.flatnonzero(mask)
    u = qmc.Sobol(4, scramble=True, seed=seed).random(n)
    band, col = np.divmod(
        pixels[np.minimum((u[:, 0] * len(pixels)).astype(np.int64), len(pixels) - 1)], 2 * n_dec
    )
    ra = (col + u[:, 1]) / (2 * n_dec) * 360.0
    dec = np.degrees(np.arcsin(np.clip((band + u[:, 2]) / n_dec * 2.0 - 1.0, -1.0, 1.0)))
    r = np.cbrt(r_lo**3 + u[:, 3] * (r_hi**3 - r_lo**3))
    return r[:, None] * unit_vectors(ra, dec)


def in_volume(p, mask, n_dec: int, r_lo: float, r_hi: float):
    """Whether points p [..., 3] (Mpc/h) lie in V: r in [r_lo, r_hi), their pixel in the mask."""
    r, ra, dec = sky_coordinates(p)
    return (r >= r_lo) & (r < r_hi) & mask[pixel_index(ra, dec, n_dec)]


def shell_grid(lmax: int = LMAX):
    """(cos theta [t], weights [t], phi [p]) of the sphere's quadrature in the local frame:
    Gauss-Legendre in cos theta, uniform in phi (the harmonic transform's nodes)."""
    x, w, _, _ = _harmonics(lmax)
    n_phi = 2 * lmax + 8
    return x, w, 2 * np.pi * np.arange(n_phi) / n_phi


def local_directions(y, lmax: int = LMAX):
    """s_hat [n_y, t, p, 3]: the grid of :func:`shell_grid` in each point's frame (pole
    n_y = y / |y|, the line of sight)."""
    x, _, phi = shell_grid(lmax)
    sin_t = np.sqrt(1.0 - x**2)
    cos_t = np.broadcast_to(x[:, None], (len(x), len(phi)))
    unit = np.stack([sin_t[:, None] * np.cos(phi), sin_t[:, None] * np.sin(phi), cos_t], -1)
    e3 = y / np.linalg.norm(y, axis=1, keepdims=True)
    ref = np.where(np.abs(e3[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    e1 = np.cross(ref, e3)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    frame = np.stack([e1, np.cross(e3, e1), e3], axis=1)  # [y, 3 local, 3 global]
    return np.einsum("tpa,yag->ytpg", unit, frame)


def kept_shell_sums(ys, inside, d_mpc_h, kern, lmax: int = LMAX, batch: int = 32):
    """(sum_y X(y) [n, n], sum_y k(y) [n]) over the points ``ys`` [n_y, 3]: X of the module
    docstring without the common 2 / pi, k the kept share of sum mu^2; ``inside(p)`` says
    whether points p [..., 3] lie in V, ``d_mpc_h`` [n] the shells' radii for the mask,
    ``kern`` from :func:`_kernel`."""
    x, w, phi = shell_grid(lmax)
    _, _, ylm, _ = _harmonics(lmax)
    legendre = (ylm * w).transpose(1, 0, 2)  # [m, l, t]: the quadrature of the l-transform
    d = np.asarray(d_mpc_h, dtype=float)
    n, n_l, n_phi = len(d), lmax + 1, len(phi)
    # q[m, l, delta, b, c] = sum_y Re(g_blm conj g_c,l+delta,m): the kernel is the same for
    # every y, so the y-sum comes first
    q = np.zeros((n_l, n_l, len(DELTAS), n, n))
    k_sum = np.zeros(n)
    for start in range(0, len(ys), batch):
        yb = ys[start : start + batch]
        s_hat = local_directions(yb, lmax)
        # the estimator's pairs: kappa at y, number counts at y - s (mu = n_y . s_hat)
        kept = np.stack([inside(yb[:, None, None] - db * s_hat) for db in d], 1)
        k_sum += kept.sum(axis=(0, 3)) @ (w * x**2) * (2 * np.pi / n_phi / (4 * np.pi / 3))
        g = kept * x[None, None, :, None]
        gm = np.fft.fft(g, axis=-1)[..., :n_l] * (2 * np.pi / n_phi)  # [y, b, t, m]
        gm = gm.transpose(3, 2, 1, 0).reshape(n_l, len(x), n * len(yb))  # [m, t, (b y)]
        glm = np.matmul(legendre, gm).reshape(n_l, n_l, n, len(yb))  # [m, l, b, y]
        for part in (glm.real, glm.imag):
            for j, delta in enumerate(DELTAS):
                lo, hi = max(0, -delta), min(n_l, n_l - delta)
                q[:, lo:hi, j] += np.matmul(
                    part[:, lo:hi], part[:, lo + delta : hi + delta].transpose(0, 1, 3, 2)
                )
    mfac = np.where(np.arange(n_l) == 0, 1.0, 2.0)  # m and -m
    return np.einsum("m,mljbc,mljbc->bc", mfac, q, kern), k_sum


def unbounded_x(kern) -> np.ndarray:
    """X_inf [n, n] (g = cos theta: g_10 = sqrt(4 pi / 3) alone), without the 2 / pi."""
    return (4 * np.pi / 3) * kern[0, 1, DELTAS.index(0)]


def xi2_window_correction(
    mask, n_dec, r_lo, r_hi, d_mpc_h, d_eff_mpc_h, width_mpc_h, b, f, p_k, lmax=LMAX
) -> np.ndarray:
    """D [n_d, n_d]: the footprint's Xi_2 beyond the aligned-pair factor, in units of the
    unbounded Xi_2's diagonal (module docstring):

        Xi_2 = Xi_2^inf K(max) / (K K) + sqrt(Xi_2^inf_bb Xi_2^inf_b'b') D_bb',
        D_bb' = [<X_bb'(y)> / (<k_b> <k_b'>) - X_inf_bb' <k>_max / (<k_b> <k_b'>)]
                / sqrt(X_inf_bb X_inf_b'b'),

    both terms from the same y so that D is zero where xi_g is short-ranged. ``p_k``: the
    linear P(k) on :data:`K_GRID`; b, f the bin's."""
    kern = _kernel(
        lmax, K_GRID, kaiser_multipoles(p_k, b, f), shell_bessel(lmax, K_GRID, d_mpc_h, width_mpc_h)
    )
    ys = sample_volume(mask, n_dec, r_lo, r_hi, N_Y, seed=0)
    x_sum, k_sum = kept_shell_sums(
        ys, lambda p: in_volume(p, mask, n_dec, r_lo, r_hi), d_eff_mpc_h, kern, lmax
    )
    x_mean, kept, x_inf = x_sum / len(ys), k_sum / len(ys), unbounded_x(kern)
    i = np.arange(len(kept))
    k_max = kept[np.maximum(i[:, None], i[None, :])]
    kk = np.outer(kept, kept)
    scale = np.sqrt(np.outer(np.diag(x_inf), np.diag(x_inf)))
    return (x_mean / kk - x_inf * k_max / kk) / scale


@functools.lru_cache(maxsize=16)
def _corrections(footprint, mask_digest, r_edges, d, d_eff, width, b, f, p_bytes):
    # mask_digest and p_bytes key the caches on the pixels and the spectrum; the windows
    # are also kept on disk beside JAX's cache (a few kB per footprint), keyed by the
    # package's digest too, since they cost ~10 s per bin
    from jaxdipole._io import save_npy_atomic
    from jaxdipole.sky.window import N_DEC, footprint_mask

    key = repr((mask_digest, r_edges, d, d_eff, width, b, f, LMAX, N_Y, N_RADIAL)).encode()
    path = _disk_path(key + p_bytes)
    if path is not None and path.is_file():
        try:
            got = np.load(path)
            if got.shape == (len(b), len(d), len(d)):
                return got
        except (OSError, ValueError):  # unreadable: made again below
            pass
    mask = footprint_mask(footprint)
    p_k = np.frombuffer(p_bytes)
    out = np.stack(
        [
            xi2_window_correction(
                mask, N_DEC, r_edges[i], r_edges[i + 1], d, d_eff, width, b[i], f[i], p_k
            )
            for i in range(len(b))
        ]
    )
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            save_npy_atomic(path, out)
        except OSError:  # a read-only cache folder: kept in memory only
            pass
    return out


def _windows_folder():
    """Where the windows are kept: beside the package's JAX cache, or None where it keeps
    none (the cache off, or a folder the user chose for JAX)."""
    from jaxdipole import _jaxconfig

    folder = _jaxconfig.own_cache_dir()
    return None if folder is None else folder.parent / "windows"


def _disk_path(key: bytes):
    """The window's file, or None where no folder is kept."""
    import hashlib

    from jaxdipole._stored import package_fingerprint

    folder = _windows_folder()
    if folder is None:
        return None
    digest = hashlib.sha256(package_fingerprint().encode() + key).hexdigest()
    return folder / f"xi2_{digest[:32]}.npy"


def footprint_xi2_corrections(
    footprint, cosmo, z_edges, d_mpc_h, d_eff_mpc_h, width_mpc_h, b, f, power_table
):
    """D [n_bins, n_d, n_d] of :func:`xi2_window_correction` for each bin of ``z_edges``
    through ``footprint`` (the forecast's b, f per bin and its linear P(k), from
    ``power_table`` as :func:`jaxdipole.power.linear_power_z0` takes it); built once per
    distinct input and kept on disk beside JAX's cache (about 10 s per bin of 30
    separations when made)."""
    from jaxdipole.cosmology import comoving_distance_mpc_h
    from jaxdipole.power import linear_power_z0
    from jaxdipole.sky.window import footprint_digest

    r = np.asarray(comoving_distance_mpc_h(cosmo, np.asarray(z_edges, dtype=float)))
    p_k = np.asarray(linear_power_z0(cosmo, K_GRID, power_table, extrapolate=True), dtype=float)
    digest = footprint_digest(footprint)
    as_tuple = lambda v: tuple(float(x) for x in np.asarray(v, dtype=float).ravel())  # noqa: E731
    return _corrections(
        footprint,
        digest,
        as_tuple(r),
        as_tuple(d_mpc_h),
        as_tuple(d_eff_mpc_h),
        None if width_mpc_h is None else float(width_mpc_h),
        as_tuple(b),
        as_tuple(f),
        p_k.tobytes(),
    ).copy()
