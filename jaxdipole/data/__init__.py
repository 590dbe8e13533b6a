"""The shipped tables (presets, imaging descriptions, samples, pairings, footprints, the
mock's parameters, the power emulator, the noise and response tables) and the scripts that
made the derived ones, each run as ``python -m jaxdipole.data.NAME``. The scripts stand on
the stages; nothing in the library imports them."""
