"""The gait's valve program (phr_sim.gait.layout): levels, shaped commands and the step's layout."""

import math

import numpy as np
import pytest

from phr_sim.gait import layout as gait_layout
from phr_sim.params import Params
from phr_sim.robot import statics

P = Params()


def test_levels_cover_the_stages_within_the_valve(paper_stages):
    levels = gait_layout.valve_levels(list(paper_stages.values()))
    assert all(P.valve.p_min_Pa <= lv <= P.valve.p_max_Pa for lv in levels)
    assert min(levels) == pytest.approx(P.valve.p_min_Pa + 0.05e6)  # 0.1505 MPa rounds up to 0.2
    # The highest level is stage 4's first 0.1 s window, 0.609 MPa averaged, rounded up to 0.65 MPa.
    # It was the valve's 0.8 MPa before issue 20: the 30 kg trunk alone (41.26 kg machine) started
    # its push at the rating; the whole machine of 30 kg front-loads less (0.78 MPa at t = 0).
    s4 = paper_stages[4]
    first = float(np.mean(s4.pressure(np.linspace(0.0, P.valve.min_action_time_s, 21))))
    assert first == pytest.approx(0.609e6, abs=0.001e6)
    assert max(levels) == statics.round_pressure(first, P.valve.level_step_Pa) == pytest.approx(0.65e6)


@pytest.mark.parametrize("number", [1, 2, 3, 4])
def test_shaped_command_obeys_the_valve(paper_stages, number):
    sched = gait_layout.shaped(paper_stages[number], gait_layout.valve_levels(list(paper_stages.values())))
    active = sched.levels[sched.levels > 0]
    assert np.all((active >= P.valve.p_min_Pa) & (active <= P.valve.p_max_Pa))
    assert np.all(sched.durations >= P.valve.min_action_time_s - 1e-12)


def test_layout_lands_the_swinging_tripod_as_the_push_ends(paper_stages):
    lay = gait_layout.gait_layout(paper_stages)
    w = lay.windows
    lift, swing, lower, push = (w[a] for a in ("shank_lift", "thigh_swing", "shank_lower", "thigh_push"))
    assert lift[0] == 0.0 and swing[0] == lift[1] and lower[0] >= swing[1]
    # the push waits for the trunk to come down on the tripod that landed short (docs/paper-errata.md) ...
    assert push[0] == pytest.approx(math.ceil(statics.landing_time(params=P) / gait_layout.FRAME_S - 1e-9) * gait_layout.FRAME_S)
    # ... and the other tripod's feet touch down when it ends, not while it still moves the body
    assert lower[1] == pytest.approx(push[1]) and lay.step_s == pytest.approx(push[1])
    program = gait_layout.gait_program(lay, 1)
    assert program.level("rf_shank_cap", lower[0] + 1e-6) > 0.0 and program.level("rf_shank_cap", swing[1] + 1e-6) == 0.0


@pytest.fixture(scope="module")
def valve_gait():
    from phr_sim.optimal.valve_gait import optimise_valve_gait

    return optimise_valve_gait()


def test_the_valve_true_walk_runs_each_stage_program_exactly(valve_gait):
    """The walk's program on the valve-true layout commands each stage's optimised action as it
    is: the driving chamber of every leg of the stage's tripod switches to the stage's level at
    the start of its window and keeps it to the action's end (bit for bit, no shaping), the
    program commands the gait's regulator settings and nothing else, and each valve action lasts
    at least the minimum action time (check_program, which the assembly runs)."""
    from phr_sim.pneumatics.program import regulator_settings, valves_needed
    from phr_sim.robot.actions import ACTIONS, tripods

    lay = gait_layout.valve_gait_layout(valve_gait)
    program = gait_layout.gait_program(lay, 2)
    assert lay.formulation == "valve" and regulator_settings(program) == valve_gait.regulators_Pa
    stance, swing = tripods(0)
    for a in ACTIONS:
        r = valve_gait.stages[a.stage]
        start = lay.windows[a.name][0]
        for leg in stance if a.tripod == "stance" else swing:
            # the action on this leg's driving chamber: the push's passive front leg vents
            (drive,) = [x for x in r.program.actions if x.port == a.drive and x.applies_to(leg)]
            name = f"{leg}_{a.chamber}"
            k = program.times[name].index(start + drive.start_s)
            assert program.levels[name][k] == drive.level_Pa
            assert program.times[name][k + 1] == pytest.approx(start + drive.end_s, abs=1e-12)
    valves = dict(v.split(": ") for v in valves_needed(program))
    # the shank lower, then the knee's hold on the push's setting, which serves it
    assert f"selector 0.15 / {valve_gait.regulators_Pa[1] / 1e6:g} MPa" in valves["shank_cap"]


def test_step_actions_place_each_program_in_its_window(valve_gait):
    lay = gait_layout.valve_gait_layout(valve_gait)
    acts = gait_layout.step_actions(lay, valve_gait.stages)
    # two per stage (driving and braking port), and the push's passive front leg venting
    assert valve_gait.stages[4].passive == ("f",) and [a["roles"] for a in acts if a["level_MPa"] == 0.0 and a["stage"] == 4
                                                       and a["chamber"] == "thigh_rod"] == [["f"]]
    assert len(acts) == 9 and [a["start_s"] for a in acts] == sorted(a["start_s"] for a in acts)
    for a in acts:
        assert a["end_s"] - a["start_s"] >= P.valve.min_action_time_s
        assert a["regulator"] is None or lay.levels_Pa[a["regulator"]] == pytest.approx(1e6 * a["level_MPa"])


@pytest.mark.parametrize("push", ["thigh", "thigh+knee"])
def test_prediction_of_many_times_is_each_time_s(paper_stages, push):
    """``GaitPrediction.many`` (a recorder's block of frames at once) gives what a call per time
    gives, to round-off (a batch's interpolation sums in another order), over three steps, both
    tripods pushing in turn; inside a window a joint follows its stage's trajectory."""
    from dataclasses import replace

    from phr_sim.optimal import stages

    p, results = P, paper_stages
    if push == "thigh+knee":
        p = replace(P, gait=replace(P.gait, push=push))
        results = {**paper_stages, 4: stages.optimise_push(params=p)}
    lay = gait_layout.gait_layout(results, params=p)
    predict = gait_layout.gait_prediction(results, lay, params=p)
    t = np.arange(1, round(3 * lay.step_s / gait_layout.FRAME_S) + 1) * gait_layout.FRAME_S
    many = predict.many(t)
    for k, tk in enumerate(t):
        one = predict(tk)
        assert one.keys() == many.keys() and len(one) == 12
        for joint, state in one.items():
            assert many[joint][k] == pytest.approx(state, rel=1e-14, abs=1e-14)
    push0, lift = lay.windows["thigh_push"][0], lay.windows["shank_lift"]
    inside = (t > push0) & (t < push0 + results[4].tf_s)  # step 0: lf (tripod A) pushes
    assert inside.any()
    np.testing.assert_allclose(many["lf_thigh"][inside], results[4].solution.state(t[inside] - push0)[:2].T, rtol=1e-14, atol=1e-14)
    lifting = (t > lift[0]) & (t < results[1].tf_s)  # rf (tripod B) lifts
    np.testing.assert_allclose(many["rf_shank"][lifting], results[1].solution.state(t[lifting])[:2].T, rtol=1e-14, atol=1e-14)
    assert np.ptp(many["rf_thigh"][:, 0]) > 0.1  # it swings
