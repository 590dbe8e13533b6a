"""The shipped imaging noise table (data/imaging_sigma_kappa.json) records, per imaging
description, the `jaxdipole sizes` command that made it; the library runs the stage
directly (make_imaging_noise.sizes_config), so the two must be the same run."""

import argparse

import pytest

from jaxdipole.cli import sizes as sizes_command
from jaxdipole.data.make_imaging_noise import command, sizes_config


@pytest.mark.parametrize("name", ["lsst-y1", "des-y6"])
def test_recorded_command_is_the_config_run(name):
    parser = argparse.ArgumentParser()
    sizes_command.add_parser(parser.add_subparsers(dest="cmd"))
    a = parser.parse_args(command(name, 1500, "out"))
    from_cli = sizes_command.config_from_args(a)
    assert from_cli == sizes_config(name, 1500)


def test_an_imaging_file_runs_in_its_own_folder_under_the_work_folder(tmp_path):
    """`compare --run-sizes` with a region's imaging given as an absolute or nested path:
    its run's folder lies under the work folder (joined as given, an absolute path was the
    file itself), one per file even where two files share a stem; built-ins keep their name."""
    from jaxdipole.data.make_imaging_noise import work_name

    a, b = tmp_path / "a" / "deep.toml", tmp_path / "b" / "deep.toml"
    work = tmp_path / "work"
    names = {work_name(str(a)), work_name(str(b)), work_name("lsst-y1")}
    assert len(names) == 3 and "lsst-y1" in names
    for n in names:
        assert (work / n).parent == work and (work / n).name.startswith(("deep-", "lsst-y1"))
