"""The CLI's names for the library's fields: an error the library raises names the fields
it is about (``ConfigError(message, fields=("sigma_kappa",))``, the message quoting each,
``'sigma_kappa'``); the command line shows each one's flag beside it (``'sigma_kappa'
(--sigma-kappa)``), taken from the command's own parser, so the library never spells a
flag."""

from __future__ import annotations

import argparse

from jaxdipole.cli.common import FORECAST_FLAGS, flag_dest

# library field -> the parser's dest, where the two names differ: the forecast options'
# from their own table, the others here
FIELD_DESTS = {
    **{field: flag_dest(flag) for field, flag, _ in FORECAST_FLAGS if flag_dest(flag) != field},
    "b_prior_frac": "b_prior",
    "d_min_mpc_h": "d_min",
    "d_min_dipole_mpc_h": "d_min",
    "d_min_clustering_mpc_h": "d_min_clustering",
    "area_max_deg2": "area_max",
    "learning_rate": "lr",
    "n_realisations": "realisations",
    "d_max_mpc_h": "d_max",
    "cell_mpc_h": "cell",
    "exact_below_mpc_h": "exact_below",
    "width_mpc_h": "width",
    "d_mpc_h": "separations",
}


def flags_of(parser: argparse.ArgumentParser) -> dict[str, str]:
    """dest -> the option's long flag, for every option of ``parser``."""
    out = {}
    for action in parser._actions:
        longs = [s for s in action.option_strings if s.startswith("--")]
        if longs and action.dest not in out:
            out[action.dest] = longs[0]
    return out


def with_flags(message: str, fields, parser: argparse.ArgumentParser) -> str:
    """``message`` with the first quoted mention of each of ``fields`` that the command has
    a flag for followed by that flag: "'sigma_kappa' not with 'pairing'" -> "'sigma_kappa'
    (--sigma-kappa) not with 'pairing' (--pairing)"."""
    flags = flags_of(parser)
    for field in fields:
        flag = flags.get(FIELD_DESTS.get(field, field))
        quoted = f"'{field}'"
        if flag is not None and quoted in message:
            message = message.replace(quoted, f"{quoted} ({flag})", 1)
    return message
