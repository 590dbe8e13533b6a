"""The measurement: the dipole estimator on sky catalogues with randoms (``jaxdipole measure``)."""
