"""The valve-true stage (phr_sim.optimal.valve_stage): its answer is a program, replayed exactly."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from phr_sim.errors import ParameterError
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
    simulation of the same program (CVODES, the shared law) reaches the stop within 0.5 ms of
    the NLP's predicted arrival and the angle agrees to 0.05 deg over the stroke."""
    r = stage2
    prog = Program.of_valve_program(r.program, ("lf_thigh",))
    for a in r.program.actions:
        assert prog.level(f"lf_thigh_{a.port}", a.start_s) == a.level_Pa
    rig = vs._rig(r.stage, params=vs.DEFAULT)
    sol, t_stop = vs.simulate(rig, r.program.regulators_Pa[0], 1.0)
    assert abs(t_stop - r.t_stop_s) < 5e-4
    t = np.linspace(0.0, min(t_stop, r.t_stop_s), 50)
    assert np.max(np.abs(np.degrees(sol.sol(t)[0] - r.state(t)[0]))) < 0.05


def _lsoda(rig, level: float, t_end: float):
    """The simulation as scipy's LSODA integrates it (rtol 1e-9, atol 1e-10, steps of at most 2 ms,
    a Python callback per rate): the same rates, held while on the start stop and pushed against
    it, the stop an event. The reference :func:`vs.simulate` was measured against."""
    from scipy.integrate import solve_ivp

    st = rig.st
    free_f, held_f = vs._compiled_rates(rig)
    port = level + rig.p_atm

    def rhs(t, y):
        d = np.asarray(free_f(y, port), float).ravel()
        if (y[0] - st.theta_start) * st.direction <= 0.0 and d[1] * st.direction <= 0.0:
            d = np.asarray(held_f(y, port), float).ravel()
        return d

    def reached(t, y):
        return (y[0] - st.theta_end) * st.direction

    reached.terminal = True
    sol = solve_ivp(rhs, (0.0, t_end), list(rig.x0), method="LSODA", events=[reached], dense_output=True,
                    rtol=1e-9, atol=1e-10, max_step=2e-3)
    return sol, (float(sol.t_events[0][0]) if sol.t_events[0].size else None)


@pytest.mark.parametrize("number, passive, level, t_end", [(1, (), 0.15e6, 0.1), (1, (), 0.21e6, 3.0),
                                                           (4, ("f",), 0.8e6, 0.3), (4, (), 0.475e6, 0.3)])
def test_the_simulation_agrees_with_lsoda(number, passive, level, t_end):
    """:func:`vs.simulate` (CVODES inside CasADi, its output a Hermite interpolant) against scipy's
    LSODA with the same law (:func:`_lsoda`) on the paper's robot: the shank lift (held on its
    start stop while its knee cap vents from the stance hold) at the valve's minimum, too slow for
    its budget, and at 0.21 MPa over 3 s (held on its end stop past the arrival), the
    passive push, and a push too slow to arrive: the same stop (within 1e-8 s; measured at most
    6.3e-10) or none, every state within 2e-6 of its largest magnitude over the stroke and over
    the dead volume's fill (the first ms; measured at most 1.6e-6, the charged shank lift's driving
    pressure 7 ms into its fill, 0.5 Pa; elsewhere 1e-7: the interpolant's error, LSODA's own
    against a Radau reference at rtol 1e-12 is about 5e-9)."""
    rig = vs._rig(vs._stage(number, params=vs.DEFAULT, inertia="links"), params=vs.DEFAULT, passive=passive)
    ref, ref_stop = _lsoda(rig, level, t_end)
    sol, t_stop = vs.simulate(rig, level, t_end)
    assert (t_stop is None) == (ref_stop is None)
    if t_stop is not None:
        assert abs(t_stop - ref_stop) < 1e-8
        assert sol.t[-1] == t_stop and sol.x[0, -1] == pytest.approx(rig.st.theta_end, abs=1e-12)
    end = t_stop if t_stop is not None else t_end
    scale = np.maximum(np.max(np.abs(ref.sol(np.linspace(0.0, end, 1001))), axis=1), 1e-12)[:, None]
    for t in (np.linspace(0.0, end, 1001), np.linspace(0.0, 1e-3, 201)):
        assert np.max(np.abs(sol.sol(t) - ref.sol(t)) / scale) < 2e-6


