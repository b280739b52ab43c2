"""The robot at rest: foot loads, the pressures that hold a pose, the push's rise (Secs. 4, 7).

Each holding pressure is the static need of a cylinder (joint torque over the stroke's lever,
by virtual work) times ``valve.hold_margin``, rounded up to a regulator step.
"""

from __future__ import annotations

import math

import numpy as np

from phr_sim.errors import ParameterError
from phr_sim.params import DEFAULT, Params
from phr_sim.robot import actions, kinematics
from phr_sim.robot.actions import JOINTS, LEGS, TRIPOD_A, TRIPOD_B
from phr_sim.robot.kinematics import hip_position, home_lengths
from phr_sim.robot.mass import leg_body, leg_mass, machine_mass
from phr_sim.robot.strokes import Stage


def static_pressure(st: Stage, theta) -> np.ndarray:
    """The driving-chamber pressure that balances gravity at ``theta`` (negative: gravity drives)."""
    theta = np.atleast_1d(np.asarray(theta, float))
    return np.array([-float(st.model.gravity(t)) / float(st.model.generalized_force(t, 1.0)) for t in theta])


#: The stance rig's one leg stands for a tripod (docs/twin.md): 3 stance legs carrying the 3
#: swinging ones, as dynamics.stance_model's default.
STANCE_LEGS = len(TRIPOD_A)
STANCE_CARRIED_LEGS = len(TRIPOD_B)


def round_pressure(p_Pa: float, step_Pa: float, rounding: str = "up") -> float:
    """``p_Pa`` on the grid of ``step_Pa``: the lowest grid value not below it (``"up"``, what a
    regulator must be set to so the stroke gets at least ``p_Pa``) or the nearest one (``"nearest"``)."""
    if rounding == "up":
        return math.ceil(p_Pa / step_Pa - 1e-9) * step_Pa
    if rounding == "nearest":
        return round(p_Pa / step_Pa) * step_Pa
    raise ParameterError("unknown rounding", value=rounding, allowed="'nearest' or 'up'")

def foot_loads(*, params: Params = DEFAULT, total_mass: float | None = None, com_x: float | None = None) -> dict[str, float]:
    """Vertical foot loads (N) in ``home``: a rigid trunk on six equally compliant legs.

    Per side the loads are linear in the foot's x, ``N_i = a + b (x_i - x_c)``, with the side's half
    weight and no moment about the centre of mass at ``x_c = com_x`` (trunk frame; default the
    robot's, the trunk's ``com_forward_m`` weighted by its share of the mass). In ``home`` the feet
    stand 260 mm in front of the hips, so the rear legs carry more than the front ones.
    """
    if total_mass is None:
        total_mass = machine_mass(params=params)
    if com_x is None:
        com_x = params.trunk.mass_kg * params.trunk.com_forward_m / total_mass
    lt, ls = home_lengths(params=params)
    foot = kinematics.foot_position(kinematics.joint_angle("thigh", lt, params=params), kinematics.joint_angle("shank", ls, params=params), params=params)
    half = total_mass * params.gravity_m_s2 / 2.0
    out = {}
    for side in "lr":
        legs = [side + p for p in "fmr"]
        u = np.array([hip_position(leg, params=params)[0] - foot[0] - com_x for leg in legs])
        A = np.array([[len(u), u.sum()], [u.sum(), (u * u).sum()]])
        a, b = np.linalg.solve(A, [half, 0.0])
        out.update({leg: float(a + b * ui) for leg, ui in zip(legs, u)})
    return out


def stance_trunk_mass(*, params: Params = DEFAULT, legs: int = STANCE_LEGS, carried_legs: int = STANCE_CARRIED_LEGS) -> float:
    """The stance rig's trunk mass: one stance leg's share of the trunk and the carried (swinging) legs.

    ``dynamics.stance_model`` moves ``legs`` stance legs alike under a trunk that does not rotate,
    so its equation of motion is ``legs`` times that of one leg under ``1 / legs`` of the load:
    ``(trunk + carried_legs x leg) / legs`` = 8.124 kg for the tripod (18.744 kg + 3 x 1.876 kg) / 3.
    """
    return (params.trunk.mass_kg + carried_legs * leg_mass(params=params)) / legs


