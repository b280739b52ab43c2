"""The paper's numeric claims (phr_sim.analysis.claims): a frozen list, each printed in the paper."""

from __future__ import annotations

import math
import re
import subprocess
from pathlib import Path

import pytest

from phr_sim.analysis import claims as analysis_claims

ROOT = Path(__file__).resolve().parents[2]
PAPER_IN_SHARED = Path("shared") / "reference" / "paper.txt"


def _paper() -> Path:
    """The paper: in the ``shared/`` beside this checkout (developers and CI), or beside the
    repository this checkout was cloned from (a local clone, such as shared/tools/fresh-check's)."""
    candidates = [ROOT.parent / PAPER_IN_SHARED]
    origin = subprocess.run(["git", "-C", str(ROOT), "config", "--get", "remote.origin.url"],
                            capture_output=True, text=True, timeout=10).stdout.strip()
    if origin and Path(origin).is_dir():
        candidates.append(Path(origin).resolve().parent / PAPER_IN_SHARED)
    for path in candidates:
        if path.exists():
            return path
    raise AssertionError(f"the paper is needed to check the claims list; looked at {[str(p) for p in candidates]}")
#: The number of numeric claims extracted once from Secs. 6-7 of paper.txt (claims.CLAIMS_PAPER).
#: Removing a claim means changing this number too: none drops out silently.
N_CLAIMS = 135


def test_claims_are_the_frozen_list():
    assert len(analysis_claims.CLAIMS_PAPER) == N_CLAIMS
    keys = [(c.quantity, c.section) for c in analysis_claims.CLAIMS_PAPER]
    assert len(set(keys)) == len(keys), "a claim is listed twice"
    for c in analysis_claims.CLAIMS_PAPER:
        assert math.isfinite(float(c.printed)) and c.unit
        assert c.section.startswith(("Sec. 6", "Sec. 7"))


def test_claims_are_printed_in_the_paper():
    text = _paper().read_text(encoding="utf-8")
    body = text[text.index("6. The Kinematics Analysis"):text.index("8. Conclusion")]
    for c in analysis_claims.CLAIMS_PAPER:
        if c.printed in body:
            continue
        m = re.search(r"\((\d*\.?\d+) pi\)", c.quantity)
        if m:  # Sec. 7 prints these as multiples of pi; the row carries them in degrees
            coef = m.group(1)
            assert f"{coef}\\pi" in body, c
            assert float(c.printed) == pytest.approx(float(coef) * 180.0, abs=0.005), c
            continue
        mantissa, exponent = c.printed.split("e")
        assert f"{mantissa} \\times 10^{{{int(exponent)}}}" in body, c
