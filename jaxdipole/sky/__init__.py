"""The sky's geometry, below every stage: sky catalogues, comoving positions, footprints
(occupied equal-area pixels and polygon files), the exact and the gridded pair sums, a
bin's pair-count window through a footprint, the shell window in harmonics, and the
kappa-noise covariance of a pair sum. The forecast (``--footprint``), the measurement and
the validation's light cones all stand on it."""
