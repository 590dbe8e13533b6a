"""The package's layering (docs/layout.md): the command line sits on top of the library
and nothing below imports it; checked on every import statement, those inside functions
included."""

import ast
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
