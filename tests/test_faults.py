"""Runs under faults: a run folder is one process's (jaxdipole/_io.py
run_lock), a write that fails (a file-size limit, a full disk: the same EFBIG/ENOSPC
path) is one line naming the file and leaves nothing half-written, and `compare` killed
at any point (SIGKILL, SIGINT, SIGTERM) then run again equals an uninterrupted run to
every digit."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from jaxdipole._io import LOCK_NAME, run_lock, save_npy_atomic, write_atomic, write_text_atomic
from jaxdipole.cli import main
from jaxdipole.errors import RunStateError

ROOT = Path(__file__).resolve().parents[1]


def env():
    # the test suite's own caches (conftest.py), so a child process starts warm
    return {**os.environ, "PYTHONPATH": str(ROOT)}


def test_a_folder_in_use_is_refused_naming_the_holder(tmp_path):
    with run_lock(tmp_path / "run", "compare run"):
        with pytest.raises(RunStateError, match=rf"compare run of process {os.getpid()}"):
            with run_lock(tmp_path / "run", "compare run"):
                pass
    with run_lock(tmp_path / "run"):  # released: free again
        pass


HOLD = """
import sys
from jaxdipole._io import run_lock
with run_lock(sys.argv[1], "validate run"):
    print("held", flush=True)
    sys.stdin.read()
"""


@pytest.mark.parametrize("command", ["compare", "validate", "sizes", "kappa"])
def test_a_second_process_on_the_same_out_is_refused(tmp_path, capsys, command):
    out = tmp_path / "out"
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(out)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        env=env(),
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        argv = {
            "compare": ["compare", "desi-bgs-x-lsst-y1", "--no-figures"],
            "validate": ["validate", "--realisations", "4"],
            "sizes": ["sizes", "--n-galaxies", "4"],
            "kappa": ["kappa", "--catalogue", "mock"],
        }[command]
        assert main([*argv, "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert f"in use by the jaxdipole validate run of process {holder.pid}" in err
        assert "Traceback" not in err and err.count("\n") == 1
        assert sorted(p.name for p in out.iterdir()) == sorted([LOCK_NAME, f"{LOCK_NAME}.owner"])
    finally:
        holder.kill()  # SIGKILL: the operating system frees the lock
        holder.wait()
    with run_lock(out):
        pass


def test_a_failed_write_names_the_file_and_leaves_nothing(tmp_path, monkeypatch):
    def full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    for write, name, payload in [
        (write_text_atomic, "t.json", "{}"),
        (write_atomic, "a.npz", {"x": np.arange(3)}),
        (save_npy_atomic, "p.npy", np.arange(3)),
    ]:
        (tmp_path / name).write_text("the previous, complete file")
        with monkeypatch.context() as m:
            m.setattr(os, "replace", full)
            with pytest.raises(OSError, match=rf"No space left on device while writing.*{name}"):
                write(tmp_path / name, payload)
        assert (tmp_path / name).read_text() == "the previous, complete file"
    assert not list(tmp_path.glob(".partial_*"))


LIMITED = """
import resource, sys
resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))
from jaxdipole.cli import main
sys.exit(main(sys.argv[1:]))
"""


# slow: a forecast process (11 s on a fresh clone); the in-process full-disk test above
# covers the same code path in the default run
@pytest.mark.slow
def test_a_file_size_limit_is_one_line_and_leaves_no_partial_file(tmp_path):
    """`ulimit -f`: Python ignores SIGXFSZ, so the write fails with EFBIG; the npz of a
    forecast is larger than 4 KiB."""
    out = tmp_path / "f"
    proc = subprocess.run(
        [sys.executable, "-c", LIMITED, "forecast", "--no-figures", "--out", str(out)],
        capture_output=True,
        text=True,
        env=env(),
        timeout=600,
    )
    assert proc.returncode == 2, proc.stderr
    assert "File too large while writing" in proc.stderr and "forecast" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not list(out.glob(".partial_*"))
    # what is there is whole: a resume or a reader never sees half a file
    for path in out.iterdir():
        if path.suffix == ".json":
            json.loads(path.read_text())


PAIRINGS = ["desi-bgs-x-lsst-y1", "desi-bgs-x-legacy"]


def compare_process(out: Path) -> subprocess.Popen:
    code = "import sys; from jaxdipole.cli import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.Popen(
        [sys.executable, "-c", code, "compare", *PAIRINGS, "--no-figures", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env(),
    )


def finished(out: Path) -> dict:
    return json.loads((out / "compare.json").read_text())


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("reference")
    proc = compare_process(out)
    _, err = proc.communicate(timeout=900)
    assert proc.returncode == 0, err
    return finished(out)


@pytest.mark.slow
@pytest.mark.parametrize(
    "sig, when",
    [
        (signal.SIGKILL, "start"),
        (signal.SIGKILL, "first pairing"),
        (signal.SIGINT, "first pairing"),
        (signal.SIGTERM, "first pairing"),
    ],
)
def test_compare_killed_then_rerun_equals_an_uninterrupted_run(tmp_path, uninterrupted, sig, when):
    out = tmp_path / "cmp"
    proc = compare_process(out)
    deadline = time.monotonic() + 600
    if when == "start":
        time.sleep(1.0)
    else:
        while not (out / "pairings" / f"{PAIRINGS[0]}.json").exists():
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline
            time.sleep(0.05)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    if proc.returncode == 0:  # finished before the signal: nothing to resume
        pytest.skip("the run ended before the signal")
    assert "Traceback" not in err
    assert not list(out.rglob(".partial_*"))
    again = compare_process(out)
    _, err = again.communicate(timeout=900)
    assert again.returncode == 0, err
    assert finished(out) == uninterrupted
