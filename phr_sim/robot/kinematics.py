"""Kinematics of the leg (paper Sec. 3): the parallel pendulum (eqs. 2-11) and the body (eqs. 12-16).

Conventions (``docs/conventions.md``): the paper's planar frame, X along the walk (the robot walks
towards -X), Y up, angles counter-clockwise positive, joint angles as the paper's Sec. 6 prints them
(thigh -62.2 deg at cylinder length 198 mm). Lengths in m, angles in rad, times in s. Every
function takes scalars or numpy arrays alike and broadcasts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from phr_sim.errors import OutOfReach, ParameterError
from phr_sim.params import DEFAULT, Params
from phr_sim.robot import so2
from phr_sim.robot.actions import ACTIONS, LEGS

# Lengths may sit this far outside the stroke (rounding of an integrated or measured length).
_LENGTH_TOL = 1e-9


@dataclass(frozen=True)
class PendulumState:
    """State of one parallel pendulum: rocker (1) and push rod (2), for cylinder length ``l``."""

    l: np.ndarray
    v: np.ndarray
    a: np.ndarray
    theta1: np.ndarray  # rocker (the joint), eq. (4)
    omega1: np.ndarray  # eq. (7)
    alpha1: np.ndarray  # eq. (10), corrected
    theta2: np.ndarray  # angle of R2 in eq. (5): direction O2 -> O3
    omega2: np.ndarray  # eq. (9)
    alpha2: np.ndarray  # eq. (11)


# The pendulum's formulas are written once on components, for two backends: ``math`` on plain
# floats (a scalar call costs a few microseconds) and numpy on arrays.
_SCALAR = SimpleNamespace(cos=math.cos, sin=math.sin, atan2=math.atan2, acos=math.acos, clip=lambda x, lo, hi: min(max(x, lo), hi))


_ARRAY = SimpleNamespace(cos=np.cos, sin=np.sin, atan2=np.arctan2, acos=np.arccos, clip=np.clip)


def _backend(*xs):
    """The scalar backend when every input is a plain number, else numpy arrays broadcast together."""
    if all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in xs):
        values = tuple(float(x) for x in xs)
        if not all(math.isfinite(x) for x in values):
            raise ParameterError("pendulum inputs must be finite", value=values)
        return _SCALAR, values
    arrays = tuple(np.asarray(x, dtype=float) for x in xs)
    if not all(np.all(np.isfinite(x)) for x in arrays):
        raise ParameterError("pendulum inputs must be finite")
    return _ARRAY, np.broadcast_arrays(*arrays)


def _vectors(joint: str, *, params: Params) -> tuple[tuple[float, float], tuple[float, float], int]:
    pendulum = params.pendulum(joint)
    return pendulum.r1_m, pendulum.r2_m, pendulum.branch


def _check_range(l, *, params: Params, m) -> None:
    lo, hi = params.cylinder.length_min_m - _LENGTH_TOL, params.cylinder.length_max_m + _LENGTH_TOL
    if m is _SCALAR:
        bad = not lo <= l <= hi
        worst = l
    else:
        mask = (l < lo) | (l > hi)
        bad = bool(np.any(mask))
        worst = float(l[mask].flat[0]) if bad else 0.0
    if bad:
        raise OutOfReach(
            "cylinder length outside its stroke",
            value=f"{worst * 1e3:.6g} mm",
            allowed=f"[{params.cylinder.length_min_m * 1e3:g}, {params.cylinder.length_max_m * 1e3:g}] mm",
        )


def check_length(l, *, params: Params = DEFAULT) -> np.ndarray:
    """``l`` as an array, or :class:`OutOfReach` when it leaves the cylinder's stroke."""
    m, (l,) = _backend(l)
    _check_range(l, params=params, m=m)
    return np.asarray(l)


def rocker_angle(r1, r2, l, branch: int, m=_ARRAY):
    """Solve eq. (4), ``q A + p B = C`` with ``p^2 + q^2 = 1``, for the rocker angle on ``branch``.

    ``A = r2^T S(1) r1``, ``B = r2^T r1``, ``C = (r1^T r1 + r2^T r2 - l^2) / 2``; writing
    ``B p + A q = rho cos(theta - phi)`` gives ``theta = phi + branch * acos(C / rho)``, in (-pi, pi].
    """
    (a1, b1), (a2, b2) = r1, r2
    A = b2 * a1 - a2 * b1  # r2^T S(1) r1
    B = a2 * a1 + b2 * b1  # r2^T r1
    C = (a1 * a1 + b1 * b1 + a2 * a2 + b2 * b2 - l * l) / 2.0
    rho = math.hypot(A, B)
    theta = m.atan2(A, B) + branch * m.acos(m.clip(C / rho, -1.0, 1.0))
    return math.pi - (math.pi - theta) % (2.0 * math.pi)


