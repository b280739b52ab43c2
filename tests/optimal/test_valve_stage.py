"""The valve-true stage (phr_sim.optimal.valve_stage): its answer is a program, replayed exactly."""

from __future__ import annotations

import numpy as np
import pytest

from phr_sim.optimal import valve_stage as vs
from phr_sim.pneumatics.program import Program


@pytest.fixture(scope="module")
def stage2():
    return vs.optimise_valve(2)


def test_the_answer_is_a_program_with_every_action_at_least_the_minimum_time(stage2):
    """Stage 2 (thigh swing): feasible, every action >= 0.1 s (by construction: the NLP asks for
    T_min + 1 us), the level within [p_min, p_max], the stroke on its stop within the stage time."""
    r = stage2
    assert r.feasible and r.program.dwell_ok()
    assert all(a.end_s - a.start_s >= 0.1 for a in r.program.actions)
    (level,) = r.program.regulators_Pa
    assert 0.15e6 <= level <= 0.8e6
    assert r.t_stop_s <= 0.1 and r.arrival_speed() <= 2.0
    assert vs.held_on_stop(r)  # the at-stop phase's assumption holds on the answer


def test_program_replays_exactly_and_agrees_with_its_own_numpy_simulation(stage2):
    """The Program the twin gets holds the optimiser's levels and switch instants unchanged; the
    numpy simulation of the same program (scipy, the shared law) reaches the stop within 0.5 ms of
    the NLP's predicted arrival and the angle agrees to 0.05 deg over the stroke."""
    r = stage2
    prog = Program.of_valve_program(r.program, ("lf_thigh",))
    for a in r.program.actions:
        assert prog.level(f"lf_thigh_{a.port}", a.start_s) == a.level_Pa
    rig = vs._rig(r.stage, params=vs.DEFAULT)
    sol, t_stop = vs.simulate(rig, [(0.0, r.program.regulators_Pa[0])], 1.0)
    assert abs(t_stop - r.t_stop_s) < 5e-4
    t = np.linspace(0.0, min(t_stop, r.t_stop_s), 50)
    assert np.max(np.abs(np.degrees(sol.sol(t)[0] - r.state(t)[0]))) < 0.05


def test_twin_follows_the_prediction_over_the_whole_stroke(stage2):
    """The twin's rig replays the program within 0.5 % of the range from the start to the predicted
    arrival (issue 15's rig target), arrives within 1 ms and at the predicted impact speed within
    5 %; after the stop only the rod's rebound off its end stop (not in the optimiser's plastic stop)
    is left."""
    from phr_sim.analysis import acceptance
    from phr_sim.twin import stage as twin_stage

    rep = twin_stage.stage_replay(stage2)
    assert rep.max_error_deg <= acceptance.VALVE_STAGE_TOLERANCE * rep.range_deg, rep.max_error_deg
    assert acceptance.valve_stage_passes(rep)
    assert abs(rep.t_stop_s - rep.t_stop_predicted_s) < 1e-3
    assert abs(rep.impact_speed_m_s / rep.impact_speed_predicted_m_s - 1.0) < 0.05
    assert rep.after_stop_error_deg < 0.02 * rep.range_deg