def _stance_leg(theta, *, params: Params):
    """A stance leg in its plane at thigh angle ``theta``, its knee on the extended stop
    (:func:`kinematics.stance_knee_angle`): the knee angle, the knee's and the foot tip's positions
    and the shank's centre of mass (on the line from knee to tip)."""
    knee = kinematics.stance_knee_angle(params=params)
    at_knee = kinematics.knee_position(theta, params=params)
    tip = kinematics.foot_position(theta, knee, params=params)
    return knee, at_knee, tip, at_knee + params.shank.com_m[0] * (tip - at_knee) / params.shank.length_m


def knee_load_N(theta_thigh, forward_N, up_N, *, params: Params = DEFAULT) -> np.ndarray:
    """The load (N) along a stance knee's cylinder, the knee on its extended stop
    (:func:`kinematics.stance_knee_angle`), the thigh at ``theta_thigh`` and the floor pushing the
    foot with ``forward_N`` and ``up_N`` at its contact point (arrays alike): the knee torque of
    the floor's force and the shank's weight, ``tau = r_x N + r_y F`` (``r`` the contact point from
    the knee in the leg's plane, its x backward), over the stroke's lever ``F_cyl = tau /
    (dl/dtheta)`` (virtual work). Negative: the load retracts the cylinder off its stop, and its
    cap chamber must supply ``-F_cyl`` to hold it."""
    theta, F, N = np.broadcast_arrays(*(np.asarray(v, float) for v in (theta_thigh, forward_N, up_N)))
    knee, at_knee, tip, shank_com = _stance_leg(theta, params=params)
    r_x, r_y = tip[0] - at_knee[0], tip[1] - params.foot.radius_m - at_knee[1]
    tau = r_x * N + r_y * F - (shank_com[0] - at_knee[0]) * params.shank.mass_kg * params.gravity_m_s2
    return tau / float(kinematics.length_gradient("shank", knee, params=params))


def static_need_N(*, params: Params = DEFAULT, loads: dict[str, float] | None = None) -> dict[str, float]:
    """The largest force (N) a cap chamber must supply to hold ``home`` per joint (``thigh``,
    ``shank``) over the feet's ``loads`` (default :func:`foot_loads`): the load along the stroke
    ``F = tau / (dl/dtheta)`` that retracts the cylinder, 0 where the load presses it onto its stop
    (the knee's: :func:`knee_load_N` of the vertical load)."""
    loads = foot_loads(params=params) if loads is None else loads
    g = params.gravity_m_s2
    lt, _ = home_lengths(params=params)
    th_t = float(kinematics.joint_angle("thigh", lt, params=params))
    _, _, foot, shank_com = _stance_leg(th_t, params=params)
    thigh_com = np.array([math.cos(th_t), math.sin(th_t)]) * params.thigh.com_m[0]
    lever = float(kinematics.length_gradient("thigh", th_t, params=params))
    need = {"thigh": 0.0, "shank": 0.0}
    for N in loads.values():
        tau_hip = foot[0] * N - (shank_com[0] * params.shank.mass_kg + thigh_com[0] * params.thigh.mass_kg) * g
        need["thigh"] = max(need["thigh"], -tau_hip / lever)
        need["shank"] = max(need["shank"], -float(knee_load_N(th_t, 0.0, N, params=params)))
    return need


def stance_knee_need_Pa(*, params: Params = DEFAULT) -> float:
    """The cap pressure (gauge Pa) that just holds the most loaded knee of a tripod in stance, a foot
    carrying half the robot's weight (:func:`tripod_holds`' load), without the hold margin or the
    regulator's rounding: the ideal holding charge of a stance knee."""
    weight = machine_mass(params=params) * params.gravity_m_s2
    need = static_need_N(params=params, loads={leg: 0.5 * weight for leg in actions.LEGS})
    return need["shank"] / params.cylinder.cap_area_m2


