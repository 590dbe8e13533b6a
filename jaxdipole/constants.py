"""Physical and conventional constants, defined once."""

from __future__ import annotations

import math

C_KM_S = 299792.458  # speed of light [km/s]
HUBBLE_DISTANCE_MPC_H = C_KM_S / 100.0  # c / H0 [Mpc/h]
FULL_SKY_DEG2 = 4.0 * math.pi * (180.0 / math.pi) ** 2  # 41252.96 deg^2
GAMMA_FIDUCIAL = 0.55  # growth index of GR, f = Omega_m(z)^gamma (Linder 2005)
# Fractional priors on b below this are a fixed b, not a prior: 1/sigma^2 would overflow
# long before, and no survey knows b to a part in 10^6.
PRIOR_FRAC_MIN = 1e-6
# a prior on b wider than this many b is no prior, and its inverse square underflows
PRIOR_FRAC_MAX = 1e3
SEED_MAX = 2**32 - 1  # JAX PRNG keys and NumPy SeedSequence both take 32-bit seeds here
