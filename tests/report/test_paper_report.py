"""The paper reproduction report (phr_sim.report.paper_report): every claim has its row, the verdicts
keep their tolerances, and docs/reproduction.md is what a fresh build writes."""

from __future__ import annotations

import argparse
import json
import math
from collections import Counter
from pathlib import Path

import pytest

from phr_sim.analysis import claims as analysis_claims
from phr_sim.analysis import paper as analysis_paper
from phr_sim.analysis import sec6
from phr_sim.params import Params
from phr_sim.report import paper_report
from tests.analysis.test_claims import N_CLAIMS

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    report = paper_report.build(out, params=Params())
    paper_report.write_markdown(report)
    return out, report


def _key(quantity, section, unit, paper):
    return (quantity, section, unit, round(float(paper), 12))


@pytest.mark.slow
@pytest.mark.xdist_group("paper_report")
def test_every_claim_has_exactly_one_row(built):
    _, report = built
    rows = Counter(_key(r.quantity, r.section, r.unit, r.paper) for r in report.rows)
    claims = Counter(_key(c.quantity, c.section, c.unit, c.printed) for c in analysis_claims.CLAIMS_PAPER)
    assert rows == claims, f"missing: {claims - rows}; extra: {rows - claims}"
    assert len(report.rows) == N_CLAIMS


@pytest.mark.slow
@pytest.mark.xdist_group("paper_report")
def test_every_sec6_row_is_in_the_report(built):
    _, report = built
    have = {(r.quantity, r.paper, r.ours) for r in report.rows}
    for r in sec6.rows(params=Params()):
        assert (r.quantity, r.paper, r.ours) in have, r.quantity


@pytest.mark.slow
@pytest.mark.xdist_group("paper_report")
def test_verdicts_keep_their_tolerances(built):
    _, report = built
    for r in report.rows:
        assert r.verdict in analysis_paper.VERDICTS, r
        assert r.reason, r
        assert math.isfinite(r.tolerance) and r.tolerance >= 0.0, r
        if r.verdict == "reproduced":
            assert r.within(), f"{r.quantity}: reproduced outside its tolerance"
        if r.verdict == "paper rounding":
            assert r.within(), f"{r.quantity}: 'paper rounding' outside its tolerance"
    counts = report.counts()
    assert sum(counts.values()) == len(report.rows)
    assert all(counts[v] > 0 for v in analysis_paper.VERDICTS)


@pytest.mark.slow
@pytest.mark.xdist_group("paper_report")
def test_known_verdicts(built):
    _, report = built
    by = {(r.quantity, r.section): r for r in report.rows}
    assert by[("vertical displacement of one push", "Sec. 6, Fig. 16")].verdict == "paper error"
    assert by[("gas per step, paper's own count", "Sec. 7, conclusion 3")].verdict == "paper error"
    assert by[("cruising range, paper's arithmetic", "Sec. 7, conclusion 3")].verdict == "reproduced"
    assert by[("cruising range, corrected", "Sec. 7, conclusion 3")].ours < 200.0
    assert by[("thigh angle, end of swing", "Sec. 6, Fig. 10")].verdict == "reproduced"
    assert by[("stage 4 time at 0.6 MPa", "Sec. 7, Fig. 22")].verdict == "not reproduced"
    # the whole machine of 30 kg (the default): Fig. 22's constant 0.5 MPa does the push in 0.3 s,
    # both ways round; the energy-optimal push's lower mean is named in the pressure row's reason
    for quantity in ("stage 4 pressure", "stage 4 control time"):
        assert by[(quantity, "Sec. 7, Fig. 22")].verdict == "reproduced"
    assert "time-mean 0.363 MPa" in by[("stage 4 pressure", "Sec. 7, Fig. 22")].reason
    for n in (1, 2, 3, 4):  # one-sided strokes cannot end at rest (docs/paper-errata.md)
        assert by[(f"stage {n} final angular velocity", "Sec. 7, stage boundaries")].verdict == "not reproduced"


@pytest.mark.slow
@pytest.mark.xdist_group("paper_report")
def test_json_shape(built):
    out, report = built
    data = analysis_paper.as_json(report)
    text = json.dumps(data, allow_nan=False)
    assert json.loads(text)["rows"][0].keys() >= {"quantity", "section", "paper", "ours", "unit", "verdict", "reason"}
    assert len(data["rows"]) == N_CLAIMS
    for row in data["rows"]:
        assert isinstance(row["paper"], float)
        assert row["ours"] is None or isinstance(row["ours"], float)
    for path in data["figures"]:
        assert Path(path).is_file() and Path(path).stat().st_size > 10_000


@pytest.mark.slow
@pytest.mark.xdist_group("paper_report")
def test_figures_have_the_paper_numbers(built):
    out, report = built
    for n in range(9, 23):
        assert f"Fig. {n}" in report.figures, n
    md = (out / paper_report.MARKDOWN).read_text(encoding="utf-8")
    for key, path in report.figures.items():
        rel = Path(path).relative_to(out).as_posix()
        assert f"]({rel})" in md, key
    assert str(out) not in md, "the markdown must link its figures relatively"


@pytest.mark.slow
@pytest.mark.xdist_group("paper_report")
def test_committed_copy_is_not_stale(built):
    """docs/reproduction.md is what `phr paper --out docs` writes (regenerate it: python scripts/reproduce_paper.py)."""
    out, _ = built
    fresh = (out / paper_report.MARKDOWN).read_text(encoding="utf-8")
    committed = DOCS / paper_report.MARKDOWN
    assert committed.exists(), "docs/reproduction.md is missing: run python scripts/reproduce_paper.py"
    assert committed.read_text(encoding="utf-8") == fresh, "docs/reproduction.md is stale: run python scripts/reproduce_paper.py"
    names = sorted(p.name for p in (out / paper_report.FIG_DIR).iterdir())
    assert sorted(p.name for p in (DOCS / paper_report.FIG_DIR).iterdir()) == names


def test_add_parser_registers_paper(tmp_path):
    from phr_sim.cli import build_parser
    from phr_sim.cli import paper as cli_paper

    args = build_parser().parse_args(["paper", "--out", str(tmp_path), "--json"])
    assert args.run is cli_paper.command and args.json and args.out == str(tmp_path)


@pytest.mark.slow
def test_without_simulation_the_simulated_rows_say_so(tmp_path, capsys):
    args = argparse.Namespace(out=str(tmp_path), json=True, no_sim=True, params=None)
    from phr_sim.cli import paper as cli_paper

    assert cli_paper.command(args, params=Params()) == 0
    data = json.loads(capsys.readouterr().out)
    sim = [r for r in data["rows"] if r["quantity"].endswith("simulated walk")]
    assert len(sim) == 4
    assert all(r["verdict"] == "not reproduced" and r["ours"] is None for r in sim)
    assert (tmp_path / paper_report.MARKDOWN).is_file()
