"""Every pass/fail limit of phr-sim in one place, and the verdicts that use them."""

from __future__ import annotations

from dataclasses import dataclass

from phr_sim.params import DEFAULT, Params
from phr_sim.robot.statics import push_rise_m

#: Acceptance of a stage replay: the MuJoCo end angle within this fraction of the stage's range.
STAGE_TOLERANCE = 0.02


#: A push rise above this leaves the landing tripod short of the ground (m): more than a foot radius.
CLOSES_M = 0.015


def short_landing(*, params: Params = DEFAULT) -> str:
    """Why the landing tripod misses the ground, in one sentence; "" when the gait closes."""
    rise = push_rise_m(params=params)
    if rise <= CLOSES_M:
        return ""
    return (f"A push raises the hips {rise * 1e3:.0f} mm, so the landing tripod, placed in the push's start pose, "
            "is that much short of the ground (docs/paper-errata.md); phr_sim/designs/closed_gait.toml is a mounting whose gait closes "
            "(docs/closed-gait.md).")


#: A walk whose mean step is below this fraction of the kinematic step length gives no range:
#: the gas per metre of a robot that stays in place is not a property of its gait.
MIN_STEP_FRACTION = 0.1


#: Analytic and simulated gas per step "agree" within this fraction (the acceptance target).
GAS_TOLERANCE = 0.05


#: Issue 15: the gas the optimiser's model predicts for a gait's valve program and the gas the twin
#: draws walking it agree within this fraction (``phr run``'s ``gait.gas_predicted_rel_error``,
#: ``phr walk``'s ``gas_predicted_rel_error``).
GAS_PREDICTED_TOLERANCE = 0.03


def gas_predicted_agrees(rel_error: float) -> bool:
    """Is a predicted gas ``rel_error`` (prediction / twin - 1) within :data:`GAS_PREDICTED_TOLERANCE`?"""
    return bool(abs(rel_error) <= GAS_PREDICTED_TOLERANCE)


#: Simulated and analytic ranges "agree" within this fraction (the acceptance target).
RANGE_TOLERANCE = 0.2


#: Mass balance tolerance (relative) between the bottle's loss and the chambers' draws.
BALANCE_RTOL = 1e-9


#: Design check (analysis.design_check): a pivot on the trunk may stand this far outside its side
#: outline (m); two parts not meant to touch may overlap this much (m: MuJoCo's contacts at rest
#: sink by micrometres); two legs' parts must stay this far apart over the gait (m).
PIVOT_MARGIN_M = 0.0
PENETRATION_MAX_M = 0.5e-3
LEG_CLEARANCE_MIN_M = 0.010


#: Acceptance of the gait: the mean step as a fraction of the kinematic step of its push (the hip's
#: travel over the stance foot, ``supply.push_step_length``: 195.6 mm for the thigh push of the
#: paper's robot, 110.2 mm for its coordinated push, 206.8 mm for the closed-gait design). At least
#: 90 % (issue #16's target); above 125 % the feet slide or hop forward.
GAIT_STEP_OF_KINEMATIC = (0.90, 1.25)


GAIT_HEADING_DEG = 5.0


#: A walk has fallen when its trunk came this close to the floor (m: on it, within MuJoCo's contact
#: margins) or tilted beyond FALL_TILT_DEG in roll or pitch (deg): a tripod does not stand it up again.
FALL_CLEARANCE_M = 0.005


FALL_TILT_DEG = 45.0


def fell(walk) -> bool:
    """Has the walk (a :class:`phr_sim.analysis.cruise.WalkResult`) fallen: its trunk within
    :data:`FALL_CLEARANCE_M` of the floor, or tilted beyond :data:`FALL_TILT_DEG`?"""
    return bool(walk.trunk_clearance_m <= FALL_CLEARANCE_M or max(abs(walk.max_roll_deg), abs(walk.max_pitch_deg)) > FALL_TILT_DEG)


def stage_passes(replay) -> bool:
    """A stage replay (:class:`phr_sim.twin.stage.StageReplay`) passes when the twin's angle at the
    optimiser's tf is within :data:`STAGE_TOLERANCE` of the stage's range and no chamber went above
    the valve's rating (which would damage the valve)."""
    return not _end_angle_off(replay) and not replay.over_valve_rating


def _end_angle_off(replay) -> bool:
    """The twin's angle at the optimiser's tf is more than :data:`STAGE_TOLERANCE` of the range off."""
    return abs(replay.theta_end_error_deg) > STAGE_TOLERANCE * replay.range_deg


#: Acceptance of a valve-true stage replay (issue 15): the largest angle difference over the stroke
#: (start to the predicted arrival on the stop) within this fraction of the range, on the single-leg
#: rig (stages 1-3) ...
VALVE_STAGE_TOLERANCE = 0.005


#: ... and on the hexapod (stage 4).
VALVE_HEXAPOD_TOLERANCE = 0.02


def valve_stage_passes(replay) -> bool:
    """A replay of a valve-true program passes when its largest difference over the stroke
    (``max_error_deg``) is within :data:`VALVE_STAGE_TOLERANCE` of the range (stage 4:
    :data:`VALVE_HEXAPOD_TOLERANCE`) and no chamber went above the valve's rating."""
    return abs(replay.max_error_deg) <= _valve_limit(replay) * replay.range_deg and not replay.over_valve_rating


def _valve_limit(replay) -> float:
    """A valve-true replay's tolerance, a fraction of its range: on the rig or on the hexapod."""
    return VALVE_HEXAPOD_TOLERANCE if replay.stage == 4 else VALVE_STAGE_TOLERANCE


