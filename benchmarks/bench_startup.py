"""What a user waits for: whole CLI processes, ``import jaxdipole`` and ``jd.forecast`` for
ten surveys in a row, each beside the previous release in the same run.

    python benchmarks/bench_startup.py [--baseline 21e01e2] [--repeats 3]

The previous release is a git worktree of ``--baseline`` (default: the last commit before
the start-up work: lazy imports, the caches, the stored executables) run with the same interpreter (PYTHONPATH first on the
path). Every figure is the median of ``--repeats`` whole processes. "cold": an empty
compilation cache (a new JAXDIPOLE_CACHE_DIR per process); "warm": the cache the cold runs
of the same command filled. The baseline has no cache, so its two columns measure the same
thing. Writes results_startup_cpu.json beside this file.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BASELINE = "21e01e2"  # the last commit before this work
COMMANDS = {
    "forecast": ["forecast", "--no-figures"],
    "fisher": ["fisher", "--no-figures"],
    "compare": ["compare", "--no-figures"],
}
CLI = "import sys; from jaxdipole.cli import main; sys.exit(main())"

# ten surveys that differ in area, nbar, b and sigma_kappa, one process, per-call seconds
TEN_SURVEYS = """
import json, sys, time
import numpy as np
import jaxdipole as jd
preset = jd.load_preset("desi-bgs-lsst-y1")
rng = np.random.default_rng(0)
times, snr = [], []
for i in range(10):
    s = rng.uniform(0.6, 1.4, size=(3, preset.n_bins))
    survey = preset.replace(
        area_deg2=float(preset.area_deg2 * rng.uniform(0.3, 2.0)),
        nbar_h3_mpc3=tuple(np.asarray(preset.nbar_h3_mpc3) * s[0]),
        b=tuple(np.asarray(preset.b) * s[1]),
        sigma_kappa=tuple(np.asarray(preset.sigma_kappa) * s[2]),
    )
    t = time.perf_counter()
    fc = jd.forecast(survey)
    snr.append(fc.snr_all)
    times.append(time.perf_counter() - t)
