"""The tripod gait replayed on the free hexapod (phr_sim.twin.walk)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from phr_sim.gait import layout as gait_layout
from phr_sim.params import Params
from phr_sim.robot import actions
from phr_sim.twin import walk

P = Params()


def test_stance_slip_reads_the_stance_feet_over_their_push(paper_stages):
    lay = gait_layout.gait_layout(paper_stages)
    legs = actions.TRIPOD_A + actions.TRIPOD_B
    t = np.arange(0.0, 2 * lay.step_s + 1e-9, gait_layout.FRAME_S)
    feet = np.zeros((t.size, len(legs), 3))
    assert walk.stance_slip_m(t, feet, legs, lay, 2) == 0.0  # planted
    w0, w1 = lay.windows["thigh_push"]
    swing = (t > w0) & (t < w1)
    feet[swing, legs.index("rf"), 0] = 0.3  # a swinging foot in step 0 moves: not a slip
    assert walk.stance_slip_m(t, feet, legs, lay, 2) == 0.0
    hop = (t > lay.step_s + w0) & (t < lay.step_s + 0.5 * (w0 + w1))
    feet[hop, legs.index("rf"), 0] = -0.05  # in step 1 rf stands, hops 50 mm back and comes down
    assert walk.stance_slip_m(t, feet, legs, lay, 2) == pytest.approx(0.05)


def test_gait_walks_and_the_gait_does_not_close(paper_stages):
    g = walk.gait_replay(paper_stages, 2)
    m = g.metrics()
    assert m["steps"] == 2 and all(math.isfinite(v) for v in m.values() if isinstance(v, float))
    assert m["distance_m"] > 0.0  # forward is +x
    assert m["trunk_drop_mm"] > 5.0  # the landing tripod is short of the ground (docs/paper-errata.md)
    assert m["gas_kg"] > 0.0
    assert sum(g.gas_by_chamber_kg.values()) == pytest.approx(m["gas_kg"], rel=1e-12)


class _Pressures:
    """A recorder keeping every frame's gauge pressures and draws."""

    def __init__(self):
        self.p, self.drawn = [], []

    def frame(self, t, twin, pn, prediction):
        self.p.append(pn.gauge())
        self.drawn.append(pn.drawn_kg())


@pytest.mark.parametrize("robot", ["paper", "closed_gait"])
def test_compiled_chambers_walk_like_the_python_chambers(robot, paper_stages, closed_gait, closed_gait_stages):
    """A 10-step walk with the compiled bank and with the Python reference: every frame's
    pressures and draws within 1e-12 relative (the same arithmetic in the same order; a
    difference would grow through the contact dynamics, so equal walks mean equal kernels).

    Each walk must go somewhere through its contacts: the closed-gait design walks 2.12 m in 10
    steps (floor 2.0 m). The paper's robot walked 0.53 m with the 30 kg trunk alone and a
    uniform-rod thigh (floor 0.5 m, before issue 20); the whole machine of 30 kg with the fitted
    thigh walks 0.45 m, its stance feet slipping, and that distance moves with the smallest change
    (0.50 m with the thigh's planar inertia 0.8 % lower: 2.60e-5 instead of 2.62e-5 kg m^2), so
    its floor is 0.3 m."""
    p, results = (P, paper_stages) if robot == "paper" else (closed_gait, closed_gait_stages)
    runs = {}
    for chamber in ("iso6358", "iso6358-python"):
        rec = _Pressures()
        g = walk.gait_replay(results, 10, params=p, chamber=chamber, recorder=rec)
        runs[chamber] = (np.array(rec.p), np.array(rec.drawn), g.distance_m)
    (pa, da, xa), (pb, db, xb) = runs["iso6358"], runs["iso6358-python"]
    assert pa.shape[0] >= 10 * 40 and xa > {"paper": 0.3, "closed_gait": 2.0}[robot]
    np.testing.assert_allclose(pa + P.supply.atmosphere_Pa, pb + P.supply.atmosphere_Pa, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(da, db, rtol=1e-12, atol=1e-30)
    assert xa == pytest.approx(xb, rel=1e-12)


def test_trunk_clearance_is_the_lowest_corner():
    """A level box 0.1 m tall at 0.3 m clears the floor by 0.25 m; rolled a quarter turn, its
    0.56 m width stands upright: 0.02 m."""
    pos = np.array([[0.0, 0.0, 0.3], [0.0, 0.0, 0.3]])
    quat = np.array([[1.0, 0.0, 0.0, 0.0], [math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0]])
    assert walk.trunk_clearance_m(pos[:1], quat[:1], (1.9, 0.56, 0.1)) == pytest.approx(0.25, abs=1e-12)
    assert walk.trunk_clearance_m(pos, quat, (1.9, 0.56, 0.1)) == pytest.approx(0.02, abs=1e-12)


def test_a_nominal_plan_and_zero_errors_walk_bit_for_bit(paper_stages):
    """The hardware-error keys at zero (whatever their seed) and the plan given as the same robot:
    every frame of the default walk, exactly. A 5 ms switch jitter moves the walk; a heavier trunk
    walks differently on the program planned for the nominal one (its stance holds) than on its own."""
    g0 = walk.gait_replay(paper_stages, 2)
    g1 = walk.gait_replay(paper_stages, 2, params=replace(P, valve=replace(P.valve, error_seed=77)), plan=P)
    assert np.array_equal(g0.trunk_pos, g1.trunk_pos) and np.array_equal(g0.trunk_quat, g1.trunk_quat)
    assert g0.gas_kg == g1.gas_kg
    jitter = walk.gait_replay(paper_stages, 2, params=replace(P, valve=replace(P.valve, switch_jitter_std_s=0.005)))
    assert not np.array_equal(g0.trunk_pos, jitter.trunk_pos)
    heavy = replace(P, trunk=replace(P.trunk, mass_kg=1.2 * P.trunk.mass_kg))
    assert gait_layout.gait_program(gait_layout.gait_layout(paper_stages, params=heavy), 2, params=heavy).levels != \
        gait_layout.gait_program(gait_layout.gait_layout(paper_stages, params=P), 2, params=P).levels
    on_own, on_nominal = (walk.gait_replay(paper_stages, 2, params=heavy, plan=plan) for plan in (heavy, P))
    assert on_own.gas_kg != on_nominal.gas_kg
