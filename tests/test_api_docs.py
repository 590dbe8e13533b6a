"""The public API's docstrings (the API pages, docs/conf.py with napoleon): every function
and class of ``jaxdipole.__all__`` documents each of its parameters (a class: each field it
is constructed from) in a numpydoc Parameters section, and a function that returns a value
has a Returns section."""

import dataclasses
import inspect
import re

import pytest

import jaxdipole as jd

SECTION = re.compile(r"^(\w[\w ]*)\n-{3,}$", re.MULTILINE)


def sections(doc: str) -> dict[str, str]:
    """A numpydoc docstring's sections, title -> text."""
    heads = list(SECTION.finditer(doc))
    return {
        h.group(1): doc[h.end() : heads[i + 1].start() if i + 1 < len(heads) else len(doc)]
        for i, h in enumerate(heads)
    }


def documented(text: str) -> set[str]:
    """The names a Parameters section lists (``name : type`` or ``a, b : type`` lines)."""
    names = set()
    for line in text.splitlines():
        m = re.match(r"^(\*{0,2}\w+(?:, \*{0,2}\w+)*)(?: : .*)?$", line)
        if m:
            names |= {n.lstrip("*") for n in m.group(1).split(", ")}
    return names


def api(kind):
    out = []
    for name in jd.__all__:
        obj = getattr(jd, name)
        # a jit-compiled function (dipole/_stored.py's StoredJit) is a callable, not a function
        if kind == "function" and callable(obj) and not inspect.isclass(obj):
            out.append(name)
        if kind == "class" and inspect.isclass(obj) and not issubclass(obj, Exception):
            out.append(name)
    return out


def parameters(obj) -> list[str]:
    if inspect.isclass(obj) and dataclasses.is_dataclass(obj):
        return [f.name for f in dataclasses.fields(obj) if f.init]
    sig = inspect.signature(obj)
    return [p for p in sig.parameters if p != "self"]


@pytest.mark.parametrize("name", api("function") + api("class"))
def test_each_public_name_documents_its_parameters(name):
    obj = getattr(jd, name)
    doc = inspect.getdoc(obj) or ""
    found = sections(doc)
    want = parameters(obj)
    if want:
        assert "Parameters" in found, f"{name}: no Parameters section"
        missing = [p for p in want if p not in documented(found["Parameters"])]
        assert not missing, f"{name}: parameters not documented: {missing}"
        extra = documented(found["Parameters"]) - set(want)
        assert not extra, f"{name}: documents parameters it does not take: {sorted(extra)}"
    if not inspect.isclass(obj):
        ret = inspect.signature(obj).return_annotation
        if ret not in (None, "None"):
            assert "Returns" in found or "Yields" in found, f"{name}: no Returns section"


def members():
    """(Class.name, function, is_property) for each public method and property of the
    public classes."""
    out = []
    for name in api("class"):
        for key, value in vars(getattr(jd, name)).items():
            if key.startswith("_"):
                continue
            fn = value.fget if isinstance(value, property) else getattr(value, "func", value)
            if inspect.isfunction(fn):
                out.append((f"{name}.{key}", fn, not inspect.isfunction(value)))
    return out


@pytest.mark.parametrize("member", members(), ids=lambda m: m[0])
def test_each_public_method_and_property_is_documented(member):
    """A property says what it is (units in its line); a method with parameters lists them,
    and one that returns a value has Returns."""
    name, fn, is_property = member
    doc = inspect.getdoc(fn) or ""
    assert doc.strip(), f"{name}: no docstring"
    if is_property:
        return
    found = sections(doc)
    want = [p for p in inspect.signature(fn).parameters if p != "self"]
    if want:
        assert "Parameters" in found, f"{name}: no Parameters section"
        assert set(want) == documented(found["Parameters"]), (name, want)
    if inspect.signature(fn).return_annotation not in (None, "None"):
        assert "Returns" in found, f"{name}: no Returns section"


def test_the_checker_sees_a_missing_parameter():
    def f(a, b):
        """Add.

        Parameters
        ----------
        a : float
            One, in Mpc/h.

        Returns
        -------
        float
        """

    doc = inspect.getdoc(f)
    assert documented(sections(doc)["Parameters"]) == {"a"}
    assert set(sections(doc)) == {"Parameters", "Returns"}


def test_the_type_checking_imports_are_the_public_names():
    """jaxdipole/__init__.py's TYPE_CHECKING block (for type checkers and IDEs) imports
    exactly the names of _MODULES, each from the module _MODULES says: the lazy table and
    the eager imports cannot drift apart."""
    import ast
    from pathlib import Path

    source = Path(jd.__file__).read_text()
    tree = ast.parse(source)
    block = next(
        n
        for n in tree.body
        if isinstance(n, ast.If) and getattr(n.test, "id", "") == "TYPE_CHECKING"
    )
    eager = {
        alias.name: node.module
        for node in block.body
        if isinstance(node, ast.ImportFrom)
        for alias in node.names
    }
    assert eager == {name: module for module, names in jd._MODULES.items() for name in names}