def test_twin_follows_the_prediction_over_the_whole_stroke(stage2):
    """The twin's rig replays the program within 0.5 % of the range from the start to the predicted
    arrival (issue 15's rig target), arrives within 1.5 ms (measured 1.0 ms early, the rod
    chamber's 0.15 MPa charge vented alike in both) and at the predicted impact speed within 5 %;
    after the stop only the rod's rebound off its end stop (not in the optimiser's plastic stop) is
    left."""
    from phr_sim.analysis import acceptance
    from phr_sim.twin import stage as twin_stage

    rep = twin_stage.stage_replay(stage2)
    assert rep.max_error_deg <= acceptance.VALVE_STAGE_TOLERANCE * rep.range_deg, rep.max_error_deg
    assert acceptance.valve_stage_passes(rep)
    assert abs(rep.t_stop_s - rep.t_stop_predicted_s) < 1.5e-3
    assert abs(rep.impact_speed_m_s / rep.impact_speed_predicted_m_s - 1.0) < 0.05
    assert rep.after_stop_error_deg < 0.02 * rep.range_deg


@dataclass(frozen=True)
class _Simulated(vs.ValveStageResult):
    """A ``hold`` program at a fixed level with the OCP's model integrated by :func:`vs.simulate`
    as its prediction (no NLP solve): what the twin's replay is compared with."""

    sim: object = None

    def state(self, t):
        return self.sim.sol(np.minimum(np.atleast_1d(np.asarray(t, float)), self.t_stop_s))


def _hold_program(st, level: float, end: float) -> vs.ValveProgram:
    actions = (vs.ValveAction(st.drive, 0.0, end, level, 0), vs.ValveAction(st.brake, 0.0, end, 0.0, None))
    return vs.ValveProgram(actions, (level,), 0.1, ())


def test_push_model_follows_the_free_hexapod_on_the_closed_gait_design():
    """Stage 4 of the closed-gait design (tripod loads equal, 0.7 s push): the OCP's model (the
    one-angle stance model with the feet rolling, ``stage(4, feet="rolling")``) under the ``hold``
    program at 0.2 MPa against the free hexapod replaying it: within 0.5 % of the range over the
    whole stroke (measured 0.15 %; with pinned feet, the paper's eq. 12, 8.8 %); the twin's rod
    comes within 1 mm of its stop (its arrival) 4 ms before the prediction's angle reaches it, at
    the predicted speed within 5 % (0.219 against 0.222 m/s)."""
    from phr_sim.params import Params
    from phr_sim.robot.strokes import stage
    from phr_sim.twin import stage as twin_stage

    p = Params.load("closed_gait")
    st = stage(4, params=p, feet="rolling")
    level = 0.2e6
    sol, t_stop = vs.simulate(vs._rig(st, params=p), level, 2.0)
    end = t_stop + vs.SETTLE_S
    res = _Simulated(st, "gas", True, "", "hold", _hold_program(st, level, end), tf_s=end, t_stop_s=t_stop,
                     omega_stop=float(sol.sol(t_stop)[1]), brake_start_Pa=vs.brake_charge_Pa(4, params=p), sim=sol)
    rep = twin_stage.stage_replay(res, params=p)
    assert rep.max_error_deg <= 0.005 * rep.range_deg, rep.max_error_deg / rep.range_deg
    assert 0.0 < t_stop - rep.t_stop_s < 6e-3
    assert abs(rep.impact_speed_m_s / rep.impact_speed_predicted_m_s - 1.0) < 0.05


@pytest.mark.parametrize("name, level, front, lifts", [("paper", 0.515e6, 4.0, (0.20, 0.24)), ("closed_gait", 0.2e6, None, None)])
def test_the_push_holds_where_the_feet_hold(name, level, front, lifts):
    """The one-angle model's push (feet planted) asks of the floor: on the closed-gait design every
    foot at most 0.62 of its load in friction over the stroke, within the twin's friction 1 (the
    twin follows to 0.15 %); on the paper's robot at 0.515 MPa the front foot 4.5 times its load
    and more from 20 ms, and none of it from 0.22 s (the acceleration's pitch lifts it), so the
    twin's front foot slips and the stroke departs from the prediction (27.9 %, docs/gpm.md); the
    middle and rear feet need at most 0.80 and 0.59."""
    from phr_sim.params import Params
    from phr_sim.robot.strokes import stage

    p = Params() if name == "paper" else Params.load(name)
    rig = vs._rig(stage(4, params=p, feet="rolling"), params=p)
    sol, t_stop = vs.simulate(rig, level, 2.0)
    t = np.linspace(0.02, t_stop, 200)
    mu = vs.foot_traction(rig, sol.sol(t), params=p)
    assert max(float(np.max(mu[leg])) for leg in ("rm", "lr")) < 0.85
    if front is None:
        assert float(np.max(mu["lf"])) < 0.65 < p.foot.friction
    else:
        assert float(np.min(mu["lf"])) > front * p.foot.friction
        assert lifts[0] < float(t[np.argmax(np.isinf(mu["lf"]))]) < lifts[1]


