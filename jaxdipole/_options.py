"""Options classes that check themselves from tables: each field declares its kind (a
choice, a switch, an integer, a number of :data:`~jaxdipole.ranges.RANGES`, a group of
fields), its flat key and its help; :func:`check_fields` is the one checker, so an options
class's ``__post_init__`` keeps only the rules that tie fields together, and the command
line builds its flags and their help from the same fields (jaxdipole/cli/common.py).

A group (:func:`group`) is a small options class of its own, for fields that only mean
something together (a footprint and its windows). Every output file records the options
flat, by key (:func:`flat`), so a group changes no output: its fields keep the keys the
flat options had ("footprint", "footprint_window", ...), and errors name those keys, which
the command line maps to its flags.
"""

from __future__ import annotations

import dataclasses
import math

from jaxdipole.errors import ConfigError
from jaxdipole.ranges import check_number, is_integer


def _field(default, kind: str, help: str, key: str | None, **extra):
    return dataclasses.field(
        default=default, metadata={"kind": kind, "help": help, "key": key, **extra}
    )


def choice(default: str, choices, help: str, key: str | None = None):
    """A field taking one of ``choices`` (``default`` first among them).

    Parameters
    ----------
    default : str
        The default, one of ``choices``.
    choices : sequence of str
        The allowed values.
    help : str
        What the field means (the command line's help).
    key : str or None
        The flat key, where it differs from the field's name.
    """
    choices = tuple(choices)
    assert default in choices, (default, choices)
    return _field(default, "choice", help, key, choices=choices)


def switch(help: str, key: str | None = None, default: bool = False):
    """A true/false field, false unless ``default``."""
    return _field(default, "switch", help, key)


def integer(default: int, low: int, high: int, help: str, metavar: str = "N", key=None):
    """An integer field within [``low``, ``high``]."""
    return _field(default, "integer", help, key, low=low, high=high, metavar=metavar)


def number(
    default,
    help: str,
    metavar: str,
    key: str | None = None,
    positive: bool = False,
    unit: str = "Mpc/h",
):
    """A float field: within RANGES[key] or, with ``positive``, any finite number > 0 (in
    ``unit``) or None; ``default`` dataclasses.MISSING for a field the caller must give."""
    return _field(default, "number", help, key, metavar=metavar, positive=positive, unit=unit)


def text(default, help: str, metavar: str, key: str | None = None):
    """A string field (or None) that the class's ``__post_init__`` checks itself."""
    return _field(default, "text", help, key, metavar=metavar)


def group(cls, default=None):
    """A field holding an options class ``cls`` (or None, the default): its fields are
    recorded flat under their own keys."""
    return dataclasses.field(default=default, metadata={"kind": "group", "cls": cls})


def _is_group(f: dataclasses.Field) -> bool:
    return f.metadata.get("kind") == "group"


def key_of(f: dataclasses.Field) -> str:
    """The flat key of field ``f``."""
    return f.metadata.get("key") or f.name


def _refuse(what: str, key: str, value, rule: str):
    raise ConfigError(f"{what} '{key}' = {value!r}: {rule}", fields=(key,))


def check_fields(obj, what: str) -> None:
    """Check (and normalise: ints to int, numbers to float) every declared field of
    ``obj``; a ConfigError names the field's key, its value and the rule. ``what`` names the
    options in the message ("forecast option")."""
    for f in dataclasses.fields(obj):
        kind, key, value = f.metadata.get("kind"), key_of(f), getattr(obj, f.name)
        if kind == "choice" and value not in f.metadata["choices"]:
            _refuse(what, key, value, f"must be one of {', '.join(f.metadata['choices'])}")
        elif kind == "switch" and not isinstance(value, bool):
            _refuse(what, key, value, "must be true or false")
        elif kind == "integer":
            lo, hi = f.metadata["low"], f.metadata["high"]
            if not is_integer(value) or not lo <= value <= hi:
                _refuse(what, key, value, f"must be an integer in [{lo}, {hi}]")
            object.__setattr__(obj, f.name, int(value))
        elif kind == "number" and f.metadata["positive"]:
            if value is None:
                continue
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, float))
                or not (math.isfinite(value) and value > 0)
            ):
                _refuse(what, key, value, f"must be a finite number > 0 ({f.metadata['unit']})")
            object.__setattr__(obj, f.name, float(value))
        elif kind == "number":
            object.__setattr__(obj, f.name, check_number(key, value, what, True))
        elif kind == "group" and not isinstance(value, f.metadata["cls"]):
            name = f.metadata["cls"].__name__
            if f.default is not None:
                _refuse(what, f.name, value, f"must be a {name}")
            if value is not None:
                _refuse(what, f.name, value, f"must be a {name} or None")