def parallel_pendulum(joint: str, l, v=0.0, a=0.0, *, params: Params = DEFAULT) -> PendulumState:
    """Rocker and push-rod state for cylinder length ``l``, rate ``v``, acceleration ``a`` (eqs. 4-11).

    Where a printed equation differs from the derivative of the one before it, the derivative is
    used: eq. (10) is printed with ``+ omega1^2 r1^T R1 r2``; differentiating eq. (6) gives
    ``- omega1^2 r2^T R1 r1`` (``docs/paper-errata.md``). Plain numbers give plain floats.
    """
    m, (l, v, a) = _backend(l, v, a)
    _check_range(l, params=params, m=m)
    r1, r2, branch = _vectors(joint, params=params)
    (a1, b1), (a2, b2) = r1, r2
    theta1 = rocker_angle(r1, r2, l, branch, m)
    c, s = m.cos(theta1), m.sin(theta1)
    ox, oy = c * a1 - s * b1, s * a1 + c * b1  # O3 = R1 r1; R1 S(1) r1 = (-oy, ox)
    den = a2 * oy - b2 * ox  # r1^T S(1) R1^T r2, the denominator of eq. (7)
    omega1 = l * v / den  # eq. (7)
    alpha1 = (v * v + l * a - omega1 * omega1 * (a2 * ox + b2 * oy)) / den  # eq. (10), corrected
    nx, ny = ox - a2, oy - b2  # eq. (5): l R2 e1 = R1 r1 - r2
    theta2 = m.atan2(ny, nx)
    k = (nx * ox + ny * oy) / l  # e2^T R2^T R1 S(1) r1
    omega2 = omega1 * k / l  # eq. (9)
    j = (nx * oy - ny * ox) / l  # e2^T R2^T R1 r1
    alpha2 = (alpha1 * k - omega1 * omega1 * j - 2.0 * v * omega2) / l  # eq. (11)
    return PendulumState(l, v, a, theta1, omega1, alpha1, theta2, omega2, alpha2)


def joint_angle(joint: str, l, *, params: Params = DEFAULT) -> np.ndarray:
    """The joint (rocker) angle for cylinder length ``l`` on the paper's branch (eqs. 2-4)."""
    m, (l,) = _backend(l)
    _check_range(l, params=params, m=m)
    r1, r2, branch = _vectors(joint, params=params)
    return rocker_angle(r1, r2, l, branch, m)


def angle_range(joint: str, *, params: Params = DEFAULT) -> tuple[float, float]:
    """The joint angles at the retracted and extended ends of the stroke, in that order."""
    cyl = params.cylinder
    return float(joint_angle(joint, cyl.length_min_m, params=params)), float(joint_angle(joint, cyl.length_max_m, params=params))


def cylinder_length(joint: str, theta, *, params: Params = DEFAULT) -> np.ndarray:
    """The cylinder length ``|R(theta) r1 - r2|`` (eq. 2): the inverse of :func:`joint_angle`."""
    _, (theta,) = _backend(theta)
    theta = np.asarray(theta)
    r1, r2 = (np.array(v) for v in _vectors(joint, params=params)[:2])
    lo, hi = sorted(angle_range(joint, params=params))
    tol = 1e-9
    bad = (theta < lo - tol) | (theta > hi + tol)
    if np.any(bad):
        worst = theta[bad].flat[0] if theta.ndim else float(theta)
        raise OutOfReach(
            f"{joint} angle outside the cylinder's stroke",
            value=f"{np.degrees(worst):.6g} deg",
            allowed=f"[{np.degrees(lo):.6g}, {np.degrees(hi):.6g}] deg",
        )
    n = so2.apply(so2.R(theta), r1) - r2.reshape((2,) + (1,) * theta.ndim)
    return np.hypot(n[0], n[1])