@pytest.fixture(scope="module")
def paper_passive_push():
    """The paper's robot's push with its front leg passive (``valve_gait.push_of``'s choice)."""
    return vs.optimise_valve(4, passive=("f",))


def test_a_push_whose_front_foot_lifts_is_solved_without_the_front_leg(paper_passive_push):
    """On the paper's robot every leg pushing lifts the front foot (push_slip says so, from the
    simulation as from the answer); with the front leg passive the push needs about 0.79 MPa on
    the two others within the same 0.3 s, and their feet stay within friction 1 while the front
    foot carries load (0.44 and 0.40 of it at most). Its program vents the front leg's driving
    chamber: the action on ``roles ("f",)``, and the pushing one on the two others."""
    res = paper_passive_push
    assert res.feasible and res.passive == ("f",) and res.program.dwell_ok()
    assert "lf foot needs a lift" in vs.simulated_push_slip() and "lf" in vs.push_slip(vs.optimise_valve(4))
    assert vs.simulated_push_slip(("f",)) == "" and vs.push_slip(res) == ""
    drive = res.driving_action()
    assert drive.roles == ("m", "r") and 0.75e6 < drive.level_Pa < 0.8e6
    assert res.t_stop_s <= vs.DEFAULT.gait.stage_times_s[3] * (1.0 + 1e-6)
    vent = [a for a in res.program.actions if a.port == res.stage.drive and a.regulator is None]
    assert [(a.roles, a.level_Pa) for a in vent] == [(("f",), 0.0)]
    with pytest.raises(ParameterError, match="passive legs"):
        vs.optimise_valve(2, passive=("f",))
    with pytest.raises(ParameterError, match="passive legs"):
        vs.optimise_valve(4, passive=("f", "m", "r"))


def test_the_twin_follows_the_push_without_its_front_leg(paper_passive_push):
    """The free hexapod replaying the paper's robot's push with its front leg passive follows the
    prediction to 2.3 % of the range over the whole stroke (every leg pushing: 27.9 %, its front
    foot dragged), and draws the predicted gas to 0.5 %. The statics the choice rests on hold
    there: the floor's forward force on each pushing foot mid-push (0.1 s) within 10 N of the
    twin's contact forces (the passive front foot's within 10 N of none), its load within 10 N;
    the passive leg's vented driving chamber within ``PASSIVE_CHAMBER_PA`` of atmosphere."""
    import mujoco

    from phr_sim.twin import stage as twin_stage

    res = paper_passive_push
    rep = twin_stage.stage_replay(res)
    assert rep.max_error_deg <= 0.025 * rep.range_deg, rep.max_error_deg / rep.range_deg
    assert rep.gas_kg == pytest.approx(res.gas_kg, rel=5e-3)

    seen, vented = {}, []

    def record(t, twin, pneumatics, prediction):
        vented.append(float(pneumatics.gauge()[pneumatics.names.index("lf_thigh_rod")]))
        if not seen and t >= 0.1:
            m, d = twin.model, twin.data
            for i in range(d.ncon):
                c = d.contact[i]
                for leg in ("lf", "rm", "lr"):
                    g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{leg}_foot")
                    if g in (c.geom1, c.geom2):
                        f = np.zeros(6)
                        mujoco.mj_contactForce(m, d, i, f)
                        seen[leg] = (1.0 if c.geom2 == g else -1.0) * (c.frame.reshape(3, 3).T @ f[:3])

    twin_stage.stage_replay(res, recorder=type("R", (), {"frame": staticmethod(record)})())
    rig = vs._rig(res.stage, params=vs.DEFAULT, passive=res.passive)
    forces = vs.push_foot_forces(rig, res.state(np.array([0.1])))
    for leg in ("rm", "lr"):
        assert float(forces[leg][0][0]) == pytest.approx(seen[leg][0], abs=10.0)
        assert float(forces[leg][1][0]) == pytest.approx(seen[leg][2], abs=10.0)
    assert abs(float(forces["lf"][0][0])) < 10.0 and abs(seen.get("lf", np.zeros(3))[0]) < 10.0
    # the passive leg's vented driving chamber, which the model takes at atmosphere, stays near it
    assert max(abs(p) for p in vented) <= vs.PASSIVE_CHAMBER_PA


