"""How much of what the pages quote the claims registry holds: the decimal numbers of
README.md and docs/*.md that no registered quote (docs/claims.toml) covers, per page.

    python tests/claims_coverage.py > docs/claims_coverage.json     # after adding claims
    python tests/claims_coverage.py --list docs/results.md          # the page's unregistered numbers

tests/test_claims.py holds docs/claims_coverage.json equal to what this counts, so a page
that gains a number nobody registered fails the default run (the count rises), and one
whose number is registered has its count lowered in the file: the registry's coverage
only moves forward. A "number" is a decimal (12.91, 0.0256): integers are mostly section
numbers, years, counts of mocks and separations in commands. Generated pages (tests.md,
cli.md) and the changelog's history are not claims.
"""

from __future__ import annotations

import json
import re
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXCLUDED = ("tests.md", "cli.md", "changelog.md")
DECIMAL = re.compile(r"(?<![\w.-])\d+\.\d+")


def pages() -> list[Path]:
    docs = sorted(p for p in (ROOT / "docs").glob("*.md") if p.name not in EXCLUDED)
    return [ROOT / "README.md", *docs]


def uncovered(page: Path, claims) -> list[tuple[str, str]]:
    """(number, context) of each decimal on ``page`` outside every registered quote."""
    text = " ".join(page.read_text().split())
    covered = bytearray(len(text))
    rel = str(page.relative_to(ROOT))
    for c in claims:
        if c["page"] != rel:
            continue
        quote = " ".join(c["quote"].split())
        start = text.find(quote)
        while start >= 0:
            covered[start : start + len(quote)] = b"\x01" * len(quote)
            start = text.find(quote, start + 1)
    return [
        (m.group(), text[max(0, m.start() - 50) : m.end() + 20])
        for m in DECIMAL.finditer(text)
        if not covered[m.start()]
    ]


def counts(claims) -> dict:
    """{"pages": {page: {"decimals": n, "unregistered": m}}, "total": {...}}."""
    out = {}
    for page in pages():
        text = " ".join(page.read_text().split())
        out[str(page.relative_to(ROOT))] = {
            "decimals": len(DECIMAL.findall(text)),
            "unregistered": len(uncovered(page, claims)),
        }
    total = {k: sum(v[k] for v in out.values()) for k in ("decimals", "unregistered")}
    return {"pages": out, "total": total}


def load_claims():
    return tomllib.loads((ROOT / "docs" / "claims.toml").read_text())["claim"]


if __name__ == "__main__":
    claims = load_claims()
    if sys.argv[1:2] == ["--list"]:
        for number, context in uncovered(ROOT / sys.argv[2], claims):
            print(f"{number:>10}  ...{context}...")
    else:
        print(json.dumps(counts(claims), indent=1))
