"""Every pass/fail limit of phr-sim in one place, and the verdicts that use them."""

from __future__ import annotations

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


#: Simulated and analytic ranges "agree" within this fraction (the acceptance target).
RANGE_TOLERANCE = 0.2


#: Mass balance tolerance (relative) between the bottle's loss and the chambers' draws.
BALANCE_RTOL = 1e-9


#: Acceptance of the gait: distance of 4 steps and heading drift (issue targets).
GAIT_DISTANCE_PER_STEP_M = (0.15, 0.25)


GAIT_HEADING_DEG = 5.0


def stage_passes(replay) -> bool:
    """A stage replay (:class:`phr_sim.twin.stage.StageReplay`) passes when the twin's angle at the
    optimiser's tf is within :data:`STAGE_TOLERANCE` of the stage's range and no chamber went above
    the valve's rating (which would damage the valve)."""
    return abs(replay.theta_end_error_deg) <= STAGE_TOLERANCE * replay.range_deg and not replay.over_valve_rating


def stage_metrics(replay) -> dict:
    """The replay's metrics with its verdict (``within_2_percent``), as ``--json`` prints them."""
    return {**replay.metrics(), "within_2_percent": abs(replay.theta_end_error_deg) <= STAGE_TOLERANCE * replay.range_deg,
            "passes": stage_passes(replay)}


def gait_passes(gait) -> bool:
    """A gait replay (:class:`phr_sim.twin.walk.GaitReplay`) passes when its distance per step is in
    :data:`GAIT_DISTANCE_PER_STEP_M`, its heading drifts at most :data:`GAIT_HEADING_DEG` and no
    chamber went above the valve's rating (which would damage the valve)."""
    if gait is None or gait.steps == 0 or gait.over_valve_rating:
        return False
    lo, hi = GAIT_DISTANCE_PER_STEP_M
    return lo * gait.steps <= gait.distance_m <= hi * gait.steps and abs(gait.heading_drift_deg) <= GAIT_HEADING_DEG


#: Relative tolerance for the Sec. 7 stage results and the range: the paper reads its pressures and
#: times off optimiser plots; claims.paper_comparison uses the same 10 %.
STAGE_RTOL = 0.10
