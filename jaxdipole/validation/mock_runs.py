"""Resumable runs over seeds: the light-cone checks draw one mock per seed and keep each
one's numbers in its own file, so a killed run resumes and a longer one reuses them.

Each seed's arrays go to ``out/{prefix}_NNN.npz`` atomically (temporary file, then rename:
_io.write_atomic) as soon as they are computed, with the run's settings beside them; a
file made with other settings is refused rather than mixed in. A seed's draws depend on
the seed alone, so no mock is lost or repeated whatever the order of kills.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np

from jaxdipole._io import write_atomic
from jaxdipole.errors import ConfigError
from jaxdipole.ranges import is_integer


def check_count(field: str, n, minimum: int = 1, why: str = "") -> int:
    """``n`` as an int >= ``minimum``; ConfigError naming ``field`` (and ``why`` the
    minimum) otherwise."""
    if not is_integer(n) or n < minimum:
        reason = f" ({why})" if why else ""
        raise ConfigError(
            f"{field} = {n!r}: must be an integer >= {minimum}{reason}", fields=(field,)
        )
    return int(n)


def check_length_mpc_h(field: str, value, allow_zero: bool = False) -> float:
    """``value`` as a finite float > 0 (>= 0 with ``allow_zero``); ConfigError naming
    ``field`` otherwise."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    v = float(value) if ok else float("nan")
    if not (np.isfinite(v) and (v > 0 or (allow_zero and v == 0))):
        bound = ">= 0" if allow_zero else "> 0"
        raise ConfigError(f"{field} = {value!r}: must be a finite number {bound}", fields=(field,))
    return v


def settings_text(settings: dict) -> str:
    """The settings as stored beside each seed's arrays (sorted JSON, so equal settings
    compare equal as text)."""
    return json.dumps(settings, sort_keys=True)


def per_seed(
    n: int,
    compute: Callable[[int], dict],
    settings: dict,
    out=None,
    prefix: str = "mock",
    describe: Callable[[int, dict], str] | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[dict]:
    """Every seed's arrays.

    Parameters
    ----------
    n : int
        Seeds 0 .. n - 1.
    compute : callable
        ``compute(seed)`` -> dict of arrays for that seed.
    settings : dict
        What the arrays depend on besides the seed (JSON-serialisable); stored with each
        seed and compared on reading.
    out : str or Path, optional
        Folder of the per-seed files; None keeps nothing on disk.
    prefix : str
        File names ``{prefix}_NNN.npz``.
    describe : callable, optional
        ``describe(seed, arrays)`` -> the line ``progress`` receives for a computed seed.
    progress : callable, optional
        Called with each computed seed's line (files read back are not announced).

    Returns
    -------
    list of dict
        [n] the arrays of each seed, in seed order.

    Raises
    ------
    ConfigError
        A seed's file holds other settings (names the field ``out``).
    """
    text = settings_text(settings)
    runs = []
    for seed in range(n):
        path = None if out is None else Path(out) / f"{prefix}_{seed:03d}.npz"
        if path is not None and path.exists():
            with np.load(path) as f:
                if str(f["settings"]) != text:
                    raise ConfigError(
                        f"{path}: made with other settings; use another 'out' folder",
                        fields=("out",),
                    )
                runs.append({key: f[key] for key in f.files if key != "settings"})
            continue
        res = compute(seed)
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            write_atomic(path, {**res, "settings": np.asarray(text)})
        runs.append(res)
        if progress is not None and describe is not None:
            progress(describe(seed, res))
    return runs