print(json.dumps({"times_s": times, "snr": snr, "file": jd.__file__}))
"""


def baseline_tree(rev: str) -> Path:
    """A git worktree of ``rev`` in the temp dir (made once, reused)."""
    path = Path(tempfile.gettempdir()) / f"jaxdipole-baseline-{rev}"
    if not path.exists():
        subprocess.run(
            ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(path), rev],
            check=True,
            capture_output=True,
        )
    return path


def run(code_root: Path, argv: list[str], env_extra: dict, cwd: Path) -> tuple[float, str]:
    # bytecode written and read as in a user's install (this machine sets
    # PYTHONDONTWRITEBYTECODE, which makes every process recompile every module)
    env = {
        k: v
        for k, v in os.environ.items()
        if not k.startswith(("JAX_", "JAXDIPOLE_")) and k != "PYTHONDONTWRITEBYTECODE"
    }
    env["PYTHONPATH"] = str(code_root)
    env.update(env_extra)
    t = time.perf_counter()
    out = subprocess.run(
        [sys.executable, *argv], capture_output=True, text=True, env=env, cwd=cwd, check=False
    )
    wall = time.perf_counter() - t
    if out.returncode != 0:
        raise RuntimeError(f"{argv} under {code_root} failed:\n{out.stderr[-2000:]}")
    return wall, out.stdout


def cli_times(code_root: Path, name: str, repeats: int, work: Path) -> dict:
    """Median wall seconds of ``repeats`` cold and then ``repeats`` warm processes, and
    whether every run printed the same table."""
    # output folders per tree: compare resumes from a folder that already holds results
    work = work / code_root.name
    work.mkdir(exist_ok=True)
    outputs = set()

    def once(out: str, cache: Path) -> float:
        t, text = run(
            code_root,
            ["-c", CLI, *COMMANDS[name], "--out", str(work / out)],
            {"JAXDIPOLE_CACHE_DIR": str(cache)},
            work,
        )
        outputs.add(_numbers_only(text))
        return t

    cold = [once(f"{name}-c{i}", work / f"cache-{name}-cold{i}") for i in range(repeats)]
    # fill the warm cache once, then time processes that find it
    once(f"{name}-fill", work / f"cache-{name}")
    warm = [once(f"{name}-w{i}", work / f"cache-{name}") for i in range(repeats)]
    return {
        "cold_s": statistics.median(cold),
        "warm_s": statistics.median(warm),
        "cold_runs_s": cold,
        "warm_runs_s": warm,
        "identical_output": len(outputs) == 1,
    }


def _numbers_only(text: str) -> str:
    """The printed table without the lines naming output folders."""
    return "\n".join(line for line in text.splitlines() if not line.startswith("wrote "))


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--baseline", default=BASELINE)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--commands", default="forecast,fisher,compare")
    ap.add_argument("--out", default=str(Path(__file__).with_name("results_startup_cpu.json")))
    args = ap.parse_args(argv)
    trees = {"this": ROOT, "previous": baseline_tree(args.baseline)}
    results = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count()}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for label, tree in trees.items():
            r = results.setdefault(label, {"tree": str(tree)})
            r["import_s"] = statistics.median(
                run(tree, ["-c", "import jaxdipole"], {"JAXDIPOLE_NO_CACHE": "1"}, work)[0]
                for _ in range(max(5, args.repeats))
            )

            def ten_surveys(cache: str) -> dict:
                env = {"JAXDIPOLE_CACHE_DIR": str(work / cache)}
                return json.loads(run(tree, ["-c", TEN_SURVEYS], env, work)[1])

            # each on an empty cache; then one more process on the first one's cache
            ten = [ten_surveys(f"ten-{label}-{i}") for i in range(args.repeats)]
            warm = ten_surveys(f"ten-{label}-0")
            assert all(t["file"].startswith(str(tree)) for t in ten), "wrong tree imported"
            r["ten_surveys"] = {
                "first_s": statistics.median(t["times_s"][0] for t in ten),
                "first_warm_cache_s": warm["times_s"][0],
                "later_median_s": statistics.median(x for t in ten for x in t["times_s"][1:]),
                "later_max_s": statistics.median(max(t["times_s"][1:]) for t in ten),
                "snr": ten[0]["snr"],
            }
            for name in args.commands.split(","):
                r[name] = cli_times(tree, name, args.repeats, work)
    this, prev = results["this"], results["previous"]
    agree = max(
        abs(a / b - 1) for a, b in zip(this["ten_surveys"]["snr"], prev["ten_surveys"]["snr"])
    )
    results["ten_surveys_snr_vs_previous_max_rel"] = agree
    Path(args.out).write_text(json.dumps(results, indent=2) + "\n")

    print(f"2-core CPU, medians of {args.repeats} processes; previous release = {args.baseline}")
    print(f"{'what':48s} {'this':>9s} {'previous':>9s} {'ratio':>7s}")
    rows = [("import jaxdipole", this["import_s"], prev["import_s"])]
    for name in args.commands.split(","):
        for kind in ("cold", "warm"):
            rows.append(
                (
                    f"jaxdipole {' '.join(COMMANDS[name])} ({kind} cache)",
                    this[name][f"{kind}_s"],
                    prev[name][f"{kind}_s"],
                )
            )
    ts, tp = this["ten_surveys"], prev["ten_surveys"]
    rows += [
        ("jd.forecast, first of ten surveys (cold cache)", ts["first_s"], tp["first_s"]),
        (
            "jd.forecast, first of ten (warm cache)",
            ts["first_warm_cache_s"],
            tp["first_warm_cache_s"],
        ),
        ("jd.forecast, the next nine (median)", ts["later_median_s"], tp["later_median_s"]),
        ("jd.forecast, the next nine (slowest)", ts["later_max_s"], tp["later_max_s"]),
    ]
    for what, a, b in rows:
        print(f"{what:48s} {a:8.3f}s {b:8.3f}s {b / a:6.1f}x")
    for name in args.commands.split(","):
        r = this[name]
        print(
            f"{name}: second run on a cold cache {r['cold_s'] / r['warm_s']:.1f}x faster; "
            f"identical output: {r['identical_output']} (previous: {prev[name]['identical_output']})"
        )
    print(f"ten surveys' S/N, this vs previous: max relative difference {agree:.1e}")


if __name__ == "__main__":
    main()
