"""The tutorials of the documentation site (docs/tutorials/*.py, jupytext percent scripts):
each is listed on the tutorials page, and (slow) each runs to the end as a script, as the
site's build executes it as a notebook; the site itself builds with warnings as errors."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TUTORIALS = sorted((ROOT / "docs" / "tutorials").glob("*.py"))


def test_every_tutorial_is_on_the_tutorials_page():
    page = (ROOT / "docs" / "tutorials" / "index.md").read_text()
    listed = {line.strip() for line in page.splitlines()}
    assert len(TUTORIALS) >= 5
    for path in TUTORIALS:
        assert path.stem in listed, f"{path.name} is not in docs/tutorials/index.md"
        assert "# %% [markdown]\n# # " in path.read_text(), f"{path.name}: no title cell"


def test_api_pages_cover_the_public_names(tmp_path):
    sys.path.insert(0, str(ROOT / "docs" / "_ext"))
    try:
        from api_pages import write_api_pages

        import jaxdipole

        names = write_api_pages(tmp_path / "api", jaxdipole)
    finally:
        sys.path.pop(0)
    assert set(names) == set(jaxdipole.__all__) - {"__version__"}
    index = (tmp_path / "api" / "index.md").read_text()
    for name in names:
        assert (tmp_path / "api" / f"{name}.md").exists()
        assert f"\n{name}\n" in index


# slow: each tutorial is a whole forecast, Fisher, optimisation, comparison or simulation run
@pytest.mark.slow
@pytest.mark.parametrize("path", TUTORIALS, ids=[p.stem for p in TUTORIALS])
def test_tutorial_runs(path, tmp_path):
    if path.stem == "fisher":
        pytest.importorskip("getdist")  # the docs extra's, for the triangle plot
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.run(
        [sys.executable, str(path)],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=1200,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]


# slow: the site without executing the tutorials (test_tutorial_runs runs them), -W
@pytest.mark.slow
def test_docs_site_builds_with_warnings_as_errors(tmp_path):
    pytest.importorskip("sphinx")
    pytest.importorskip("myst_nb")
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "sphinx",
            "-W",
            "-q",
            "-b",
            "html",
            "-D",
            "nb_execution_mode=off",
            str(ROOT / "docs"),
            str(tmp_path / "html"),
        ],
        capture_output=True,
        text=True,
        timeout=1200,
        env=dict(os.environ, MPLBACKEND="Agg"),
    )
    assert proc.returncode == 0, proc.stderr[-5000:]
    api = tmp_path / "html" / "api"
    import jaxdipole

    for name in set(jaxdipole.__all__) - {"__version__"}:
        assert (api / f"{name}.html").exists(), name
