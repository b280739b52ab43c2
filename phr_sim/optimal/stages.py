"""The four gait stages of Sec. 7 as optimal-control problems, solved with :mod:`phr_sim.optimal.gpm`.

Stage 1 lifts the shank (its cylinder retracts: the rod-side chamber drives), stage 2 swings the
thigh forward (extends: cap side), stage 3 lowers the shank (extends: cap side) and stage 4 moves the
body over three stance legs (the thigh cylinders retract: rod side). Boundary angles come from the
kinematics (the paper's Sec. 7 rounds them; ``docs/conventions.md``). Three formulations:

``paper``
    min integral p^2 dt with a one-sided p in [p_min, p_max]; reach the end angle at a fixed tf,
    velocity free: the stroke ends on the cylinder's stop, and the arrival speed is reported.
``rest-to-rest``
    omega(tf) = 0 as well. One-sided actuation cannot do it (the minimum pressure out-drives
    gravity); ``actuation="double"`` lets the other chamber brake (a signed pressure, positive in
    the driving chamber, negative in the braking one, counted in driving-chamber equivalent).
``min-time``
    min tf with p in [p_min, p_max], end as in ``paper``.

Before solving, each stage's feasibility window comes from constant-pressure strokes: the fastest
at p_max, the slowest at p_min. It diagnoses infeasible requests and seeds the optimiser's guess.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Literal

import casadi as ca
import numpy as np

from phr_sim.errors import Infeasible, NotConverged, ParameterError
from phr_sim.optimal import gpm
from phr_sim.optimal.nodes import lg_nodes
from phr_sim.params import DEFAULT, MPA, Params
from phr_sim.robot import kinematics
from phr_sim.robot.statics import static_pressure, tripod_load_shares
from phr_sim.robot.strokes import (
    Stage,
    Window,
    _stroke,
    integrate_stroke,
    stage,
    window,
)

Formulation = Literal["paper", "rest-to-rest", "min-time"]


Actuation = Literal["single", "double"]


FORMULATIONS = ("paper", "rest-to-rest", "min-time")


@dataclass(frozen=True)
class StageResult:
    """What the optimiser found for one stage (SI inside; the ``as_dict`` keys carry units)."""

    stage: Stage
    formulation: str
    actuation: str
    feasible: bool
    reason: str
    tf_s: float
    p_bounds_Pa: tuple[float, float]
    window: Window | None
    solution: gpm.Solution | None = None
    objective: float = math.nan
    iterations: int = 0
    solve_time_s: float = 0.0
    note: str = ""
    samples: dict = field(default_factory=dict)
    #: How the push moves the body ([gait] push): "thigh" (knees on their stops) or "thigh+knee"
    #: (:func:`optimise_push`; the solution's state is then [theta_t, omega_t, theta_s, omega_s]).
    push: str = "thigh"

    def pressure(self, t) -> np.ndarray:
        """The optimised driving-chamber pressure in Pa, polynomial interpolation (eq. 50)."""
        return MPA * np.asarray(self.solution.control(t))[0]

    def joint_states(self, t) -> np.ndarray:
        """The driven joint's predicted ``(theta, omega)`` (rad, rad/s) at the times ``t`` in
        [0, tf], one row each."""
        return np.asarray(self.solution.state(np.atleast_1d(np.asarray(t, float))))[:2].T

    def knee_pressure(self, t) -> np.ndarray:
        """A coordinated push's knee pressure in Pa: signed, cap-equivalent (positive in the cap
        chamber, which holds the knee against its load; negative in the rod chamber)."""
        if self.push != "thigh+knee":
            raise ParameterError("only a coordinated push drives the knee", value=self.push)
        return MPA * np.asarray(self.solution.control(t))[1]

    def knee_state(self, t) -> np.ndarray:
        """A coordinated push's knee ``[theta_s, omega_s]`` (rad, rad/s), at rest on its end after tf."""
        if self.push != "thigh+knee":
            raise ParameterError("only a coordinated push drives the knee", value=self.push)
        t = np.asarray(t, float)
        x = np.asarray(self.solution.state(np.clip(t, 0.0, self.tf_s)))[2:4]
        return np.array([x[0], np.where(t < self.tf_s, x[1], 0.0)])

    @property
    def mean_pressure_Pa(self) -> float:
        """The time average of the optimised pressure over [0, tf] (Pa): the Gauss quadrature of its
        interpolating polynomial (eq. 56's weights; exact for that polynomial). Not the mean of the
        node values ``samples["p_Pa"]``: the Legendre-Gauss nodes crowd towards both ends."""
        if self.solution is None:
            return math.nan
        _, w = lg_nodes(self.solution.u.shape[1])
        return float(MPA * 0.5 * np.dot(w, self.solution.u[0]))

    def theta_end(self) -> float:
        return float(self.solution.x[0, -1]) if self.solution is not None else math.nan

    def omega_end(self) -> float:
        return float(self.solution.x[1, -1]) if self.solution is not None else math.nan

    def arrival_speed(self) -> float:
        """The rod's speed when the stroke reaches its end (m/s): the impact on the stop."""
        if self.solution is None:
            return math.nan
        return abs(self.stage.lever(self.theta_end()) * self.omega_end())

    def as_dict(self) -> dict:
        """The JSON result of ``phr optimise`` for this stage."""
        p = self.samples.get("p_Pa")
        return {
            "stage": self.stage.number,
            "joint": self.stage.joint,
            "formulation": self.formulation,
            "actuation": self.actuation,
            "feasible": self.feasible,
            "reason": self.reason,
            "note": self.note,
            "tf_s": self.tf_s,
            "p_min_MPa": float(np.min(p)) / MPA if p is not None else None,
            "p_max_MPa": float(np.max(p)) / MPA if p is not None else None,
            "p_mean_MPa": self.mean_pressure_Pa / MPA if p is not None else None,
            "objective": self.objective if self.feasible else None,
            "theta_end_deg": math.degrees(self.theta_end()) if self.feasible else None,
            "omega_end_rad_s": self.omega_end() if self.feasible else None,
            "arrival_speed_m_s": self.arrival_speed() if self.feasible else None,
            "iterations": self.iterations,
            "solve_time_s": self.solve_time_s,
            "window_s": [self.window.fastest.t_s, self.window.slowest.t_s if math.isfinite(self.window.slowest.t_s) else None] if self.window else None,
        }


