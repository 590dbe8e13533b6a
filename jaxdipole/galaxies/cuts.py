"""A survey's own cuts on its size sample, as data the response calibration re-applies.

The size sample's selection is BGS Bright's (r < r_max and the colour box,
galaxies/catalogue.bgs_bright) and, beside it, any cut a survey makes on what a
magnification moves: a magnitude, a colour, the half-light radius or the r-band surface
brightness. Each is written once, as text,

    "r_half_arcsec > 0.5"     "19 < mag_z < 21"     "mu_r < 23.5"     "g-r < 1.2"

and re-applied to every de-magnified, magnified or moved catalogue the response is measured
on (sizes/kappa_run.py), so the response holds the galaxies each cut lets in and out. The
quantities (``QUANTITIES``): mag_g, mag_r, mag_z, the colours g-r and r-z, r_half_arcsec and
mu_r = mag_r + 5 log10(r_half_arcsec) + 2.5 log10(2 pi), the mean surface brightness
within the half-light radius [mag / arcsec^2]. A cut on anything else (a mask bit, a
morphological type, a fibre magnitude, which the catalogue does not carry and a
magnification moves in ways the package does not model) is refused, naming it: apply it
before (jaxdipole convert applies the imaging's quality cuts) knowing that its effect on
the response is not measured.
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np

from jaxdipole.errors import ConfigError

QUANTITIES = ("mag_g", "mag_r", "mag_z", "g-r", "r-z", "r_half_arcsec", "mu_r")
_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


@dataclasses.dataclass(frozen=True)
class Cut:
    """lo < quantity < hi (either bound may be infinite)."""

    quantity: str
    lo: float = -math.inf
    hi: float = math.inf

    def text(self) -> str:
        if math.isinf(self.lo):
            return f"{self.quantity} < {self.hi:g}"
        if math.isinf(self.hi):
            return f"{self.quantity} > {self.lo:g}"
        return f"{self.lo:g} < {self.quantity} < {self.hi:g}"


def parse_cut(text: str, field: str = "cuts") -> Cut:
    """A cut written as "Q < HI", "Q > LO", "LO < Q < HI" (module docstring)."""
    t = " ".join(str(text).split())
    name = r"([A-Za-z_][A-Za-z0-9_\-]*)"
    forms = (
        (rf"^({_NUMBER}) < {name} < ({_NUMBER})$", lambda m: (m[2], float(m[1]), float(m[3]))),
        (rf"^{name} < ({_NUMBER})$", lambda m: (m[1], -math.inf, float(m[2]))),
        (rf"^{name} > ({_NUMBER})$", lambda m: (m[1], float(m[2]), math.inf)),
    )
    for pattern, read in forms:
        m = re.match(pattern, t)
        if m:
            quantity, lo, hi = read(m)
            break
    else:
        raise ConfigError(
            f"'{field}': {text!r} is not a cut; write Q < HI, Q > LO or LO < Q < HI with Q one "
            f"of {', '.join(QUANTITIES)}",
            fields=(field,),
        )
    if quantity not in QUANTITIES:
        raise ConfigError(
            f"'{field}': {text!r} cuts on {quantity!r}, which the response calibration cannot "
            f"re-apply to a de-magnified catalogue (it re-applies {', '.join(QUANTITIES)}); "
            "apply it before, knowing its effect on the response is not measured",
            fields=(field,),
        )
    if not lo < hi:
        raise ConfigError(f"'{field}': {text!r} keeps nothing ({lo:g} >= {hi:g})", fields=(field,))
    return Cut(quantity, lo, hi)


def quantity(cat, name: str) -> np.ndarray:
    """The catalogue's value of a cut's quantity (module docstring)."""
    if name in ("g-r", "r-z"):
        a, b = name.split("-")
        return getattr(cat, f"mag_{a}") - getattr(cat, f"mag_{b}")
    if name == "mu_r":
        with np.errstate(divide="ignore", invalid="ignore"):
            return cat.mag_r + 5.0 * np.log10(cat.r_half_arcsec) + 2.5 * math.log10(2.0 * math.pi)
    return getattr(cat, name)


def cuts_mask(cat, cuts) -> np.ndarray:
    """True for the galaxies inside every cut of ``cuts`` (Cut or their text)."""
    keep = np.ones(len(cat), dtype=bool)
    for c in cuts:
        c = c if isinstance(c, Cut) else parse_cut(c)
        v = quantity(cat, c.quantity)
        with np.errstate(invalid="ignore"):
            keep &= (v > c.lo) & (v < c.hi)
    return keep