def length_gradient(joint: str, theta, *, params: Params = DEFAULT) -> np.ndarray:
    """``dl/dtheta = (R r1)^T S(1) r2 / l``, the cylinder's lever arm: joint torque = F dl/dtheta."""
    theta = np.asarray(theta, dtype=float)
    r1, r2 = (np.array(v) for v in _vectors(joint, params=params)[:2])
    R1r1 = so2.apply(so2.R(theta), r1)
    n = R1r1 - r2.reshape((2,) + (1,) * theta.ndim)
    l = np.hypot(n[0], n[1])
    return np.einsum("i...,i...->...", R1r1, so2.apply(so2.S1, np.broadcast_to(r2.reshape((2,) + (1,) * theta.ndim), n.shape))) / l


def cylinder_inclination(theta2) -> np.ndarray:
    """The cylinder axis' angle from the X axis folded into (-pi/2, pi/2], as Fig. 11 plots it.

    The thigh's rod points from O2 towards -X; the paper measures it from -X (31.42 deg), which is
    the same line's inclination.
    """
    theta2 = np.asarray(theta2, dtype=float)
    return np.arctan(np.tan(theta2))


@dataclass(frozen=True)
class BodyState:
    """The hip (thigh joint O0) relative to the stance foot tip: position, velocity, acceleration."""

    p: np.ndarray  # (2, ...) eq. (12)
    v: np.ndarray  # eq. (14)
    a: np.ndarray  # eq. (16)


def _leg_vectors(*, params: Params, shape) -> tuple[np.ndarray, np.ndarray]:
    ones = np.ones(shape)
    r01 = np.array([params.thigh.length_m * ones, 0.0 * ones])  # knee O1 in the thigh frame
    r12 = np.array([params.shank.length_m * ones, 0.0 * ones])  # foot O2 in the shank frame
    return r01, r12


def foot_position(theta_thigh, theta_shank, *, params: Params = DEFAULT) -> np.ndarray:
    """The foot tip relative to the hip, ``R0 (r01 + R1 r12)`` (the leg part of eq. 12)."""
    theta0, theta1 = np.broadcast_arrays(np.asarray(theta_thigh, float), np.asarray(theta_shank, float))
    r01, r12 = _leg_vectors(params=params, shape=theta0.shape)
    return so2.apply(so2.R(theta0), r01 + so2.apply(so2.R(theta1), r12))


def knee_position(theta_thigh, *, params: Params = DEFAULT) -> np.ndarray:
    """The knee (shank joint) relative to the hip, ``R0 r01``."""
    theta0 = np.asarray(theta_thigh, float)
    r01, _ = _leg_vectors(params=params, shape=theta0.shape)
    return so2.apply(so2.R(theta0), r01)


def body_state(theta0, omega0, alpha0, theta1, omega1=0.0, alpha1=0.0, *, params: Params = DEFAULT) -> BodyState:
    """The hip relative to the stance foot (eqs. 12, 14, 16), the foot fixed at the origin.

    Eq. (12) with ``r_I2 = 0`` and ``r_B0 = 0``: ``p_B = -R0 (r01 + R1 r12)``; its derivatives are
    eqs. (14) and (16) with ``dR/dt = omega R S(1)``.
    """
    th0, w0, a0, th1, w1, a1 = np.broadcast_arrays(*(np.asarray(x, float) for x in (theta0, omega0, alpha0, theta1, omega1, alpha1)))
    r01, r12 = _leg_vectors(params=params, shape=th0.shape)
    R0, R1 = so2.R(th0), so2.R(th1)
    R1r12 = so2.apply(R1, r12)
    u = r01 + R1r12  # r01 + R1 r12
    R0u = so2.apply(R0, u)
    R0R1r12 = so2.apply(R0, R1r12)
    S = so2.S1
    p = -R0u
    v = -w0 * so2.apply(S, R0u) - w1 * so2.apply(S, R0R1r12)  # eq. (14)
    a = (
        -a0 * so2.apply(S, R0u)
        - a1 * so2.apply(S, R0R1r12)
        + w0**2 * R0u
        + (2.0 * w0 * w1 + w1**2) * R0R1r12
    )  # eq. (16)
    return BodyState(p, v, a)


def leg_unit_angle(theta_thigh, theta_shank) -> np.ndarray:
    """The leg unit's angle about the foot tip, ``theta = pi - theta_t - theta_s`` (eq. 25).

    The paper's eq. (25) uses magnitudes; with our signed angles it reads ``pi + theta_t + theta_s``.
    """
    return so2.wrap(np.pi + np.asarray(theta_thigh, float) + np.asarray(theta_shank, float))


