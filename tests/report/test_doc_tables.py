"""The generated tables of docs/cruising.md and docs/closed-gait.md are current (regenerate them:
``python scripts/regenerate_docs.py``).

The cheap tables are computed again and compared character for character; the long ones (100-step
walks, walks until the bottle is empty, the design variants) by the fingerprint of what they were
computed from (both robots' parameters and 10-step walks), which any change to the parameters, the
stages, the chambers or the twin moves.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from phr_sim.report import doc_tables

ROOT = Path(__file__).resolve().parents[2]
CHEAP = [b for b in doc_tables.BLOCKS if not b.long]
LONG = [b for b in doc_tables.BLOCKS if b.long]


def _page(block: doc_tables.Block) -> str:
    return (ROOT / block.page).read_text(encoding="utf-8")


@pytest.mark.xdist_group("docs")
@pytest.mark.parametrize("block", CHEAP, ids=[f"{b.page}:{b.name}" for b in CHEAP])
def test_cheap_table_is_what_its_command_computes(block, doc_inputs):
    body, digest = doc_tables.read_block(_page(block), block.name)
    assert digest is None
    assert body == doc_tables.RENDER[(block.page, block.name)](doc_inputs), \
        f"{block.page}: table {block.name} is stale: run python scripts/regenerate_docs.py"


@pytest.mark.xdist_group("docs")
@pytest.mark.parametrize("block", LONG, ids=[f"{b.page}:{b.name}" for b in LONG])
def test_long_table_was_computed_from_todays_inputs(block, doc_inputs):
    body, digest = doc_tables.read_block(_page(block), block.name)
    assert body.startswith("| "), f"{block.page}: table {block.name} is empty"
    assert digest == doc_tables.long_fingerprint(doc_inputs), \
        f"{block.page}: table {block.name} was computed from other inputs: run python scripts/regenerate_docs.py"


def test_every_generated_marker_is_a_known_table():
    known = {(b.page, b.name) for b in doc_tables.BLOCKS}
    found = set()
    for path in sorted((ROOT / "docs").glob("*.md")):
        for name in re.findall(r"<!-- generated: ([a-z0-9-]+)", path.read_text(encoding="utf-8")):
            found.add((f"docs/{path.name}", name))
    assert found == known


@pytest.mark.xdist_group("docs")
def test_a_stale_table_is_noticed(doc_inputs, tmp_path):
    """The check fails on a changed number and on a changed input, and passes on today's pages."""
    for page in {b.page for b in doc_tables.BLOCKS}:
        (tmp_path / page).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / page).write_text((ROOT / page).read_text(encoding="utf-8"), encoding="utf-8")
    assert doc_tables.stale(tmp_path, doc_inputs) == []
    page = tmp_path / "docs/cruising.md"
    page.write_text(page.read_text(encoding="utf-8").replace("| 600.0 |", "| 601.0 |"), encoding="utf-8")
    changed = dict(doc_inputs, cruise={**doc_inputs["cruise"], "design": {
        **doc_inputs["cruise"]["design"], "simulated": {**doc_inputs["cruise"]["design"]["simulated"], "distance_m": 2.0}}})
    stale = doc_tables.stale(tmp_path, changed)
    assert any("corrections differs" in s for s in stale)
    assert sum("other inputs" in s for s in stale) == len(LONG)


def test_blocks_are_rewritten_in_place():
    text = "a\n" + doc_tables._marker("x", None) + "old\n<!-- end: x -->\nb\n"
    new = doc_tables.write_block(text, "x", "| new |\n", "0123456789abcdef")
    assert doc_tables.read_block(new, "x") == ("| new |\n", "0123456789abcdef")
    assert new.startswith("a\n") and new.endswith("<!-- end: x -->\nb\n")
    with pytest.raises(KeyError):
        doc_tables.read_block(text, "y")