def replay_passes(replay) -> bool:
    """The stage rule of the replay's formulation: :func:`valve_stage_passes` for a valve-true
    program (the largest difference over the stroke), else :func:`stage_passes` (the end angle)."""
    return (valve_stage_passes if replay.formulation == "valve" else stage_passes)(replay)


def _off(replay) -> float | None:
    """How far a replay that misses its rule is off, a fraction of its range (None if it passes)."""
    if replay.formulation == "valve":
        f = abs(replay.max_error_deg) / replay.range_deg
        return f if f > _valve_limit(replay) else None
    return abs(replay.theta_end_error_deg) / replay.range_deg if _end_angle_off(replay) else None


def stage_metrics(replay) -> dict:
    """The replay's metrics with its verdict, as ``--json`` prints them: ``within_2_percent`` (the
    end angle) and ``passes`` (:func:`replay_passes`)."""
    return {**replay.metrics(), "within_2_percent": not _end_angle_off(replay), "passes": replay_passes(replay)}


def gait_passes(gait) -> bool:
    """A gait replay (:class:`phr_sim.twin.walk.GaitReplay`) passes when its mean step is within
    :data:`GAIT_STEP_OF_KINEMATIC` of its kinematic step, its heading drifts at most :data:`GAIT_HEADING_DEG` and no
    chamber went above the valve's rating (which would damage the valve)."""
    return not gait_faults(gait)


def gait_faults(gait) -> list[str]:
    """Why a gait fails :func:`gait_passes`, in words (empty when it passes)."""
    if gait is None or gait.steps == 0:
        return ["not walked"]
    lo, hi = GAIT_STEP_OF_KINEMATIC
    per_step, drift, kin = gait.distance_m / gait.steps, gait.heading_drift_deg, gait.kinematic_step_m
    why = []
    if not lo * kin <= per_step <= hi * kin:
        why.append(f"{per_step:.3f} m per step outside [{lo * kin:.3f}, {hi * kin:.3f}] m "
                   f"({lo:g}-{hi:g} x the kinematic {kin:.4f} m)")
    if not abs(drift) <= GAIT_HEADING_DEG:
        why.append(f"heading drift {drift:.1f} deg beyond {GAIT_HEADING_DEG:g} deg")
    if gait.over_valve_rating:
        why.append(f"{len(gait.over_valve_rating)} chambers above the valve's rating")
    return why


#: Relative tolerance for the Sec. 7 stage results and the range: the paper reads its pressures and
#: times off optimiser plots; claims.paper_comparison uses the same 10 %.
STAGE_RTOL = 0.10


@dataclass(frozen=True)
class Verdict:
    """The acceptance of a run: the stage replays (:func:`replay_passes`) and the gait
    (:func:`gait_passes`), each with the reason in words."""

    stages: bool | None  # None: the run replayed no stage (phr walk)
    stages_why: str
    gait: bool
    gait_why: str

    @property
    def line(self) -> str:
        """``verdict: stages PASS (...), gait FAIL (...)``, the last line of ``phr run`` and ``phr walk``."""
        word = lambda ok: "not replayed" if ok is None else "PASS" if ok else "FAIL"
        return f"verdict: stages {word(self.stages)} ({self.stages_why}), gait {word(self.gait)} ({self.gait_why})"

    def as_dict(self) -> dict:
        return {"stages": self.stages, "stages_why": self.stages_why, "gait": self.gait, "gait_why": self.gait_why,
                "line": self.line}


def verdict(replays: dict | None, gait, stages: tuple[int, ...] = (1, 2, 3, 4)) -> Verdict:
    """The :class:`Verdict` of stage replays ``replays`` (stage number -> StageReplay; a stage of
    ``stages`` missing from it had no solution to replay; ``None``: the run replays no stage, as
    ``phr walk``) and ``gait`` (anything with ``steps``, ``distance_m``, ``heading_drift_deg`` and
    ``over_valve_rating``: a GaitReplay or a cruise WalkResult; ``None``: not walked)."""
    if replays is None:
        stages_ok, stages_why = None, "phr run replays them"
    else:
        missing = [n for n in stages if n not in replays]
        off = {n: f for n, r in replays.items() if (f := _off(r)) is not None}
        valve = any(r.formulation == "valve" for r in replays.values())
        over = sorted(n for n, r in replays.items() if r.over_valve_rating)
        why = []
        if missing:
            why.append("no solution for stage " + ", ".join(map(str, missing)))
        if off and valve:
            why.append("largest difference over the stroke " + ", ".join(f"{100 * f:.1f} % (stage {n})" for n, f in sorted(off.items()))
                       + f" > {100 * VALVE_STAGE_TOLERANCE:g} % of range (stage 4: {100 * VALVE_HEXAPOD_TOLERANCE:g} %)")
        elif off:
            why.append("end angle off " + ", ".join(f"{100 * f:.1f} % (stage {n})" for n, f in sorted(off.items()))
                       + f" > {100 * STAGE_TOLERANCE:g} % of range")
        if over:
            why.append("a chamber above the valve's rating in stage " + ", ".join(map(str, over)))
        stages_ok = not why
        stages_why = "; ".join(why) if why else (
            f"{len(replays)}/{len(stages)} strokes within their tolerance over the whole stroke" if valve else
            f"{len(replays)}/{len(stages)} end angles within {100 * STAGE_TOLERANCE:g} % of range")
    faults = gait_faults(gait)
    gait_why = "; ".join(faults) if faults else \
        f"{gait.distance_m / gait.steps:.3f} m per step, heading drift {gait.heading_drift_deg:.1f} deg"
    return Verdict(stages_ok, stages_why, not faults, gait_why)