@dataclass(frozen=True)
class _Dynamics:
    """``x' = f_c(x, p, c)`` of a stage's joint model with the control in MPa, the model's numbers
    ``c`` an input (:attr:`phr_sim.robot.dynamics.JointModel.f_c`). Equal for equal model
    structures, so stages that share a structure share one NLP whatever their parameters."""

    structure: tuple
    f_c: ca.Function = field(compare=False)

    def __call__(self, x, u, t, c):
        return self.f_c(x, MPA * u[0], c)


def _pressure_squared(x, u, t, c):
    """The paper's running cost p^2 (MPa^2)."""
    return u[0] ** 2


def _final_time(x0, xf, t0, tf, c):
    """The min-time cost tf."""
    return tf


def _ocp(st: Stage, formulation: str, tf, p_lo: float, p_hi: float, omega_limit: float | None,
         u_scale: float | None = None, tf_scale: float | None = None) -> gpm.OCP:
    """Stage ``st``'s problem in ``formulation``; the control scale is ``u_scale`` MPa (default:
    the larger pressure bound), the final time's ``tf_scale`` (default: from the tf bounds)."""
    lo, hi = sorted((st.theta_start, st.theta_end))
    w = math.inf if omega_limit is None else omega_limit
    rest = formulation == "rest-to-rest"
    return gpm.OCP(
        dynamics=_Dynamics(st.model.structure, st.model.f_c),
        n_x=2, n_u=1, t0=0.0, tf=tf,
        x0=[st.theta_start, 0.0], xf=[st.theta_end, 0.0 if rest else None],
        x_lb=[lo, -w], x_ub=[hi, w], u_lb=[p_lo / MPA], u_ub=[p_hi / MPA],
        running_cost=_pressure_squared if formulation != "min-time" else None,
        terminal_cost=_final_time if formulation == "min-time" else None,
        x_scale=[max(abs(lo), abs(hi)), 10.0],
        u_scale=[max(abs(p_lo), abs(p_hi)) / MPA if u_scale is None else u_scale], tf_scale=tf_scale,
        constants=st.model.constants,
    )


