"""The claims registry (docs/claims.toml): every registered number is quoted on its page as
the registry writes it, and its command, rerun, prints it (within the printed rounding).
A claim with run = "default" is rerun in the default run, run = "slow" with -m slow; a
claim of an example script is checked against the script's recorded transcript
(examples/record.py) in the default run, and run = "recorded" says its script is too long
to rerun in CI (the transcript's header gives its time)."""

import importlib.util
import json
import re
import shlex
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from jaxdipole.cli import main

ROOT = Path(__file__).resolve().parents[1]
CLAIMS = tomllib.loads((ROOT / "docs" / "claims.toml").read_text())["claim"]
FIELDS = {"id", "page", "quote", "command", "kind", "run"}

_spec = importlib.util.spec_from_file_location("record", ROOT / "examples" / "record.py")
record = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(record)


def is_script(claim) -> bool:
    """A claim made by an example script, `python examples/NAME.py ...`."""
    return claim["command"].startswith("python examples/")


SCRIPT_CLAIMS = [c for c in CLAIMS if is_script(c)]


def spaces(text: str) -> str:
    """Runs of whitespace (line breaks included) as one space, ends stripped."""
    return " ".join(text.split())


def values(claim) -> list[str]:
    v = claim["value"]
    return [v] if isinstance(v, str) else list(v)


REDUCE = {
    # a page that writes a span of a table's numbers ("1.15-2.5x"), or how far they come
    # from one ("within 0.9%")
    "range": lambda x: [min(x), max(x)],
    "max-deviation": lambda x: [max(abs(v - 1.0) for v in x)],
    "range-deviation": lambda x: [min(abs(v - 1.0) for v in x), max(abs(v - 1.0) for v in x)],
    "max-abs": lambda x: [max(abs(v) for v in x)],
    # x a fraction of the whole, the page saying how much the rest adds to it (1/x - 1)
    "range-added": lambda x: [min(1.0 / v - 1.0 for v in x), max(1.0 / v - 1.0 for v in x)],
}


def reduced(claim, output: str) -> list:
    """The numbers the claim reads in ``output``: each pattern's matches (:func:`found`),
    or their ``reduce`` (a REDUCE name; "none" keeps the matches), times ``scale``; each
    given once for every pattern or as a list of one per pattern."""
    patterns = claim["pattern"]
    patterns = [patterns] if isinstance(patterns, str) else patterns
    how = per_pattern(claim, "reduce", "none")
    # the page may write the output's number in other units or sign ("below by 0.65%")
    scale = per_pattern(claim, "scale", 1.0)
    out = []
    for p, h, k in zip(patterns, how, scale):
        numbers = [float(v) for v in found({"pattern": p}, output)]
        out.extend(k * v for v in (numbers if h == "none" else REDUCE[h](numbers)))
    return out


def per_pattern(claim, field: str, default) -> list:
    """A field given once for every pattern or as a list of one per pattern."""
    n = 1 if isinstance(claim["pattern"], str) else len(claim["pattern"])
    v = claim.get(field, default)
    v = [v] * n if not isinstance(v, list) else v
    assert len(v) == n, (claim["id"], field, v)
    return v


def tolerance(claim, value: str) -> float:
    """The claim's ``tolerance``, or else half a unit of the last digit ``value`` writes
    (the page quotes a printed, rounded number; "11" is 10.5-11.5, "0.55" 0.545-0.555)."""
    if "tolerance" in claim:
        return claim["tolerance"]
    mantissa = value.lower().split("e")[0]
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    exponent = int(value.lower().split("e")[1]) if "e" in value.lower() else 0
    return 0.5 * 10.0 ** (exponent - decimals) * (1 + 1e-9)