def option_fields(cls) -> list[tuple[str, dataclasses.Field]]:
    """(flat key, field) of every declared field of ``cls``, groups expanded in place."""
    out = []
    for f in dataclasses.fields(cls):
        if _is_group(f):
            out += option_fields(f.metadata["cls"])
        elif "kind" in f.metadata:
            out.append((key_of(f), f))
    return out


def group_flat(cls, value) -> dict:
    """The flat keys of a group ``cls`` holding ``value``; None gives its first key None
    and the others their defaults."""
    if value is not None:
        return flat(value)
    keys = option_fields(cls)
    return {k: (None if i == 0 else g.default) for i, (k, g) in enumerate(keys)}


def flat(obj) -> dict:
    """Every option of ``obj`` by flat key, in field order (:func:`group_flat` for a
    group)."""
    out = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if _is_group(f):
            out.update(group_flat(f.metadata["cls"], value))
        else:
            out[key_of(f)] = value
    return out


def group_from_flat(cls, merged: dict, values: dict, what: str, head_value: str = ""):
    """The group ``cls`` of flat keys ``merged`` (None where its first key is None or
    missing); a key of its others in ``values`` (the caller's own) that is not its default
    is refused without the first (it means nothing without it); ``head_value``: the one
    value the first may take, named in that error (compare's footprint 'own')."""
    keys = option_fields(cls)
    head = keys[0][0]
    if merged.get(head) is None:
        for k, g in keys[1:]:
            if k in values and values[k] != g.default:
                raise ConfigError(
                    f"{what} '{k}' = {values[k]!r} without a '{head}': it is one of the "
                    f"{head}'s settings; name "
                    + (f"'{head}' {head_value!r}" if head_value else f"one with '{head}'"),
                    fields=(k, head),
                )
        return None
    return from_flat(cls, {k: merged[k] for k, _ in keys if k in merged}, what)


def from_flat(cls, values: dict, what: str, base=None):
    """``cls`` built from flat keys (``values`` over ``base``'s, or over the defaults);
    each group through :func:`group_from_flat`. A group may also come whole, under its
    field's name (``nonlinear=Nonlinear(...)``, ``footprint=Footprint(...)``), with any
    of its flat keys in ``values`` applied over it."""
    known = [k for k, _ in option_fields(cls)]
    groups = {f.name: f.metadata["cls"] for f in dataclasses.fields(cls) if _is_group(f)}
    # a group's field name that is no flat key, or, under its head's key (footprint), a
    # value that is no head's value (a name or None): the group itself
    whole = {
        k: v
        for k, v in values.items()
        if k in groups and (k not in known or not isinstance(v, (str, type(None))))
    }
    values = {k: v for k, v in values.items() if k not in whole}
    bad = sorted(set(values) - set(known))
    if bad:
        names = ", ".join([*known, *(g for g in groups if g not in known)])
        raise ConfigError(f"{what}: unknown option {bad[0]!r} (options: {names})")
    merged = {**(flat(base) if base is not None else {}), **values}
    kwargs = {}
    for f in dataclasses.fields(cls):
        if _is_group(f):
            sub = f.metadata["cls"]
            if f.name in whole:
                own = {k: values[k] for k, _ in option_fields(sub) if k in values}
                given = whole[f.name]
                # the class refuses a value that is no such group, naming the field
                use = own and isinstance(given, sub)
                kwargs[f.name] = from_flat(sub, own, what, given) if use else given
            elif f.default is None:
                kwargs[f.name] = group_from_flat(sub, merged, values, what)
            else:
                given = {k: merged[k] for k, _ in option_fields(sub) if k in merged}
                kwargs[f.name] = from_flat(sub, given, what)
        elif key_of(f) in merged:
            kwargs[f.name] = merged[key_of(f)]
    return cls(**kwargs)
