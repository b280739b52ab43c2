"""The tripod gait on the free hexapod, open loop from ``home``: :func:`gait_replay` and its metrics
(distance, heading, drift, trunk drop, touchdown speed, foot slip, gas by chamber).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from phr_sim.errors import ParameterError
from phr_sim.gait.layout import (
    GaitLayout,
    gait_layout,
    gait_prediction,
    gait_program,
    program_levels,
)
from phr_sim.optimal import stages
from phr_sim.params import DEFAULT, Params
from phr_sim.pneumatics.program import Program, check_program, delivered, regulator_settings
from phr_sim.pneumatics.supply import push_step_length, regulator_outlets
from phr_sim.robot.actions import TRIPOD_A, TRIPOD_B
from phr_sim.twin.chambers import Excursion, Pneumatics
from phr_sim.twin.loop import Recorder, check_actuators, run
from phr_sim.twin.twin import Twin


@dataclass(frozen=True)
class GaitReplay:
    """The hexapod walking ``steps`` steps of the tripod gait, open loop."""

    steps: int
    step_time_s: float
    t: np.ndarray
    trunk_pos: np.ndarray  # (n, 3) world
    trunk_quat: np.ndarray  # (n, 4) w x y z
    step_displacement_m: np.ndarray  # forward (+x) per step
    heading_drift_deg: float
    lateral_drift_m: float
    max_pitch_deg: float
    max_roll_deg: float
    foot_slip_m: float  # largest horizontal travel of a stance foot during its push (stance_slip_m)
    trunk_drop_mm: np.ndarray  # per swap: the fall of the trunk as the pushing tripod lifts
    touchdown_speed_m_s: np.ndarray  # per swap: the trunk's downward speed at touchdown
    gas_kg: float  # drawn from the supply, all chambers
    gas_by_chamber_kg: dict[str, float]
    gas_account_kg: dict[str, np.ndarray]  # Pneumatics.accounts at the end: drawn, air, vented, pushed, stored
    excursions: tuple[Excursion, ...] = ()  # chambers above the valve's rating or their regulator's level
    trunk_clearance_m: float = math.nan  # the lowest the trunk's box came to the floor (trunk_clearance_m)
    #: each regulator's setting -> what it delivered (supply.regulator_outlets; the same without errors)
    regulator_outlets_Pa: dict[float, float] = field(default_factory=dict)
    kinematic_step_m: float = math.nan  # the hip's travel over the stance foot in one push (supply.push_step_length)

    @property
    def over_valve_rating(self) -> tuple[Excursion, ...]:
        """The chambers that went above the valve's rating (``valve.p_max_Pa``): the valve's damage."""
        return tuple(e for e in self.excursions if e.limit == "valve_rating")

    @property
    def distance_m(self) -> float:
        return float(np.sum(self.step_displacement_m))

    def metrics(self) -> dict:
        return {
            "steps": self.steps,
            "distance_m": self.distance_m,
            "step_length_m": float(np.mean(self.step_displacement_m)) if self.steps else 0.0,
            "heading_drift_deg": self.heading_drift_deg,
            "lateral_drift_m": self.lateral_drift_m,
            "pitch_max_deg": self.max_pitch_deg,
            "roll_max_deg": self.max_roll_deg,
            "foot_slip_mm": 1e3 * self.foot_slip_m,
            "trunk_drop_mm": float(np.max(self.trunk_drop_mm)) if self.trunk_drop_mm.size else 0.0,
            "touchdown_speed_m_s": float(np.max(self.touchdown_speed_m_s)) if self.touchdown_speed_m_s.size else 0.0,
            "gas_kg": self.gas_kg,
            "kinematic_step_m": self.kinematic_step_m,
            "trunk_clearance_mm": 1e3 * self.trunk_clearance_m,
            "chambers_over_valve_rating": len(self.over_valve_rating),
            "over_pressure": [e.as_dict() for e in self.excursions],
        }


def _yaw_pitch_roll(q: np.ndarray) -> tuple[float, float, float]:
    w, x, y, z = q
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    return yaw, pitch, roll


def trunk_clearance_m(pos: np.ndarray, quat: np.ndarray, size: tuple[float, float, float]) -> float:
    """The lowest the trunk's box (full edges ``size``, centred on the trunk's frame) came to the
    floor: its lowest corner's height (m) over the poses ``pos`` (n, 3) and ``quat`` (n, 4, w x y z)."""
    w, x, y, z = (quat[:, i] for i in range(4))
    up = np.stack((2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)), axis=1)  # R's third row
    return float(np.min(pos[:, 2] - np.abs(up) @ (0.5 * np.asarray(size, dtype=float))))


def stance_slip_m(t: np.ndarray, feet: np.ndarray, legs: tuple[str, ...], layout: GaitLayout, steps: int) -> float:
    """The largest horizontal travel (m) of a stance foot from the start of its push, over the push
    window of each of ``steps`` steps; 0 for feet that stay planted. Read from the foot positions
    alone (``feet``: frames x legs x 3), so a foot that hops and comes down elsewhere counts as well
    as one that slides, whatever its contact force does in between."""
    w0, w1 = layout.windows["thigh_push"]
    slip = 0.0
    for k in range(steps):
        stance = TRIPOD_A if k % 2 == 0 else TRIPOD_B
        window = (t >= k * layout.step_s + w0 - 1e-9) & (t <= k * layout.step_s + w1 + 1e-9)
        if not np.any(window):
            continue
        for j, leg in enumerate(legs):
            if leg in stance:
                seg = feet[window, j, :2]
                slip = max(slip, float(np.max(np.linalg.norm(seg - seg[0], axis=1))))
    return slip