def _solved_ocp(st: Stage, formulation: str, tf, bounds: tuple[float, float], omega_limit: float | None) -> gpm.OCP:
    """The problem :func:`optimise` solves: :func:`_ocp` with the control scaled in MPa and the final
    time in the paper's stage time (10 s where it is free)."""
    time_scale = 10.0 if formulation == "min-time" else st.claim.tf_s
    return _ocp(st, formulation, tf, *bounds, omega_limit, u_scale=1.0, tf_scale=time_scale)


def _infeasible(st, formulation, actuation, reason, tf, bounds, win, note="") -> StageResult:
    return StageResult(st, formulation, actuation, False, reason, tf, bounds, win, note=note)


def _guess_from_stroke(st: Stage, p_Pa: float, tf: float):
    run = integrate_stroke(st.model, [st.theta_start, 0.0], p_Pa, tf, rtol=1e-9, atol=1e-11)

    def guess(t):
        x = run.state(np.clip(t, 0.0, tf))
        return x, np.full((1,) + np.shape(t), p_Pa / MPA)

    return guess


def optimise(
    number: int,
    formulation: Formulation = "paper",
    actuation: Actuation = "single",
    *,
    tf: float | None = None,
    p_min: float | None = None,
    p_max: float | None = None,
    nodes: int = 20,
    omega_limit: float | None = None,
    params: Params = DEFAULT,
    inertia: str = "links",
) -> StageResult:
    """The minimum-pressure (or minimum-time) input of stage ``number``; never raises for infeasible."""
    if formulation not in FORMULATIONS:
        raise ParameterError("unknown formulation", value=formulation, allowed=", ".join(FORMULATIONS))
    if actuation not in ("single", "double"):
        raise ParameterError("unknown actuation", value=actuation, allowed="'single' or 'double'")
    if not (isinstance(nodes, int) and 3 <= nodes <= 200):
        raise ParameterError("nodes out of range", value=nodes, allowed="3 to 200")
    valve = params.valve
    p_min = valve.p_min_Pa if p_min is None else float(p_min)
    p_max = valve.p_max_Pa if p_max is None else float(p_max)
    if not (0.0 <= p_min < p_max):
        raise ParameterError("pressure bounds must satisfy 0 <= p_min < p_max", value=(p_min / MPA, p_max / MPA), allowed="MPa")
    if p_max > valve.p_max_Pa:
        raise ParameterError(
            "p_max exceeds the valve's rating", value=f"{p_max / MPA:g} MPa", allowed=f"<= {valve.p_max_Pa / MPA:g} MPa",
            hint="use a valve with a higher rating: set [valve] p_max_MPa in a parameter file",
        )
    if tf is not None and not (math.isfinite(tf) and 0.0 < tf <= 10.0):
        raise ParameterError("tf out of range", value=tf, allowed="(0, 10] s")
    st = stage(number, params=params, inertia=inertia)
    win = window(st, p_min, p_max)
    double = actuation == "double"
    bounds = (-p_max * st.brake_ratio(params=params), p_max) if double else (p_min, p_max)
    note = ""

    if formulation == "rest-to-rest" and not double:
        hold_end = float(static_pressure(st, st.theta_end)[0])
        reason = (
            f"a one-sided pressure >= {p_min / MPA:g} MPa cannot stop the stroke: at the end angle "
            f"{math.degrees(st.theta_end):.2f} deg gravity is balanced by {hold_end / MPA:.3f} MPa, so the "
            f"joint still accelerates at the lowest pressure; use --actuation double (the other chamber brakes)"
        )
        return _infeasible(st, formulation, actuation, reason, tf or params.gait.stage_times_s[number - 1], bounds, win)

    tf_arg = params.gait.stage_times_s[number - 1] if tf is None else tf
    if formulation == "min-time":
        tf_arg = (0.2 * win.fastest.t_s, 10.0)
    else:
        if formulation == "paper":
            lo, hi, what = win.fastest.t_s, win.slowest.t_s, f"one-sided strokes at {p_min / MPA:g}-{p_max / MPA:g} MPa"
        else:
            lo, hi, what = min_rest_time(st, bounds, nodes, omega_limit), math.inf, "rest-to-rest strokes with the braking chamber"
        if not math.isfinite(lo):
            reason = (f"none of the {what} reaches its stop: even at {p_max / MPA:g} MPa the cylinder cannot move the joint's "
                      "load (a lighter trunk, a larger bore or a higher [valve] p_max_MPa)")
            return _infeasible(st, formulation, actuation, reason, tf_arg, bounds, win)
        if not lo <= tf_arg <= hi:
            edge = min(max(tf_arg, lo), hi)
            why = f"tf = {tf_arg:g} s lies outside the feasible window [{lo:.4g}, {hi:.4g}] s of {what}"
            if tf is not None:
                return _infeasible(st, formulation, actuation, why, tf_arg, bounds, win)
            whose = "the paper's" if tf_arg == st.claim.tf_s else "the stage time"
            # just inside the edge: at the edge itself the feasible set is a single point
            tf_arg = edge * (1.0 - 1e-3 if edge == hi else 1.0 + 1e-3)
            note = f"{whose} {why}; solved just inside its nearest edge, at {tf_arg:.4g} s"
    if formulation == "paper":
        near = p_min if tf_arg > 0.99 * win.slowest.t_s else p_max if tf_arg < 1.01 * win.fastest.t_s else None
        guess = None if near is None else _guess_from_stroke(st, near, tf_arg)
        tf_guess = None
    elif formulation == "min-time":
        guess, tf_guess = _guess_from_stroke(st, p_max, win.fastest.t_s), win.fastest.t_s
    else:
        guess, tf_guess = None, None
    ocp = _solved_ocp(st, formulation, tf_arg, bounds, omega_limit)
    try:
        sol = gpm.transcription(ocp, nodes).solve_ocp(ocp, guess, tf_guess=tf_guess)
    except (Infeasible, NotConverged) as exc:
        reason = f"the optimiser found no solution ({exc.status}"
        reason += f"; binding: {exc.binding})" if exc.binding else ")"
        if omega_limit is not None:
            reason += f"; the |omega| <= {omega_limit:g} rad/s bound excludes every one-sided swing"
        return _infeasible(st, formulation, actuation, reason, float(tf_arg) if not isinstance(tf_arg, tuple) else math.nan, bounds, win, note)
    t = np.linspace(0.0, sol.tf, 201)
    x = sol.state(t)
    samples = {"t": t, "theta": x[0], "omega": x[1], "p_Pa": MPA * sol.u[0]}
    return StageResult(st, formulation, actuation, True, "", float(sol.tf), bounds, win, sol,
                       float(sol.objective), int(sol.iterations), float(sol.solve_time), note, samples)



