"""Open-loop replay of the optimised pressures in MuJoCo: the paper's ADAMS check, automated.

The optimiser's pressure traces go through the valve (:func:`phr_sim.pneumatics.valve.shape`: levels, limits,
the 0.1 s minimum action time) into a chamber model (:class:`phr_sim.pneumatics.valve.ChamberSim`, ISO 6358 or
the first-order lag) whose pressure MuJoCo's cylinder actuators apply. Nothing closes a loop: what
the twin does with the commands is the result.

Two experiments:

* :func:`stage_replay`: one stage on the single-leg rig (trunk welded; the parent joint locked,
  as the analytic swing model holds it) or, for stage 4, on the free hexapod with one tripod
  pushing and the other carried, lifted; MuJoCo against the optimiser's predicted angle.
* :func:`gait_replay`: the tripod gait on the free hexapod: while tripod A (lf, rm, lr) pushes the
  body (stage 4), tripod B (rf, lm, rr) lifts, swings and places (stages 1-3), then they swap.
  With the paper's geometry the landing tripod is short of the ground (docs/paper-errata.md); the trunk's drop
  and the touchdown speed are measured, not hidden.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from phr_sim.errors import Infeasible
from phr_sim.optimal import stages
from phr_sim.optimal.valve_gait import ValveGait, optimise_valve_gait
from phr_sim.optimal.valve_stage import ROLES, Objective, ValveStageResult
from phr_sim.params import DEFAULT, Params
from phr_sim.pneumatics import valve as pneumatics_valve
from phr_sim.pneumatics.program import Program, check_program, valves_needed
from phr_sim.robot import kinematics
from phr_sim.robot.actions import ACTIONS, TRIPOD_A, TRIPOD_B, action, tripods
from phr_sim.robot.statics import (
    landing_time,
    round_pressure,
    tripod_holds,
    tripod_load_shares,
)

#: Simulation time between two recorded frames (s): 100 Hz, ten frames per valve action.
FRAME_S = 0.01


def valve_levels(results, *, params: Params = DEFAULT) -> tuple[float, ...]:
    """The supply levels the optimised stages need: each stage's pressure averaged over every
    minimum-action window, rounded up to ``valve.level_step_Pa`` (the duplex regulators of Sec. 2)."""
    window = params.valve.min_action_time_s
    out = set()
    for r in results:
        if not r.feasible:
            continue
        edges = np.arange(0.0, r.tf_s + 1e-12, window)
        edges = np.append(edges[edges < r.tf_s - 1e-9], r.tf_s)
        traces = [r.pressure]
        if r.push == "thigh+knee":
            traces = [tr for share in tripod_load_shares(params=params).values()
                      for tr in _push_traces(r, 3.0 * share, params=params).values()]
        for trace in traces:
            for a, b in zip(edges[:-1], edges[1:]):
                mean = float(np.mean(trace(np.linspace(a, b, 21))))
                if r.push == "thigh+knee" and mean <= 0.0:
                    continue  # a chamber exhausted over this window needs no level
                mean = float(np.clip(mean, params.valve.p_min_Pa, params.valve.p_max_Pa))
                out.add(min(round_pressure(mean, params.valve.level_step_Pa), params.valve.p_max_Pa))
    return tuple(sorted(out)) or params.valve.levels_Pa


def _push_traces(result, scale: float, *, params: Params) -> dict[str, Callable]:
    """A coordinated push's chamber pressures (gauge Pa, functions of time) for a leg carrying
    ``scale`` times the model's third of the load: the thigh's rod pressure, and the knee's signed
    cap-equivalent pressure split into its cap (positive part) and rod chamber (negative part over
    the area ratio), all scaled by ``scale`` (the trunk's weight and inertia dominate each leg's
    load, and the push's equations are linear in it)."""
    ratio = params.cylinder.cap_area_m2 / params.cylinder.rod_area_m2
    return {"thigh_rod": lambda t: scale * result.pressure(t),
            "shank_cap": lambda t: scale * np.clip(result.knee_pressure(t), 0.0, None),
            "shank_rod": lambda t: scale * np.clip(-result.knee_pressure(t) * ratio, 0.0, None)}


def push_schedules(result, levels, *, params: Params = DEFAULT) -> dict[str, dict[str, pneumatics_valve.Schedule]]:
    """The valve schedules of a coordinated push, by hip position (``"f"``, ``"m"``, ``"r"``) and
    chamber (``"thigh_rod"``, ``"shank_cap"``, ``"shank_rod"``): each leg's traces scaled by three
    times its share of the tripod's load (:func:`tripod_load_shares`), shaped as a stage's driving
    chamber is (:func:`shaped`; the knee chambers to the nearest level: they brake a fold that the
    load drives, where more pressure is not the safe side)."""
    t = np.linspace(0.0, max(result.tf_s, params.valve.min_action_time_s), 201)
    tt = np.minimum(t, result.tf_s)
    out = {}
    for pos, share in tripod_load_shares(params=params).items():
        out[pos] = {chamber: pneumatics_valve.shape(t, np.clip(trace(tt), 0.0, params.valve.p_max_Pa), levels, params=params,
                                                   rounding="up" if chamber == "thigh_rod" else "nearest")
                    for chamber, trace in _push_traces(result, 3.0 * share, params=params).items()}
    return out


def _trace(result, *, params: Params) -> tuple[np.ndarray, np.ndarray]:
    tf = result.tf_s
    t = np.linspace(0.0, max(tf, params.valve.min_action_time_s), 201)
    return t, result.pressure(np.minimum(t, tf))


def shaped(result, levels, *, params: Params = DEFAULT) -> pneumatics_valve.Schedule:
    """The valve schedule of a stage's driving chamber: its optimised pressure (the positive part
    of a double-acting one), held to the minimum action time."""
    t, p = _trace(result, params=params)
    return pneumatics_valve.shape(t, np.clip(p, 0.0, params.valve.p_max_Pa), levels, params=params, rounding="up")


def braking(result, levels, *, params: Params = DEFAULT) -> pneumatics_valve.Schedule | None:
    """The braking chamber's schedule of a double-acting stage (None for one-sided actuation): the
    negative part of the signed pressure, which is in driving-chamber equivalent, converted to the
    braking chamber's own pressure by the ratio of the piston areas."""
    if result.actuation != "double":
        return None
    t, p = _trace(result, params=params)
    ratio = result.stage.brake_ratio(params=params)
    return pneumatics_valve.shape(t, np.clip(-p / ratio, 0.0, params.valve.p_max_Pa), levels, params=params, rounding="up")


def program_schedule(result: ValveStageResult, levels, *, params: Params = DEFAULT) -> pneumatics_valve.Schedule:
    """The valve-true stage's driving action as a schedule, exactly as optimised: its level from 0
    to the action's end (no shaping, no rounding; ``levels`` are the gait's regulator settings)."""
    return _action_schedule(result.driving_action(), result, levels)


def _action_schedule(act, result: ValveStageResult, levels) -> pneumatics_valve.Schedule:
    """One valve action of ``result``'s program as a schedule: its level from its start to its end."""
    return pneumatics_valve.Schedule(np.array([act.start_s, act.end_s]), np.array([act.level_Pa]), (), 0.0, 0.0,
                                     tuple(levels), result.program.min_dwell_s)


@dataclass(frozen=True)
class GaitLayout:
    """Where the four actions sit in one step of :func:`gait_program`, and their valve schedules."""

    step_s: float
    windows: dict  # action -> (start, end) within the step, s
    schedules: dict  # stage number -> valve.Schedule of the driving chamber
    brakes: dict  # stage number -> valve.Schedule of the braking chamber, or None (one-sided)
    levels_Pa: tuple
    #: The push's kind ([gait] push) and, for "thigh+knee", its schedules by hip position and
    #: chamber (:func:`push_schedules`), which replace ``schedules[4]`` for the stance legs.
    push: str = "thigh"
    push_legs: dict = field(default_factory=dict)
    #: The stance holds (chamber -> gauge Pa) where a valve-true gait serves them from its
    #: regulators (:class:`phr_sim.optimal.valve_gait.ValveGait`); None: :func:`tripod_holds`.
    holds_Pa: dict | None = None
    formulation: str = "paper"
    #: The supply levels the program may command (:func:`check_program`), set by the builder:
    #: :func:`program_levels` of a shaped gait; a valve-true gait's regulators and nothing else.
    supply_levels_Pa: tuple = ()

    @property
    def stage_levels_Pa(self) -> dict:
        """Action -> the levels its shaped schedule applies (gauge Pa)."""
        return {action(n).name: tuple(float(x) for x in s.levels) for n, s in self.schedules.items()}


def gait_layout(results: dict[int, stages.StageResult], *, params: Params = DEFAULT, levels=None) -> GaitLayout:
    """The step's timing: each swing stage gets a slot of at least the valve's minimum action time;
    the push waits until the trunk has come down on the new tripod (:func:`landing_time`), and the
    shank lower ends with the push (not before it), so the swinging tripod touches down as the
    stance tripod stops moving the body. Stages of the paper's formulation are shaped through the
    valve (:func:`shaped`); valve-true ones (:func:`valve_gait_layout`) keep their programs."""
    levels = valve_levels(list(results.values()), params=params) if levels is None else tuple(levels)
    return replace(_layout(results, {n: shaped(results[n], levels, params=params) for n in (1, 2, 3, 4)},
                           {n: braking(results[n], levels, params=params) for n in (1, 2, 3, 4)}, levels, params=params),
                   supply_levels_Pa=program_levels(levels, params=params))


def valve_gait_layout(gait: ValveGait, *, params: Params = DEFAULT) -> GaitLayout:
    """:func:`gait_layout` of the valve-true gait: each stage's program as it was optimised
    (:func:`program_schedule`; the braking ports vent), on the gait's regulators, the stance holds
    at the settings that serve them. A push with passive legs (``ValveStageResult.passive``) gives
    each stance leg its own thigh rod schedule by hip position (``push_legs``): the pushing legs'
    level, the passive legs' vent."""
    if not gait.feasible:
        raise Infeasible(f"the gait has no valve program: {gait.reason}")
    levels = gait.regulators_Pa
    push = gait.stages[4]
    legs = {}
    if push.passive:
        rod = [a for a in push.program.actions if a.port == push.stage.drive]
        legs = {role: {f"thigh_{push.stage.drive}": _action_schedule(next(a for a in rod if a.serves(role)), push, levels)}
                for role in ROLES}
    return replace(_layout(gait.stages, {n: program_schedule(gait.stages[n], levels, params=params) for n in (1, 2, 3, 4)},
                           dict.fromkeys((1, 2, 3, 4)), levels, params=params),
                   holds_Pa=dict(gait.holds_Pa), formulation="valve", push_legs=legs, supply_levels_Pa=tuple(levels))


def valve_gait_plan(*, params: Params = DEFAULT, regulators: int | None = None, levels_Pa: tuple[float, ...] | None = None,
                    objective: Objective = "gas", require: bool = True) -> tuple[ValveGait, GaitLayout | None]:
    """The valve-true gait (:func:`optimise_valve_gait` on at most ``regulators`` settings, or on
    the fixed ``levels_Pa``) and its step's layout (:func:`valve_gait_layout`). An infeasible gait
    raises :class:`Infeasible`, or with ``require=False`` comes without a layout (None), for a
    caller that reports it."""
    gait = optimise_valve_gait(params=params, regulators=regulators, objective=objective, levels_Pa=levels_Pa)
    if not gait.feasible and not require:
        return gait, None
    return gait, valve_gait_layout(gait, params=params)


def _layout(results, sched: dict, brakes: dict, levels, *, params: Params) -> GaitLayout:
    slot = [max(float(sched[n].switch_times[-1]), params.valve.min_action_time_s) for n in (1, 2, 3)]
    push = float(sched[4].switch_times[-1])
    wait = max(slot[0], math.ceil(landing_time(params=params) / FRAME_S - 1e-9) * FRAME_S)  # on a frame
    lower = max(slot[0] + slot[1], wait + push - slot[2])
    windows = {"shank_lift": (0.0, slot[0]), "thigh_swing": (slot[0], slot[0] + slot[1]),
               "shank_lower": (lower, lower + slot[2]), "thigh_push": (wait, wait + push)}
    legs = push_schedules(results[4], levels, params=params) if results[4].push == "thigh+knee" else {}
    return GaitLayout(max(wait + push, lower + slot[2]), windows, sched, brakes, levels, results[4].push, legs)


def step_actions(layout: GaitLayout, results) -> list[dict]:
    """One step of a valve-true gait as its actions, in time order: per stage the tripod that
    runs it, the chamber, the legs by hip position it commands (``roles``, empty: all) and each
    valve action at its place in the step (s; each at least the valve's minimum action time, the
    last staying on), level and regulator as optimised."""
    out = []
    for a in ACTIONS:
        start = layout.windows[a.name][0]
        for act in results[a.stage].program.actions:
            # each stage was solved at its setting exactly (valve_gait): the setting is its level
            regulator = None if act.regulator is None else layout.levels_Pa.index(act.level_Pa)
            out.append({"stage": a.stage, "action": a.name, "tripod": a.tripod, "chamber": f"{a.joint}_{act.port}",
                        "roles": list(act.roles), "start_s": start + act.start_s, "end_s": start + act.end_s,
                        "level_MPa": act.level_Pa / 1e6, "regulator": regulator})
    return sorted(out, key=lambda d: (d["start_s"], d["stage"]))


def step_program(layout: GaitLayout, gait: ValveGait, *, params: Params = DEFAULT) -> dict:
    """A valve-true gait's program as ``--json`` prints it: one step's actions
    (:func:`step_actions`), the regulator settings, the minimum action time, the holds, the valves
    the walk's program needs (:func:`valves_needed`, read off two steps of :func:`gait_program`)
    and the step's length."""
    return {"actions": step_actions(layout, gait.stages), "regulators_MPa": [p / 1e6 for p in layout.levels_Pa],
            "min_dwell_s": params.valve.min_action_time_s, "holds_MPa": {k: v / 1e6 for k, v in gait.holds_Pa.items()},
            "valves": list(valves_needed(gait_program(layout, 2, params=params))), "step_s": layout.step_s}


def action_windows(layout: GaitLayout, steps: int) -> list[tuple[str, float, float]]:
    """Every action of ``steps`` steps of :func:`gait_program` as ``(label, start_s, end_s)``, in
    time order: ``("step 1: shank_lift", 0.0, 0.1)``, ..."""
    windows = [(f"step {k + 1}: {name}", k * layout.step_s + a, k * layout.step_s + b)
               for k in range(steps) for name, (a, b) in layout.windows.items()]
    return sorted(windows, key=lambda w: (w[1], w[2]))


def program_levels(levels, *, params: Params = DEFAULT, holds: dict | None = None) -> tuple[float, ...]:
    """The supply levels a program of the gait may use (gauge Pa): the optimised stages' ``levels``,
    the stance holds (``holds``, chamber -> gauge Pa, a regulator each; default :func:`tripod_holds`)
    and the parameter set's regulator levels (``valve.levels_Pa``)."""
    holds = tripod_holds(params=params) if holds is None else holds
    return tuple(sorted(set(float(x) for x in (*levels, *(p for p in holds.values() if p > 0.0), *params.valve.levels_Pa))))


def gait_program(layout: GaitLayout, steps: int, *, params: Params = DEFAULT) -> Program:
    """The valve program of ``steps`` tripod steps laid out by :func:`gait_layout`.

    A step starts with the swinging tripod lifting its shanks (stage 1): the trunk comes down onto
    the other tripod, which landed at the end of the step before (short of the ground with the
    paper's mounting: its gait does not close, docs/paper-errata.md). Only when it has landed does that tripod
    push (stage 4), while the swinging tripod swings its thighs (stage 2) and then lowers its shanks
    (stage 3) to touch down as the push ends. In its slot each valve
    stays open and holds the piston on its stop. Stance knees hold on their stops
    (:func:`tripod_holds`) until the push; in a coordinated push (``layout.push == "thigh+knee"``)
    they then follow the push's schedules (:func:`push_schedules`) and keep their last level
    until the tripod swings. A swinging leg keeps the chamber of its last stroke pressurised at the
    lowest supply level. The assembled program is checked (:func:`check_program`) before it is
    returned.
    """
    sched, brakes, levels, t_step = layout.schedules, layout.brakes, layout.levels_Pa, layout.step_s
    (s2_off, _), (s3_off, _), (wait, _) = (layout.windows[a] for a in ("thigh_swing", "shank_lower", "thigh_push"))
    holds = tripod_holds(params=params) if layout.holds_Pa is None else layout.holds_Pa
    swing_hold = min(levels)
    program = Program()

    def brake(actuator: str, t: float, n: int) -> None:
        if brakes[n] is not None:
            program.schedule(actuator, t, brakes[n], then=0.0)

    for k in range(steps):
        t0 = k * t_step
        stance, swing = tripods(k)
        s1, s2, s3 = t0, t0 + s2_off, t0 + s3_off
        for leg in stance:
            program.hold(f"{leg}_thigh_cap", t0, swing_hold)
            program.hold(f"{leg}_thigh_rod", t0, 0.0)
            program.hold(f"{leg}_shank_cap", t0, holds[f"{leg}_shank_cap"])
            program.hold(f"{leg}_shank_rod", t0, 0.0)
            program.hold(f"{leg}_thigh_cap", t0 + wait, 0.0)
            if layout.push_legs:
                for chamber, sch in layout.push_legs[leg[1]].items():
                    # the knee keeps its last level until the tripod swings; a last segment the
                    # trace cut short is merged into the one before it (Program.schedule)
                    after = swing_hold if chamber == "thigh_rod" else float(sch.levels[-1])
                    program.schedule(f"{leg}_{chamber}", t0 + wait, sch, then=after)
            else:
                program.schedule(f"{leg}_thigh_rod", t0 + wait, sched[4], then=swing_hold)
                brake(f"{leg}_thigh_cap", t0 + wait, 4)
        for leg in swing:
            program.hold(f"{leg}_shank_cap", s1, 0.0)
            program.schedule(f"{leg}_shank_rod", s1, sched[1], then=swing_hold)
            brake(f"{leg}_shank_cap", s1, 1)
            program.hold(f"{leg}_thigh_rod", s1, swing_hold)
            program.hold(f"{leg}_thigh_cap", s1, 0.0)
            program.hold(f"{leg}_thigh_rod", s2, 0.0)
            program.schedule(f"{leg}_thigh_cap", s2, sched[2], then=swing_hold)
            brake(f"{leg}_thigh_rod", s2, 2)
            program.hold(f"{leg}_shank_rod", s3, 0.0)
            program.schedule(f"{leg}_shank_cap", s3, sched[3], then=holds[f"{leg}_shank_cap"])
            brake(f"{leg}_shank_rod", s3, 3)
    check_program(program, layout.supply_levels_Pa, params=params)
    return program


@dataclass(frozen=True, eq=False)
class GaitPrediction:
    """The optimiser's prediction of every joint during the gait of :func:`gait_program`
    (:func:`gait_prediction`): called with a time, ``{joint: (angle, rate)}``; :meth:`many` gives
    the same for an array of times at once (each stage's trajectory interpolated once for all)."""

    results: dict
    step_s: float
    windows: dict
    knee: float
    #: per stage: where it rests after its window, interpolated once
    rest: dict

    def _states(self, n: int, tau: np.ndarray) -> np.ndarray:
        """Stage ``n``'s (angle, rate) at times ``tau`` (m,) into its window, (m, 2): its start
        angle before, its end angle after."""
        r = self.results[n]
        out = np.empty((len(tau), 2))
        before, after = tau <= 0.0, tau >= r.tf_s
        inside = ~(before | after)
        out[before] = (r.stage.theta_start, 0.0)
        out[after] = self.rest[n]
        if inside.any():
            out[inside] = r.joint_states(tau[inside])
        return out

    def many(self, t) -> dict[str, np.ndarray]:
        """``{joint: (m, 2)}``: each joint's (angle, rate) at the times ``t`` (m,) (s)."""
        t = np.asarray(t, dtype=float).reshape(-1)
        k = t // self.step_s
        tau = t - k * self.step_s
        w = self.windows
        push = tau - w["thigh_push"][0]
        stance_knee = np.tile((self.knee, 0.0), (len(t), 1))
        if self.results[4].push == "thigh+knee":
            pushing = push > 0.0
            stance_knee[pushing] = np.asarray(self.results[4].knee_state(push[pushing])).T
        stance_thigh = self._states(4, push)
        lower = w["shank_lower"][0]
        shank = np.where((tau < lower)[:, None], self._states(1, tau), self._states(3, tau - lower))
        swing_thigh = self._states(2, tau - w["thigh_swing"][0])
        a_stands = (k % 2 == 0)[:, None]  # tripod A pushes on even steps (actions.tripods)
        out = {}
        for leg in TRIPOD_A + TRIPOD_B:
            stands = a_stands if leg in TRIPOD_A else ~a_stands
            out[f"{leg}_thigh"] = np.where(stands, stance_thigh, swing_thigh)
            out[f"{leg}_shank"] = np.where(stands, stance_knee, shank)
        return out

    def __call__(self, t: float) -> dict[str, tuple[float, float]]:
        return {name: (float(v[0, 0]), float(v[0, 1])) for name, v in self.many([t]).items()}


def gait_prediction(results: dict[int, stages.StageResult], layout: GaitLayout, *, params: Params = DEFAULT) -> GaitPrediction:
    """The optimiser's prediction of every joint during the gait of :func:`gait_program`.

    Each joint follows its stage's optimised trajectory from the start of its window, rests at the
    stage's end angle after it, and at the start angle before. The first step's swinging tripod
    starts from ``home`` with its thigh extended, where the prediction of its backward return
    does not apply.
    """
    rest = {n: (float(results[n].joint_states([results[n].tf_s])[0, 0]), 0.0) for n in (1, 2, 3, 4)}
    return GaitPrediction(results=results, step_s=layout.step_s, windows=layout.windows,
                          knee=kinematics.stance_knee_angle(params=params), rest=rest)
