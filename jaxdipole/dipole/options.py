"""The modelling choices of a forecast (:class:`ForecastOptions`) and their groups: the
footprint with its windows (:class:`Footprint`) and the small-scale model of the spectra
(:class:`Nonlinear`).

Each field declares its kind, its key and its help (jaxdipole/_options.py): one checker
refuses a bad value naming the key, the command line builds its flags from the same
fields, and every output file records the options flat by key (:meth:`ForecastOptions.as_dict`),
the keys the options had before they were grouped.
"""

from __future__ import annotations

import dataclasses

from jaxdipole._options import (
    check_fields,
    choice,
    flat,
    from_flat,
    group,
    integer,
    number,
    switch,
    text,
)
from jaxdipole.dipole.covariance import NOISE_MODELS
from jaxdipole.dipole.depth import DEPTHS
from jaxdipole.dipole.wide_angle import SKIES
from jaxdipole.errors import ConfigError
from jaxdipole.fog import FOG_MODELS
from jaxdipole.spectra import SPECTRA

# "camb-emu": Eisenstein-Hu corrected to CAMB, following the cosmology (power.py);
# "table": a P(k) table the caller supplies
POWER_SPECTRA = ("camb-emu", "eh", "camb", "table")
SHELLS = ("contiguous", "paper")
FOOTPRINT_WINDOWS = ("shells", "aligned-pair")
FOOTPRINT_XI1_WINDOWS = ("volume", "aligned-pair")
# kappa_hat's response to kappa_v: its response to a magnification, or with the
# estimator's response to the observed redshift (sizes/estimators/velocity.py)
DOPPLER_RESPONSES = ("magnification", "velocity")
# compare's footprint: each pairing region through the footprint its file names
OWN = "own"
WHAT = "forecast option"


@dataclasses.dataclass(frozen=True)
class Footprint:
    """A footprint the bins are seen through, and the windows its covariance takes.

    Parameters
    ----------
    name : str
        A name of sky/footprint.FOOTPRINTS or a file of RA Dec [polygon] rows in degrees
        (sky/polygons.py); ``"own"`` only in compare (each pairing region's own).
    xi2_window : {"shells", "aligned-pair"}
        The window of Xi_2: from each kappa object's kept shell (default;
        sky/shell_window.py) or the pair-count window's K(max) / (K K), as for the other
        terms (an upper bound on Xi_2, seconds faster). Key ``footprint_window``.
    xi1_window : {"volume", "aligned-pair"}
        The window of Xi_1: none beyond the footprint's volume (default: the modes that
        carry Xi_1 are coherent over the pairs an edge removes, docs/physics.md section 13)
        or the pair-count window's factor (the slab's rule). Key ``footprint_xi1_window``.
    """

    name: str = text(
        None,
        "the bins seen through a footprint: its pair-count window in the covariance, its "
        "area as the survey's (docs/physics.md section 13); NAME one of des, decals, "
        "des-decals, desi-lsst-proxy, or a file of RA Dec [polygon] rows in degrees "
        "(default: none, a footprint much wider than the separations)",
        metavar="NAME|FILE",
        key="footprint",
    )
    xi2_window: str = choice(
        "shells",
        FOOTPRINT_WINDOWS,
        "with a footprint, its window of Xi_2: shells (default: from each kappa object's kept "
        "shell) or aligned-pair (the pair-count window, as the other terms: an upper bound, "
        "faster) (docs/physics.md section 13)",
        key="footprint_window",
    )
    xi1_window: str = choice(
        "volume",
        FOOTPRINT_XI1_WINDOWS,
        "with a footprint, its window of Xi_1 (cosmic variance): volume (default: none beyond "
        "the footprint's volume) or aligned-pair (the pair-count window's factor, as the "
        "slab's) (docs/physics.md section 13)",
        key="footprint_xi1_window",
    )

    def __post_init__(self):
        check_fields(self, WHAT)
        if self.name != OWN:
            from jaxdipole.sky.window import check_footprint

            check_footprint(self.name)


