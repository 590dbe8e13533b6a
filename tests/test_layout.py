"""The package's layering (docs/layout.md): the command line sits on top of the library
and nothing below imports it; checked on every import statement, those inside functions
included."""

import ast
import re
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "jaxdipole"


def imports(path: Path, here: str | None = None) -> set[str]:
    """Every module ``path`` (the module ``here``) imports: absolute names, relative imports
    resolved."""
    tree = ast.parse(path.read_text(), filename=str(path))
    if here is None:
        here = ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = here.rsplit(".", node.level)[0]
                base = f"{parent}.{base}" if base else parent
            out.add(base)
            out |= {f"{base}.{a.name}" for a in node.names}
    return out


def library_modules():
    return [p for p in PACKAGE.rglob("*.py") if "cli" not in p.relative_to(PACKAGE).parts]


def test_no_library_module_imports_the_cli():
    offenders = {
        str(p.relative_to(PACKAGE)): sorted(m for m in imports(p) if m.startswith("jaxdipole.cli"))
        for p in library_modules()
    }
    offenders = {k: v for k, v in offenders.items() if v}
    assert not offenders, offenders


def test_every_command_is_in_the_cli_package():
    """No stage folder keeps a command module of its own."""
    stray = [str(p.relative_to(PACKAGE)) for p in library_modules() if "command" in p.stem]
    assert not stray, stray


def test_the_check_sees_an_import_of_the_cli(tmp_path):
    """An import inside a function, and a relative one, are seen."""
    probe = tmp_path / "probe.py"
    probe.write_text("def f():\n    from jaxdipole.cli.common import load_survey\n")
    assert "jaxdipole.cli.common" in imports(probe, "jaxdipole.dipole.probe")
    probe.write_text("from ..cli import common\n")
    assert "jaxdipole.cli.common" in imports(probe, "jaxdipole.dipole.probe")


FLAG = re.compile(r"(?<![\w-])--[a-z]")


def flag_strings(path: Path) -> list[tuple[int, str]]:
    """The string literals of ``path`` that spell a command-line flag, docstrings and other
    bare string statements aside."""
    tree = ast.parse(path.read_text(), filename=str(path))
    bare = {
        id(n.value)
        for n in ast.walk(tree)
        if isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant)
    }
    return [
        (n.lineno, n.value)
        for n in ast.walk(tree)
        if isinstance(n, ast.Constant)
        and isinstance(n.value, str)
        and id(n) not in bare
        and FLAG.search(n.value)
    ]


def test_no_library_module_spells_a_flag():
    """The library names fields (errors.JaxdipoleError's ``fields``) and the CLI shows
    their flags (cli/flags.py); the scripts of jaxdipole/data, command lines of their own,
    are not library."""
    found = {
        f"{p.relative_to(PACKAGE)}:{line}": text[:80]
        for p in library_modules()
        if p.relative_to(PACKAGE).parts[0] != "data"
        for line, text in flag_strings(p)
    }
    assert not found, found


# runs the command line does not offer: their errors name their own parameters
LIBRARY_ONLY = (
    "validation/lightcone_signal.py",
    "validation/lightcone_covariance.py",
    "validation/lightcone_cosmic_variance.py",
)


def named_fields(path: Path) -> set[str]:
    """The ``fields=(...)`` literals of ``path``'s errors."""
    named = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.keyword) and node.arg == "fields":
            if isinstance(node.value, ast.Tuple):
                named |= {e.value for e in node.value.elts if isinstance(e, ast.Constant)}
    return named


def test_every_field_an_error_names_has_a_flag():
    """Each field the library's errors name (``fields=(...)`` literals) is an option of some
    command, under its own name or cli/flags.FIELD_DESTS's: a misspelt field would lose its
    flag silently. In the runs of LIBRARY_ONLY, which no command offers, each is one of the
    module's parameters or dataclass fields instead."""
    from jaxdipole.cli import _parser
    from jaxdipole.cli.flags import FIELD_DESTS, flags_of

    dests = set()
    for sub in _parser().commands.values():
        dests |= set(flags_of(sub))
    named = set()
    for p in library_modules():
        if str(p.relative_to(PACKAGE)) not in LIBRARY_ONLY:
            named |= named_fields(p)
    assert named, "no error names a field"
    orphans = sorted(f for f in named if FIELD_DESTS.get(f, f) not in dests)
    assert not orphans, orphans
    for rel in LIBRARY_ONLY:
        tree = ast.parse((PACKAGE / rel).read_text())
        own = {a.arg for n in ast.walk(tree) if isinstance(n, ast.arguments) for a in n.args}
        own |= {n.target.id for n in ast.walk(tree) if isinstance(n, ast.AnnAssign)}
        stray = sorted(named_fields(PACKAGE / rel) - own)
        assert not stray, (rel, stray)


