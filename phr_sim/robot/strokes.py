"""A gait stage's stroke: its joint model and stops, and the one integration of that model (Sec. 4, 7).

:func:`stage` gives each of the four actions of :mod:`phr_sim.robot.actions` its joint model
(:mod:`phr_sim.robot.dynamics`) and its boundary angles, stop to stop. :func:`integrate_stroke`
integrates a model under a pressure, constant or a function of time, with scipy; every
constant-pressure stroke of the package (the feasibility windows, the optimiser's guesses, the
check of an optimised control, the twin's comparisons) is this one integration.

    stroke = integrate_stroke(model, [theta0, 0.0], 0.15e6, 1.0, stop=theta_stop)
    stroke.t_stop, stroke.angle(t)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Callable

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from phr_sim.errors import ParameterError
from phr_sim.params import DEFAULT, Params
from phr_sim.robot import dynamics, kinematics
from phr_sim.robot.actions import action


@dataclass(frozen=True)
class StageClaim:
    """What Sec. 7 says a stage needs."""

    p_MPa: float
    tf_s: float
    text: str


@dataclass(frozen=True)
class Stage:
    """One gait stage: its action's joint model (Sec. 4), boundary angles and chambers."""

    number: int
    name: str
    joint: str
    model: dynamics.JointModel
    theta_start: float
    theta_end: float
    drive: str  # the chamber that drives the stroke: "cap" or "rod"
    claim: StageClaim
    feet: str = "pinned"  # the stance feet: "pinned" (a point, the paper's eq. 12) or "rolling"
    #: the parameters the model was built with (not part of the stage's identity: the model is)
    params: Params = field(default=DEFAULT, repr=False, compare=False)

    def lever(self, theta) -> float:
        """The driving cylinder's ``dl/dtheta`` at ``theta`` with the stage's own geometry
        (:func:`kinematics.length_gradient`): the rod's speed is ``lever(theta) omega``."""
        return float(kinematics.length_gradient(self.joint, theta, params=self.params))

    @property
    def direction(self) -> float:
        return math.copysign(1.0, self.theta_end - self.theta_start)

    @property
    def range_rad(self) -> float:
        return abs(self.theta_end - self.theta_start)

    @property
    def brake(self) -> str:
        """The chamber opposite the driving one."""
        return "cap" if self.drive == "rod" else "rod"

    def brake_ratio(self, *, params: Params) -> float:
        """Braking force per unit driving-equivalent pressure: A_brake / A_drive."""
        cyl = params.cylinder
        return cyl.area_m2(self.brake) / cyl.area_m2(self.drive)


# Sec. 7: Fig. 19 "0.15 MPa ... only needs 0.08 s"; Fig. 20 "0.15 MPa and control time is 0.1 s";
# Fig. 21 "also 0.15 MPa"; Fig. 22 "0.5 MPa, and control time is 0.3 s".
STAGE_CLAIMS = {
    1: StageClaim(0.15, 0.08, "0.15 MPa, 0.08 s (0.1 MPa if 0.1 s)"),
    2: StageClaim(0.15, 0.1, "0.15 MPa, 0.1 s"),
    3: StageClaim(0.15, 0.1, "0.15 MPa, 0.1 s"),
    4: StageClaim(0.5, 0.3, "0.5 MPa, 0.3 s (0.6 MPa in 0.1 s not smooth)"),
}


#: The sections of :class:`Params` no stage model reads: parameter sets that differ only in them
#: share one :class:`Stage` (its windows integrated once). The optimiser's NLP is shared more
#: widely, by every stage of a model structure whatever its parameters
#: (:func:`phr_sim.optimal.stages.transcription`).
NOT_IN_STAGE = ("foot", "valve", "chamber", "supply", "stroke_profile", "gait")
#: The swing stages' models do not read the trunk either (the hip is held in the air).
NOT_IN_SWING = NOT_IN_STAGE + ("trunk",)


