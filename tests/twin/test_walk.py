"""The tripod gait replayed on the free hexapod (phr_sim.twin.walk)."""

import math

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