def holding_pressures(*, params: Params = DEFAULT, loads: dict[str, float] | None = None) -> dict[str, float]:
    """Gauge pressures (Pa) per actuator that hold ``home``: each cylinder pressed onto its extended stop.

    For each joint the foot load ``N`` and the links' weights give a joint torque ``tau``; along the
    stroke that is the load ``F = tau / (dl/dtheta)`` (virtual work). The extended stop can only
    push back (retract), so the cap chamber must supply ``max(0, -F)``. The knee's load retracts its
    cylinder (about 260 N on a rear leg): its cap pressure is ``valve.hold_margin`` times that, rounded up,
    the same on every knee. The thigh's load presses its cylinder onto the stop by itself; it gets
    the valve's minimum pressure as a preload. Rod chambers are vented.
    """
    need = static_need_N(params=params, loads=loads)
    area = params.cylinder.cap_area_m2
    out = {}
    p_min, p_max = params.valve.p_min_Pa, params.valve.p_max_Pa
    for joint in JOINTS:
        p = params.valve.hold_margin * need[joint] / area
        p = max(p_min, round_pressure(p, params.valve.hold_step_Pa))
        if p > p_max:
            raise ParameterError(
                f"holding the {joint} cylinder on its stop ({'knee' if joint == 'shank' else 'hip'}) needs more than the valve's maximum pressure",
                value=f"{p / 1e6:.3f} MPa ({params.valve.hold_margin:g} x the static need {need[joint] / area / 1e6:.3f} MPa, "
                      f"rounded up to {params.valve.hold_step_Pa / 1e6:g} MPa)",
                allowed=f"<= {p_max / 1e6:g} MPa",
                hint="lighten the trunk or move the cylinder pivots, or lower [valve] hold_margin or hold_step_MPa",
            )
        for leg in LEGS:
            out[f"{leg}_{joint}_cap"] = p
            out[f"{leg}_{joint}_rod"] = 0.0
    return out


def tripod_holds(*, params: Params = DEFAULT) -> dict[str, float]:
    """Holding pressures for a leg of a tripod in stance: the home keyframe's rule (1.5 times the
    static need) for a foot carrying half the robot's weight. On three legs the most loaded foot
    carries up to that (195 of 405 N at the start of a push); the six-leg home pressures let the
    knees fold."""
    weight = machine_mass(params=params) * params.gravity_m_s2
    return holding_pressures(params=params, loads={leg: 0.5 * weight for leg in actions.LEGS})


def push_rise_m(*, params: Params = DEFAULT) -> float:
    """How far a push raises the hips over the stance foot, stop to stop (m). ``[gait] push =
    "thigh"``: the knee on its stance stop, 67 mm with the paper's mounting (docs/paper-errata.md),
    about 0 with a push arc that straddles the vertical. ``"thigh+knee"``: the knee cylinder
    retracts with the thigh's, -10.3 mm on the paper's robot (the hips end a little low)."""
    thigh_retracted, thigh_extended = kinematics.angle_range("thigh", params=params)
    knee = kinematics.stance_knee_angle(params=params)
    knee_end = kinematics.angle_range("shank", params=params)[0] if params.gait.push == "thigh+knee" else knee
    return float(kinematics.foot_position(thigh_extended, knee, params=params)[1] - kinematics.foot_position(thigh_retracted, knee_end, params=params)[1])


def landing_time(*, params: Params = DEFAULT) -> float:
    """How long the trunk takes to come down onto a tripod that landed short: free fall over the
    push's rise (:func:`push_rise_m`), with 20 % to settle."""
    return 1.2 * math.sqrt(2.0 * max(push_rise_m(params=params), 0.0) / params.gravity_m_s2)


def tripod_load_shares(*, params: Params = DEFAULT) -> dict[str, float]:
    """Each stance foot's share of a tripod's load at mid-push, by hip position (``"f"``, ``"m"``,
    ``"r"``; tripod B mirrors tripod A): a tripod is statically determinate, so the three vertical
    loads follow from the vertical balance and the two moments about the centre of mass (trunk
    frame, the centre of mass at the trunk's ``com_forward_m`` weighted by its share of the mass).
    The feet stand ahead of their hips by the mean of the push's start and end offsets
    (:func:`push_rise_m`'s poses). On the paper's rectangle the middle foot carries half the load."""
    thigh_retracted, thigh_extended = kinematics.angle_range("thigh", params=params)
    knee = kinematics.stance_knee_angle(params=params)
    knee_end = kinematics.angle_range("shank", params=params)[0] if params.gait.push == "thigh+knee" else knee
    ahead = -0.5 * float(kinematics.foot_position(thigh_extended, knee, params=params)[0]
                         + kinematics.foot_position(thigh_retracted, knee_end, params=params)[0])
    com_x = params.trunk.mass_kg * params.trunk.com_forward_m / machine_mass(params=params)
    feet = np.array([[hip_position(leg, params=params)[0] + ahead, hip_position(leg, params=params)[1]] for leg in TRIPOD_A])
    A = np.vstack([np.ones(3), feet[:, 0], feet[:, 1]])
    shares = np.linalg.solve(A, [1.0, com_x, 0.0])
    return {leg[1]: float(x) for leg, x in zip(TRIPOD_A, shares)}


