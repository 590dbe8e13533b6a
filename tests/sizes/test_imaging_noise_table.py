"""The shipped imaging noise table (data/imaging_sigma_kappa.json) records, per imaging
description, the `jaxdipole sizes` command that made it; the library runs the stage
directly (make_imaging_noise.sizes_config), so the two must be the same run."""

import argparse

import pytest

from jaxdipole.data.make_imaging_noise import command, sizes_config
from jaxdipole.sizes import command as sizes_command


@pytest.mark.parametrize("name", ["lsst-y1", "des-y6"])
def test_recorded_command_is_the_config_run(name):
    parser = argparse.ArgumentParser()
    sizes_command.add_parser(parser.add_subparsers(dest="cmd"))
    a = parser.parse_args(command(name, 1500, "out"))
    from_cli = sizes_command.config_from_args(a)
    assert from_cli == sizes_config(name, 1500)
