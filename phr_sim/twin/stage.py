"""One gait stage replayed open loop on its MuJoCo rig, through the valve and the chamber model,
against the optimiser's prediction (the paper's ADAMS check).

Stages 1-3 run on the single-leg rig (trunk welded, the parent joint locked as the analytic swing
model holds it); stage 4 on the free hexapod with one tripod pushing and the other carried.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from phr_sim.errors import ParameterError
from phr_sim.gait.layout import braking, program_levels, shaped, valve_levels
from phr_sim.optimal import stages
from phr_sim.optimal.valve_gait import stance_holds
from phr_sim.optimal.valve_stage import BRAKE_FILL_S, ValveStageResult
from phr_sim.params import DEFAULT, Params
from phr_sim.pneumatics import valve
from phr_sim.pneumatics.program import Program, check_program
from phr_sim.robot import kinematics
from phr_sim.robot.actions import TRIPOD_A, TRIPOD_B
from phr_sim.robot.statics import tripod_holds
from phr_sim.twin.chambers import Excursion, Pneumatics
from phr_sim.twin.loop import Recorder, check_actuators, run
from phr_sim.twin.model import Options, Soft
from phr_sim.twin.twin import Twin


def rig_options(timestep_s: float) -> Options:
    """A stage rig's simulation options at ``timestep_s``: the loop-closing pins at twice the step
    (MuJoCo's floor), no softer than the model's default pin."""
    return Options(timestep_s=timestep_s, pin=Soft(timeconst_s=min(2.0 * timestep_s, Options().pin.timeconst_s)))


#: The stage rigs step at 0.1 ms (walks at the model's 0.5 ms): the semi-implicit Euler's error over
#: a fast stroke is of first order, about 2 % of the stroke's range per ms of step (the valve-true
#: shank lift of the paper's robot: 0.91 % at 0.5 ms, 0.45 % at 0.25 ms, 0.18 % at 0.1 ms against the
#: optimiser; docs/twin.md), so a rig that checks the optimiser to 0.5 % needs the finer step.
RIG_OPTIONS = rig_options(1e-4)


@dataclass(frozen=True)
class StageReplay:
    """MuJoCo against the optimiser for one stage, after valve shaping."""

    stage: int
    joint: str
    t: np.ndarray
    theta: np.ndarray  # MuJoCo
    theta_pred: np.ndarray  # the optimiser, held at its end angle after tf
    schedule: valve.Schedule | None  # the shaped schedule; None for a valve-true program (replayed as is)
    tf_s: float
    theta_end_error_deg: float  # at tf
    range_deg: float
    rms_error_deg: float  # over [0, tf]
    t_stop_s: float  # when the stroke reaches its stop (nan if it does not)
    impact_speed_m_s: float  # the rod's speed arriving at the stop
    excursions: tuple[Excursion, ...] = ()  # chambers above the valve's rating or their regulator's level
    max_error_deg: float = math.nan  # the largest |twin - prediction| over the stroke (until the predicted stop)
    t_stop_predicted_s: float = math.nan  # when the prediction reaches the stop
    impact_speed_predicted_m_s: float = math.nan
    gas_kg: float = math.nan  # supply gas the twin's driven chambers drew over the replay
    # the largest |twin - stop angle| after the predicted stop: the twin's rod rebounding off its end
    # stop (a rigid, plastic stop in the optimiser's model) or arriving late
    after_stop_error_deg: float = math.nan
    formulation: str = "paper"  # the optimiser's formulation: "valve" for a valve-true program

    @property
    def over_valve_rating(self) -> tuple[Excursion, ...]:
        """The chambers that went above the valve's rating (``valve.p_max_Pa``): the valve's damage."""
        return tuple(e for e in self.excursions if e.limit == "valve_rating")

    def metrics(self) -> dict:
        return {
            "theta_end_error_deg": self.theta_end_error_deg,
            "range_deg": self.range_deg,
            "rms_error_deg": self.rms_error_deg,
            "max_error_deg": self.max_error_deg,
            "t_stop_s": self.t_stop_s,
            "t_stop_predicted_s": self.t_stop_predicted_s,
            "impact_speed_m_s": self.impact_speed_m_s,
            "chambers_over_valve_rating": len(self.over_valve_rating),
            "over_pressure": [e.as_dict() for e in self.excursions],
            "impact_speed_predicted_m_s": self.impact_speed_predicted_m_s,
            "gas_kg": self.gas_kg,
            "after_stop_error_deg": self.after_stop_error_deg,
            "formulation": self.formulation,
        }


def stage_rig(number: int, *, params: Params, options: Options = RIG_OPTIONS) -> tuple[Twin, str, tuple[str, ...]]:
    """The rig of a stage, posed at the stage's start, and the cylinder that drives it."""
    lo, hi = params.cylinder.length_min_m, params.cylinder.length_max_m
    if number == 4:
        twin = Twin(params=params, rig="free", lag=False, options=options)
        for leg in TRIPOD_B:
            twin.set_leg(leg, hi, lo)
            twin.lock(f"{leg}_thigh")
            twin.lock(f"{leg}_shank")
        return twin, "thigh", TRIPOD_A
    twin = Twin(params=params, rig="single_leg", lag=False, legs=("lf",), options=options)
    start = {1: (lo, hi), 2: (lo, lo), 3: (hi, lo)}[number]
    twin.set_leg("lf", *start)
    held = "thigh" if number in (1, 3) else "shank"
    twin.lock(f"lf_{held}")
    return twin, "shank" if number in (1, 3) else "thigh", ("lf",)


#: The longest stage replay (s): a stage lasts 0.04-0.3 s, a user's program may run on.
MAX_REPLAY_S = 60.0


def stage_replay(result: stages.StageResult | ValveStageResult, *, params: Params = DEFAULT, chamber: str = "iso6358", levels=None,
                 extra_s: float = 0.05, recorder: Recorder | None = None, program: Program | None = None,
                 options: Options = RIG_OPTIONS) -> StageReplay:
    """Replay stage ``result`` open loop in MuJoCo through the valve and the chamber model.

    ``options``: the rig's simulation options (default :data:`RIG_OPTIONS`, a 0.1 ms step).
    ``program`` replaces the shaped optimiser pressures by a user's schedule (e.g. a valve
    controller's log, :meth:`Program.from_csv`), on the rig's actuators; the comparison is still
    with the optimiser's prediction. A :class:`ValveStageResult` (``--formulation valve``) is
    replayed as its own program (:meth:`Program.of_valve_program`: no shaping, no rounding) and
    compared with its predicted trajectory over the whole program. Every program is checked against
    the valve (:func:`check_program`, the levels of :func:`program_levels`) before the twin runs it.
    """
    if not result.feasible:
        raise ParameterError("an infeasible stage cannot be replayed", value=result.stage.number, hint=result.reason)
    number = result.stage.number
    valve_true = isinstance(result, ValveStageResult)
    if valve_true:
        sched, levels = None, result.program.regulators_Pa
    else:
        levels = valve_levels([result], params=params) if levels is None else levels
        sched = shaped(result, levels, params=params)
    twin, joint, legs = stage_rig(number, params=params, options=options)
    # Before the stroke the chambers the gait leaves charged settle (BRAKE_FILL_S, the joints on
    # their stops): the stance tripod's thigh and knee caps on stage 4 (a valve-true push's knees at
    # what it asks of them), and a valve-true stage's braking chambers at its start charge.
    if valve_true and not math.isfinite(result.brake_start_Pa):
        raise ParameterError("a valve-true stage names its braking chamber's start pressure",
                             value=result.brake_start_Pa, hint="optimise_valve sets brake_start_Pa")
    # The levels are the program's regulators, the stance holds (a valve-true push's own) and the
    # hold the stage was solved from where its gait gave one (``hold_Pa``, one of that gait's
    # settings), so a braking start that none of them serves is refused.
    tripod = stance_holds(result, params=params) if valve_true and number == 4 else tripod_holds(params=params)
    given = (result.hold_Pa,) if valve_true and result.hold_Pa is not None else ()
    supply = program_levels((*levels, *given), params=params, holds=tripod)
    holds = {}
    if number == 4:
        holds = {f"{leg}_{side}": tripod[f"{leg}_{side}"] for leg in legs for side in ("thigh_cap", "shank_cap")}
    if valve_true:
        holds |= {f"{leg}_{joint}_{result.stage.brake}": result.brake_start_Pa for leg in legs}
    pn = Pneumatics(twin, chamber)
    if holds:
        settle = Program()
        for name, level in holds.items():
            settle.hold(name, 0.0, level)
        check_program(settle, supply, params=params)
        run(twin, pn, settle, BRAKE_FILL_S, None, None, None)
        twin.data.time = 0.0
    if program is None:
        if valve_true:
            program = Program.of_valve_program(result.program, tuple(f"{leg}_{joint}" for leg in legs))
        else:
            program = Program()
            brake = braking(result, levels, params=params)
            for leg in legs:
                program.schedule(f"{leg}_{joint}_{result.stage.drive}", 0.0, sched)
                if brake is not None:
                    program.schedule(f"{leg}_{joint}_{result.stage.brake}", 0.0, brake, then=0.0)
        for leg in legs if number == 4 else ():  # the stance knees hold through the push
            program.hold(f"{leg}_shank_cap", 0.0, holds[f"{leg}_shank_cap"])
    check_actuators(program, twin)
    duration = max(result.tf_s, sched.switch_times[-1] if sched else 0.0, program.end()) + extra_s
    if not duration <= MAX_REPLAY_S:
        raise ParameterError("the program runs too long for a stage replay", value=f"{duration:.4g} s",
                             allowed=f"<= {MAX_REPLAY_S:g} s (its last switch plus {extra_s:g} s)")
    check_program(program, supply, params=params, end=duration)
    # On three stance legs the analytic model's one angle is their common angle: we compare the
    # mean of the tripod's thighs (the lightly loaded front leg runs ahead; docs/twin.md).
    names = [f"{leg}_{joint}" for leg in legs]
    ts, rows = [], []
    stroke_end = 0.0 if result.stage.direction * float(kinematics.length_gradient(joint, result.stage.theta_start, params=params)) < 0 else params.cylinder.stroke_m
    index = [twin.joints.index(n) for n in names]
    stroke_q, stroke_v, hinge_q = twin.stroke_qpos[index], twin.stroke_qvel[index], twin.hinge_qpos[index]

    def on_step(t):  # every physics step: only copy, the means are taken once at the end
        q, v = twin.data.qpos, twin.data.qvel
        ts.append(t)
        rows.append(np.concatenate((q[hinge_q], q[stroke_q], v[stroke_v])))

    def predict(t):
        x = result.state(min(t, result.tf_s))[:, 0] if valve_true else result.solution.state(min(t, result.tf_s))
        return {n: (float(x[0]), float(x[1])) for n in names}

    on_step(0.0)
    run(twin, pn, program, duration, on_step, recorder, predict)
    t = np.array(ts)
    # per step: the mean hinge angle, stroke and stroke speed of the driven legs
    theta, stroke, speed = np.array(rows).reshape(len(rows), 3, len(index)).mean(axis=2).T
    ev = np.column_stack((stroke, speed))
    if valve_true:
        pred = result.state(t)[0]
    else:
        pred = np.where(t <= result.tf_s, result.solution.state(np.minimum(t, result.tf_s))[0], result.stage.theta_end)
    t_pred = result.t_stop_s if valve_true else result.tf_s
    # the stroke, until the predicted arrival; afterwards the prediction rests on the stop
    inside = t <= t_pred
    err = np.degrees(theta - pred)
    # The stop is reached when the rod comes within 1 mm of it; the impact speed is the rod's
    # fastest speed over the last 2 mm before the stop (the cushion brakes inside that).
    gap = np.abs(ev[:, 0] - stroke_end)
    at_stop = np.nonzero(gap < 1e-3)[0]
    if at_stop.size:
        k = int(at_stop[0])
        t_stop = float(t[k])
        approach = np.nonzero(gap[: k + 1] < 2e-3)[0]
        impact = float(np.max(np.abs(ev[approach, 1])))
    else:
        t_stop, impact = math.nan, math.nan
    drive = [pn.names.index(f"{leg}_{joint}_{result.stage.drive}") for leg in legs]
    after = np.abs(err[~inside])
    return StageReplay(
        number, joint, t, theta, pred, sched, result.tf_s,
        float(np.interp(result.tf_s, t, err)), math.degrees(result.stage.range_rad),
        float(np.sqrt(np.mean(err[inside] ** 2))), t_stop, impact, pn.excursions(),
        float(np.max(np.abs(err[inside]))), float(t_pred), float(result.arrival_speed()),
        float(np.sum(pn.drawn_kg()[drive])), float(np.max(after)) if after.size else math.nan, result.formulation,
    )
