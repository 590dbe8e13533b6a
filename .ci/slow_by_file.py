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
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# files whose peak memory leaves no room for a second heavy file beside them: none now. In a
# process of its own tests/validation/test_lightcone.py peaks at 6.8 GB and
# tests/sky/test_noise.py at 7.0 GB (this runner, 2026-12-25), both well inside 23 GB beside
# each other; the 12.5 GB once seen was an xdist worker's, with earlier files' memory in it
ALONE: tuple[str, ...] = ()
# the longest files first, so that the two processes finish together rather than one long
# file running alone at the end (seconds with this runner on a fresh clone, 2026-12-25, part
# of the time beside other work; every other file took under 190 s)
LONG_FIRST = (
    "tests/validation/test_lightcone.py",  # 992 s
    "tests/sizes/test_calibration.py",  # 731 s
    "tests/test_claims.py",  # 709 s
    "tests/design/test_optimise.py",  # 592 s
    "tests/dipole/test_coffe.py",  # 539 s
    "tests/test_survey.py",  # 309 s
    "tests/sizes/test_kappa.py",  # 254 s
    "tests/sky/test_noise.py",  # 240 s
    "tests/sizes/test_estimators.py",  # 209 s
)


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
    cmd = [sys.executable, "-m", "pytest", "-q", "-m", "slow", "-n", "0", "-rs", path]
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
    return proc, log, time.monotonic()


def run(files: list[str], jobs: int, log_dir: Path) -> list[tuple[str, int, float, int]]:
    """(file, exit status, wall s, peak kB) of each file, ``jobs`` at a time."""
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
        done.append((path, code, wall, usage.ru_maxrss))
        text = Path(log.name).read_text()
        tail = text if code != 0 else "\n".join(text.strip().splitlines()[-1:])
        print(f"[{code}] {path}: {wall:.0f} s, peak {usage.ru_maxrss / 1e6:.2f} GB\n{tail}")
        sys.stdout.flush()
    return done


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("files", nargs="*", help="test files (default: every file with a slow test)")
    args = p.parse_args()
    files = args.files or slow_files()
    shared = [f for f in LONG_FIRST if f in files]
    shared += [f for f in files if f not in ALONE and f not in shared]
    alone = [f for f in files if f in ALONE]
    with tempfile.TemporaryDirectory() as tmp:
        results = run(shared, args.jobs, Path(tmp))
        results += run(alone, 1, Path(tmp))
    print("\nslow suite by file (wall s, peak GB, exit status), slowest first:")
    for path, code, wall, kb in sorted(results, key=lambda r: -r[2]):
        print(f"  {wall:7.0f}  {kb / 1e6:6.2f}  {code}  {path}")
    failed = [r[0] for r in results if r[1] not in (0, 5)]
    print(
        f"{len(results)} files, {len(failed)} failed" + (f": {', '.join(failed)}" if failed else "")
    )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