def found(claim, output: str) -> list[str]:
    """The numbers the claim's patterns find in ``output``, pattern by pattern, match by
    match, group by group (a group holding a row splits at its spaces, commas and "+-")."""
    patterns = claim["pattern"]
    patterns = [patterns] if isinstance(patterns, str) else patterns
    out = []
    for p in patterns:
        for m in re.findall(p, output, flags=re.MULTILINE):
            for group in [m] if isinstance(m, str) else m:
                # a group may hold a row of numbers ("0.912, 0.951", "1.1 2.3" or
                # "1.056+-0.032 1.072+-0.039"); a thousands separator is not a separator
                # ("5,900" is 5900)
                parts = [t for t in re.split(r",\s+|\s+|\+-", group.strip(", ")) if t]
                out.extend(re.sub(r"(?<=\d),(?=\d{3})", "", t) for t in parts)
    return out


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
        assert c["run"] in ("default", "slow", "recorded"), c["id"]
        if is_script(c):
            # its transcript is read in the default run; it is rerun with -m slow or, when
            # the script is too long for CI, only recorded
            assert c["kind"] in ("text", "number") and c["run"] in ("slow", "recorded"), c["id"]
            assert record.transcript_path(c["command"]).is_file(), (c["id"], "no transcript")
        else:
            assert c["run"] != "recorded", c["id"]
        if c["kind"] == "stored":
            # a script's numbers: its command writes ``file``, which a test of its own
            # regenerates (in part) and compares; here the page is checked against the file
            assert c["command"].startswith("python -m jaxdipole.data."), c["id"]
            assert {"file", "key", "value"} <= set(c), c["id"]
            continue
        assert c["command"].startswith(("jaxdipole ", "python examples/")), c["id"]
        if c["kind"] == "number":
            assert {"pattern", "value"} <= set(c), c["id"]
            assert set(per_pattern(c, "reduce", "none")) <= {"none", *REDUCE}, c["id"]
            per_pattern(c, "scale", 1.0)
            assert c.get("relation", "at most") == "at most", c["id"]
            for p in [c["pattern"]] if isinstance(c["pattern"], str) else c["pattern"]:
                assert re.compile(p).groups >= 1, (c["id"], p)


@pytest.mark.parametrize("claim", CLAIMS, ids=[c["id"] for c in CLAIMS])
def test_each_claim_is_quoted_on_its_page(claim):
    """The page holds the quote, and the quote writes each registered value in order (or,
    with order = "columns", each once)."""
    page = spaces((ROOT / claim["page"]).read_text())
    quote = spaces(claim["quote"])
    assert quote in page, f"{claim['page']} does not quote {quote!r}"
    if claim["kind"] in ("number", "stored"):
        rest = re.sub(r"(?<=\d),(?=\d{3})", "", quote)  # 82,588 is the number 82588
        if claim.get("order") == "columns":
            # a table whose columns the output prints in another order: each value once,
            # as a whole number of the quote (its sign aside: "+-0.06")
            tokens = re.findall(r"\d[\d.]*(?:e[-+]?\d+)?", rest)
            for v in values(claim):
                assert v.lstrip("+-") in tokens, (claim["id"], v, quote)
                tokens.remove(v.lstrip("+-"))
            return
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
        assert abs(float(g) - float(w)) <= tolerance(claim, w), (claim["id"], g, w)


def check_reproduced(claim, output: str) -> None:
    if claim["kind"] == "text":
        assert spaces(claim["quote"]) in spaces(output), (claim["id"], output)
        return
    got, want = reduced(claim, output), values(claim)
    assert len(got) == len(want), (claim["id"], got, want)
    for g, w in zip(got, want):
        if claim.get("relation") == "at most":  # "within 10%": a bound, not a rounding
            assert g <= float(w), (claim["id"], g, w)
        else:
            assert abs(g - float(w)) <= tolerance(claim, w), (claim["id"], g, w)


@pytest.mark.parametrize(
    "claim",
    [
        pytest.param(c, id=c["id"], marks=() if c["run"] == "default" else pytest.mark.slow)
        for c in CLAIMS
        if c["kind"] != "stored" and not is_script(c)
    ],
)
def test_each_claim_is_reproduced_by_its_command(claim, tmp_path, monkeypatch, capsys):
    check_reproduced(claim, rerun(claim, tmp_path, monkeypatch, capsys))


