"""Open-loop replay in MuJoCo through the valve and the chamber model, against the optimiser."""

import math

import numpy as np
import pytest

from phr_sim.errors import ParameterError
from phr_sim.gait import layout as gait_layout
from phr_sim.optimal import stages as optimal_stages
from phr_sim import params as params_mod
from phr_sim.params import Params
from phr_sim.pneumatics import program as pneumatics_program
from phr_sim.robot import actions, statics, strokes
from phr_sim.twin import chambers, loop, walk
from phr_sim.twin import stage as twin_stage

P = Params()


@pytest.fixture(scope="module")
def stages():
    return {n: optimal_stages.optimise(n) for n in (1, 2, 3, 4)}


@pytest.fixture(scope="module")
def replays(stages):
    return {n: twin_stage.stage_replay(r) for n, r in stages.items()}


def test_levels_cover_the_stages_within_the_valve(stages):
    levels = gait_layout.valve_levels(list(stages.values()))
    assert all(P.valve.p_min_Pa <= lv <= P.valve.p_max_Pa for lv in levels)
    assert min(levels) == pytest.approx(P.valve.p_min_Pa + 0.05e6)  # 0.1505 MPa rounds up to 0.2
    assert max(levels) == P.valve.p_max_Pa  # stage 4 starts at 0.8 MPa


@pytest.mark.parametrize("number", [1, 2, 3, 4])
def test_shaped_command_obeys_the_valve(stages, number):
    sched = gait_layout.shaped(stages[number], gait_layout.valve_levels(list(stages.values())))
    active = sched.levels[sched.levels > 0]
    assert np.all((active >= P.valve.p_min_Pa) & (active <= P.valve.p_max_Pa))
    assert np.all(sched.durations >= P.valve.min_action_time_s - 1e-12)


@pytest.mark.parametrize("number", [1, 2])
def test_stage_end_angle_within_2_percent(replays, number):
    """The acceptance of the replay: MuJoCo's angle at the optimiser's tf within 2 % of the range."""
    m = replays[number].metrics()
    assert abs(m["theta_end_error_deg"]) <= 0.02 * m["range_deg"], m


def test_stage4_on_a_real_tripod_is_late(replays):
    """Stage 4 on the free hexapod: the mean of the three stance thighs reaches the stop about
    10 ms after tf and is 1.2 deg (5 % of the range) short at tf. The analytic model's legs share
    the load equally under a trunk that neither turns nor sinks into its stops; on the real tripod
    the loads differ (the centre of mass is over the feet only at mid-push), the trunk pitches, and
    the rod chambers fill through the valve. Pinned at 7 %; the report flags it against the 2 %
    target (the stance-rig test of tests/test_twin.py shows the dynamics themselves agree)."""
    m = replays[4].metrics()
    assert abs(m["theta_end_error_deg"]) <= 0.07 * m["range_deg"], m
    assert replays[4].t_stop_s == pytest.approx(replays[4].tf_s, abs=0.03)


def test_stage3_lags_the_prediction_and_says_why(replays):
    """Stage 3 (shank lower, 41 ms) is the fastest: the cap chamber fills through the valve's
    sonic conductance while the optimiser assumes the pressure at once, so the twin arrives late
    (measured 1.07 deg of 19.6 short at tf, on its stop 1 ms later). A finding, pinned here."""
    rep = replays[3]
    m = rep.metrics()
    assert 0.02 * m["range_deg"] < abs(m["theta_end_error_deg"]) < 0.08 * m["range_deg"]
    assert m["t_stop_s"] > rep.tf_s


@pytest.mark.parametrize("number", [1, 2, 3, 4])
def test_every_stroke_reaches_its_stop(replays, number):
    m = replays[number].metrics()
    assert math.isfinite(m["t_stop_s"]) and m["impact_speed_m_s"] > 0.0
    assert replays[number].theta[-1] == pytest.approx(strokes.stage(number).theta_end, abs=math.radians(0.5))