@dataclasses.dataclass(frozen=True)
class Nonlinear:
    """The small-scale model: the spectra P_dd, P_dt, P_tt and the fingers of god.

    Parameters
    ----------
    spectra : str
        "linear" or a nonlinear fit (spectra.py, ``SPECTRA``).
    fog : {"gaussian", "lorentzian"}
        The fingers-of-god damping of Delta (fog.py).
    fog_sigma_v_mpc_h : float
        Its one-dimensional velocity dispersion in Mpc/h (0: none).
    """

    spectra: str = choice(
        "linear",
        SPECTRA,
        "matter and velocity spectra: linear (default), halofit (P_dd only), bel2019 or "
        "jennings2012 (halofit P_dd with fitted P_dt, P_tt; docs/physics.md section 6)",
    )
    fog: str = choice(
        "gaussian", FOG_MODELS, "fingers-of-god damping of Delta: gaussian (default) or lorentzian"
    )
    fog_sigma_v_mpc_h: float = number(
        0.0, "velocity dispersion of the fingers of god [Mpc/h] (default 0: none)", "MPC_H"
    )

    def __post_init__(self):
        check_fields(self, WHAT)


@dataclasses.dataclass(frozen=True)
class ForecastOptions:
    """The modelling choices of a forecast, recorded in every output file (flat, by key:
    :meth:`as_dict`).

    Parameters
    ----------
    noise : {"galaxy", "cell"}
        The kappa noise power: sigma^2 / nbar (default) or the paper's sigma^2 l_p^3
        (docs/physics.md section 2).
    kappa_shot : bool
        Add Xi_4, the kappa shot noise, to the covariance.
    power : {"camb-emu", "eh", "camb", "table"}
        The linear P(k): Eisenstein-Hu times a CAMB correction fitted over the cosmology
        (default; power.py), Eisenstein-Hu, a CAMB table of the cosmology (the ``camb``
        extra), or a table the caller passes to :func:`~jaxdipole.dipole.prepare.prepare`.
    shell_width_mpc_h : float or None
        The contiguous separation shells' width in Mpc/h (None: the separation spacing;
        prepare sets the width used).
    shells : {"contiguous", "paper"}
        Separation shells that tile the separations, j1 and Xi_3 averaged over them
        (default), or j1 at the bin centre and shells of width l_p in Xi_3 (the paper's).
    nonlinear : Nonlinear
        The spectra and the fingers of god (keys ``spectra``, ``fog``,
        ``fog_sigma_v_mpc_h``).
    z_nodes : int
        Sub-shells per redshift bin over which the forecast is pair-weighted (1: the bin
        centre; dipole/zbins.py; the forecast only).
    lensing : bool
        Add the lensing dipole (Delta in front of the kappa galaxy, dipole/lensing.py) to
        the signal (the forecast only).
    depth : {"slab", "infinite"}
        The pair-count window of each bin's radial extent (default; dipole/depth.py), or
        none (the paper's, and a periodic box's).
    sky : {"full", "flat"}
        The wide-angle geometry of the estimator's line of sight at the number-count
        galaxy (default; dipole/wide_angle.py), or plane-parallel (the paper's).
    doppler_response : {"magnification", "velocity"}
        kappa_hat's response to the Doppler convergence: its response to a magnification
        (default; the paper's assumption), or that times 1 + epsilon_z (1 + z) /
        (1/(r calH) - 1) with the survey's measured ``redshift_response`` epsilon_z, the
        estimator's response to the redshift a velocity also moves
        (sizes/estimators/velocity.py).
    footprint : Footprint or str or None
        None (transverse extent much wider than the separations) or the footprint whose
        pair-count window replaces the slab's in the covariance and whose area replaces
        the survey's (sky/window.py; depth "slab" and z_nodes 1 only); a name or file is
        ``Footprint(name)``, its windows the defaults.
    """

    noise: str = choice(
        "galaxy",
        NOISE_MODELS,
        "kappa noise power: galaxy (default, sigma^2/nbar, what Poisson-galaxy simulations "
        "show: jaxdipole validate) or cell (the paper's, sigma^2 l_p^3)",
    )
    kappa_shot: bool = switch("add the kappa-signal x shot-noise term the paper drops (Xi_4)")
    power: str = choice(
        "camb-emu",
        POWER_SPECTRA,
        "linear P(k): camb-emu (default; Eisenstein-Hu times a CAMB correction fitted over "
        "the cosmology, within 0.5% of CAMB), eh (Eisenstein-Hu) or camb (a CAMB table of the "
        "cosmology; needs the camb extra)",
    )
    shell_width_mpc_h: float | None = number(
        None,
        "width of the contiguous shells [Mpc/h] (default: the separation spacing)",
        "MPC_H",
        positive=True,
    )
    shells: str = choice(
        "contiguous",
        SHELLS,
        "separation shells: contiguous (default; they tile the separations, what an "
        "estimator counts) or paper (j1 at the bin centre, shells of width l_p in Xi_3)",
    )
    nonlinear: Nonlinear = group(Nonlinear, default=Nonlinear())
    z_nodes: int = integer(
        1,
        1,
        64,
        "forecast: average each redshift bin over N sub-shells with the estimator's pair "
        "weights (default 1: the bin centre; docs/physics.md section 7)",
    )
    lensing: bool = switch(
        "forecast: add the lensing dipole (Delta in front of the kappa galaxy) to the signal"
    )
    depth: str = choice(
        "slab",
        DEPTHS,
        "slab (default): the estimator loses the pairs that do not fit in a bin's radial "
        "extent (docs/physics.md section 9); infinite: no such loss (the paper's)",
    )
    sky: str = choice(
        "full",
        SKIES,
        "full (default): the wide-angle geometry of the estimator's line of sight at the "
        "number-count galaxy (docs/physics.md section 1); flat: plane-parallel (the paper's)",
    )
    doppler_response: str = choice(
        "magnification",
        DOPPLER_RESPONSES,
        "kappa_hat's response to the Doppler convergence: magnification (default; its "
        "response at fixed redshift, the paper's assumption) or velocity (with the survey's "
        "redshift_response, the estimator's response to the redshift a velocity moves; "
        "docs/sizes.md)",
    )
    footprint: Footprint | None = group(Footprint)

    def __post_init__(self):
        if isinstance(self.footprint, str):
            object.__setattr__(self, "footprint", Footprint(self.footprint))
        check_fields(self, WHAT)
        if self.shell_width_mpc_h is not None and self.shells == "paper":
            raise ConfigError(
                f"{WHAT} 'shell_width_mpc_h' = {self.shell_width_mpc_h!r}: the paper's shells "
                "have width l_p; a width goes with 'shells' 'contiguous'",
                fields=("shell_width_mpc_h", "shells"),
            )
        fp = self.footprint
        if fp is None:
            return
        if fp.name == OWN:
            raise ConfigError(
                f"{WHAT} 'footprint' = {OWN!r}: each pairing region's own footprint is "
                "compare's; a forecast sees one survey through one footprint (a name or a file)",
                fields=("footprint",),
            )
        for bad, why in (
            (self.depth != "slab", f"depth {self.depth!r}: the window holds the bins' depth"),
            (self.z_nodes != 1, f"z_nodes {self.z_nodes}: the window is the whole bin's"),
        ):
            if bad:
                raise ConfigError(
                    f"{WHAT} 'footprint' = {fp.name!r} with {why}; use 'depth' 'slab' and "
                    "'z_nodes' 1",
                    fields=("footprint", "depth", "z_nodes"),
                )

    def as_dict(self) -> dict:
        """Every option by its flat key (recorded in each output file): the groups'
        fields under their keys, a missing footprint as ``footprint`` None.

        Returns
        -------
        dict
        """
        return flat(self)

    @classmethod
    def from_flat(cls, values: dict, base: ForecastOptions | None = None) -> ForecastOptions:
        """The options of flat keys (:meth:`as_dict`'s), over ``base``'s or the defaults.

        Parameters
        ----------
        values : dict
            Options by key (``footprint``, ``footprint_window``, ``spectra``, ...), or a
            group whole under its field's name (``nonlinear``, ``footprint``).
        base : ForecastOptions or None
            The options the values replace (None: the defaults).

        Returns
        -------
        ForecastOptions
        """
        return from_flat(cls, values, WHAT, base)

    def refuse_forecast_only(self, who: str) -> None:
        """Refuse the options only the forecast implements: the lensing term and
        bin-averaged sub-shells.

        Parameters
        ----------
        who : str
            The stage that refuses them, named in the error (e.g. "the Fisher matrices").
        """
        if self.lensing:
            raise ConfigError(
                f"{WHAT} 'lensing': {who} use the Doppler dipole only; "
                "the forecast reports the lensing term's size",
                fields=("lensing",),
            )
        if self.z_nodes != 1:
            raise ConfigError(
                f"{WHAT} 'z_nodes' = {self.z_nodes}: {who} use the "
                "bin-centre model only (one f_i and b_i per bin); use 1",
                fields=("z_nodes",),
            )