def test_an_action_on_some_legs_reaches_only_their_cylinders():
    """``Program.of_valve_program``: an action with ``roles`` commands the cylinders of those legs
    (a leg's role is its name's second letter), one without them every cylinder."""
    prog = vs.ValveProgram((vs.ValveAction("rod", 0.0, 0.3, 0.7e6, 0, ("m", "r")), vs.ValveAction("rod", 0.0, 0.3, 0.0, None, ("f",)),
                            vs.ValveAction("cap", 0.0, 0.3, 0.0, None)), (0.7e6,), 0.1, ())
    out = Program.of_valve_program(prog, ("lf_thigh", "rm_thigh", "lr_thigh"))
    assert [out.level(f"{leg}_thigh_rod", 0.1) for leg in ("lf", "rm", "lr")] == [0.0, 0.7e6, 0.7e6]
    assert all(out.times[f"{leg}_thigh_cap"] == [0.0] for leg in ("lf", "rm", "lr"))


@pytest.mark.parametrize("passive", ["f", 1, (1,)])
def test_passive_legs_that_are_not_roles_are_refused(passive):
    """``passive`` is a tuple (or list) of roles: anything else is one clear error, not a hash's."""
    with pytest.raises(ParameterError, match="passive legs"):
        vs.optimise_valve(4, passive=passive)


def test_the_predicted_state_is_defined_at_every_time_phase_ends_included(paper_passive_push):
    """``ValveStageResult.state`` at the arrival on the stop (where the stroke phase ends and the
    at-stop phase starts, linked to round-off) is on the stop, not an unset value."""
    res = paper_passive_push
    x = res.state(np.array([res.t_stop_s, *(ph.t0 for ph in res.solution.phases), res.tf_s]))
    assert np.isfinite(x).all() and (x[[2, 3, 4, 5]] > 0.0).all()
    assert x[0, 0] == pytest.approx(res.stage.theta_end, abs=1e-6)


def test_a_push_solved_from_another_hold_is_replayed_from_it():
    """A push solved from a thigh-cap hold its gait's setting gives (0.25 MPa here, as a set of
    settings without the valve's 0.15 MPa minimum gives it) is replayed from that hold: the
    closed-gait design's twin then follows it within 2 % of the range (measured 0.15 %; settled at
    the home keyframe's 0.15 MPa instead, 6.9 % of an earlier answer), on the predicted gas within
    1 % (measured 0.93 %: the ladder's third mesh solves it at 0.2017 MPa, docs/gpm.md "Solve
    time"; the first mesh's 0.2217 MPa answer drew 5.7 % more and agreed to 0.5 %)."""
    from phr_sim.params import Params
    from phr_sim.twin import stage as twin_stage

    p = Params.load("closed_gait")
    res = vs.optimise_valve(4, params=p, hold_Pa=0.25e6)
    rep = twin_stage.stage_replay(res, params=p)
    assert res.feasible and rep.max_error_deg <= 0.02 * rep.range_deg, rep.max_error_deg / rep.range_deg
    assert rep.gas_kg == pytest.approx(res.gas_kg, rel=1e-2)