def test_chamber_model_choice_changes_the_arrival(stages):
    iso = twin_stage.stage_replay(stages[3], chamber="iso6358")
    lag = twin_stage.stage_replay(stages[3], chamber="lag")
    assert iso.t_stop_s != lag.t_stop_s


def test_layout_lands_the_swinging_tripod_as_the_push_ends(stages):
    lay = gait_layout.gait_layout(stages)
    w = lay.windows
    lift, swing, lower, push = (w[a] for a in ("shank_lift", "thigh_swing", "shank_lower", "thigh_push"))
    assert lift[0] == 0.0 and swing[0] == lift[1] and lower[0] >= swing[1]
    # the push waits for the trunk to come down on the tripod that landed short (docs/paper-errata.md) ...
    assert push[0] == pytest.approx(math.ceil(statics.landing_time(params=P) / gait_layout.FRAME_S - 1e-9) * gait_layout.FRAME_S)
    # ... and the other tripod's feet touch down when it ends, not while it still moves the body
    assert lower[1] == pytest.approx(push[1]) and lay.step_s == pytest.approx(push[1])
    program = gait_layout.gait_program(lay, 1)
    assert program.level("rf_shank_cap", lower[0] + 1e-6) > 0.0 and program.level("rf_shank_cap", swing[1] + 1e-6) == 0.0


def test_stance_slip_reads_the_stance_feet_over_their_push(stages):
    lay = gait_layout.gait_layout(stages)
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


def test_gait_walks_and_the_gait_does_not_close(stages):
    g = walk.gait_replay(stages, 2)
    m = g.metrics()
    assert m["steps"] == 2 and all(math.isfinite(v) for v in m.values() if isinstance(v, float))
    assert m["distance_m"] > 0.0  # forward is +x
    assert m["trunk_drop_mm"] > 5.0  # the landing tripod is short of the ground (docs/paper-errata.md)
    assert m["gas_kg"] > 0.0
    assert sum(g.gas_by_chamber_kg.values()) == pytest.approx(m["gas_kg"], rel=1e-12)


def test_pneumatics_mass_balance(stages):
    """Every chamber's stored gas change equals what entered minus what left (1e-9 relative)."""
    from phr_sim.twin.twin import Twin

    twin = Twin(rig="free", lag=False)
    pn = chambers.Pneumatics(twin)
    m0 = pn.bank.m.copy()
    layout = gait_layout.gait_layout(stages)
    loop.run(twin, pn, gait_layout.gait_program(layout, 1), layout.step_s, None, None, None)
    for m, start, m_in, m_out in zip(pn.bank.m, m0, pn.bank.m_in, pn.bank.m_out):
        assert m - start == pytest.approx(m_in - m_out, rel=1e-9, abs=1e-15)


def test_schedule_csv():
    prog = pneumatics_program.Program.from_csv("time_s,lf_shank_rod_MPa\n0,0.3\n0.1,0\n")
    assert prog.level("lf_shank_rod", 0.05) == pytest.approx(0.3e6) and prog.level("lf_shank_rod", 0.2) == 0.0
    for bad, fragment in [("t,lf_MPa\n0,1\n", "header"), ("time_s,lf_shank_rod_MPa\n0,0.9\n", "out of range"),
                          ("time_s,lf_shank_rod_MPa\n0.1,0.3\n0.1,0.3\n", "increase"), ("time_s,lf_shank_rod\n0,0.3\n", "unknown"),
                          ("time_s,lf_shank_rod_MPa\n0,x\n", "not a number"), ("time_s,lf_shank_rod_MPa\n0,nan\n", "out of range")]:
        with pytest.raises(ParameterError, match=fragment):
            pneumatics_program.Program.from_csv(bad)


