"""Linear matter power: Eisenstein-Hu, Eisenstein-Hu corrected to CAMB, or a table.

Three kinds of P(k, z = 0), all carried to redshift z with this package's growth factor
D(z)^2, which is exact for scale-independent growth (massless neutrinos, as in
:class:`Cosmology`):

- Eisenstein & Hu (1998) with wiggles (``table=None``; 3% from CAMB near k = 0.1 h/Mpc);
- :class:`PowerEmulator` (the forecast's default, ``power="camb-emu"``): Eisenstein-Hu of the
  cosmology times exp(q(k, u)), q a quadratic polynomial in u = (theta - centre) /
  half_width, theta = (Omega_c, Omega_b, h, n_s), fitted at each k node to ln(P_CAMB / P_EH)
  over CAMB runs that fill a box of +-10 sigma (Planck 2018) about the fiducial
  (data/make_power_emulator.py, which wrote data/power_emulator.json with its checks). It
  follows the cosmology and is differentiable in it; docs/physics.md section 11;
- :class:`PowerTable`: ln k and ln P(k) at z = 0 (for example from CAMB, see
  :func:`camb_power_table`), interpolated in ln-ln with interpax cubic splines, fixed at
  the cosmology it was made for.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from jaxdipole._pytree import as_array, pytree_dataclass, static_field
from jaxdipole._stored import stored_jit
from jaxdipole.cosmology import Cosmology, growth_factor, linear_power_eh
from jaxdipole.errors import ConfigError, MissingDependencyError

EMULATOR_FILE = "data/power_emulator.json"


@pytree_dataclass
class PowerTable:
    """Tabulated linear P(k, z = 0), interpolated by a cubic spline in ln k.

    Parameters
    ----------
    ln_k : jax.Array
        ln of k in h/Mpc, [n_k], increasing.
    ln_p : jax.Array
        ln of P in (Mpc/h)^3, [n_k].
    """

    ln_k: jax.Array
    ln_p: jax.Array

    follows_cosmology = False


@pytree_dataclass
class PowerEmulator:
    """The CAMB correction to Eisenstein-Hu (module docstring): ln(P_CAMB / P_EH) at z = 0
    as a polynomial in the cosmology per k node, a cubic spline in ln k between nodes.

    Parameters
    ----------
    ln_k : jax.Array
        The nodes, ln of k in h/Mpc, [n_k].
    coefficients : jax.Array
        [n_k, n_terms] coefficients of :func:`basis_terms` at each node.
    slopes : jax.Array
        Their cubic spline's d/dln k at the nodes, [n_k, n_terms].
    centre, half_width : jax.Array
        The fit box of (Omega_c, Omega_b, h, n_s), [4] each: u = (theta - centre) /
        half_width in [-1, 1].
    N_eff : float
        The N_eff it was fitted at (static; a cosmology with another is refused).
    T_cmb_K : float
        The CMB temperature in K it was fitted at (static).
    """

    ln_k: jax.Array
    coefficients: jax.Array
    slopes: jax.Array
    centre: jax.Array
    half_width: jax.Array
    N_eff: float = static_field(default=3.046)
    T_cmb_K: float = static_field(default=2.7255)

    follows_cosmology = True


EMULATOR_PARAMS = ("Omega_c", "Omega_b", "h", "n_s")


def basis_terms(u: ArrayLike) -> jax.Array:
    """[..., 15]: 1, u_i, u_i u_j (i <= j) for u [..., 4], the quadratic basis of the fit."""
    u = jnp.asarray(u, dtype=float)
    n = u.shape[-1]
    quad = [u[..., i] * u[..., j] for i in range(n) for j in range(i, n)]
    return jnp.stack([jnp.ones(u.shape[:-1]), *[u[..., i] for i in range(n)], *quad], axis=-1)


@stored_jit
def _spline_slopes(ln_k, values):
    import interpax  # here and below: only when traced (0.3 s to import, with equinox)

    return interpax.approx_df(ln_k, values, method="cubic2", axis=0)


@functools.lru_cache(maxsize=1)
def load_power_emulator() -> PowerEmulator:
    """The fit shipped in data/power_emulator.json, read once per process (a pytree of
    immutable concrete arrays, so the one copy is safe to share; nothing traced is kept).

    Returns
    -------
    PowerEmulator
    """
    import json
    from importlib import resources

    data = json.loads(resources.files("jaxdipole").joinpath(EMULATOR_FILE).read_text())
    ln_k, coefficients = as_array(data["ln_k_h_mpc"], float), as_array(data["coefficients"], float)
    return PowerEmulator(
        ln_k=ln_k,
        coefficients=coefficients,
        # the spline is linear in its values, so the slopes of every basis term's column
        # are solved for once here, not (as a tridiagonal system) in every traced call
        slopes=_spline_slopes(ln_k, coefficients),
        centre=as_array(data["centre"], float),
        half_width=as_array(data["half_width"], float),
        N_eff=float(data["N_eff"]),
        T_cmb_K=float(data["T_cmb_K"]),
    )


def check_emulator_range(cosmo: Cosmology, emu: PowerEmulator) -> None:
    """Refuse a concrete cosmology outside the box the correction was fitted in (traced
    values are not checked: a Fisher matrix or optimiser step stays well inside)."""
    for name, static in (("N_eff", emu.N_eff), ("T_cmb_K", emu.T_cmb_K)):
        if abs(float(getattr(cosmo, name)) - static) > 1e-9 * static:
            raise ConfigError(
                f"cosmology field '{name}' = {getattr(cosmo, name)!r}: the camb-emu P(k) was "
                f"fitted at {name} = {static}; use 'power' 'camb' (a CAMB table of this "
                "cosmology) or 'eh'",
                fields=("power",),
            )
    lo = np.asarray(emu.centre) - np.asarray(emu.half_width)
    hi = np.asarray(emu.centre) + np.asarray(emu.half_width)
    for name, a, b in zip(EMULATOR_PARAMS, lo, hi):
        try:
            value = float(getattr(cosmo, name))
        except (TypeError, jax.errors.ConcretizationTypeError):
            continue  # traced
        if not a - 1e-12 <= value <= b + 1e-12:
            raise ConfigError(
                f"cosmology field '{name}' = {value:g}: outside [{a:.4g}, {b:.4g}], the "
                "box (+-10 sigma of Planck 2018) the camb-emu P(k) was fitted in; use 'power' "
                "'camb' (a CAMB table of this cosmology) or 'eh'",
                fields=("power",),
            )


def emulator_log_correction(cosmo: Cosmology, emu: PowerEmulator, lnk) -> jax.Array:
    """ln(P_CAMB / P_EH) at ln k (h/Mpc), held at its end values outside the nodes."""
    theta = jnp.stack([jnp.asarray(getattr(cosmo, p), dtype=float) for p in EMULATOR_PARAMS])
    phi = basis_terms((theta - emu.centre) / emu.half_width)
    import interpax

    x = jnp.clip(lnk.ravel(), emu.ln_k[0], emu.ln_k[-1])
    return interpax.interp1d(
        x, emu.ln_k, emu.coefficients @ phi, method="cubic2", fx=emu.slopes @ phi
    ).reshape(lnk.shape)


def make_power_table(k_h_mpc: ArrayLike, p_mpc3_h3: ArrayLike) -> PowerTable:
    """Validate and wrap a z = 0 table. k must be positive and increasing, P positive.

    Parameters
    ----------
    k_h_mpc : array_like
        Wavenumbers in h/Mpc, [n_k].
    p_mpc3_h3 : array_like
        Linear P(k) at z = 0 in (Mpc/h)^3, [n_k].

    Returns
    -------
    PowerTable
    """
    k = np.asarray(k_h_mpc, dtype=float)
    p = np.asarray(p_mpc3_h3, dtype=float)
    if k.ndim != 1 or k.shape != p.shape or k.size < 8:
        raise ConfigError(
            f"power table: k has shape {k.shape} and P has shape {p.shape}; need equal 1-D shapes with >= 8 points"
        )
    if not (np.all(np.isfinite(k)) and np.all(k > 0) and np.all(np.diff(k) > 0)):
        raise ConfigError(
            "power table field 'k_h_mpc': must be finite, > 0 and strictly increasing"
        )
    if not (np.all(np.isfinite(p)) and np.all(p > 0)):
        bad = p[~(np.isfinite(p) & (p > 0))][0]
        raise ConfigError(
            f"power table field 'p_mpc3_h3' has value {bad!r}: must be finite and > 0"
        )
    return PowerTable(ln_k=jnp.log(k), ln_p=jnp.log(p))


def linear_power(
    cosmo: Cosmology,
    k_h_mpc: ArrayLike,
    z: ArrayLike,
    table: PowerTable | PowerEmulator | None = None,
    extrapolate: bool = False,
) -> jax.Array:
    """P_m(k, z) in (Mpc/h)^3: Eisenstein-Hu if ``table`` is None, Eisenstein-Hu times the
    CAMB correction for a :class:`PowerEmulator`, else the :class:`PowerTable`.

    A table is used as given (its amplitude is not renormalised to cosmo.sigma8).
    Outside its k range the result is NaN unless ``extrapolate``, which continues
    ln P linearly in ln k from the table's last decade at high k (first at low k); the
    forecast asks for that only at the ultraviolet tail nodes of Xi_2 (quadrature.py).

    Parameters
    ----------
    cosmo : Cosmology
    k_h_mpc : array_like
        Wavenumbers in h/Mpc.
    z : array_like
        Redshift, broadcast against ``k_h_mpc``; the growth factor D(z) of ``cosmo``.
    table : PowerTable or PowerEmulator or None
        The z = 0 spectrum's source (above).
    extrapolate : bool
        Continue a table beyond its k range as a power law (else NaN there).

    Returns
    -------
    jax.Array
        P_m(k, z) in (Mpc/h)^3, broadcast shape of ``k_h_mpc`` and ``z``.
    """
    return linear_power_z0(cosmo, k_h_mpc, table, extrapolate) * growth_factor(cosmo, z) ** 2


def linear_power_z0(
    cosmo: Cosmology,
    k_h_mpc: ArrayLike,
    table: PowerTable | PowerEmulator | None = None,
    extrapolate=False,
) -> jax.Array:
    """P_m(k, z = 0) of :func:`linear_power` (no growth factor computed)."""
    if table is None or isinstance(table, PowerEmulator):
        p_eh = linear_power_eh(cosmo, k_h_mpc, 0.0, with_growth=False)
        if table is None:
            return p_eh
        lnk = jnp.log(jnp.asarray(k_h_mpc, dtype=float))
        return p_eh * jnp.exp(emulator_log_correction(cosmo, table, lnk))
    lnk = jnp.log(jnp.asarray(k_h_mpc, dtype=float))
    import interpax

    # interpax takes 1-D query points; k may be a broadcast table such as k[None, :].
    ln_p = interpax.interp1d(
        lnk.ravel(), table.ln_k, table.ln_p, method="cubic2", extrap=False
    ).reshape(lnk.shape)
    if extrapolate:
        ln_p = jnp.where(lnk > table.ln_k[-1], _edge_power_law(table, lnk, -1), ln_p)
        ln_p = jnp.where(lnk < table.ln_k[0], _edge_power_law(table, lnk, 0), ln_p)
    return jnp.exp(ln_p)


def _edge_power_law(table: PowerTable, lnk, end):
    """ln P continued as a power law fitted across the last ln 10 of the table at ``end``."""
    ln_k, ln_p = table.ln_k, table.ln_p
    k_end = ln_k[end]
    k_in = k_end - jnp.log(10.0) if end == -1 else k_end + jnp.log(10.0)
    p_in = jnp.interp(k_in, ln_k, ln_p)
    slope = (ln_p[end] - p_in) / (k_end - k_in)
    return ln_p[end] + slope * (lnk - k_end)


def camb_power_table(
    cosmo: Cosmology, k_min_h_mpc: float = 1e-5, k_max_h_mpc: float = 20.0, n_k: int = 800
) -> PowerTable:
    """Run CAMB (optional extra ``jaxdipole[camb]``) for the linear z = 0 matter power.

    Massless neutrinos with N_eff from ``cosmo``, A_s chosen so sigma_8 matches.

    Parameters
    ----------
    cosmo : Cosmology
    k_min_h_mpc, k_max_h_mpc : float
        The table's k range in h/Mpc.
    n_k : int
        Log-spaced nodes.

    Returns
    -------
    PowerTable
        P(k, z = 0) in (Mpc/h)^3 (not differentiable in ``cosmo``: CAMB runs outside JAX).
    """
    try:
        import camb
    except ImportError as exc:  # pragma: no cover - exercised only without the extra
        raise MissingDependencyError(
            "camb_power_table needs CAMB: pip install 'jaxdipole[camb]'"
        ) from exc
    pars = camb_params(cosmo, k_max_h_mpc)
    results = camb.get_results(pars)
    s8 = results.get_sigma8_0()
    kh, _, pk = results.get_matter_power_spectrum(minkh=k_min_h_mpc, maxkh=k_max_h_mpc, npoints=n_k)
    return make_power_table(kh, pk[0] * (float(cosmo.sigma8) / s8) ** 2)


def camb_params(cosmo: Cosmology, k_max_h_mpc=20.0, redshifts=(0.0,)):
    """CAMB parameters matching ``cosmo`` (flat, massless neutrinos, no reionisation effect on P)."""
    import camb

    h = float(cosmo.h)
    pars = camb.set_params(
        H0=100 * h,
        ombh2=float(cosmo.Omega_b) * h**2,
        omch2=float(cosmo.Omega_c) * h**2,
        mnu=0.0,
        num_massive_neutrinos=0,
        nnu=cosmo.N_eff,
        TCMB=cosmo.T_cmb_K,
        ns=float(cosmo.n_s),
        As=2.1e-9,
        omk=0.0,
    )
    pars.set_matter_power(redshifts=list(redshifts), kmax=k_max_h_mpc * h * 1.2, nonlinear=False)
    return pars
