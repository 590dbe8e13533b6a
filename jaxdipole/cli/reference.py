"""The CLI reference page (docs/cli.md), generated from the argparse parsers themselves so
that it cannot drift from what the commands accept; tests/test_cli_reference.py checks
that the page in the repository is the one this makes.

    python -m jaxdipole.cli.reference > docs/cli.md
"""

from __future__ import annotations

import os

# argparse wraps help to the terminal: a fixed width makes the page the same everywhere
WIDTH = 96


def cli_reference() -> str:
    """docs/cli.md: the top-level help, then each command's, as Markdown."""
    from jaxdipole.cli import COMMANDS, _parser

    saved = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = str(WIDTH + 2)
    try:
        parser = _parser()
        sub = next(a for a in parser._actions if a.dest == "command")
        parts = [
            "# Command-line reference",
            "",
            "Generated from the parsers by `python -m jaxdipole.cli.reference > docs/cli.md`;",
            "`jaxdipole COMMAND --help` prints the same.",
            "",
            "```text",
            parser.format_help().rstrip(),
            "```",
        ]
        for name in COMMANDS:
            parts += ["", f"## `jaxdipole {name}`", "", "```text"]
            parts += [sub.choices[name].format_help().rstrip(), "```"]
    finally:
        if saved is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = saved
    return "\n".join(parts) + "\n"


if __name__ == "__main__":
    print(cli_reference(), end="")
