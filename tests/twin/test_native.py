"""The twin stepped natively (phr_sim.twin.native): the same run as one physics step per call."""

from dataclasses import replace

import numpy as np
import pytest

from phr_sim.errors import ParameterError
from phr_sim.gait import layout as gait_layout
from phr_sim.params import Params
from phr_sim.pneumatics.program import Program
from phr_sim.twin import loop, native
from phr_sim.twin.chambers import Pneumatics
from phr_sim.twin.twin import Twin

pytestmark = pytest.mark.skipif(not native.AVAILABLE, reason="needs numba and libmujoco")


def _run(params, stages, steps, *, one_by_one: bool):
    """``steps`` gait steps; ``one_by_one``: an ``on_step`` hook, which makes the loop take the
    physics steps one per Python call."""
    layout = gait_layout.gait_layout(stages, params=params)
    twin = Twin(params=params, rig="free", lag=False)
    pn = Pneumatics(twin)
    frames = []
    loop.run(twin, pn, gait_layout.gait_program(layout, steps, params=params), steps * layout.step_s,
             (lambda t: None) if one_by_one else None, None, None, on_frame=lambda t: frames.append(t))
    return twin, pn, frames


@pytest.mark.parametrize("robot", ["paper", "closed_gait"])
def test_native_steps_are_the_per_step_loop_bit_for_bit(robot, paper_stages, closed_gait, closed_gait_stages):
    """A 10-step walk of each robot: the state, every chamber's pressure and gas accounts, the
    excursions and the frame times equal to the last bit (the same arithmetic in the same order)."""
    params, stages = (Params(), paper_stages) if robot == "paper" else (closed_gait, closed_gait_stages)
    (t1, p1, f1), (t2, p2, f2) = (_run(params, stages, 10, one_by_one=b) for b in (False, True))
    assert p1.native and f1 == f2 and t1.time == t2.time
    assert np.array_equal(t1.data.qpos, t2.data.qpos) and np.array_equal(t1.data.qvel, t2.data.qvel)
    for name in ("p", "m", "m_drawn", "m_air", "m_vented", "m_pushed", "substeps"):
        assert np.array_equal(getattr(p1.bank, name), getattr(p2.bank, name)), name
    assert p1.excursions() == p2.excursions() and np.array_equal(p1.commands, p2.commands)


def test_a_level_above_the_regulator_is_refused_natively():
    """0.6 MPa commanded behind a 0.5 MPa regulator: the bank's one-line error, natively too."""
    p = Params()
    p = replace(p, supply=replace(p.supply, regulator_Pa=0.5e6))
    twin = Twin(params=p, rig="free", lag=False)
    pn = Pneumatics(twin)
    program = Program()
    program.hold("lf_thigh_cap", 0.0041, 0.6e6)  # from the tenth physics step (t = 9 dt) on
    with pytest.raises(ParameterError, match="above the pressure regulator"):
        loop.run(twin, pn, program, 0.02, None, None, None)
    assert twin.time == pytest.approx(9 * twin.timestep, abs=1e-12)  # nothing of the refused step moved


class _Forwarded:
    """A recorder that keeps nothing: the loop runs ``mj_forward`` before each of its frames."""

    def __init__(self):
        self.frames = 0

    def frame(self, t, twin, pneumatics, prediction) -> None:
        assert twin.forwarded
        self.frames += 1


def test_a_step_after_a_recorders_mj_forward_is_the_same_step_bit_for_bit(paper_stages):
    """The first step after a frame's ``mj_forward`` keeps its position and velocity stages
    (native.can_skip): a 4-step walk with such a recorder is the walk without, to the last bit."""
    params = Params()
    layout = gait_layout.gait_layout(paper_stages, params=params)
    runs = []
    for recorder in (None, _Forwarded()):
        twin = Twin(params=params, rig="free", lag=False)
        pn = Pneumatics(twin)
        loop.run(twin, pn, gait_layout.gait_program(layout, 4, params=params), 4 * layout.step_s, None, recorder, None)
        runs.append((twin, pn))
    (t1, p1), (t2, p2) = runs
    assert p2.native and native.can_skip(t2.model) and recorder.frames > 100  # the posed first steps ran
    assert np.array_equal(t1.data.qpos, t2.data.qpos) and np.array_equal(t1.data.qvel, t2.data.qvel)
    assert np.array_equal(p1.bank.p, p2.bank.p) and np.array_equal(p1.bank.m_drawn, p2.bank.m_drawn)