def test_the_push_forces_take_the_strokes_own_acceleration(paper_passive_push):
    """valve_stage.push_foot_forces evaluates the joint's acceleration for all states at once;
    it is the stroke's rate of ``_rates`` state by state (the joint model under the legs' mean net
    pressure), to 1e-12, and zero where the joint is held: the floor's forces are those of
    statics.tripod_foot_forces at that acceleration, bit for bit."""
    from phr_sim.robot import statics

    res = paper_passive_push
    rig, xs, moving = vs._sampled_push(res, params=vs.DEFAULT)
    port = res.driving_action().level_Pa + rig.p_atm
    free_rates = vs._compiled_rates(vs._law(rig))[0]
    alpha = np.array([float(free_rates(xs[:, i], port)[1]) if moving[i] else 0.0 for i in range(xs.shape[1])])
    assert moving.any() and not moving.all()
    forces = vs.push_foot_forces(rig, xs, moving=moving)
    pushing, passive, p_net = vs._net_pressures(rig, xs)
    torque = rig.A_d * np.abs([rig.st.lever(th) for th in xs[0]])
    offsets = {leg: torque * (passive if leg[1] in rig.passive else pushing) - torque * p_net for leg in forces}
    ref = statics.tripod_foot_forces(xs[0], xs[1], alpha, feet=rig.st.feet, torque_offsets=offsets)
    for leg in forces:
        np.testing.assert_allclose(forces[leg], ref[leg], rtol=1e-12, atol=1e-9)


def test_a_fixed_level_stroke_is_its_simulation():
    """With the level fixed the ``hold`` program is determined: :func:`vs.simulated_stage` gives its
    gas without an NLP, within the collocation's error of the NLP's at the same level (measured
    0.0-1.0 % on the paper's swing stages from their charged braking chambers, the shank lift the
    farthest), and says why a level that cannot meet the limits cannot (the shank lift at the
    valve's minimum: its knee cap, charged to the stance hold, vents too slowly)."""
    for number in (1, 2, 3):
        res = vs.optimise_valve(number)
        sim = vs.simulated_stage(number, res.program.regulators_Pa[0])
        assert sim.fault == "" and sim.gas_kg == pytest.approx(res.gas_kg, rel=0.015), number
        assert np.asarray(sim.end_state)[0] == pytest.approx(res.stage.theta_end, abs=1e-9)
    assert "does not reach its stop" in vs.simulated_stage(1, vs.DEFAULT.valve.p_min_Pa).fault
    assert vs.brake_charge_Pa(1) == pytest.approx(0.55e6) and vs.brake_charge_Pa(2) == vs.DEFAULT.valve.p_min_Pa


def test_the_landing_knees_charge_is_the_fill_of_their_cap():
    """:func:`vs.charge_gas_kg`: the knee cap from the shank lower's end state to the stance hold,
    the stage's law held on its stop (CVODES), against scipy's LSODA fill of the same still chamber
    (:func:`vs._filled`) to 1e-4; nothing where the hold is below the chamber."""
    res = vs.optimise_valve(3)
    x_end = res.state(res.tf_s)[:, 0]
    charge = vs.charge_gas_kg(3, x_end, 0.56e6)
    rig = vs._rig(res.stage, params=vs.DEFAULT)
    V, _ = rig.volumes(float(res.stage.model.length(res.stage.theta_end)))
    _, m = vs._filled(vs.MPA * x_end[2], 1e-3 * x_end[3], V, 0.56e6 + rig.p_atm, vs.CHARGE_S, params=vs.DEFAULT)
    assert charge > 0.0 and charge == pytest.approx(m - 1e-3 * x_end[3], rel=1e-4)
    assert vs.charge_gas_kg(3, x_end, 0.5 * (vs.MPA * x_end[2] - rig.p_atm)) == 0.0


def test_a_stage_starts_from_its_own_robots_charge():
    """A stage's braking start is its robot's, whatever its joint model reads: the closed-gait
    design's shank lift from that design's knee hold (the tripod rule on its own trunk mass, 0.55
    MPa), not the one of the stage's model parameters (which keep the default trunk: 0.40 MPa), and
    its rig replay settles the knee cap there and follows the prediction."""
    from phr_sim.params import Params
    from phr_sim.robot.statics import tripod_holds
    from phr_sim.twin import stage as twin_stage

    p = Params.load("closed_gait")
    res = vs.optimise_valve(1, params=p)
    assert res.brake_start_Pa == pytest.approx(tripod_holds(params=p)["lf_shank_cap"]) == pytest.approx(vs.brake_charge_Pa(1, params=p))
    assert tripod_holds(params=res.stage.params)["lf_shank_cap"] != pytest.approx(res.brake_start_Pa)
    rep = twin_stage.stage_replay(res, params=p)
    assert rep.max_error_deg <= 0.005 * rep.range_deg


