"""Physical and conventional constants, defined once."""

from __future__ import annotations

import math

C_KM_S = 299792.458  # speed of light [km/s]
HUBBLE_DISTANCE_MPC_H = C_KM_S / 100.0  # c / H0 [Mpc/h]
FULL_SKY_DEG2 = 4.0 * math.pi * (180.0 / math.pi) ** 2  # 41252.96 deg^2
GAMMA_FIDUCIAL = 0.55  # growth index of GR, f = Omega_m(z)^gamma (Linder 2005)
