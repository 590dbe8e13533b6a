"""docs/tests.md, the index of every test and the run that holds it (default or slow), is
made from the test files themselves, so a page can never call a slow check a default one:

    python tests/test_index.py > docs/tests.md

A test is slow when its module sets ``pytestmark = pytest.mark.slow`` or it carries
``@pytest.mark.slow``; "default and slow" where its parameters are split between the two
(``pytest.param(..., marks=pytest.mark.slow)``)."""

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _is_slow_mark(node) -> bool:
    """``pytest.mark.slow`` (bare, or as a call's function)."""
    node = node.func if isinstance(node, ast.Call) else node
    return isinstance(node, ast.Attribute) and node.attr == "slow"


def _summary(fn) -> str:
    doc = ast.get_docstring(fn) or ""
    first = " ".join(doc.split("\n\n")[0].split())
    return first.replace("|", "\\|")


def _runs(fn, module_slow: bool) -> str:
    if module_slow or any(_is_slow_mark(d) for d in fn.decorator_list):
        return "slow"
    for d in fn.decorator_list:
        if isinstance(d, ast.Call) and getattr(d.func, "attr", "") == "parametrize":
            kinds = _param_runs(d.args[1]) if len(d.args) > 1 else {"default"}
            if kinds == {"slow"}:
                return "slow"
            if "slow" in kinds:
                return "default and slow"
    return "default"


def _param_runs(values) -> set:
    """The runs a parametrize list's entries fall in: a ``pytest.param(..., marks=...slow)``
    is slow, a conditional mark either, anything else default; a comprehension's element
    stands for all of its entries."""
    if isinstance(values, (ast.ListComp, ast.GeneratorExp)):
        return _param_runs(ast.List(elts=[values.elt]))
    if not isinstance(values, (ast.List, ast.Tuple)):
        return {"default"}
    kinds = set()
    for e in values.elts:
        marks = [k.value for k in getattr(e, "keywords", []) if k.arg == "marks"]
        if not marks:
            kinds.add("default")
        elif isinstance(marks[0], ast.IfExp):
            kinds |= {"default", "slow"}
        else:
            kinds.add("slow" if _is_slow_mark(marks[0]) else "default")
    return kinds


def index() -> str:
    lines = [
        "# The tests: which run holds each",
        "",
        "Made from the test files by `python tests/test_index.py > docs/tests.md`;",
        "`tests/test_index.py` fails when this page is stale. *default*: `python -m pytest -q`",
        "(the README's test command); *slow*: `python -m pytest -q -m slow`. Both run in CI",
        "(`.ci/run`). The first paragraph of each test's docstring, where it has one.",
        "",
    ]
    counts = {"default": 0, "slow": 0, "default and slow": 0}
    body = []
    for path in sorted((ROOT / "tests").rglob("test_*.py")):
        tree = ast.parse(path.read_text())
        module_slow = any(
            isinstance(n, ast.Assign)
            and any(isinstance(t, ast.Name) and t.id == "pytestmark" for t in n.targets)
            and _is_slow_mark(n.value)
            for n in tree.body
        )
        tests = [
            n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name.startswith("test_")
        ]
        if not tests:
            continue
        body += ["", f"## `{path.relative_to(ROOT)}`", "", "| test | run | what it checks |"]
        body += ["|---|---|---|"]
        for fn in tests:
            run = _runs(fn, module_slow)
            counts[run] += 1
            body.append(f"| `{fn.name}` | {run} | {_summary(fn)} |")
    lines.append(
        f"{sum(counts.values())} test functions (before parametrisation): "
        f"{counts['default']} default, {counts['slow']} slow, "
        f"{counts['default and slow']} with parameters in both."
    )
    return "\n".join(lines + body) + "\n"


def test_the_test_index_page_is_current():
    page = (ROOT / "docs" / "tests.md").read_text()
    assert page == index(), "docs/tests.md is stale: python tests/test_index.py > docs/tests.md"


def test_a_slow_mark_is_seen():
    """The index's own reading: a decorator, a module mark and a split parametrisation."""
    src = (
        "import pytest\n"
        "@pytest.mark.slow\n"
        "def test_a(): pass\n"
        "@pytest.mark.parametrize('x', [1, pytest.param(2, marks=pytest.mark.slow)])\n"
        "def test_b(x): pass\n"
        "def test_c(): pass\n"
    )
    fns = [n for n in ast.parse(src).body if isinstance(n, ast.FunctionDef)]
    assert [_runs(f, False) for f in fns] == ["slow", "default and slow", "default"]
    assert _runs(fns[2], True) == "slow"


if __name__ == "__main__":
    sys.stdout.write(index())