def test_replay_refuses_infeasible_and_unknown_actuators(stages):
    with pytest.raises(ParameterError):
        twin_stage.stage_replay(optimal_stages.optimise(1, "rest-to-rest"))
    prog = pneumatics_program.Program()
    prog.hold("rr_thigh_cap", 0.0, 0.3e6)
    with pytest.raises(ParameterError, match="does not have"):
        twin_stage.stage_replay(stages[1], program=prog)


def test_watchdog_catches_an_open_loop_and_a_sunk_trunk():
    from phr_sim.errors import UnstableSimulation
    from phr_sim.twin.twin import Twin

    twin = Twin(rig="free", lag=False)
    loop.watchdog(twin)  # home is sound
    twin.data.qpos[twin.qpos_adr["lf_thigh_stroke"]] -= 0.01  # the rod 10 mm off its pin
    twin.forward(force=True)  # the state was written directly, as a crash would leave it
    with pytest.raises(UnstableSimulation, match="lf_thigh"):
        loop.watchdog(twin)
    twin.reset()
    twin.data.qpos[twin.root_qpos + 2] = -0.1
    twin.forward(force=True)
    with pytest.raises(UnstableSimulation, match="below the ground"):
        loop.watchdog(twin)


def test_nan_state_is_unstable():
    from phr_sim.errors import UnstableSimulation
    from phr_sim.twin.twin import Twin

    twin = Twin(rig="free", lag=False)
    twin.data.qvel[0] = float("nan")
    with pytest.raises(UnstableSimulation):
        twin.step()


def test_double_acting_replay_brakes_and_the_valve_cannot_time_it():
    """Rest-to-rest with the braking chamber: the replay commands the brake chamber with the
    negative part of the signed pressure (converted by the area ratio). Stage 1's whole stroke
    takes 80 ms while a valve level holds at least 100 ms, so the shaped brake (0.15 MPa from the
    start) stops the shank far short: the double-acting optimum cannot be applied by this valve."""
    r = optimal_stages.optimise(1, "rest-to-rest", "double")
    brake = gait_layout.braking(r, gait_layout.valve_levels([r]))
    assert brake is not None and np.max(brake.levels) >= P.valve.p_min_Pa
    assert gait_layout.braking(optimal_stages.optimise(1), gait_layout.valve_levels([r])) is None  # one-sided: no brake
    m = twin_stage.stage_replay(r).metrics()
    assert abs(m["theta_end_error_deg"]) > 0.5 * m["range_deg"]
    assert math.isnan(m["t_stop_s"])  # it never reaches its stop


class _Pressures:
    """A recorder keeping every frame's gauge pressures and draws."""

    def __init__(self):
        self.p, self.drawn = [], []

    def frame(self, t, twin, pn, prediction):
        self.p.append(pn.gauge())
        self.drawn.append(pn.drawn_kg())


@pytest.mark.parametrize("robot", ["paper", "closed_gait"])
def test_compiled_chambers_walk_like_the_python_chambers(robot, stages):
    """A 10-step walk with the compiled bank and with the Python reference: every frame's
    pressures and draws within 1e-12 relative (the same arithmetic in the same order; a
    difference would grow through the contact dynamics, so equal walks mean equal kernels)."""
    p = P if robot == "paper" else params_mod.load("closed_gait")
    results = stages if robot == "paper" else {n: optimal_stages.optimise(n, params=p) for n in (1, 2, 3, 4)}
    runs = {}
    for chamber in ("iso6358", "iso6358-python"):
        rec = _Pressures()
        g = walk.gait_replay(results, 10, params=p, chamber=chamber, recorder=rec)
        runs[chamber] = (np.array(rec.p), np.array(rec.drawn), g.distance_m)
    (pa, da, xa), (pb, db, xb) = runs["iso6358"], runs["iso6358-python"]
    assert pa.shape[0] >= 10 * 40 and xa > 0.5
    np.testing.assert_allclose(pa + P.supply.atmosphere_Pa, pb + P.supply.atmosphere_Pa, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(da, db, rtol=1e-12, atol=1e-30)
    assert xa == pytest.approx(xb, rel=1e-12)
