"""Reading a sigma_kappa.json from ``jaxdipole sizes``, or a kappa.json from ``jaxdipole
kappa``, back into a survey (``--sigma-kappa FILE [--estimator NAME]`` of forecast, fisher
and optimise): every way a file can be malformed is a ConfigError naming the option and the
file."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from jaxdipole.errors import ConfigError

# A bin's response carries kappa information when it is measured away from zero at this
# many standard errors: the rule of the files' writers (sizes/estimators/summary.py, sizes/kappa_run.py)
# and of this reader's check of their 'informative' flags.
INFORMATIVE_SIGMA = 3.0


def is_informative(response, response_error):
    """|response| > INFORMATIVE_SIGMA x its error (False where either is undefined)."""
    with np.errstate(invalid="ignore"):
        return np.abs(response) > INFORMATIVE_SIGMA * np.asarray(response_error)


# the per-bin numbers of both files' rows: JSON numbers or null, never strings
_NUMBERS = ("response", "response_error", "sigma_kappa_total", "sigma_kappa_effective")


def _is_number(v) -> bool:
    """A JSON number (not a bool, which Python counts as an int, nor a string)."""
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _check_estimators(data: dict, where: str) -> None:
    """A sigma_kappa.json's estimator tables agree with its own z_edges and with each other:
    every estimator one row per bin, each row of a table made the same way
    ('response_from'), and no estimator both given and listed as not measured."""
    n = len(data["z_edges"]) - 1
    for name, rows in data["estimators"].items():
        here = f"{where}: estimator {name!r}"
        if not (isinstance(rows, list) and all(isinstance(r, dict) for r in rows)):
            raise ConfigError(f"{here}: {rows!r} is not a list of bins")
        if len(rows) != n:
            raise ConfigError(f"{here}: {len(rows)} bins for the file's {n} redshift bins")
        made = {str(r.get("response_from")) for r in rows}
        if len(made) > 1:
            raise ConfigError(f"{here}: its bins' 'response_from' differ ({sorted(made)})")
        _check_rows(rows, here)
    not_measured = data.get("not_measured") or {}
    if not isinstance(not_measured, dict):
        raise ConfigError(f"{where}: 'not_measured' = {not_measured!r} is not a table")
    both = sorted(set(not_measured) & set(data["estimators"]))
    if both:
        raise ConfigError(
            f"{where}: estimator {both[0]!r} is listed as not measured "
            f"({not_measured[both[0]]}) and given values"
        )


def _check_rows(rows, where: str) -> None:
    """Each bin's response, its error, 'informative' and sigma_kappa_effective agree as the
    writers make them. A bin flagged informative with a measured response needs a finite
    nonzero response (negative is allowed: some estimators' responses change sign) with a
    finite error >= 0, the flag by :func:`is_informative`, and effective = total /
    |response| where both are given (1e-6: the files hold 17 digits). A bin flagged
    uninformative carries no kappa information whatever its numbers; the flag must then
    agree with them where both are finite."""
    for i, r in enumerate(rows):
        here = f"{where}: bin {i}"
        flag = r.get("informative")
        if not isinstance(flag, bool):
            raise ConfigError(f"{here}: 'informative' = {flag!r} must be true or false")
        for key in _NUMBERS:
            v = r.get(key)
            if v is not None and not _is_number(v):
                raise ConfigError(f"{here}: {key!r} = {v!r} must be a number or null")
        e, de = r.get("response"), r.get("response_error")
        if de is not None and not (math.isfinite(de) and de >= 0):
            raise ConfigError(f"{here}: response error {de!r} must be finite and >= 0")
        if e is not None and not math.isfinite(e):
            raise ConfigError(f"{here}: response {e!r} must be finite")
        if e is None:
            continue  # not measured: eta = 1 assumed
        if de is not None and flag != bool(is_informative(e, de)):
            if de > 0:
                ratio = f"|response| / error = {abs(e) / de:.3g}"
            else:  # 0 / 0 has no ratio to print
                ratio = f"response {e!r} +- 0 (|response| / error is {'undefined' if e == 0 else 'infinite'})"
            raise ConfigError(
                f"{here}: 'informative' = {str(flag).lower()} but {ratio} (informative means "
                f"|response| / error > {INFORMATIVE_SIGMA:g})"
            )
        if not flag:
            continue  # no kappa information, whatever the numbers
        if de is None:
            raise ConfigError(f"{here}: 'informative' = true with response {e!r} but no error")
        total, eff = r.get("sigma_kappa_total"), r.get("sigma_kappa_effective")
        if isinstance(total, (int, float)) and isinstance(eff, (int, float)):
            if not math.isclose(eff, total / abs(e), rel_tol=1e-6):
                raise ConfigError(
                    f"{here}: sigma_kappa_effective {eff!r} is not sigma_kappa_total / "
                    f"|response| = {total / abs(e)!r}"
                )


def _fraction(rows, dead) -> np.ndarray | None:
    """response_error / abs(response) per bin, 0 in the bins ``dead`` (no kappa information:
    no calibration to carry) and where the file gives no error; None if it gives none."""
    if all(r.get("response_error") is None for r in rows):
        return None
    return np.array(
        [
            0.0
            if i in dead or not r.get("response") or r.get("response_error") is None
            else abs(float(r["response_error"]) / float(r["response"]))
            for i, r in enumerate(rows)
        ]
    )


def _effective(rows):
    """(sigma_kappa_effective per bin, NaN where undefined; the bins without kappa
    information; the response's fractional errors) of an estimator's rows."""
    dead = [i for i, r in enumerate(rows) if not r["informative"]]
    sig = np.array(
        [
            float("nan")
            if r["sigma_kappa_effective"] is None
            else float(r["sigma_kappa_effective"])
            for r in rows
        ]
    )
    return sig, dead, _fraction(rows, dead)


def read_sigma_kappa(
    path, z_edges, estimator: str | None = None
) -> tuple[np.ndarray, str, list[int], np.ndarray | None]:
    """sigma_kappa per bin from a sigma_kappa.json (``jaxdipole sizes``) or a kappa.json
    (``jaxdipole kappa``), checked against ``z_edges``: the effective value (total /
    abs(response)) of ``estimator`` (default: the file's default estimator; a kappa.json
    holds one), or sigma_kappa,total with eta = 1 for a file made before responses were
    measured. Returns (sigma, what was read, bins that carry no kappa information, the
    response's fractional error per bin or None)."""
    try:
        return _read_sigma_kappa(path, z_edges, estimator)
    except ConfigError as exc:
        if exc.fields:
            raise
        # every other refusal is of the file: the error names the option that gave it
        raise ConfigError(str(exc), fields=("sigma_kappa",)) from None


def _read_sigma_kappa(path, z_edges, estimator):
    """:func:`read_sigma_kappa` without naming the option in its errors."""
    where = f"'sigma_kappa' = {str(path)!r}"
    frac = None
    try:
        data = json.loads(Path(path).read_text())
        file_edges = [float(x) for x in data["z_edges"]]
        estimators = data.get("estimators")
        if "kappa_csv" in data:  # a kappa.json from jaxdipole kappa
            name = data["estimator"]
            if estimator is not None and estimator != name:
                raise ConfigError(
                    f"'estimator' = {estimator!r}: {path} is jaxdipole kappa's for "
                    f"estimator {name!r} only",
                    fields=("estimator", "sigma_kappa"),
                )
            rows = data["bins"]
            _check_rows(rows, where)
            sig, dead, frac = _effective(rows)
            what = (
                f"estimator {name!r}, sigma_kappa_effective (jaxdipole kappa on "
                f"{data['catalogue']['path']}, response from the data)"
            )
        elif estimators is None:
            if estimator is not None:
                raise ConfigError(
                    f"{where} has no per-estimator values (made before they existed); drop "
                    f"'estimator' {estimator!r}",
                    fields=("sigma_kappa", "estimator"),
                )
            for i, b in enumerate(data["bins"]):
                v = b["sigma_kappa_total"]
                if not _is_number(v):
                    raise ConfigError(
                        f"{where}: bin {i}: 'sigma_kappa_total' = {v!r} must be a number"
                    )
            sig = np.array([float(b["sigma_kappa_total"]) for b in data["bins"]])
            what, dead = "sigma_kappa_total (eta = 1 assumed)", []
        else:
            if not (isinstance(estimators, dict) and estimators):
                raise ValueError(f"'estimators' = {estimators!r} is not a table of estimators")
            name = data.get("default_estimator") if estimator is None else estimator
            if name not in estimators:
                if estimator is None:
                    raise ValueError(f"its default_estimator {name!r} is not among its estimators")
                not_measured = data.get("not_measured")
                if isinstance(not_measured, dict) and name in not_measured:
                    raise ConfigError(
                        f"'estimator' = {name!r}: {path} did not measure it "
                        f"({not_measured[name]}); it has {', '.join(map(str, estimators))}",
                        fields=("estimator", "sigma_kappa"),
                    )
                raise ConfigError(
                    f"'estimator' = {name!r}: {path} has {', '.join(map(str, estimators))}",
                    fields=("estimator", "sigma_kappa"),
                )
            _check_estimators(data, where)
            rows = estimators[name]
            sig, dead, frac = _effective(rows)
            what = f"estimator {name!r}, sigma_kappa_effective ({rows[0]['response_from']})"
    except FileNotFoundError:
        raise ConfigError(f"{where}: no such file") from None
    except (ValueError, KeyError, TypeError, AttributeError, IndexError, OverflowError) as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(
            f"{where}: not a sigma_kappa.json from jaxdipole sizes ({type(exc).__name__}: {exc})"
        ) from None
    if len(file_edges) != len(z_edges) or not np.allclose(file_edges, z_edges):
        raise ConfigError(f"{where} has z_edges {file_edges}, the survey {list(z_edges)}")
    if len(sig) != len(z_edges) - 1:
        raise ConfigError(
            f"{where}: {len(sig)} bins of sigma_kappa for its {len(z_edges) - 1} redshift bins"
        )
    live = np.array([i not in dead for i in range(len(sig))])
    if not np.all(np.isfinite(sig[live]) & (sig[live] > 0)):
        raise ConfigError(f"{where}: sigma_kappa {sig.tolist()} must be finite and > 0")
    if frac is not None and not np.all(np.isfinite(frac) & (frac < 0.9)):
        raise ConfigError(
            f"{where}: response errors {frac.tolist()} (fractional) must be finite and < 0.9"
        )
    return sig, what, dead, frac


def read_redshift_response(path) -> tuple[float, ...] | None:
    """epsilon_z = eta_z / eta per bin from a kappa.json of ``jaxdipole kappa``
    (sizes/estimators/velocity.py), 0 in a bin that carries no kappa information; None for
    a file without it (a sigma_kappa.json, or a kappa.json made before it was measured).
    Read after :func:`read_sigma_kappa` has checked the file and its bins."""
    data = json.loads(Path(path).read_text())
    if "kappa_csv" not in data or "redshift_response_method" not in data:
        return None
    out = []
    for i, row in enumerate(data["bins"]):
        v = row.get("redshift_response")
        if v is not None and not _is_number(v):
            raise ConfigError(
                f"'sigma_kappa' = {str(path)!r}: bin {i}: 'redshift_response' = {v!r} must be "
                "a number or null",
                fields=("sigma_kappa",),
            )
        out.append(0.0 if v is None else float(v))
    return tuple(out)


def validated_floor(estimator: str, z_edges) -> tuple[float, ...] | None:
    """The response floor the planted-kappa checks verify for ``estimator`` in the bins
    ``z_edges`` (data/response_prior.json, made by data/make_response_prior.py), or None
    where none was verified: another estimator, or bins other than the checks' own."""
    from importlib import resources

    if estimator != "learned":
        return None
    table = json.loads(
        resources.files("jaxdipole").joinpath("data/response_prior.json").read_text()
    )
    edges = table["z_edges"]
    if len(edges) != len(z_edges) or not np.allclose(edges, z_edges):
        return None
    return tuple(float(x) for x in table["response_floor_frac"])