def push_hip_height(q, *, params: Params = DEFAULT) -> np.ndarray:
    """The hip's height over the stance foot (m) at thigh and knee angles ``q = (theta_t, theta_s)``
    (eq. 12, the foot at the origin); broadcasts over columns."""
    q = np.asarray(q, float)
    return -kinematics.foot_position(q[0], q[1], params=params)[1]


def optimise_push(*, params: Params = DEFAULT, nodes: int = 20, tf: float | None = None) -> StageResult:
    """The coordinated push (``[gait] push = "thigh+knee"``): the body moving over three stance legs
    with thigh and knee driven together (:func:`phr_sim.robot.dynamics.stance_knee_model`).

    From both cylinders extended (the landing pose, at rest) until the thigh cylinder reaches its
    retracted stop at ``tf`` (default ``[gait] stage_times_s[3]``), the knee free in its stroke; the
    hip's height over the stance foot stays within ``[gait] hip_band_m`` of its start at every
    collocation point (a path constraint). The aim is the trunk's forward travel,
    ``J = -(x_hip(0) - x_hip(tf)) / s + int (p_t^2 + p_s^2) dt / MPa^2`` with ``s`` the push's
    kinematic travel (so the pressure term only picks among pushes of nearly equal travel). Controls
    (eq. 50): the thigh's rod pressure in ``[p_min, p_top]``, the knee's signed cap-equivalent
    pressure from ``-p_top A_rod / A_cap`` (its rod chamber) to ``p_top``, where ``p_top`` is the
    valve's ``p_max`` over three times the largest load share of a tripod's feet
    (:func:`phr_sim.robot.statics.tripod_load_shares`): the gait scales each leg's pressures by
    three times its share, and the most loaded leg must stay within the valve.
    Never raises for an infeasible problem: the result says why.
    """
    from phr_sim.robot.dynamics import stance_knee_model

    st = stage(4, params=params)
    valve, cyl = params.valve, params.cylinder
    tf = params.gait.stage_times_s[3] if tf is None else float(tf)
    if not (math.isfinite(tf) and 0.0 < tf <= 10.0):
        raise ParameterError("tf out of range", value=tf, allowed="(0, 10] s")
    knee_lo, knee_hi = kinematics.angle_range("shank", params=params)
    knee0 = kinematics.stance_knee_angle(params=params)
    model = stance_knee_model(params=params)
    q0 = np.array([st.theta_start, knee0])
    h0 = float(push_hip_height(q0, params=params))
    x_hip0 = -float(kinematics.foot_position(*q0, params=params)[0])
    travel = x_hip0 + float(kinematics.foot_position(st.theta_end, knee_lo, params=params)[0])
    band = params.gait.hip_band_m
    lo_t, hi_t = sorted((st.theta_start, st.theta_end))
    # every leg gets the pressures scaled by three times its load share (gait.layout.push_schedules):
    # the most loaded one must stay within the valve's range
    top = valve.p_max_Pa / (3.0 * max(tripod_load_shares(params=params).values()))
    knee_bounds = (-top * cyl.rod_area_m2 / cyl.cap_area_m2, top)
    bounds = (valve.p_min_Pa, top)
    f, hip = model.f, model.hip
    phase = gpm.Phase(
        dynamics=lambda x, u, p, t: f(x, MPA * u),
        n_x=4, n_u=2, t0=0.0, tf=tf,
        x0=[st.theta_start, 0.0, knee0, 0.0], xf=[st.theta_end, None, None, None],
        x_lb=[lo_t, -20.0, knee_lo, -20.0], x_ub=[hi_t, 20.0, knee_hi, 20.0],
        u_lb=[bounds[0] / MPA, knee_bounds[0] / MPA], u_ub=[bounds[1] / MPA, knee_bounds[1] / MPA],
        running_cost=lambda x, u, p, t: u[0] ** 2 + u[1] ** 2,
        terminal_cost=lambda x0, xf, t0, tf_, p: (hip(ca.vertcat(xf[0], xf[2]))[0] - x_hip0) / travel,
        path=lambda x, u, p, t: [hip(ca.vertcat(x[0], x[2]))[1] - h0], n_path=1, path_lb=[-band], path_ub=[band],
        x_scale=[abs(lo_t), 10.0, abs(knee_lo), 10.0], u_scale=[1.0, 1.0],
    )

    def guess(t):
        s = np.clip(np.asarray(t, float) / tf, 0.0, 1.0)
        lt = cyl.length_max_m - cyl.stroke_m * s
        th = kinematics.joint_angle("thigh", lt, params=params)
        kn = kinematics.joint_angle("shank", lt, params=params)
        rate = cyl.stroke_m / tf
        x = np.array([th, np.gradient(th, t) if np.ndim(t) and np.size(t) > 1 else np.zeros_like(th),
                      kn, np.gradient(kn, t) if np.ndim(t) and np.size(t) > 1 else np.zeros_like(kn)])
        del rate
        u = np.array([np.full_like(s, 0.5), np.full_like(s, 0.3)])
        return x, u

    try:
        sol = gpm.solve_problem(gpm.Problem([phase]), nodes=nodes, guess=guess).phases[0]
    except (Infeasible, NotConverged) as exc:
        reason = f"the optimiser found no coordinated push ({exc.status}"
        reason += f"; binding: {exc.binding})" if exc.binding else ")"
        return StageResult(st, "paper", "single", False, reason, tf, bounds, None, push="thigh+knee")
    t = np.linspace(0.0, sol.tf, 201)
    x = sol.state(t)
    samples = {"t": t, "theta": x[0], "omega": x[1], "theta_knee": x[2], "omega_knee": x[3],
               "hip_height_m": push_hip_height(x[[0, 2]], params=params), "p_Pa": MPA * sol.u[0],
               "p_knee_Pa": MPA * sol.u[1]}
    return StageResult(st, "paper", "single", True, "", float(sol.tf), bounds, window(st, *bounds), sol,
                       float(sol.objective), int(sol.iterations), float(sol.solve_time), "", samples, push="thigh+knee")


