"""The package as a user installs it: one version (jaxdipole/_version.py) that the CLI
prints, the metadata, CITATION.cff and every output file carry; the license as an SPDX
string; and a wheel built from the repository that installs in a fresh venv with its data
files and forecasts the same numbers as the editable install (slow)."""

import json
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import jaxdipole as jd
from jaxdipole.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_the_cli_prints_the_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"jaxdipole {jd.__version__}"
    assert re.fullmatch(r"\d+\.\d+\.\d+", jd.__version__)


def test_one_version_and_an_spdx_license():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    project = meta["project"]
    assert "version" in project["dynamic"]
    attr = meta["tool"]["setuptools"]["dynamic"]["version"]["attr"]
    assert attr == "jaxdipole._version.__version__"
    assert project["license"] == "MIT" and (ROOT / "LICENSE").exists()
    cff = (ROOT / "CITATION.cff").read_text()
    assert re.search(r'^version: "([^"]+)"$', cff, re.M).group(1) == jd.__version__


def test_forecast_outputs_record_the_version(tmp_path):
    out = tmp_path / "f"
    assert main(["forecast", "--no-figures", "--out", str(out)]) == 0
    assert json.loads((out / "forecast.json").read_text())["jaxdipole_version"] == jd.__version__
    assert (out / "forecast.csv").read_text().startswith(f"# jaxdipole {jd.__version__},")
    with np.load(out / "forecast.npz") as f:
        assert str(f["jaxdipole_version"]) == jd.__version__


def _snr_lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if "S/N" in line or line[:2] == " 0"]


@pytest.mark.slow
def test_a_wheel_installs_in_a_fresh_venv_and_forecasts_the_same(tmp_path):
    """`pip wheel` (PEP 517, the build backend in its own environment, as `python -m build`
    does) then `pip install` of that wheel, with its dependencies, in a new venv; its
    `jaxdipole forecast` (run outside the checkout, so only the wheel's files are found)
    prints the table the editable install prints."""
    dist = tmp_path / "dist"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(dist), str(ROOT)],
        check=True,
        timeout=600,
    )
    (wheel,) = dist.glob("jaxdipole-*.whl")
    assert wheel.name.startswith(f"jaxdipole-{jd.__version__}-")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    python = venv / "bin" / "python"
    subprocess.run([python, "-m", "pip", "install", "-q", str(wheel)], check=True, timeout=1800)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("JAX_", "PYTHONPATH"))}
    env["JAXDIPOLE_CACHE_DIR"] = str(tmp_path / "cache")
    work = tmp_path / "work"
    work.mkdir()
    argv = ["forecast", "--no-figures", "--out", "o"]
    got = subprocess.run(
        [venv / "bin" / "jaxdipole", *argv], capture_output=True, text=True, cwd=work, env=env
    )
    assert got.returncode == 0, got.stderr
    where = subprocess.run(
        [python, "-c", "import jaxdipole; print(jaxdipole.__file__)"],
        capture_output=True,
        text=True,
        cwd=work,
        env=env,
    ).stdout
    assert str(venv) in where  # the wheel's copy, not the checkout
    mine = subprocess.run(
        [sys.executable, "-m", "jaxdipole.cli", *argv], capture_output=True, text=True, cwd=work
    )
    assert mine.returncode == 0, mine.stderr
    assert _snr_lines(got.stdout) == _snr_lines(mine.stdout) and _snr_lines(got.stdout)


def test_chunk_files_record_the_version_and_tables_stay_plain(tmp_path):
    """The resumable runs' chunk files (_io.write_atomic) carry the version as an array; the
    per-galaxy kappa.csv and the optimiser's history.csv keep a plain header, so that
    np.genfromtxt(names=True) and pandas read them as they are (their versions are in the
    kappa.json and optimise.json written beside them)."""
    from jaxdipole._io import read_chunk, write_atomic
    from jaxdipole.design.optimise import History
    from jaxdipole.design.report import write_optimise_outputs
    from jaxdipole.sizes.kappa_run import _write_csv

    write_atomic(tmp_path / "c.npz", {"index": np.arange(3)})
    got = read_chunk(tmp_path / "c.npz", ("index", "jaxdipole_version"), "test")
    assert str(got["jaxdipole_version"]) == jd.__version__
    _write_csv(
        tmp_path / "kappa.csv", np.zeros(2), np.ones(2, int), np.zeros(2, int), np.zeros(2), {}
    )
    table = np.genfromtxt(tmp_path / "kappa.csv", delimiter=",", names=True)
    assert table.dtype.names == ("kappa_hat", "selected", "bin", "z") and table.shape == (2,)
    hist = History(
        step=np.arange(2),
        objective=np.zeros(2),
        m_lim=np.full(2, 19.5),
        area_deg2=np.full(2, 5900.0),
        l_p_mpc_h=np.full(2, 4.0),
        z_edges=np.zeros((2, 5)),
    )
    write_optimise_outputs(tmp_path / "o", {"config": {"objective": "snr"}}, hist, figures=False)
    names = np.genfromtxt(tmp_path / "o" / "history.csv", delimiter=",", names=True).dtype.names
    assert names[0] == "step"
    summary = json.loads((tmp_path / "o" / "optimise.json").read_text())
    assert summary["jaxdipole_version"] == jd.__version__
