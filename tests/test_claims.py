"""The claims registry (docs/claims.toml): every registered number is quoted on its page as
the registry writes it, and its command, rerun, prints it (within the printed rounding).
A claim with run = "default" is rerun in the default run, the others with -m slow."""

import json
import re
import shlex
import tomllib
from pathlib import Path

import pytest

from jaxdipole.cli import main

ROOT = Path(__file__).resolve().parents[1]
CLAIMS = tomllib.loads((ROOT / "docs" / "claims.toml").read_text())["claim"]
FIELDS = {"id", "page", "quote", "command", "kind", "run"}


def spaces(text: str) -> str:
    """Runs of whitespace (line breaks included) as one space, ends stripped."""
    return " ".join(text.split())


def values(claim) -> list[str]:
    v = claim["value"]
    return [v] if isinstance(v, str) else list(v)


def found(claim, output: str) -> list[str]:
    """The numbers the claim's patterns find in ``output``, pattern by pattern, line by
    line."""
    patterns = claim["pattern"]
    patterns = [patterns] if isinstance(patterns, str) else patterns
    return [m for p in patterns for m in re.findall(p, output, flags=re.MULTILINE)]


def stored(claim) -> list:
    """The values a "stored" claim reads: key ``key`` (dotted, list indices as numbers) of
    the JSON file ``file`` that its command writes beside the script."""
    value = json.loads((ROOT / claim["file"]).read_text())
    for part in claim["key"].split("."):
        value = value[int(part)] if part.isdigit() else value[part]
    return value if isinstance(value, list) else [value]


def test_the_registry_is_well_formed():
    ids = [c["id"] for c in CLAIMS]
    assert len(ids) == len(set(ids)), "claim ids must be unique"
    for c in CLAIMS:
        assert FIELDS <= set(c), (c["id"], FIELDS - set(c))
        assert c["kind"] in ("text", "number", "stored"), c["id"]
        assert c["run"] in ("default", "slow"), c["id"]
        if c["kind"] == "stored":
            # a script's numbers: its command writes ``file``, which a test of its own
            # regenerates (in part) and compares; here the page is checked against the file
            assert c["command"].startswith("python -m jaxdipole.data."), c["id"]
            assert {"file", "key", "value", "tolerance"} <= set(c), c["id"]
            continue
        assert c["command"].startswith("jaxdipole "), c["id"]
        if c["kind"] == "number":
            assert {"pattern", "value", "tolerance"} <= set(c), c["id"]
            for p in [c["pattern"]] if isinstance(c["pattern"], str) else c["pattern"]:
                assert re.compile(p).groups == 1, (c["id"], p)


@pytest.mark.parametrize("claim", CLAIMS, ids=[c["id"] for c in CLAIMS])
def test_each_claim_is_quoted_on_its_page(claim):
    """The page holds the quote, and the quote writes each registered value in order."""
    page = spaces((ROOT / claim["page"]).read_text())
    quote = spaces(claim["quote"])
    assert quote in page, f"{claim['page']} does not quote {quote!r}"
    if claim["kind"] in ("number", "stored"):
        rest = quote
        for v in values(claim):
            assert v in rest, (claim["id"], v, quote)
            rest = rest[rest.index(v) + len(v) :]


# one run per command in a worker: several claims quote the same run
_OUTPUTS: dict[str, str] = {}


def rooted(argv: list[str]) -> list[str]:
    """The command's arguments with the repository's files (a config under examples/) as
    absolute paths: the command runs in a scratch folder."""
    return [str(ROOT / a) if (ROOT / a).is_file() else a for a in argv]


def rerun(claim, tmp_path, monkeypatch, capsys) -> str:
    command = claim["command"]
    if command not in _OUTPUTS:
        argv = rooted(shlex.split(command)[1:])
        monkeypatch.chdir(tmp_path)
        capsys.readouterr()
        assert main(argv) == 0, command
        _OUTPUTS[command] = capsys.readouterr().out
    return _OUTPUTS[command]


@pytest.mark.parametrize(
    "claim", [c for c in CLAIMS if c["kind"] == "stored"], ids=lambda c: c["id"]
)
def test_each_stored_claim_is_its_files(claim):
    """The page quotes what the script's file holds, to the digits it prints."""
    got, want = stored(claim), values(claim)
    assert len(got) == len(want), (claim["id"], got, want)
    for g, w in zip(got, want):
        assert abs(float(g) - float(w)) <= claim["tolerance"], (claim["id"], g, w)


def check_reproduced(claim, output: str) -> None:
    if claim["kind"] == "text":
        assert spaces(claim["quote"]) in spaces(output), (claim["id"], output)
        return
    got, want = found(claim, output), values(claim)
    assert len(got) == len(want), (claim["id"], got, want)
    for g, w in zip(got, want):
        assert abs(float(g) - float(w)) <= claim["tolerance"], (claim["id"], g, w)


@pytest.mark.parametrize(
    "claim",
    [
        pytest.param(c, id=c["id"], marks=() if c["run"] == "default" else pytest.mark.slow)
        for c in CLAIMS
        if c["kind"] != "stored"
    ],
)
def test_each_claim_is_reproduced_by_its_command(claim, tmp_path, monkeypatch, capsys):
    check_reproduced(claim, rerun(claim, tmp_path, monkeypatch, capsys))


def test_a_changed_number_fails_the_check():
    """The check itself: a value off by more than its tolerance, or a table row that
    differs, is caught."""
    number = next(c for c in CLAIMS if c["id"] == "headline-snr")
    check_reproduced(number, "all bins combined: S/N = 12.914\n")
    with pytest.raises(AssertionError):
        check_reproduced(number, "all bins combined: S/N = 12.93\n")
    table = next(c for c in CLAIMS if c["id"] == "headline-table")
    with pytest.raises(AssertionError):
        check_reproduced(table, table["quote"].replace("9.04", "9.05"))
    kept = next(c for c in CLAIMS if c["id"] == "response-prior-floor")
    wrong = {**kept, "value": ["0.0296", *kept["value"][1:]]}
    with pytest.raises(AssertionError):
        test_each_stored_claim_is_its_files(wrong)


@pytest.mark.parametrize("footprint", ["desi-lsst-proxy", "des-decals"])
def test_the_slab_at_a_footprints_area_config_holds_that_area(footprint):
    """The configs the 'slab at the footprint's area' claims run are the preset at exactly
    the footprint's measured area (and nothing else changed)."""
    from jaxdipole.measure.window import footprint_mask_area_deg2

    cfg = tomllib.loads(
        (ROOT / "examples" / "configs" / f"slab-at-{footprint}-area.toml").read_text()
    )
    assert cfg == {"preset": "desi-bgs-lsst-y1", "area_deg2": footprint_mask_area_deg2(footprint)}