def optimise_gait(params: Params = DEFAULT, *, formulation: Formulation = "paper", actuation: Actuation = "single",
                  nodes: int = 20) -> dict[int, StageResult]:
    """The four stages of the gait optimised (:func:`optimise`), by stage number; all must be feasible
    (:class:`ParameterError` names the ones that are not and why). With ``[gait] push =
    "thigh+knee"`` stage 4 is the coordinated push (:func:`optimise_push`)."""
    res = {n: optimise(n, formulation, actuation, nodes=nodes, params=params) for n in (1, 2, 3)}
    res[4] = optimise_push(params=params, nodes=nodes) if params.gait.push == "thigh+knee" else \
        optimise(4, formulation, actuation, nodes=nodes, params=params)
    bad = [n for n, r in res.items() if not r.feasible]
    if bad:
        raise ParameterError("the gait needs all four stages feasible", value=bad,
                             hint="; ".join(res[n].reason for n in bad))
    return res

def transcription(st: Stage, formulation: str, nodes: int = 20) -> gpm.Transcription:
    """The NLP that :func:`optimise` solves for the stage: one per model structure
    (:attr:`phr_sim.robot.dynamics.JointModel.structure`), formulation and node count, built once
    (:func:`phr_sim.optimal.gpm.transcription`) and shared by every stage and parameter set of that
    structure: the model's numbers, boundary angles, final time, pressure bounds and scales are
    inputs of each solve."""
    tf = (0.01, 10.0) if formulation == "min-time" else st.claim.tf_s
    return gpm.transcription(_ocp(st, formulation, tf, 0.0, MPA, None), nodes)


