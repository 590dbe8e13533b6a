"""One Markdown page per public name of jaxdipole (``jaxdipole.__all__``), rendered by
autodoc, and the index that lists them by kind; written into docs/api/ before each build
(that folder is generated, not kept in git), so a name added to the package gets its page
and a name removed loses it."""

from __future__ import annotations

import inspect
import shutil
from pathlib import Path

KINDS = (
    ("class", "Classes (containers and configurations)"),
    ("function", "Functions"),
    ("data", "Constants and choices"),
)


def kind_of(obj) -> str:
    if inspect.isclass(obj):
        return "class"
    if callable(obj):
        return "function"
    return "data"


def directive(name: str, kind: str) -> str:
    if kind == "class":
        return f"```{{eval-rst}}\n.. autoclass:: jaxdipole.{name}\n   :members:\n```\n"
    if kind == "function":
        return f"```{{eval-rst}}\n.. autofunction:: jaxdipole.{name}\n```\n"
    return f"```{{eval-rst}}\n.. autodata:: jaxdipole.{name}\n   :annotation:\n```\n"


def write_api_pages(folder: Path, package) -> list[str]:
    """Write folder/index.md and folder/NAME.md for every public name; returns the names."""
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    names = [n for n in package.__all__ if n != "__version__"]
    groups: dict[str, list[str]] = {k: [] for k, _ in KINDS}
    for name in names:
        kind = kind_of(getattr(package, name))
        groups[kind].append(name)
        module = getattr(getattr(package, name), "__module__", None) or "jaxdipole"
        where = f"Defined in `{module}`.\n\n" if kind != "data" else ""
        value = "" if kind != "data" else f"Value: `{getattr(package, name)!r}`\n\n"
        (folder / f"{name}.md").write_text(
            f"# jaxdipole.{name}\n\n{where}{value}{directive(name, kind)}", encoding="utf-8"
        )
    lines = [
        "# API reference",
        "",
        "Every public name of the package (`jaxdipole.__all__`), from its docstring. Units",
        "are in the names and docstrings (`d_mpc_h`, `area_deg2`; the conventions page fixes",
        "them). Submodules are importable too, but only these names are the stable API.",
        "",
    ]
    for kind, title in KINDS:
        lines += [f"## {title}", "", "```{toctree}", ":maxdepth: 1", ""]
        lines += groups[kind] + ["```", ""]
    (folder / "index.md").write_text("\n".join(lines), encoding="utf-8")
    return names
