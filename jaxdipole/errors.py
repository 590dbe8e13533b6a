"""The project's error types. The CLI turns these into one-line messages (exit 2); any
other exception is a bug and keeps its traceback.

Each subclasses the builtin it refines, so ``except ValueError`` in user code still works.
"""

from __future__ import annotations


class JaxdipoleError(Exception):
    """Base of every error a user can cause (bad input, a damaged run folder, a missing extra).

    Parameters
    ----------
    message : str
        The one-line error, naming each field it is about in quotes (``'sigma_kappa'``).
    fields : tuple of str
        Those fields' names: the command line shows each one's flag beside it
        (jaxdipole/cli/flags.py), so the library never spells a flag.
    """

    def __init__(self, message: str = "", fields: tuple[str, ...] = ()):
        super().__init__(message)
        self.fields = tuple(fields)


class ConfigError(JaxdipoleError, ValueError):
    """An input that cannot be used: a survey, cosmology, option or file. The message names
    the field and its value (the base's ``fields`` the ones it is about)."""


class FisherError(JaxdipoleError, ValueError):
    """A Fisher matrix that cannot be inverted, or a parameter set that cannot be built."""


class RunStateError(JaxdipoleError, RuntimeError):
    """An output folder whose contents do not fit the run: another configuration, a file
    missing, repeated or unreadable. The message names the folder or file."""


class MissingDependencyError(JaxdipoleError, ImportError):
    """An optional dependency that is not installed; the message gives the pip command."""


def check_type(argument: str, value, expected: type, hint: str = "") -> None:
    """Raise a ConfigError naming ``argument`` when ``value`` is not an ``expected``: the
    public entry points call it first, so a wrong type is one line, not a deep traceback."""
    if not isinstance(value, expected):
        raise ConfigError(
            f"argument {argument!r} = {value!r:.80}: must be a {expected.__name__}"
            + (f" ({hint})" if hint else "")
        )
