"""Where the test suite's time goes: a pytest plugin that logs every JAX compilation.

    PYTHONPATH=benchmarks python -m pytest -q -p compile_log     # one file per worker
    python benchmarks/compile_log.py                               # the summary

Each worker appends ``seconds event function test`` lines to
``$JAXDIPOLE_COMPILE_LOG`` (default ``compile_log/``) from JAX's own duration events
(tracing, lowering, XLA compilation; ``jax.monitoring``). The summary prints the
totals per event, the functions that cost most and the tests that compiled most.
"""

from __future__ import annotations

import collections
import os
import sys
from pathlib import Path

_FOLDER = Path(os.environ.get("JAXDIPOLE_COMPILE_LOG", "compile_log"))
_EVENTS = ("compile", "trac", "lower")
_current = ["(collection)"]


def pytest_configure(config):
    import jax.monitoring

    _FOLDER.mkdir(parents=True, exist_ok=True)
    worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
    out = open(_FOLDER / f"{worker}.txt", "a", buffering=1)

    def listen(event, duration, **kw):
        if any(e in event for e in _EVENTS):
            out.write(f"{duration:.4f} {event} {kw.get('fun_name', '?')} {_current[0]}\n")

    jax.monitoring.register_event_duration_secs_listener(listen)


def pytest_runtest_setup(item):
    _current[0] = item.nodeid


def summary(folder: Path = _FOLDER, top: int = 15) -> str:
    per_event, per_fun, calls, per_test = (collections.Counter() for _ in range(4))
    for path in sorted(folder.glob("*.txt")):
        for line in path.read_text().splitlines():
            seconds, event, fun, test = line.split(" ", 3)
            per_event[event] += float(seconds)
            if event.endswith("backend_compile_duration"):
                per_fun[fun] += float(seconds)
                calls[fun] += 1
                per_test[test.split("[")[0]] += float(seconds)
    rows = ["seconds  event"] + [f"{s:7.1f}  {e}" for e, s in per_event.most_common()]
    rows += ["", "seconds  compilations  function (XLA compilation)"]
    rows += [f"{s:7.1f}  {calls[f]:12d}  {f}" for f, s in per_fun.most_common(top)]
    rows += ["", "seconds  test (XLA compilation)"]
    rows += [f"{s:7.1f}  {t}" for t, s in per_test.most_common(top)]
    return "\n".join(rows)


if __name__ == "__main__":
    print(summary(Path(sys.argv[1]) if len(sys.argv) > 1 else _FOLDER))
