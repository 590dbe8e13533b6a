"""Record an example's output as the transcript the docs quote (docs/claims.toml).

    python examples/record.py NAME [ARGS ...]      # runs `python examples/NAME.py ARGS`

The scripts under examples/ make numbers that README.md and docs/ quote, in runs of seconds
to an hour. Each run that a page quotes is kept as a transcript,
examples/output/NAME[__ARGS].txt: a header ending in a line `# ---` (the command, the script's sha256, the commit
and whether the tree had changes, the wall time and whether the run resumed, the machine) and then the script's
standard output as it printed it. tests/test_claims.py checks every quoted number against
its transcript in the default run and refuses a transcript made by another version of the
script; the claims whose script takes under a minute it reruns with -m slow.

The script runs in examples/output/work/NAME[__ARGS]/ (not tracked), so files it writes
stay out of the repository and a killed resumable run (the light-cone checks, the
headline band's kappa runs) resumes when recorded again. The transcript is written only
when the script succeeds, atomically.
"""

import hashlib
import os
import platform
import re
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
OUTPUT = HERE / "output"
END = "# ---"


def label(name: str, args: list[str]) -> str:
    """The transcript's name: the script, then its arguments with each run of characters
    other than letters, digits, '.' and ',' as one '-'."""
    if not args:
        return name
    slug = re.sub(r"[^A-Za-z0-9.,]+", "-", " ".join(args)).strip("-")
    return f"{name}__{slug}"


def transcript_path(command: str) -> Path:
    """examples/output/LABEL.txt for a command `python examples/NAME.py ARGS`."""
    import shlex

    argv = shlex.split(command)
    if (
        argv[:1] != ["python"]
        or len(argv) < 2
        or not re.fullmatch(r"examples/[a-z_]+\.py", argv[1])
    ):
        raise ValueError(f"not a command of an example script: {command!r}")
    return OUTPUT / f"{label(Path(argv[1]).stem, argv[2:])}.txt"


def script_sha256(name: str) -> str:
    return hashlib.sha256((HERE / f"{name}.py").read_bytes()).hexdigest()


def header(transcript: str) -> dict[str, str]:
    """The transcript's header lines ``# key: value`` as a dict."""
    out = {}
    for line in transcript.splitlines():
        if line == END:
            return out
        key, _, value = line[2:].partition(": ")
        out[key] = value
    raise ValueError("not a transcript: no header end line")


def body(transcript: str) -> str:
    """The script's output: the transcript after its header."""
    return transcript.split(END + "\n", 1)[1]


def _commit() -> str:
    def git(*a):
        return subprocess.run(
            ["git", *a], cwd=HERE.parent, capture_output=True, text=True, check=False
        ).stdout.strip()

    rev = git("rev-parse", "--short=12", "HEAD") or "unknown"
    dirty = git("status", "--porcelain", "--untracked-files=no", "--", "jaxdipole", "examples")
    return f"{rev}{' (with uncommitted changes to jaxdipole/ or examples/)' if dirty else ''}"


def record(name: str, args: list[str]) -> Path:
    script = HERE / f"{name}.py"
    if not re.fullmatch(r"[a-z_]+", name) or not script.is_file() or name == "record":
        raise SystemExit(f"record.py: no example script examples/{name}.py")
    work = OUTPUT / "work" / label(name, args)
    work.mkdir(parents=True, exist_ok=True)
    command = " ".join(["python", f"examples/{name}.py", *args])
    commit = _commit()  # the code the run starts with (a commit made during it is not)
    # a resumable script reuses what a killed run left: its wall time is then not the cost
    held = sum(1 for p in work.rglob("*") if p.is_file())
    t0 = time.time()
    run = subprocess.run(
        [sys.executable, str(script), *args], cwd=work, stdout=subprocess.PIPE, text=True
    )
    wall = time.time() - t0
    sys.stdout.write(run.stdout)
    if run.returncode != 0:
        raise SystemExit(f"record.py: {command} failed (exit {run.returncode}); nothing written")
    head = {
        "command": command,
        "script sha256": script_sha256(name),
        "commit": commit,
        "wall": f"{wall:.0f} s"
        + (f" (resumed: {held} files of an earlier run in its work folder)" if held else ""),
        "machine": f"{os.cpu_count()} cores, {platform.machine()}, Python {platform.python_version()}",
        "recorded": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
    }
    path = OUTPUT / f"{label(name, args)}.txt"
    tmp = path.with_suffix(".txt.tmp")
    tmp.write_text("".join(f"# {k}: {v}\n" for k, v in head.items()) + END + "\n" + run.stdout)
    os.replace(tmp, path)
    print(f"recorded {path.relative_to(HERE.parent)} ({wall:.0f} s)", file=sys.stderr)
    return path


if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] in ("-h", "--help"):
        raise SystemExit(__doc__)
    record(sys.argv[1], sys.argv[2:])
