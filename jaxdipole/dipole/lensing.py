"""The gravitational-lensing contamination of the dipole: Delta in front of the kappa galaxy.

The size of a galaxy at comoving distance r_2 responds to the total convergence, the
Doppler kappa_v plus the lensing kappa_g = (3/2) Omega_m (H0/c)^2 int_0^r2 dr r (r_2 - r)/r_2
delta(r)/a(r). A Delta galaxy at r_1 < r_2 sits in front of it and is correlated with the
matter that lenses it, so <Delta(x_1) kappa_g(x_2)> is odd along the line of sight and adds
to the measured dipole (Bonvin et al. 2017, Sec. 3). Flat sky, distant observer, d << r,
b the Delta tracer's bias, s = d mu = r_2 - r_1 and r_perp = d sqrt(1 - mu^2):

    <Delta kappa_g>(r_perp, s) = A_L b int_{-inf}^{s} dpi (s - pi) xi(sqrt(r_perp^2 + pi^2)),
    A_L = (3/2) Omega_m (H0/c)^2 (1 + z),

whose odd part in s is exactly (s/2) w_p(r_perp) (the lever-arm growth cancels between s
and -s; docs/physics.md section 8). Its dipole, with int_0^1 mu^2 J0(x sqrt(1 - mu^2)) dmu
= j1(x)/x, is a single k-integral:

    xi_L(d) = (3/2) int dmu mu <Delta kappa_g> = (3/(4 pi)) A_L b int dk P_dd(k) j1(k d) > 0,

of the opposite sign to the Doppler dipole at z < 0.5. Not included: the magnification
bias of the Delta counts (kappa_g in front of the Delta galaxy), its correlation with
kappa_v, and the corrections of order d/r to the lens weight.
"""

from __future__ import annotations

from jaxdipole.constants import HUBBLE_DISTANCE_MPC_H
from jaxdipole.cosmology import Cosmology


def lensing_amplitude(cosmo: Cosmology, z):
    """A_L = (3/2) Omega_m (H0/c)^2 (1 + z) in (h/Mpc)^2."""
    return 1.5 * cosmo.Omega_m * (1.0 + z) / HUBBLE_DISTANCE_MPC_H**2
