"""The slow suite one test file per process, two processes at a time (the longest first),
then any file that needs the machine's memory to itself (ALONE) one by one.

Why not ``pytest -n 2``: an xdist worker lives for the whole suite and carries every
compiled JAX program and every freed-but-kept page of the files it ran before, so its
memory grows file by file; beside another heavy file a worker was killed for memory (23 GB
here) on a test that needs 0.7 GB. A fresh process per file holds only that file's peak,
which this runner prints for each file (wall time and peak resident memory, from wait4),
so the next heavy file is seen before it kills anything.

Usage: python .ci/slow_by_file.py [--jobs N] [FILE ...]   (from the repository root; the
files default to every file with a slow test)
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# files whose peak memory leaves no room for a second heavy file beside them: none now. In a
# process of its own the largest peak is 4.4 GB (tests/design/test_optimise.py; this
# runner, 2026-12-25, after the light-cone sampler's chunks took test_lightcone.py from 6.8
# GB to 2.5 and test_noise.py from 7.0 to 1.8); the 12.5 GB once seen was an xdist
# worker's, with earlier files' memory in it
ALONE: tuple[str, ...] = ()
# each file's CPU seconds in this runner (`bash .ci/run` on a fresh clone of 6bb83fa,
# 2026-12-25, 56 min in all): the files start longest first, so that the two processes
# finish together rather than one long file running alone at the end; a file not listed
# counts as SECONDS_UNKNOWN
SECONDS = {
    "tests/validation/test_lightcone.py": 789,
    "tests/test_claims.py": 788,
    "tests/sizes/test_calibration.py": 568,
    "tests/test_survey.py": 333,
    "tests/dipole/test_coffe.py": 266,
    "tests/design/test_optimise.py": 215,
    "tests/sizes/test_kappa.py": 207,
    "tests/test_spectra.py": 175,
    "tests/sizes/test_velocity.py": 154,
    "tests/sizes/test_estimators.py": 149,
    "tests/test_tutorials.py": 137,
    "tests/sky/test_noise.py": 111,
    "tests/sizes/test_response.py": 107,
    "tests/dipole/test_depth.py": 79,
    "tests/fisher/test_fisher.py": 77,
    "tests/dipole/test_zbins.py": 63,
    "tests/test_option_combinations.py": 61,
    "tests/dipole/test_wide_angle.py": 56,
    "tests/test_faults.py": 53,
    "tests/dipole/test_smooth_quadrature.py": 49,
    "tests/dipole/test_prepare.py": 48,
    "tests/test_power_emulator.py": 48,
    "tests/dipole/test_environment.py": 47,
    "tests/test_cli.py": 45,
    "tests/test_packaging.py": 44,
    "tests/galaxies/test_selection.py": 43,
    "tests/test_stored.py": 42,
    "tests/dipole/test_signal_covariance.py": 41,
    "tests/test_pairings.py": 38,
    "tests/sizes/test_invariant_estimators.py": 38,
    "tests/validation/test_magnified.py": 36,
    "tests/test_compile_cache.py": 36,
    "tests/sizes/test_sizes_run.py": 30,
    "tests/dipole/test_gradients.py": 26,
    "tests/measure/test_footprint_expectation.py": 24,
    "tests/measure/test_jackknife.py": 23,
    "tests/sizes/test_sizes.py": 21,
    "tests/galaxies/test_independent.py": 21,
    "tests/validation/test_simulate.py": 20,
    "tests/sky/test_window.py": 19,
    "tests/test_bad_inputs.py": 18,
    "tests/fisher/test_sweep.py": 18,
    "tests/dipole/test_lensing.py": 16,
    "tests/sizes/test_sersicfit.py": 15,
    "tests/sizes/test_imaging.py": 14,
    "tests/sky/test_shell_window.py": 10,
    "tests/test_cosmology.py": 8,
    "tests/dipole/test_velocity_response.py": 5,
}
SECONDS_UNKNOWN = 60


def slow_files() -> list[str]:
    """Every test file with a slow test, as pytest collects them."""
    out = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-m", "slow", "-n", "0", "--collect-only"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    files = []
    for line in out.splitlines():
        if "::" in line:
            f = line.split("::", 1)[0]
            if f not in files:
                files.append(f)
    return files


def start(path: str, log_dir: Path):
    log = open(log_dir / (path.replace("/", "__") + ".log"), "w")
    # the three slowest tests of each file are printed, to show where the suite's time goes
    cmd = [sys.executable, "-m", "pytest", "-q", "-m", "slow", "-n", "0", "-rs"]
    cmd += ["--durations=3", "--durations-min=30", path]
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
    return proc, log, time.monotonic()


def run(files: list[str], jobs: int, log_dir: Path) -> list[tuple[str, int, float, int, float]]:
    """(file, exit status, wall s, peak kB, CPU s) of each file, ``jobs`` at a time."""
    pending = list(files)
    running: dict[int, tuple[str, object, float]] = {}
    done = []
    while pending or running:
        while pending and len(running) < jobs:
            path = pending.pop(0)
            proc, log, t0 = start(path, log_dir)
            running[proc.pid] = (path, log, t0)
        pid, status, usage = os.wait4(-1, 0)
        if pid not in running:
            continue
        path, log, t0 = running.pop(pid)
        log.close()
        code = os.waitstatus_to_exitcode(status)
        wall = time.monotonic() - t0
        # ru_maxrss is in kB on Linux
        cpu = usage.ru_utime + usage.ru_stime
        done.append((path, code, wall, usage.ru_maxrss, cpu))
        text = Path(log.name).read_text()
        lines = text.strip().splitlines()
        # on success: the slowest tests (pytest's durations lines) and the summary line
        slowest = [ln for ln in lines if re.match(r"\s*[0-9.]+s (call|setup|teardown) ", ln)]
        tail = text if code != 0 else "\n".join([*slowest, *lines[-1:]])
        print(
            f"[{code}] {path}: {wall:.0f} s, CPU {cpu:.0f} s, "
            f"peak {usage.ru_maxrss / 1e6:.2f} GB\n{tail}"
        )
        sys.stdout.flush()
    return done


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("files", nargs="*", help="test files (default: every file with a slow test)")
    args = p.parse_args()
    files = args.files or slow_files()
    shared = sorted(
        (f for f in files if f not in ALONE), key=lambda f: -SECONDS.get(f, SECONDS_UNKNOWN)
    )
    alone = [f for f in files if f in ALONE]
    with tempfile.TemporaryDirectory() as tmp:
        results = run(shared, args.jobs, Path(tmp))
        results += run(alone, 1, Path(tmp))
    print("\nslow suite by file (wall s, CPU s, peak GB, exit status), slowest first:")
    for path, code, wall, kb, cpu in sorted(results, key=lambda r: -r[2]):
        print(f"  {wall:7.0f}  {cpu:7.0f}  {kb / 1e6:6.2f}  {code}  {path}")
    print(
        f"sum of wall times {sum(r[2] for r in results):.0f} s, "
        f"of CPU times {sum(r[4] for r in results):.0f} s"
    )
    failed = [r[0] for r in results if r[1] not in (0, 5)]
    print(
        f"{len(results)} files, {len(failed)} failed" + (f": {', '.join(failed)}" if failed else "")
    )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