def stage(number: int, *, params: Params = DEFAULT, inertia: str = "links", feet: str = "pinned") -> Stage:
    """Stage ``number`` (1-4) of the tripod gait's swing and push (one object per distinct set of
    the parameters its model reads).

    ``feet`` (the push only; a swing's foot is in the air): ``"pinned"``, each stance foot a fixed
    point (the paper's eq. 12), or ``"rolling"``, the free hexapod's: each foot a sphere of
    ``[foot] radius_m`` rolling on the floor, so the hips advance ``r`` farther per radian of the
    leg's turn (:func:`dynamics.stance_model`'s ``foot_radius``)."""
    if number not in (1, 2, 3, 4):
        raise ParameterError("unknown stage", value=number, allowed="1, 2, 3 or 4")
    if feet not in ("pinned", "rolling"):
        raise ParameterError("unknown stance feet", value=feet, allowed="'pinned' or 'rolling'")
    stance = action(number).tripod == "stance"
    feet = feet if stance else "pinned"
    unread = NOT_IN_STAGE if stance else NOT_IN_SWING
    if feet == "rolling":
        unread = tuple(name for name in unread if name != "foot")
    return _stage(number, inertia, feet, params=replace(params, **{name: getattr(DEFAULT, name) for name in unread}))


@lru_cache(maxsize=32)
def _stage(number: int, inertia: str, feet: str = "pinned", *, params: Params) -> Stage:
    act = action(number)
    l_thigh, l_shank = act.start_lengths(params=params)
    theta_thigh = float(kinematics.joint_angle("thigh", l_thigh, params=params))
    theta_shank = float(kinematics.joint_angle("shank", l_shank, params=params))
    if act.tripod == "stance":
        model = dynamics.stance_model(params=params, chamber=act.drive, inertia=inertia,
                                      foot_radius=params.foot.radius_m if feet == "rolling" else 0.0)
    elif act.joint == "shank":
        model = dynamics.swing_model("shank", params=params, chamber=act.drive, parent_angle=theta_thigh, inertia=inertia)
    else:
        model = dynamics.swing_model("thigh", params=params, chamber=act.drive, knee_angle=theta_shank, inertia=inertia)
    start, end = (float(kinematics.joint_angle(act.joint, length, params=params)) for length in act.stroke_lengths(params=params))
    return Stage(number, act.title, act.joint, model, start, end, act.drive, STAGE_CLAIMS[number], feet, params)


# ----- the one integration -----


@dataclass(frozen=True)
class IntegratedStroke:
    """A solution of ``x' = f(x, p)``: dense in ``[0, t_end]`` (unless integrated with ``dense=False``),
    ended at the stop if one was given."""

    sol: object  # scipy's OdeResult, with dense output unless dense=False
    t_end: float  # where it ended: the stop, a stall, or the requested end
    t_stop: float | None  # the time the stop angle was reached; None if it was not (or none was given)
    omega_stop: float  # the joint's rate at the stop (nan if not reached)

    def state(self, t) -> np.ndarray:
        """``[theta, omega]`` at time(s) ``t`` (within ``[0, t_end]``)."""
        return self.sol.sol(t)

    def angle(self, t) -> np.ndarray:
        return self.sol.sol(t)[0]