def hip_over_foot_vector(theta_shank, *, params: Params = DEFAULT) -> np.ndarray:
    """``r_f``, the hip in the leg unit's frame (Sec. 6: [463; 216.5] mm at the stance knee)."""
    th1 = np.asarray(theta_shank, float)
    return params.thigh.length_m * so2.apply(so2.R(-th1), so2.E1) + np.array([params.shank.length_m, 0.0])


@dataclass(frozen=True)
class ProfiledStroke:
    """A constant-acceleration stroke from rest: ``l(t)``, ``v(t)``, ``a(t)`` sampled at ``t``."""

    t: np.ndarray
    l: np.ndarray
    v: np.ndarray
    a: np.ndarray


def stroke(l_start: float, l_end: float, samples: int = 201, *, params: Params = DEFAULT) -> ProfiledStroke:
    """The Sec. 6 stroke: from rest at ``l_start`` with constant acceleration to ``l_end``.

    The acceleration is the profile's (10 m/s^2); the duration follows, ``sqrt(2 |dl| / a)``, which
    for the 50 mm stroke is the paper's 0.1 s.
    """
    if samples < 2:
        raise ParameterError("a stroke needs at least 2 samples", value=samples, allowed=">= 2")
    check_length(np.array([l_start, l_end]), params=params)
    acc = params.stroke_profile.acceleration_m_s2 * np.sign(l_end - l_start)
    duration = np.sqrt(2.0 * abs(l_end - l_start) / params.stroke_profile.acceleration_m_s2)
    t = np.linspace(0.0, duration, samples)
    l = l_start + 0.5 * acc * t**2
    l[-1] = l_end
    return ProfiledStroke(t, l, acc * t, np.full_like(t, acc))


@dataclass(frozen=True)
class Motion:
    """One action of the gait under the Sec. 6 stroke: the stroke and the pendulum it drives."""

    name: str
    joint: str
    stroke: ProfiledStroke
    pendulum: PendulumState


def sec6_motions(samples: int = 201, *, params: Params = DEFAULT) -> dict[str, Motion]:
    """The four actions of one step (Sec. 2, Fig. 3) under the Sec. 6 stroke profile.

    ``shank_lift`` (248 -> 198 mm), ``thigh_swing`` (198 -> 248), ``shank_lower`` (198 -> 248) and
    ``thigh_push`` (248 -> 198, the body moving over the stance foot).
    """
    out = {}
    for act in ACTIONS:
        s = stroke(*act.stroke_lengths(params=params), samples, params=params)
        out[act.name] = Motion(act.name, act.joint, s, parallel_pendulum(act.joint, s.l, s.v, s.a, params=params))
    return out


def stance_knee_angle(*, params: Params = DEFAULT) -> float:
    """The knee angle in stance: the shank cylinder extended onto its stop (Sec. 6: -60 deg)."""
    return float(joint_angle("shank", params.cylinder.length_max_m, params=params))


def home_lengths(*, params: Params = DEFAULT) -> tuple[float, float]:
    """The start-of-step stance: thigh cylinder extended (-85.557 deg), knee on its stance stop."""
    return params.cylinder.length_max_m, params.cylinder.length_max_m


def hip_height(*, params: Params = DEFAULT) -> float:
    """Height of the hips (the trunk frame) over the floor in ``home``: the foot sphere on the floor.

    The foot tip of :func:`foot_position` is the foot sphere's centre (site
    ``{leg}_foot``); it stands one foot radius above the floor.
    """
    lt, ls = home_lengths(params=params)
    foot = foot_position(joint_angle("thigh", lt, params=params), joint_angle("shank", ls, params=params), params=params)
    return float(-foot[1]) + params.foot.radius_m


def hip_position(leg: str, *, params: Params = DEFAULT) -> list[float]:
    """The hip of ``leg`` in the trunk frame: x = +pitch (front), 0, -pitch (rear); y = +-half width."""
    if leg not in LEGS:
        raise ParameterError("unknown leg", value=leg, allowed=", ".join(LEGS))
    x = {"f": 1.0, "m": 0.0, "r": -1.0}[leg[1]] * params.trunk.hip_pitch_m
    half = params.trunk.middle_hip_half_width_m if leg[1] == "m" else params.trunk.hip_half_width_m
    y = (1.0 if leg[0] == "l" else -1.0) * half
    return [x, y, 0.0]