def tripod_foot_forces(theta, omega, alpha, *, params: Params = DEFAULT, feet: str = "rolling",
                       torque_offsets: dict[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
    """The floor's force on each stance foot of tripod A, ``(forward F, up N)`` (N), in a push of
    the one-angle stance model (Sec. 4.2) at thigh angle, rate and acceleration ``theta, omega,
    alpha`` (arrays alike), all three feet planted: what the push asks of the floor.

    The machine (mass ``M``; its centre of mass at the hips' height, offset by the trunk's and the
    legs' own, the legs taken in the stance legs' pose) accelerates with the hips, ``a = d^2 hip /
    dt^2`` of eq. (12) (the feet ``"rolling"``, as :func:`phr_sim.robot.strokes.stage` has them, or
    ``"pinned"``). The vertical loads follow from the vertical balance and the moments about the
    centre of mass (a tripod is statically determinate; accelerating forward moves ``M z_c a_x``
    of moment onto the rear foot). The three legs stand alike and their cylinders pull alike, so
    each leg's moment about its hip, ``-(H F_i + d N_i)`` (the contact point ``d`` ahead of and
    ``H`` below the hip), is the same for all three: with ``sum F_i = M a_x``,
    ``F_i = M a_x / 3 + (d / H) (sum N / 3 - N_i)``. A foot slips where ``|F_i| > mu N_i``.

    ``torque_offsets``: where the cylinders do not pull alike (a leg whose cylinder vents, a
    per-leg push), each leg's cylinder torque about its hip less the three legs' mean, ``tau_i -
    mean tau`` (N m, in the push's sense: a cylinder that pushes harder than the mean has a
    positive offset), by leg of tripod A: ``F_i`` grows by ``offset_i / H``, the harder pushing
    legs taking more of the forward force. The vertical loads do not
    change (the horizontal forces' sum is still ``M a_x``). ``tests/robot/test_statics.py`` checks
    it against the twin's contact forces."""
    theta, omega, alpha = np.broadcast_arrays(*(np.asarray(v, float) for v in (theta, omega, alpha)))
    knee = kinematics.stance_knee_angle(params=params)
    r = params.foot.radius_m
    step = 1e-5

    def hip(th, rolled: bool):  # the hip over its foot's contact point (forward, up), the roll's advance with it
        tip = kinematics.foot_position(th, knee, params=params)
        return np.array([tip[0] + (r * th if rolled else 0.0), r - tip[1]])

    fwd, H = hip(theta, False)
    rolled = feet == "rolling"
    d1 = (hip(theta + step, rolled) - hip(theta - step, rolled)) / (2.0 * step)
    d2 = (hip(theta + step, rolled) - 2.0 * hip(theta, rolled) + hip(theta - step, rolled)) / step**2
    a_x, a_z = d1 * alpha + d2 * omega**2
    M = machine_mass(params=params)
    m_leg, _, leg_com, _, _ = leg_body(knee, params=params)
    legs_z = np.sin(theta) * leg_com[0] + np.cos(theta) * leg_com[1]  # a leg's centre below its hip
    z_c = H + (params.trunk.mass_kg * params.trunk.com_height_m + 6.0 * m_leg * legs_z) / M
    x_c = params.trunk.mass_kg * params.trunk.com_forward_m / M
    W = M * (params.gravity_m_s2 + a_z)
    hips = np.array([hip_position(leg, params=params)[:2] for leg in TRIPOD_A])
    N = np.empty((3,) + theta.shape)
    for k in np.ndindex(theta.shape):
        A = np.vstack([np.ones(3), hips[:, 0] - fwd[k], hips[:, 1]])
        N[(slice(None),) + k] = np.linalg.solve(A, [W[k], W[k] * x_c - M * z_c[k] * a_x[k], 0.0])
    offsets = {} if torque_offsets is None else torque_offsets
    return {leg: np.array([M * a_x / 3.0 + (-fwd / H) * (W / 3.0 - N[i]) + np.asarray(offsets.get(leg, 0.0)) / H, N[i]])
            for i, leg in enumerate(TRIPOD_A)}