def test_a_braking_start_no_regulator_serves_is_refused():
    """The rig's settle is checked against the program's regulators, the stance holds and the hold
    the stage was solved from (``hold_Pa``, None here): a braking start that none of them serves
    (0.3337 MPa) is refused before the twin runs, naming the chamber; the stage's own start (the
    knee hold) passes."""
    from dataclasses import replace

    from phr_sim.errors import ParameterError
    from phr_sim.twin import stage as twin_stage

    res = vs.optimise_valve(1)
    odd = replace(res, brake_start_Pa=0.3337e6)
    with pytest.raises(ParameterError, match="shank_cap at t = 0.0000 s: 0.3337 MPa is no supply level in use"):
        twin_stage.stage_replay(odd)
    rep = twin_stage.stage_replay(res)
    assert rep.max_error_deg <= 0.005 * rep.range_deg


def test_a_stroke_whose_integration_fails_runs_again_with_shorter_steps():
    """The paper's shank lower at 0.1975 MPa, simulated 0.1 % past its budget (the fixed-level
    check's span): CVODES's corrector fails near the stop with :data:`vs.SIM_OPTIONS`, so the run is
    made again with :data:`vs.CAREFUL_SIM_OPTIONS`, and it agrees with LSODA as every stroke does
    (the stop within 1e-8 s, the states within 2e-6 of their magnitude)."""
    rig = vs._rig(vs._stage(3, params=vs.DEFAULT, inertia="links"), params=vs.DEFAULT)
    level, span = 0.1975e6, 0.1 * (1.0 + vs.CHECK_RTOL)
    with pytest.raises(RuntimeError, match="CV_CONV_FAILURE"):
        vs._simulators(vs._law(rig)).stroke(x0=rig.x0, p=[level + rig.p_atm, span])
    sol, t_stop = vs.simulate(rig, level, span)
    ref, ref_stop = _lsoda(rig, level, span)
    assert t_stop is not None and abs(t_stop - ref_stop) < 1e-8
    t = np.linspace(0.0, t_stop, 1001)
    scale = np.maximum(np.max(np.abs(ref.sol(t)), axis=1), 1e-12)[:, None]
    assert np.max(np.abs(sol.sol(t) - ref.sol(t)) / scale) < 2e-6


def test_a_stroke_no_level_makes_in_time_is_infeasible_by_its_simulation():
    """With the stage times at 1 us the budget is the valve's 0.1 s, and the push does not reach
    its stop in it even at the valve's maximum: infeasible at once, saying so, not a solver's
    'no solution' after five meshes."""
    from phr_sim.params import with_overrides

    p = with_overrides(vs.DEFAULT, {"gait": {"stage_times_s": [1e-6] * 4}})
    res = vs.optimise_valve(4, params=p)
    assert not res.feasible and "even at the valve's maximum 0.8 MPa the stroke does not reach its stop within its 0.100 s" in res.reason
    assert res.solve_time_s < 1.0


def test_a_fixed_level_no_mesh_solves_is_read_off_its_simulation():
    """The paper's shank lower at 0.45 MPa from a rod held at 0.56 MPa: IPOPT stalls on every mesh,
    but with the level fixed the stroke is determined and its simulation meets the limits, so the
    result is the simulated program (``solved_by``): its gas that of :func:`vs.simulated_stage`
    within 0.1 % (measured 0.07 %), its dwell the valve's, and the twin's rig follows it within
    0.5 % of the range (measured 0.18 %) on the same gas within 1 %."""
    from phr_sim.twin import stage as twin_stage

    res = vs.optimise_valve(3, level_Pa=0.45e6, hold_Pa=0.56e6)
    assert res.feasible and res.solved_by == "simulation" and res.as_dict()["solved_by"] == "simulation"
    assert res.solution.attempts and all("Maximum_Iterations_Exceeded" in a for a in res.solution.attempts)
    assert res.gas_kg == pytest.approx(vs.simulated_stage(3, 0.45e6, hold_Pa=0.56e6).gas_kg, rel=1e-3)
    assert res.program.dwell_ok() and res.program.regulators_Pa == (0.45e6,)
    rep = twin_stage.stage_replay(res)
    assert rep.max_error_deg <= 0.005 * rep.range_deg and rep.gas_kg == pytest.approx(res.gas_kg, rel=1e-2)