@lru_cache(maxsize=64)
def min_rest_time(st: Stage, bounds: tuple[float, float], nodes: int = 20, omega_limit: float | None = None) -> float:
    """The shortest rest-to-rest stroke with the signed pressure in ``bounds`` (a min-time problem)."""
    fastest = _stroke(st, bounds[1]).t_s   # the p_max stroke of the stage's window
    ocp = _ocp(st, "rest-to-rest", (0.5 * fastest, 10.0), *bounds, omega_limit)
    ocp = replace(ocp, running_cost=None, terminal_cost=_final_time)
    try:
        return float(gpm.solve(ocp, nodes=nodes, tf_guess=2.0 * fastest).tf)
    except (Infeasible, NotConverged):
        return math.inf


def replay_analytic(result: StageResult, interpolation: str = "polynomial") -> np.ndarray:
    """Integrate the stage under the solution's control with scipy: the terminal state [theta, omega].

    The independent check of the transcription: ``polynomial`` uses eq. (50), ``linear`` joins
    the Legendre-Gauss samples by straight lines (what a sampled controller would apply).
    """
    if result.solution is None:
        raise ParameterError("the stage has no solution to replay", value=result.reason)
    sol = result.solution
    control = sol.control if interpolation == "polynomial" else sol.control_linear
    if interpolation not in ("polynomial", "linear"):
        raise ParameterError("unknown interpolation", value=interpolation, allowed="'polynomial' or 'linear'")
    model = result.stage.model
    run = integrate_stroke(model, [result.stage.theta_start, 0.0], lambda t: MPA * float(np.asarray(control(t)).ravel()[0]),
                           sol.tf, method="DOP853", rtol=1e-12, atol=1e-12)
    return run.sol.y[:, -1]