def integrate_stroke(
    model: dynamics.JointModel,
    x0,
    p: float | Callable[[float], float],
    t_end: float,
    stop: float | None = None,
    *,
    direction: float = 1.0,
    stall: bool = False,
    method: str = "RK45",
    rtol: float = 1e-10,
    atol: float = 1e-12,
    max_step: float = math.inf,
    dense: bool = True,
) -> IntegratedStroke:
    """Integrate ``model`` from ``x0 = [theta, omega]`` under the pressure ``p`` (Pa, or a function of
    time) to ``t_end``, or until ``theta`` reaches ``stop`` (rad; the cylinder's end stop).
    ``dense=False`` keeps no interpolant (the stop's time and rate are the same; ``state`` is then
    not available).

    ``direction`` is the sign of the stroke (the event is ``(theta - stop) direction``); with
    ``stall`` the integration also ends where the joint turns back before the stop (a pressure too
    low to finish the stroke). At ``rtol = 1e-10`` the integration error is far below any
    comparison made with it.
    """
    rhs = (lambda t, x: model.rhs(x, p(t))) if callable(p) else (lambda t, x: model.rhs(x, p))
    events = []
    if stop is not None:

        def reached(t, x):
            return (x[0] - stop) * direction

        reached.terminal = True
        events.append(reached)
    if stall:

        def stalled(t, x):
            return x[1] * direction + 1e-9 if t > 1e-6 else 1.0

        stalled.terminal = True
        stalled.direction = -1
        events.append(stalled)
    sol = solve_ivp(rhs, (0.0, float(t_end)), list(map(float, x0)), method=method, events=events or None,
                    rtol=rtol, atol=atol, max_step=max_step, dense_output=dense)
    hit = stop is not None and sol.t_events[0].size > 0
    return IntegratedStroke(sol=sol, t_end=float(sol.t[-1]), t_stop=float(sol.t_events[0][0]) if hit else None,
                            omega_stop=float(sol.y_events[0][0][1]) if hit else math.nan)


# ----- constant-pressure strokes of a stage and its feasibility window -----


@dataclass(frozen=True)
class Stroke:
    """A constant-pressure stroke of a stage from rest: time to the end angle (inf if never) and speed there."""

    p_Pa: float
    t_s: float
    omega_end: float


def constant_stroke(st: Stage, p_Pa: float, horizon_s: float = 3.0) -> Stroke:
    """The stage at constant pressure from rest until it reaches its end angle (the stop)."""
    run = integrate_stroke(st.model, [st.theta_start, 0.0], p_Pa, horizon_s, st.theta_end, direction=st.direction,
                           stall=True, max_step=horizon_s / 50, dense=False)
    if run.t_stop is None:
        return Stroke(p_Pa, math.inf, math.nan)
    return Stroke(p_Pa, run.t_stop, run.omega_stop)


@dataclass(frozen=True)
class Window:
    """The final times a one-sided constant pressure in [p_min, p_max] can give."""

    fastest: Stroke  # at p_max
    slowest: Stroke  # at p_min; t_s = inf when p_min cannot finish the stroke


@lru_cache(maxsize=128, typed=True)
def _stroke(st: Stage, p_Pa: float) -> Stroke:
    """:func:`constant_stroke` with the default horizon, integrated once per stage and pressure."""
    return constant_stroke(st, p_Pa)


@lru_cache(maxsize=64, typed=True)
def window(st: Stage, p_min: float, p_max: float) -> Window:
    """Fastest and slowest constant-pressure strokes of the stage (Sec. 7 bounds); cached."""
    return Window(_stroke(st, p_max), _stroke(st, p_min))


def pressure_for_time(st: Stage, tf: float, p_min: float, p_max: float) -> float:
    """The constant pressure whose stroke takes ``tf`` (bisection on the monotone stroke time)."""
    win = window(st, p_min, p_max)
    if tf >= win.slowest.t_s:
        return p_min
    if tf <= win.fastest.t_s:
        return p_max
    lo = p_min
    if math.isinf(win.slowest.t_s):
        lo = brentq(lambda p: 1.0 if math.isinf(constant_stroke(st, p).t_s) else -1.0, p_min, p_max, xtol=100.0)
        lo += 2.0
    return brentq(lambda p: constant_stroke(st, p).t_s - tf, lo, p_max, xtol=10.0)



def swing(name: str, p: float, t_end: float = 1.0, *, params: Params = DEFAULT) -> tuple[IntegratedStroke, float, float]:
    """A swing action (``shank_lift``, ``thigh_swing``, ``shank_lower``) at constant ``p`` until its
    stop: the :class:`IntegratedStroke`, the start and the stop angle."""
    st = stage(action(name).stage, params=params)
    return integrate_stroke(st.model, [st.theta_start, 0.0], p, t_end, st.theta_end), st.theta_start, st.theta_end