def transcript(claim) -> str:
    """The recorded output of a script claim's command, refused when the transcript was
    made by another command or another version of the script."""
    text = record.transcript_path(claim["command"]).read_text()
    head = record.header(text)
    argv = shlex.split(claim["command"])
    name = Path(argv[1]).stem
    assert head["command"] == claim["command"], (claim["id"], head["command"])
    assert head["script sha256"] == record.script_sha256(name), (
        f"{claim['id']}: examples/{name}.py changed since its transcript was recorded; "
        f"rerun `python examples/record.py {' '.join([name, *argv[2:]])}`"
    )
    return record.body(text)


@pytest.mark.parametrize("claim", SCRIPT_CLAIMS, ids=[c["id"] for c in SCRIPT_CLAIMS])
def test_each_script_claim_is_its_transcript(claim):
    """The page quotes what the script printed when it was recorded, and the transcript is
    the current script's."""
    check_reproduced(claim, transcript(claim))


def test_every_transcript_is_quoted():
    """No transcript is kept that no claim reads (a stale run left behind)."""
    used = {record.transcript_path(c["command"]) for c in SCRIPT_CLAIMS}
    kept = set(record.OUTPUT.glob("*.txt"))
    assert kept <= used, sorted(p.name for p in kept - used)


_RERUNS: dict[str, str] = {}


@pytest.mark.slow
@pytest.mark.parametrize(
    "claim",
    [c for c in SCRIPT_CLAIMS if c["run"] == "slow"],
    ids=lambda c: c["id"],
)
def test_each_script_claim_is_reproduced_by_its_script(claim, tmp_path):
    """The script, run again now (in a scratch folder), prints the quoted numbers: the
    transcript's check above cannot see a library change that moves them."""
    command = claim["command"]
    if command not in _RERUNS:
        argv = shlex.split(command)
        run = subprocess.run(
            [sys.executable, str(ROOT / argv[1]), *argv[2:]],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            check=False,
        )
        assert run.returncode == 0, (command, run.stderr[-2000:])
        _RERUNS[command] = run.stdout
    check_reproduced(claim, _RERUNS[command])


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
    bound = {
        "id": "a bound",
        "kind": "number",
        "pattern": r"^x = (\S+)$",
        "value": "10",
        "relation": "at most",
    }
    check_reproduced(bound, "x = 9.7\n")
    with pytest.raises(AssertionError):
        check_reproduced(bound, "x = 10.2\n")
    kept = next(c for c in CLAIMS if c["id"] == "response-prior-floor")
    wrong = {**kept, "value": ["0.0296", *kept["value"][1:]]}
    with pytest.raises(AssertionError):
        test_each_stored_claim_is_its_files(wrong)


@pytest.mark.parametrize("footprint", ["desi-lsst-proxy", "des-decals"])
def test_the_slab_at_a_footprints_area_config_holds_that_area(footprint):
    """The configs the 'slab at the footprint's area' claims run are the preset at exactly
    the footprint's measured area (and nothing else changed)."""
    from jaxdipole.sky.window import footprint_mask_area_deg2

    cfg = tomllib.loads(
        (ROOT / "examples" / "configs" / f"slab-at-{footprint}-area.toml").read_text()
    )
    assert cfg == {"preset": "desi-bgs-lsst-y1", "area_deg2": footprint_mask_area_deg2(footprint)}


def test_the_registry_coverage_file_is_current():
    """docs/claims_coverage.json is what tests/claims_coverage.py counts: a page that gains an
    unregistered number fails here (register it, or regenerate the file and say why not)."""
    import claims_coverage

    now = claims_coverage.counts(CLAIMS)
    kept = json.loads((ROOT / "docs" / "claims_coverage.json").read_text())
    worse = {
        p: (kept["pages"].get(p, {}).get("unregistered"), v["unregistered"])
        for p, v in now["pages"].items()
        if v["unregistered"] > kept["pages"].get(p, {}).get("unregistered", 0)
    }
    assert not worse, f"pages with new unregistered numbers (kept, now): {worse}"
    assert now == kept, (
        "docs/claims_coverage.json is stale: python tests/claims_coverage.py > "
        "docs/claims_coverage.json"
    )
