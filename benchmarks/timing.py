"""The benchmarks' one timing rule: the median of ``repeats`` timed calls after one untimed
call (compilation and caches warm)."""

import statistics
import time


def median_time(fn, repeats: int) -> float:
    """Median wall time [s] of ``repeats`` calls of ``fn()``, after one untimed call."""
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)
