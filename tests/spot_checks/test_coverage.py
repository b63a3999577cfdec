"""Every committed table has a row spot-check (issue 38): a table added to figures/ without one fails here."""

from __future__ import annotations

import re

from .spot import FIGURES, REPO

COVERS = re.compile(r"@covers\(([^)]*)\)")
NAME = re.compile(r"[\"']([^\"']+\.csv)[\"']")


def covered_tables() -> dict[str, str]:
    """``{table: test file}`` for every table named in a ``@covers(...)`` of tests/spot_checks."""
    found = {}
    for path in sorted((REPO / "tests" / "spot_checks").glob("test_*.py")):
        for args in COVERS.findall(path.read_text()):
            for name in NAME.findall(args):
                found[name] = path.name
    return found


def committed_tables() -> list[str]:
    """Every committed CSV table under figures/ (not figures/variants/, which is never committed), relative."""
    return sorted(str(p.relative_to(FIGURES)) for p in FIGURES.rglob("*.csv")
                  if "variants" not in p.relative_to(FIGURES).parts)


def test_every_committed_table_has_a_spot_check():
    covered = covered_tables()
    missing = [t for t in committed_tables() if t not in covered]
    assert not missing, f"committed tables without a row spot-check in tests/spot_checks: {missing}"


def test_every_spot_check_names_a_committed_table():
    stale = sorted(set(covered_tables()) - set(committed_tables()))
    assert not stale, f"spot checks name tables that figures/ does not hold: {stale}"
