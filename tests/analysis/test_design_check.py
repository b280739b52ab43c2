"""Tests of phr_sim.analysis.design_check: pivots inside the trunk, overlapping parts, clearance
between legs; the closed-gait design as it was (the paper's 1.9 m trunk box) fails, as it is passes."""

from __future__ import annotations

import pytest

from phr_sim.analysis import acceptance
from phr_sim.analysis import design_check
from tests import factories

#: The closed-gait design before the redesign: its legs on the paper's 1.90 x 0.56 x 0.10 m trunk.
OLD_TRUNK_M = (1.90, 0.56, 0.10)


@pytest.fixture(scope="module")
def old_design(closed_gait_stages):
    params = factories.robot(design="closed_gait", size_m=OLD_TRUNK_M)
    return design_check.check(params=params, stages=closed_gait_stages)


@pytest.fixture(scope="module")
def new_design(closed_gait, closed_gait_stages):
    return design_check.check(params=closed_gait, stages=closed_gait_stages)


@pytest.fixture(scope="module")
def paper(paper_stages):
    return design_check.check(params=factories.robot(), stages=paper_stages)


def test_old_closed_gait_fails_with_the_parts_and_depths(old_design):
    r = old_design
    assert not r.passed
    # the rear thigh cylinders' pivots 197.5 mm behind the 1.9 m trunk, all six 68.3 mm above its top
    rear = {p.name: p for p in r.pivots_outside if p.name.endswith("r_thigh_cyl_base")}
    assert set(rear) == {"lr_thigh_cyl_base", "rr_thigh_cyl_base"}
    for p in rear.values():
        assert p.beyond_x_m == pytest.approx(0.1975, abs=1e-4)
        assert p.beyond_z_m == pytest.approx(0.06832, abs=1e-4)
    assert len([p for p in r.pivots_outside if p.name.endswith("thigh_cyl_base")]) == 6
    # the front and rear thighs 65 mm into the trunk box (thigh radius 15 mm + 50 mm half-height)
    depth = {(q.part1, q.part2): -q.distance_m for q in r.penetrations}
    for leg in ("lf", "rf", "lr", "rr"):
        assert depth[("trunk_part", f"{leg}_thigh_part")] == pytest.approx(0.065, abs=0.5e-3)
    # the front thigh tubes 61.6 mm (they are hinged on the trunk: excluded from the physics, measured here)
    assert depth[("trunk_part", "lf_thigh_tube_part")] == pytest.approx(0.0616, abs=0.5e-3)
    assert r.deepest.distance_m == pytest.approx(-0.065, abs=0.5e-3)
    text = "\n".join(r.failures())
    assert "lr_thigh_cyl_base" in text and "trunk_part and lf_thigh_part overlap 65.0 mm" in text


def test_new_closed_gait_passes(new_design):
    r = new_design
    assert r.passed, r.failures()
    assert not r.walk_error and r.steps == 2
    assert all(p.beyond_m <= 0.0 for p in r.pivots)
    # the closest: a front or rear leg's tube 5 mm off the trunk's side (2 x 0.175 m wide, legs at 0.20 m)
    assert r.deepest.distance_m == pytest.approx(0.005, abs=0.2e-3)
    assert r.leg_clearance.distance_m >= acceptance.LEG_CLEARANCE_MIN_M


def test_paper_robot_passes(paper):
    assert paper.passed, paper.failures()
    # the thigh tubes lie against the trunk's sides (20 mm radius, 20 mm off the side): touching, no more
    assert abs(paper.deepest.distance_m) <= 1e-9 and paper.deepest.part1 == "trunk_part"
    assert "thigh_tube" in paper.deepest.part2
    assert paper.leg_clearance.distance_m == pytest.approx(0.2244, abs=1e-3)


def test_as_dict_names_the_failures(old_design, new_design):
    d = old_design.as_dict()
    assert d["passed"] is False and len(d["failures"]) == len(old_design.failures()) > 8
    assert d["deepest_overlap"]["distance_mm"] == pytest.approx(-65.0, abs=0.5)
    assert new_design.as_dict()["passed"] is True and new_design.as_dict()["failures"] == []
