"""A package's public face, imported lazily (PEP 562): each name comes from its module on
first use, so importing a package costs nothing until one of its names is needed (the
size stage's GalSim, the plots' matplotlib, JAX itself)."""

from __future__ import annotations

import importlib
import sys


def lazy_face(package: str, modules: dict[str, tuple[str, ...]]):
    """(``__all__``, ``__getattr__``, ``__dir__``) for ``package`` whose public names are
    ``modules``: {module path (absolute, or relative to ``package`` when it starts with a
    dot): names it defines}. A name not in the table raises AttributeError, so Python's
    import of a submodule of the same package (``from package import module``) still
    works."""
    exports = {}
    for module, names in modules.items():
        path = f"{package}{module}" if module.startswith(".") else module
        for name in names:
            if name in exports:
                raise ValueError(f"{package}: {name!r} exported twice")
            exports[name] = path

    def __getattr__(name: str):
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        sys.modules[package].__dict__[name] = value  # later lookups skip this
        return value

    def __dir__() -> list[str]:
        return sorted(set(sys.modules[package].__dict__) | set(exports))

    return sorted(exports), __getattr__, __dir__
