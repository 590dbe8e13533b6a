"""Survey pairings: spectroscopic samples, imaging descriptions and their overlaps, and
``jaxdipole compare`` (which pairing gives the best dipole)."""
