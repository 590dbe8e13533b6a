"""Command line: ``jaxdipole forecast``, ``compare``, ``fisher``, ``optimise``, ``validate``,
``sizes``, ``kappa``, ``measure``, ``fit``, ``nulls`` and ``convert``.

Parser assembly and dispatch only; each command is a module of this package
(``forecast``, ``fisher``, ``optimise``, ``validate``, ``compare``, ``measure``, ``fit``,
``nulls``, ``sizes``, ``kappa``, ``convert``), the arguments they share in ``common``. The library never imports this package.
Errors a user can cause (:mod:`jaxdipole.errors`, and files that cannot be read or
written) become one line on stderr and exit status 2; anything else is a bug and keeps
its traceback.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import warnings

from jaxdipole import _jaxconfig
from jaxdipole._version import __version__
from jaxdipole.cli import compare as compare_command
from jaxdipole.cli import convert as convert_command
from jaxdipole.cli import fisher as fisher_command
from jaxdipole.cli import fit as fit_command
from jaxdipole.cli import forecast as forecast_command
from jaxdipole.cli import kappa as kappa_command
from jaxdipole.cli import measure as measure_command
from jaxdipole.cli import nulls as nulls_command
from jaxdipole.cli import optimise as optimise_command
from jaxdipole.cli import sizes as sizes_command
from jaxdipole.cli import validate as validate_command
from jaxdipole.cli.flags import with_flags
from jaxdipole.errors import ConfigError, JaxdipoleError

COMMANDS = {
    "forecast": forecast_command,
    "compare": compare_command,
    "fisher": fisher_command,
    "optimise": optimise_command,
    "sizes": sizes_command,
    "validate": validate_command,
    "kappa": kappa_command,
    "measure": measure_command,
    "fit": fit_command,
    "nulls": nulls_command,
    "convert": convert_command,
}


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error (the option and the value, no usage block)."""

    def error(self, message):
        self.exit(2, f"jaxdipole: error: {self.prog}: {message} (see {self.prog} --help)\n")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="jaxdipole", description="Doppler magnification dipole forecasts")
    p.add_argument("--version", action="version", version=f"jaxdipole {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    for name, module in COMMANDS.items():
        module.add_parser(sub)
        sub.choices[name].add_argument(
            "--no-cache",
            action="store_true",
            help="do not read or write the compilation cache (JAXDIPOLE_NO_CACHE=1 does the "
            "same; JAXDIPOLE_CACHE_DIR moves it)",
        )
    p.commands = sub.choices
    return p


def _refuse_empty_values(parser, args) -> None:
    """An option given an explicit empty value (``--config ""``) is refused, naming it:
    argparse takes it, and a later ``if args.config`` would read it as not given."""
    for action in parser.commands[args.command]._actions:
        value = getattr(args, action.dest, None)
        values = value if isinstance(value, (list, tuple)) else [value]
        if action.default != "" and any(isinstance(v, str) and not v.strip() for v in values):
            name = action.option_strings[-1] if action.option_strings else action.dest
            raise ConfigError(
                f"option '{name}' = {value!r}: an empty value; give one, or leave the option out"
            )


class _CacheWarnings(warnings.catch_warnings):
    """JAX warns, and recompiles, when a compilation-cache entry cannot be read; it does
    not replace the entry, so every later run would warn again. Those warnings become one
    note and the entries are deleted (written afresh next run); other warnings pass."""

    def __init__(self):
        super().__init__(record=True)

    def __enter__(self):
        self._records = super().__enter__()
        warnings.simplefilter("default")
        return self._records

    def __exit__(self, *exc):
        super().__exit__(*exc)
        texts = [str(w.message) for w in self._records]
        bad = [t for t in texts if _jaxconfig.UNREADABLE in t]
        unwritten = [t for t in texts if _jaxconfig.UNWRITABLE in t]
        for w, text in zip(self._records, texts):
            if _jaxconfig.UNREADABLE not in text and _jaxconfig.UNWRITABLE not in text:
                warnings.showwarning(w.message, w.category, w.filename, w.lineno)
        removed = _jaxconfig.discard_unreadable(bad)
        if bad:
            print(
                f"jaxdipole: note: {len(bad)} compilation-cache entries could not be read and "
                f"were recompiled; {removed} deleted (written afresh on the next run)",
                file=sys.stderr,
            )
        if unwritten:
            # one line for what JAX repeats per entry, with its first reason
            reason = unwritten[0].split(": ", 1)[-1]
            print(
                f"jaxdipole: note: {len(unwritten)} compilation-cache entries could not be "
                f"written ({reason}; another process using the same cache folder?); the "
                "results are unaffected, the next run compiles them again",
                file=sys.stderr,
            )


class Terminated(Exception):
    """SIGTERM, raised in the main thread so that every ``finally`` runs (workers stopped)."""


def _on_sigterm(signum, frame):
    raise Terminated()


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.no_cache:
        _jaxconfig.disable_cache()
    # figures go to files; set here, never on import of the package, and without
    # importing matplotlib (0.1 s) in a run that draws nothing
    if "matplotlib" in sys.modules:
        sys.modules["matplotlib"].use("Agg")
    else:
        os.environ["MPLBACKEND"] = "Agg"
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        _refuse_empty_values(parser, args)
        with _CacheWarnings():
            return COMMANDS[args.command].run(args)
    except Terminated:
        print("jaxdipole: terminated; run the same command again to resume", file=sys.stderr)
        return 143
    except (JaxdipoleError, OSError) as exc:
        message = str(exc)
        if getattr(exc, "fields", ()):
            message = with_flags(message, exc.fields, parser.commands[args.command])
        print(f"jaxdipole: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        # finished chunks are on disk; validate and sizes pick up from them
        print("jaxdipole: interrupted; run the same command again to resume", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
