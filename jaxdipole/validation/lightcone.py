"""Light-cone mocks with a footprint: Gaussian fields seen from an observer, sampled into
sky catalogues (numbers, randoms, kappa) for ``jaxdipole measure``.

One Gaussian linear density field delta_0 at z = 0 (power P_m(k) of the forecast's
``--power``, white noise from ``numpy.random.default_rng(seed)``) on a grid of
``cell_mpc_h`` that holds the cone from z_min to z_max over the footprint, observer at the
origin. With V = f calH D grad(psi_0), psi_0(k) = delta_0(k) / k^2 (docs/physics.md
section 1), at a galaxy at x = r n and redshift z(r):

    Delta  = D(z) [ b(z) delta_W - f(z) n_i n_j T_ij ],   T_ij = IFFT[-k_i k_j / k^2 W delta_0],
    kappa_v = -A(z) f(z) calH(z) D(z) n_i u_i,           u_i  = IFFT[i k_i / k^2 delta_0],

the paper's Delta and kappa_v exactly (the Kaiser term with the local line of sight, no
plane-parallel step), A = 1 - 1/(calH r). Delta is smoothed by a Gaussian W(k) =
exp(-k^2 R^2 / 2) (``smoothing_mpc_h``) so that it stays above -1 in almost every cell;
kappa_v is not smoothed. Number-count galaxies are Poisson draws of nbar(z) V_cell
max(1 + Delta, 0) per cell, placed uniformly within their cell and then cut exactly to the
footprint and the range (every cell's draws are made, so that a mock does not depend on
which cells the draw skips as unable to reach the cone) (the footprint's polygons on equal-area pixels of 0.079 deg^2,
sky.footprint.footprint_pixels); randoms are drawn the same way with Delta = 0 and ``randoms_per_galaxy`` times the
density; the kappa catalogue is the number-count galaxies themselves with kappa_hat =
kappa_v + sigma_kappa(z) x N(0, 1). nbar(z) (from the survey's dN/dz: :func:`nbar_at`),
sigma_kappa per redshift bin and b(z) (b0 / D(z) where the survey gives b0, else per bin)
are the survey's.

What the mean of the estimator is for such a mock (:func:`clipping_factors`): for jointly
Gaussian Delta and kappa, Stein's lemma gives <max(1 + Delta, 0) kappa> = P(Delta > -1)
<Delta kappa>, and the estimator divides by the mean density E[max(1 + Delta, 0)], so the
measured dipole is c = P(Delta > -1) / E[max(1 + Delta, 0)] times the one of the smoothed
field (c from the mock's own cells, per bin); the smoothing enters the expectation as W(k)
on P(k) (measure/expectation.py). The cell adds no smoothing to the pairs beyond that: each
galaxy carries its cell's Delta and kappa_v, so pairs see the fields at cell centres, and
separations well above the cell (>= 3 cells) are what the mock checks. The grid is a cube
as wide as the cone's longest side: the Gaussian field is periodic on it, and a grid thin
along one axis makes a pair's periodic images correlate at a few hundred Mpc/h.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial import cKDTree

from jaxdipole.cosmology import Cosmology
from jaxdipole.errors import ConfigError
from jaxdipole.measure.expectation import tabulated_power
from jaxdipole.sky.catalogues import SkyCatalogue
from jaxdipole.sky.footprint import (
    FOOTPRINT_N_DEC,
    FOOTPRINTS,
    footprint_pixels,
    in_pixel_footprint,
    pixel_centres,
)
from jaxdipole.sky.geometry import (
    at_redshift,
    background_table,
    sky_coordinates,
    unit_vectors,
)
from jaxdipole.survey import Survey

MAX_CELLS = 320**3


def check_lightcone_footprint(footprint) -> str:
    """``footprint`` as a name of sky.footprint.FOOTPRINTS (the light cone draws on the
    named footprints' pixels); ConfigError naming the field otherwise."""
    if footprint not in FOOTPRINTS:
        raise ConfigError(
            f"footprint = {footprint!r}: must be one of {', '.join(FOOTPRINTS)} "
            "(the light cone draws on the named footprints' pixels)",
            fields=("footprint",),
        )
    return footprint


@dataclasses.dataclass(frozen=True)
class LightconeConfig:
    """footprint: a name of sky.footprint.FOOTPRINTS; z range of the mock (within the
    survey's bins); cell and smoothing in Mpc/h; randoms per galaxy; seed."""

    footprint: str = "des-decals"
    z_min: float = 0.1
    z_max: float = 0.3
    cell_mpc_h: float = 8.0
    smoothing_mpc_h: float = 12.0
    randoms_per_galaxy: float = 3.0
    seed: int = 0


def _grid_for_cone(config: LightconeConfig, r_min: float, r_max: float, margin: float):
    """(origin [3], shape) of a grid holding the cone r_min..r_max over the footprint."""
    rng = np.random.default_rng(12345)  # the grid's extent only, not the fields
    ra = rng.uniform(0.0, 360.0, 400_000)
    dec = np.degrees(np.arcsin(rng.uniform(-1.0, 1.0, 400_000)))
    keep = in_pixel_footprint(config.footprint, ra, dec)
    n = unit_vectors(ra[keep], dec[keep])
    pts = np.concatenate([r_min * n, r_max * n])
    lo, hi = pts.min(axis=0) - margin, pts.max(axis=0) + margin
    # a cube as wide as the cone's longest side: the field is periodic on the grid, and a
    # thin axis (the cone over 1,171 deg^2 is 400 Mpc/h deep along z but 1,340 wide) would
    # correlate each pair with its periodic images at separations of a few hundred Mpc/h,
    # which the velocity field (kappa) feels most
    side = float(np.max(hi - lo))
    centre = 0.5 * (lo + hi)
    lo = centre - 0.5 * side
    n_side = int(np.ceil(side / config.cell_mpc_h))
    shape = (n_side, n_side, n_side)
    if int(np.prod(shape, dtype=np.int64)) > MAX_CELLS:
        raise ConfigError(
            f"light cone of {shape} cells of {config.cell_mpc_h:g} Mpc/h: above {MAX_CELLS:.3g}; "
            "use a larger cell, a smaller footprint or a lower z_max"
        )
    return lo, shape


def _fields(config: LightconeConfig, cosmo: Cosmology, origin, shape, power_z0, axis=None):
    """(delta_W, n n T, n . u, r) on the grid's cells (module docstring), NumPy [nx, ny, nz];
    with a unit vector ``axis``, also (a a T, a . u): the same fields with one line of sight
    a for every cell (the plane-parallel limit, for checks that separate wide-angle
    effects from the footprint's)."""
    from scipy import fft

    cell = config.cell_mpc_h
    rng = np.random.default_rng(config.seed)
    white = rng.standard_normal(shape)
    kx, ky = (2 * np.pi * np.fft.fftfreq(n, d=cell) for n in shape[:2])
    kz = 2 * np.pi * np.fft.rfftfreq(shape[2], d=cell)
    k_vec = np.meshgrid(kx, ky, kz, indexing="ij", sparse=True)
    k2 = k_vec[0] ** 2 + k_vec[1] ** 2 + k_vec[2] ** 2
    k = np.sqrt(k2)
    safe_k = np.where(k > 0, k, 1.0)
    amp = np.where(k > 0, np.sqrt(tabulated_power(power_z0)(safe_k) / cell**3), 0.0)
    delta_k = fft.rfftn(white, workers=-1) * amp
    del white, amp
    w = np.exp(-0.5 * k2 * config.smoothing_mpc_h**2)
    inv_k2 = np.where(k2 > 0, 1.0 / np.where(k2 > 0, k2, 1.0), 0.0)
    centres = [origin[a] + cell * (np.arange(shape[a]) + 0.5) for a in range(3)]
    x = np.meshgrid(*centres, indexing="ij", sparse=True)
    r = np.sqrt(x[0] ** 2 + x[1] ** 2 + x[2] ** 2)
    n = [xa / r for xa in x]
    irfft = lambda a: fft.irfftn(a, s=shape, workers=-1)  # noqa: E731
    delta_w = irfft(w * delta_k)
    nnt = np.zeros(shape)
    aat = None if axis is None else np.zeros(shape)
    for a in range(3):
        for b in range(a, 3):
            t_ab = irfft(-k_vec[a] * k_vec[b] * inv_k2 * w * delta_k)
            nnt += (1.0 if a == b else 2.0) * n[a] * n[b] * t_ab
            if axis is not None:
                aat += (1.0 if a == b else 2.0) * axis[a] * axis[b] * t_ab
    nu = np.zeros(shape)
    au = None if axis is None else np.zeros(shape)
    for a in range(3):
        u_a = irfft(1j * k_vec[a] * inv_k2 * delta_k)
        nu += n[a] * u_a
        if axis is not None:
            au += axis[a] * u_a
    if axis is None:
        return delta_w, nnt, nu, r
    return delta_w, nnt, nu, r, aat, au


def nbar_at(survey: Survey, bg: dict, z) -> np.ndarray:
    """nbar(z) in (h/Mpc)^3: the survey's dN/dz per deg^2 (constant in its slices) over the
    volume per deg^2 per unit z, r^2 / (calH (1 + z)) (pi/180)^2, where the survey gives
    dN/dz (so nbar ~ 1/r^2 within a slice, as the forecast's sub-shells have it,
    dipole/zbins.py); else the bins' nbar."""
    if survey.dndz_z_edges is None:
        return _bin_values(survey, z, survey.nbar_h3_mpc3)
    edges = np.asarray(survey.dndz_z_edges)
    idx = np.clip(np.searchsorted(edges, z, side="right") - 1, 0, len(edges) - 2)
    per_deg2 = np.asarray(survey.dndz_per_deg2, dtype=float)[idx]
    r, calh = at_redshift(bg, "r", z), at_redshift(bg, "calH", z)
    return per_deg2 * calh * (1.0 + z) / (r**2 * (np.pi / 180.0) ** 2)


def _bin_values(survey: Survey, z, values):
    idx = np.clip(
        np.searchsorted(np.asarray(survey.z_edges), z, side="right") - 1, 0, survey.n_bins - 1
    )
    return np.asarray(values, dtype=float)[idx]


def _reachable_cells(origin, shape, cell, footprint, r_lo, r_hi) -> np.ndarray:
    """Whether each cell (flat index) can hold a point of the cone: its centre c (at distance
    r_c) within half the cell's diagonal h of the range [r_lo, r_hi), and within angle
    asin(h / r_c) + rho of a footprint pixel's centre, rho the largest centre-to-corner angle of the footprint's
    pixels (a point's pixel centre lies within rho of it). Conservative, with a margin for
    rounding: a cell outside it holds no object the cuts keep (the draw's speed only)."""
    n_dec = FOOTPRINT_N_DEC  # in_pixel_footprint's
    h = 0.5 * np.sqrt(3.0) * cell
    axes = [origin[a] + cell * (np.arange(shape[a]) + 0.5) for a in range(3)]
    c = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    rc = np.sqrt(np.sum(c * c, axis=1))
    pad = 1e-6 * cell
    out = (rc + h + pad >= r_lo) & (rc - h - pad < r_hi)
    pix = np.flatnonzero(footprint_pixels(footprint, n_dec))
    band, col = np.divmod(pix, 2 * n_dec)
    centre = unit_vectors(*(v[pix] for v in pixel_centres(n_dec)))
    rho = 0.0
    for db, dc in ((0, 0), (0, 1), (1, 0), (1, 1)):
        dec = np.degrees(np.arcsin(np.clip((band + db) / n_dec * 2.0 - 1.0, -1.0, 1.0)))
        corner = unit_vectors((col + dc) / (2 * n_dec) * 360.0, dec)
        rho = max(rho, float(np.max(np.arccos(np.clip(np.sum(corner * centre, 1), -1, 1)))))
    near = np.flatnonzero(out)
    alpha = np.arcsin(np.clip(h / np.maximum(rc[near], 1e-30), 0.0, 1.0))
    theta = np.minimum(alpha + 1.01 * rho + 1e-6, np.pi)
    dist, _ = cKDTree(centre).query(
        c[near] / np.maximum(rc[near], 1e-30)[:, None],
        distance_upper_bound=float(2.0 * np.sin(0.5 * theta.max())) + 1e-12,
    )
    # chord distance 2 sin(angle / 2) of the nearest footprint pixel centre
    angle = 2.0 * np.arcsin(np.clip(0.5 * np.where(np.isfinite(dist), dist, 2.0), 0.0, 1.0))
    out[near] = (angle <= theta) | (rc[near] <= h)
    return out


def _sample(rng, rate, origin, shape, cell, footprint, r_lo, r_hi, table, reachable):
    """Poisson counts of ``rate`` per cell, uniform positions, exact cuts: (x, ra, dec, z,
    cell index) of the kept objects. Every object's position is drawn, in chunks, so that
    the random stream is the same whichever cells are ``reachable``
    (:func:`_reachable_cells`); only those cells' objects are placed and cut."""
    counts = rng.poisson(rate.ravel())
    cells = np.repeat(np.arange(counts.size), counts)
    chunk = 1 << 22
    parts = []
    for start in range(0, max(cells.size, 1), chunk):
        c = cells[start : start + chunk]
        u = rng.uniform(size=(c.size, 3))
        near = reachable[c]
        c, u = c[near], u[near]
        idx = np.column_stack(np.unravel_index(c, shape))
        x = origin + cell * (idx + u)
        r, ra, dec = sky_coordinates(x)
        keep = (r >= r_lo) & (r < r_hi)
        keep[keep] = in_pixel_footprint(footprint, ra[keep], dec[keep])
        parts.append((x[keep], ra[keep], dec[keep], r[keep], c[keep]))
    x, ra, dec, r, c = (np.concatenate([p[i] for p in parts]) for i in range(5))
    z = np.interp(r, table[1], table[0])
    return x.reshape(-1, 3), ra, dec, z, c


def lightcone_fields(
    survey: Survey, cosmo: Cosmology, config: LightconeConfig, power_z0, axis=None
) -> dict:
    """The mock's fields on its grid's cells, before any galaxy is drawn (module
    docstring): 'Delta' and 'kappa_v' (NumPy [nx, ny, nz]) with 'r', 'z', 'nbar' of each
    cell centre, the grid's 'origin' and 'shape', the cone's comoving 'r_lo', 'r_hi', the
    background table 'bg' and the (z, r) 'table'; and the linear pieces they are built
    from, 'delta_w', 'nnt', 'nu' (and with a unit vector ``axis``, 'aat' and 'au', the
    same with one line of sight a for every cell). ``power_z0(k)``: P_m(k, z = 0) in
    (Mpc/h)^3 for k in h/Mpc."""
    edges = np.asarray(survey.z_edges)
    if config.z_min < edges[0] - 1e-12 or config.z_max > edges[-1] + 1e-12:
        raise ConfigError(
            f"light cone z range [{config.z_min}, {config.z_max}]: outside the survey's bins "
            f"[{edges[0]}, {edges[-1]}]"
        )
    bg = background_table(cosmo, config.z_max)
    table = (bg["z"], bg["r"])
    r_lo, r_hi = (float(np.interp(z, *table)) for z in (config.z_min, config.z_max))
    origin, shape = _grid_for_cone(config, r_lo, r_hi, margin=2 * config.cell_mpc_h)
    fields = _fields(config, cosmo, origin, shape, power_z0, axis)
    delta_w, nnt, nu, r_cell = fields[:4]
    z_cell = np.interp(np.clip(r_cell, 0, table[1][-1]), table[1], table[0])
    d_cell, f_cell = at_redshift(bg, "D", z_cell), at_redshift(bg, "f", z_cell)
    if survey.bias_b0 is not None:
        b_cell = survey.bias_b0 / d_cell
    else:
        b_cell = _bin_values(survey, z_cell, survey.b)
    calh = at_redshift(bg, "calH", z_cell)
    out = {
        "Delta": d_cell * (b_cell * delta_w - f_cell * nnt),
        "kappa_v": -(1.0 - 1.0 / (calh * r_cell)) * f_cell * calh * d_cell * nu,
        "r": r_cell,
        "z": z_cell,
        "nbar": nbar_at(survey, bg, z_cell),
        "origin": origin,
        "shape": shape,
        "r_lo": r_lo,
        "r_hi": r_hi,
        "bg": bg,
        "table": table,
        "delta_w": delta_w,
        "nnt": nnt,
        "nu": nu,
    }
    if axis is not None:
        out["aat"], out["au"] = fields[4:]
    return out


def lightcone_mock(survey: Survey, cosmo: Cosmology, config: LightconeConfig, power_z0):
    """(numbers, randoms, kappa, info) for one seed (module docstring). ``power_z0(k)``:
    P_m(k, z = 0) in (Mpc/h)^3 for k in h/Mpc. ``info`` holds per redshift bin the clipping
    factor c, the fraction of cells clipped, and the catalogue sizes; ``info["kappa_v"]`` is
    kappa_v of each kappa object (kappa_hat less its noise), ``info["kappa_v_randoms"]`` at
    each random."""
    edges = np.asarray(survey.z_edges)
    fields = lightcone_fields(survey, cosmo, config, power_z0)
    big_delta, kappa_v, r_cell, z_cell = (fields[k] for k in ("Delta", "kappa_v", "r", "z"))
    origin, shape, table = fields["origin"], fields["shape"], fields["table"]
    r_lo, r_hi, nbar = fields["r_lo"], fields["r_hi"], fields["nbar"]
    del fields
    cell = config.cell_mpc_h
    rng = np.random.default_rng([config.seed, 1])
    rate_d = nbar * cell**3 * np.maximum(1.0 + big_delta, 0.0)
    reachable = _reachable_cells(origin, shape, cell, config.footprint, r_lo, r_hi)
    xd, ra_d, dec_d, z_d, c_d = _sample(
        rng, rate_d, origin, shape, cell, config.footprint, r_lo, r_hi, table, reachable
    )
    rate_r = config.randoms_per_galaxy * nbar * cell**3
    _, ra_r, dec_r, z_r, c_r = _sample(
        rng, rate_r, origin, shape, cell, config.footprint, r_lo, r_hi, table, reachable
    )
    sigma = _bin_values(survey, z_d, survey.sigma_kappa)
    kappa_hat = kappa_v.ravel()[c_d] + sigma * rng.standard_normal(len(z_d))
    numbers = SkyCatalogue(ra_d, dec_d, z_d, np.ones(len(z_d)), name="mock numbers catalogue")
    randoms = SkyCatalogue(ra_r, dec_r, z_r, np.ones(len(z_r)), name="mock randoms catalogue")
    kappa = SkyCatalogue(
        ra_d, dec_d, z_d, np.ones(len(z_d)), kappa_hat, name="mock kappa catalogue"
    )
    info = {
        "shape": shape,
        "clipping_factor": [],
        "clipped_fraction": [],
        # the kappa catalogue's noise-free part, for checks that split the covariance, and
        # kappa_v at the randoms (an unclustered kappa sample on the same fields)
        "kappa_v": kappa_v.ravel()[c_d],
        "kappa_v_randoms": kappa_v.ravel()[c_r],
    }
    in_range = (r_cell >= r_lo) & (r_cell < r_hi)
    for i in range(survey.n_bins):
        sel = in_range & (z_cell >= edges[i]) & (z_cell < edges[i + 1])
        if not np.any(sel):
            continue
        dv = big_delta[sel]
        info["clipping_factor"].append(float(np.mean(dv > -1) / np.mean(np.maximum(1 + dv, 0))))
        info["clipped_fraction"].append(float(np.mean(dv <= -1)))
    return numbers, randoms, kappa, info