def gait_replay(results: dict[int, stages.StageResult], steps: int = 4, *, params: Params = DEFAULT,
                chamber: str = "iso6358", levels=None, layout: GaitLayout | None = None,
                recorder: Recorder | None = None, stop: Callable[[], bool] | None = None,
                program: Program | None = None, progress: Callable[[float, float], None] | None = None,
                plan: Params | None = None, predict: bool = True) -> GaitReplay:
    """Walk ``steps`` steps of the tripod gait on the free hexapod, open loop, from ``home``.

    ``params`` is the robot that walks (the twin), ``plan`` the one the valve program is laid out
    for (default: the same): an open-loop program planned on a nominal robot, run on a perturbed one.
    ``layout`` is :func:`gait_layout`'s (computed from ``results`` and ``levels`` when not given).
    ``program`` replaces the gait's valve program by a user's (its step time is still the
    optimised stages' one, for the per-step measures); it is checked against the valve
    (:func:`check_program`, the levels of :func:`program_levels`) before the twin runs it, as
    :func:`delivered` makes it: with the regulators' and valves' errors of ``params``.
    ``progress(t, duration)`` is called every frame with the simulated time and the walk's full
    length (s), e.g. for a progress bar. ``predict=False`` hands the recorder an empty prediction,
    for one that does not read it (a :class:`phr_sim.twin.loop.Prediction` costs only when read,
    and a ``TwinRecorder`` evaluates a block of frames' predictions at once).
    """
    plan = params if plan is None else plan
    if not (isinstance(steps, int) and 1 <= steps <= 10_000):
        raise ParameterError("steps out of range", value=steps, allowed="1 to 10000")
    missing = [n for n in (1, 2, 3, 4) if n not in results or not results[n].feasible]
    if missing:
        raise ParameterError("the gait needs all four stages feasible", value=missing)
    layout = gait_layout(results, params=plan, levels=levels) if layout is None else layout
    t_step = layout.step_s
    if program is None:
        program = gait_program(layout, steps, params=plan)  # checked as it is assembled
    else:
        check_program(program, program_levels(layout.levels_Pa, params=plan), params=plan, end=steps * t_step)
    twin = Twin(params=params, rig="free", lag=False)
    check_actuators(program, twin)
    outlets = regulator_outlets(regulator_settings(program), params=params)
    program = delivered(program, params=params)
    pn = Pneumatics(twin, chamber)
    legs = twin.legs
    ts, pos, quat, foot_log = [], [], [], []

    def sample(t):
        p, q = twin.trunk_pose()
        ts.append(t)
        pos.append(p)
        quat.append(q)
        f = twin.foot_positions()
        foot_log.append([f[leg] for leg in legs])
        if progress is not None:
            progress(t, steps * t_step)

    sample(0.0)
    prediction = gait_prediction(results, layout, params=plan) if predict else None
    run(twin, pn, program, steps * t_step, None, recorder, prediction, stop, on_frame=sample)
    if twin.time > ts[-1] + 1e-9:
        sample(twin.time)
    t = np.array(ts)
    pos = np.array(pos)
    quat = np.array(quat)
    feet = np.array(foot_log)
    done = min(steps, int(math.floor(t[-1] / t_step + 1e-6)))
    marks = [int(np.argmin(np.abs(t - k * t_step))) for k in range(done + 1)]
    disp = np.diff(pos[marks, 0]) if done else np.zeros(0)
    ypr = np.array([_yaw_pitch_roll(q) for q in quat])
    drops, speeds = [], []
    for k in range(1, done + 1):
        window = (t >= (k - 1) * t_step + 0.5 * t_step) & (t <= min(k * t_step + 0.5 * t_step, t[-1]))
        if not np.any(window):
            continue
        z = pos[window, 2]
        before = z[np.searchsorted(t[window], k * t_step) - 1] if k * t_step <= t[window][-1] else z[-1]
        drops.append(1e3 * max(0.0, before - float(np.min(z[t[window] >= k * t_step])) if np.any(t[window] >= k * t_step) else 0.0))
        vz = np.gradient(pos[:, 2], t)[window]
        speeds.append(float(max(0.0, -np.min(vz))))
    slip = stance_slip_m(t, feet, legs, layout, done)
    drawn = pn.drawn_kg()
    return GaitReplay(
        steps=done, step_time_s=t_step, t=t, trunk_pos=pos, trunk_quat=quat, step_displacement_m=disp,
        heading_drift_deg=math.degrees(ypr[-1, 0] - ypr[0, 0]), lateral_drift_m=float(pos[-1, 1] - pos[0, 1]),
        max_pitch_deg=float(np.degrees(np.max(np.abs(ypr[:, 1])))), max_roll_deg=float(np.degrees(np.max(np.abs(ypr[:, 2])))),
        foot_slip_m=slip, trunk_drop_mm=np.array(drops), touchdown_speed_m_s=np.array(speeds),
        gas_kg=float(np.sum(drawn)), gas_by_chamber_kg=dict(zip(pn.names, drawn.tolist())), gas_account_kg=pn.accounts(),
        excursions=pn.excursions(), trunk_clearance_m=trunk_clearance_m(pos, quat, params.trunk.size_m),
        regulator_outlets_Pa=outlets, kinematic_step_m=push_step_length(params=params),
    )