def layer_contracts() -> list[tuple[str, list[list[str]]]]:
    """Each layers contract of pyproject.toml: (its container, its layers top first, each a
    list of full module names)."""
    import tomllib

    config = tomllib.loads((PACKAGE.parent / "pyproject.toml").read_text())
    out = []
    for c in config["tool"]["importlinter"]["contracts"]:
        if c["type"] != "layers":
            continue
        container = c.get("containers", [""])[0]
        prefix = f"{container}." if container else ""
        out.append(
            (
                container or "jaxdipole",
                [[prefix + m.strip() for m in layer.split("|")] for layer in c["layers"]],
            )
        )
    return out


def test_every_room_has_a_layer():
    """Each subpackage and module of jaxdipole (and of each contract's container) stands
    in one layer, so a new one cannot sit outside the contract."""
    contracts = layer_contracts()
    assert [c for c, _ in contracts] == ["jaxdipole", "jaxdipole.sizes"]
    for container, layers in contracts:
        folder = PACKAGE.parent.joinpath(*container.split("."))
        rooms = {
            f"{container}.{p.stem if p.is_file() else p.name}"
            for p in folder.iterdir()
            if (p.suffix == ".py" and p.stem != "__init__") or (p / "__init__.py").is_file()
        }
        placed = [m for layer in layers for m in layer]
        assert len(placed) == len(set(placed)), "a module in two layers"
        assert rooms == set(placed), (sorted(rooms - set(placed)), sorted(set(placed) - rooms))


def test_the_layers_hold_for_every_import_statement():
    """The same rule as import-linter's, by this file's own reading of every import
    (those inside functions included): a module imports only its own room and the rooms
    of lower layers."""
    upward = []
    for container, layers in layer_contracts():
        depth = container.count(".") + 2
        rank = {m: i for i, layer in enumerate(layers) for m in layer}

        def room(name, depth=depth):
            parts = name.split(".")
            return ".".join(parts[:depth]) if len(parts) >= depth else None

        for p in PACKAGE.rglob("*.py"):
            here = ".".join(p.relative_to(PACKAGE.parent).with_suffix("").parts)
            mine = room(here)
            if mine not in rank:
                continue
            for name in imports(p, here):
                other = room(name)
                if other in rank and other != mine and rank[other] <= rank[mine]:
                    upward.append(f"{here} -> {name}")
    assert not upward, sorted(set(upward))


def test_the_import_contracts_hold():
    """import-linter's contracts of pyproject.toml ([tool.importlinter]): the layers, top
    (the command line) to bottom (units and errors)."""
    from importlinter.cli import lint_imports

    root = PACKAGE.parent
    assert lint_imports(config_filename=str(root / "pyproject.toml")) == 0


def test_every_subpackage_has_a_public_face():
    """Each subpackage's __init__ names its public face (``__all__``, from its ``_MODULES``
    table, imported lazily): every name resolves, is defined where the table says (for
    functions and classes), and none hides a submodule of the same name."""
    import importlib

    faces = [p.parent for p in PACKAGE.glob("*/__init__.py") if p.parent.name not in ("data",)]
    assert len(faces) >= 9
    for folder in faces:
        name = f"jaxdipole.{folder.name}"
        pkg = importlib.import_module(name)
        table = getattr(pkg, "_MODULES", None)
        if folder.name == "cli":
            assert table is None  # the command line's face is main()
            continue
        assert table, name
        submodules = {p.stem for p in folder.glob("*.py")} | {
            p.parent.name for p in folder.glob("*/__init__.py")
        }
        assert set(pkg.__all__) == {n for names in table.values() for n in names}, name
        for module, names in table.items():
            for attr in names:
                assert attr not in submodules, f"{name}.{attr} hides a submodule"
                value = getattr(pkg, attr)
                owner = getattr(value, "__module__", None)
                if callable(value) and owner and owner.startswith("jaxdipole"):
                    assert owner == f"{name}{module}", (attr, owner, module)


def test_examples_drive_the_public_faces():
    """The example scripts import names from ``jaxdipole`` and the rooms' faces
    (``jaxdipole.ROOM``) only, never a private module or name; a module of a room (``from
    jaxdipole.sizes.measurers import blending``) and the data scripts' tables
    (jaxdipole/data) are public too."""
    import importlib.util

    deep = []
    for path in sorted((PACKAGE.parent / "examples").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.ImportFrom) or not (node.module or "").startswith(
                "jaxdipole"
            ):
                continue
            parts = node.module.split(".")
            for alias in node.names:
                private = alias.name.startswith("_") or any(p.startswith("_") for p in parts)
                is_module = (
                    len(parts) > 1
                    and importlib.util.find_spec(node.module).submodule_search_locations is not None
                    and importlib.util.find_spec(f"{node.module}.{alias.name}") is not None
                )
                if private or (len(parts) > 2 and parts[1] != "data" and not is_module):
                    deep.append(f"{path.name}: from {node.module} import {alias.name}")
    assert not deep, deep
