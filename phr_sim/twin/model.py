"""The MuJoCo model of the hexapod, built as a :class:`mujoco.MjSpec` from :class:`~phr_sim.params.Params`.

This module is the one source of truth for the twin's model: ``models/phr.xml`` and
``models/scene.xml`` are its output for the default parameters (``scripts/build_model.py``), and
the tests check that every pivot, length, mass, inertia and area of the compiled model is the
parameters'. Everything here is pure: it builds specs and strings, it writes no files.

Frames (``docs/conventions.md``, ``docs/twin.md``): paper X -> MuJoCo -x, paper Y -> MuJoCo z, so
the robot walks towards MuJoCo +x and the left legs sit at +y. A paper vector (px, py) in a leg's
plane is the local MuJoCo vector (-px, 0, py). Every hinge axis is +y: a counter-clockwise paper
rotation is a positive rotation about +y, so each hinge's ``qpos`` is the paper's signed angle.
Links have the identity orientation at ``qpos = 0`` (the thigh along paper +X = MuJoCo -x).

Each cylinder is a mechanism: a tube hinged on the parent at O2, a rod on a slide along the tube
axis (``qpos`` = extension beyond the retracted length), and the rod's end pinned to the driven
link at O3 by an equality ``connect`` between two sites.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import mujoco
import numpy as np

from phr_sim.errors import ParameterError
from phr_sim.params import DEFAULT, Params
from phr_sim.robot import kinematics
from phr_sim.robot.actions import CHAMBERS, JOINTS, LEGS
from phr_sim.robot.kinematics import hip_height, hip_position, home_lengths
from phr_sim.robot.statics import holding_pressures, stance_trunk_mass

RIGS = ("free", "single_leg", "stance")


#: The collision bits (``contype``/``conaffinity``): the floor has MuJoCo's default 1/1, a foot
#: 1/0 (it touches the floor only), the robot's parts (class ``part``) 2/2: every link, tube and
#: rod touches the trunk and every other part but not the floor, less the pairs of
#: :func:`part_excludes`.
PART_BIT = 2


def hinged_pairs(leg: str) -> tuple[tuple[str, str], ...]:
    """The body pairs of one leg that overlap by construction: the knee (thigh and shank overlap at
    their hinge), each rod in its tube, each rod's end on the link it is pinned to, and the knee
    cylinder's tube hinged on the thigh. Their contacts are excluded and no check measures them."""
    return (
        (f"{leg}_thigh", f"{leg}_shank"),
        (f"{leg}_thigh_tube", f"{leg}_thigh_rod"),
        (f"{leg}_shank_tube", f"{leg}_shank_rod"),
        (f"{leg}_thigh_rod", f"{leg}_thigh"),
        (f"{leg}_shank_rod", f"{leg}_shank"),
        (f"{leg}_shank_tube", f"{leg}_thigh"),
    )


def part_excludes(leg: str) -> tuple[tuple[str, str], ...]:
    """The body pairs of one leg whose contacts the model excludes: :func:`hinged_pairs`, and the
    thigh cylinder's tube against the trunk, which carries its pivot O2 (on the paper's robot the
    tube lies against the trunk's side; the design check still measures how far it goes in). The
    thigh against the trunk is not excluded: a leg mounted beside the trunk clears it."""
    return hinged_pairs(leg) + (("trunk", f"{leg}_thigh_tube"),)


@dataclass(frozen=True)
class Soft:
    """A MuJoCo soft constraint: ``solref = (timeconst, dampratio)``, ``solimp = (dmin, dmax, width)``.

    The static violation under a force ``f`` is about ``f (1 - d) A / (d k)`` with
    ``k = 1 / (dmax^2 timeconst^2 dampratio^2)`` and ``A`` the constraint's inverse mass, which for a
    cylinder's light rod is large (1/0.043 kg): MuJoCo's default (0.02 s, d = 0.9-0.95) would let
    the pins stretch by centimetres. The defaults below (d = 0.9999, MuJoCo's maximum) keep stops and
    pins within micrometres under 0.8 MPa (``docs/twin.md``). MuJoCo raises any ``timeconst``
    below twice the timestep to that (its "refsafe" rule): 1 ms is the floor at 0.5 ms.
    """

    timeconst_s: float = 0.002
    dampratio: float = 1.0
    dmin: float = 0.9999
    dmax: float = 0.9999
    width: float = 0.001

    @property
    def solref(self) -> list[float]:
        return [self.timeconst_s, self.dampratio]

    @property
    def solimp(self) -> list[float]:
        return [self.dmin, self.dmax, self.width, 0.5, 2.0]


@dataclass(frozen=True)
class Cushion:
    """The cylinder's end stops: the stroke slide's joint limit.

    A stiff, critically damped stop by default (the paper's cylinder has no cushion data): a rod
    arriving at speed v sinks about ``v * stop.timeconst_s / e`` before it stops. Raise
    ``stop.timeconst_s`` or lower the impedance for a softer landing, and ``margin_m`` to let the
    stop act that far before the end of the stroke.
    """

    stop: Soft = field(default_factory=Soft)
    margin_m: float = 0.0


@dataclass(frozen=True)
class Options:
    """How the model is simulated (``docs/twin.md`` gives the reasons for each default)."""

    # Semi-implicit Euler at 0.5 ms, chosen by the convergence study of docs/twin.md: the largest step
    # at which halving it moves every swing stage's end angle by less than 0.05 deg (1 ms moves the
    # thigh swing's by 0.10 deg). The forces read at a step are the forces applied over it. It runs
    # half a step ahead (an angle error of omega dt / 2, 0.3-0.7 % RMS of a 0.15 MPa swing). MuJoCo's
    # Euler treats joint damping implicitly, as implicitfast does; implicitfast adds only actuator
    # and fluid velocity derivatives, which this model has none of (fixed gains, no bias: a flow
    # model sets ctrl from outside), so both give the same trajectory (to 1e-15 rad) and Euler is
    # 1.25x faster. Choose "implicitfast" once a velocity-dependent actuator enters the model. RK4
    # at 1 ms matches the analytic swing to 0.001 % but its stiff constraint forces vary within a
    # step, so contact and stop forces read between steps are off by up to 20 % in stance, and it
    # costs 1.5x more.
    timestep_s: float = 0.0005
    integrator: str = "euler"
    # Elliptic friction cones and sparse Jacobians: the same physics as pyramidal/dense to within
    # the solver's tolerance, and together 1.1x faster for this 42-dof, 66-row model.
    cone: str = "elliptic"
    jacobian: str = "sparse"
    # MuJoCo's constraint islands: the robot is one island (every leg hangs on the trunk), so finding
    # them each step is pure cost (1.1x). True splits a scene with several separate bodies.
    islands: bool = False
    cushion: Cushion = field(default_factory=Cushion)
    # The rod's pin: the loop-closing connect, at twice the timestep (MuJoCo's floor): an 0.8 MPa
    # stroke slamming onto its stop stretches it by 35 um (by 140 um with a 2 ms time constant).
    pin: Soft = field(default_factory=lambda: Soft(timeconst_s=0.001))
    # The foot on the floor.
    contact: Soft = field(default_factory=lambda: Soft(timeconst_s=0.004, dmin=0.95, dmax=0.99, width=0.001))
    # The test rig's joint locks (equality joint, off until Twin.lock).
    lock: Soft = field(default_factory=Soft)
    # Viscous damping of the link hinges and of the stroke (seal friction); 0 as in the paper.
    joint_damping: float = 0.0
    stroke_damping: float = 0.0

    def __post_init__(self) -> None:
        if self.integrator not in _INTEGRATORS:
            raise ParameterError("unknown integrator", value=self.integrator, allowed=", ".join(_INTEGRATORS))
        if self.cone not in _CONES:
            raise ParameterError("unknown friction cone", value=self.cone, allowed=", ".join(_CONES))
        if self.jacobian not in _JACOBIANS:
            raise ParameterError("unknown jacobian", value=self.jacobian, allowed=", ".join(_JACOBIANS))
        if not (0.0 < self.timestep_s <= 0.01):
            raise ParameterError("timestep is not usable", value=self.timestep_s, allowed="(0, 0.01] s")


_INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}


_CONES = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}


_JACOBIANS = {"dense": mujoco.mjtJacobian.mjJAC_DENSE, "sparse": mujoco.mjtJacobian.mjJAC_SPARSE, "auto": mujoco.mjtJacobian.mjJAC_AUTO}


def to_mj(v) -> list[float]:
    """A paper-plane vector ``(px, py)`` as the local MuJoCo vector ``(-px, 0, py)``."""
    return [-float(v[0]), 0.0, float(v[1])]


def from_mj(v) -> np.ndarray:
    """A MuJoCo vector (last axis x, y, z) as the paper-plane vector ``(-x, z)``."""
    v = np.asarray(v, float)
    return np.stack([-v[..., 0], v[..., 2]], axis=-1)


def quat_y(theta: float) -> list[float]:
    """The quaternion of a rotation by ``theta`` about +y (a counter-clockwise paper rotation)."""
    return [math.cos(theta / 2.0), 0.0, math.sin(theta / 2.0), 0.0]


def leg_pose(l_thigh: float, l_shank: float, *, params: Params = DEFAULT) -> dict[str, float]:
    """The six ``qpos`` of one leg whose cylinders have pin-to-pin lengths ``l_thigh``, ``l_shank``.

    Keys are the joint names without the leg prefix: ``thigh``, ``shank`` (the paper's joint
    angles), ``thigh_tube``, ``shank_tube`` (``theta2``, the cylinder's direction O2 -> O3 in its
    parent's frame) and ``thigh_stroke``, ``shank_stroke`` (extension beyond the retracted length).
    """
    out = {}
    for joint, l in (("thigh", l_thigh), ("shank", l_shank)):
        state = kinematics.parallel_pendulum(joint, l, params=params)
        out[joint] = float(state.theta1)
        out[f"{joint}_tube"] = float(state.theta2)
        out[f"{joint}_stroke"] = float(l) - params.cylinder.length_min_m
    return out


def tube_inertia(mass: float, planar: float, radius: float) -> list[float]:
    """Diagonal inertia of a link, tube or rod in its frame (x along its axis, y the hinge axis).

    The paper gives only the planar one (about y, at the centre of mass). About the part's own
    axis we take a tube of ``radius``, ``m r^2 / 2``; about the third axis the planar one (a
    slender rod). The triangle inequality holds for any such pair.
    """
    return [mass * radius**2 / 2.0, planar, planar]


def _defaults(spec: mujoco.MjSpec, *, params: Params, opts: Options, lag: bool) -> dict[str, mujoco.MjsDefault]:
    cyl = params.cylinder
    main = spec.add_default("phr", spec.default)
    main.joint.axis = [0.0, 1.0, 0.0]
    main.joint.damping = [opts.joint_damping, 0.0, 0.0]
    main.site.group = 4
    main.site.size = [0.005, 0.0, 0.0]
    main.geom.contype = 0
    main.geom.conaffinity = 0
    main.equality.solref = opts.pin.solref
    main.equality.solimp = opts.pin.solimp
    c = {"phr": main}
    c["visual"] = spec.add_default("visual", main)
    c["visual"].geom.group = 2
    c["visual"].geom.density = 0.0
    c["collision"] = spec.add_default("collision", main)
    c["collision"].geom.group = 3
    c["foot"] = spec.add_default("foot", c["collision"])
    g = c["foot"].geom
    g.type = mujoco.mjtGeom.mjGEOM_SPHERE
    g.size = [params.foot.radius_m, 0.0, 0.0]
    g.contype = 1
    g.conaffinity = 0
    g.condim = 3
    g.priority = 1  # the foot's friction and softness win over the floor's
    g.friction = [params.foot.friction, 0.005, 0.0001]
    g.solref = opts.contact.solref
    g.solimp = opts.contact.solimp
    # The robot's parts against each other (PART_BIT): frictionless, as stiff as the foot's contact.
    c["part"] = spec.add_default("part", c["collision"])
    g = c["part"].geom
    g.contype = PART_BIT
    g.conaffinity = PART_BIT
    g.condim = 1
    g.density = 0.0
    g.solref = opts.contact.solref
    g.solimp = opts.contact.solimp
    c["thigh"] = spec.add_default("thigh", main)
    c["shank"] = spec.add_default("shank", main)
    c["cylinder_tube"] = spec.add_default("cylinder_tube", main)
    c["cylinder_rod"] = spec.add_default("cylinder_rod", main)
    j = c["cylinder_rod"].joint
    j.type = mujoco.mjtJoint.mjJNT_SLIDE
    j.axis = [-1.0, 0.0, 0.0]  # along the tube, from O2 towards O3
    j.range = [0.0, cyl.stroke_m]
    j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    j.damping = [opts.stroke_damping, 0.0, 0.0]
    j.solref_limit = opts.cushion.stop.solref
    j.solimp_limit = opts.cushion.stop.solimp
    j.margin = opts.cushion.margin_m
    c["lock"] = spec.add_default("lock", main)
    c["lock"].equality.solref = opts.lock.solref
    c["lock"].equality.solimp = opts.lock.solimp
    c["lock"].equality.active = False
    c["cylinder"] = spec.add_default("cylinder", main)
    a = c["cylinder"].actuator
    a.trntype = mujoco.mjtTrn.mjTRN_JOINT
    if lag:
        # the command is the valve's: a supply level in [0, p_max]
        a.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        a.ctrlrange = [0.0, params.valve.p_max_Pa]
    else:
        # the command is the chamber's gauge pressure, whatever it is: below atmosphere it pulls,
        # above the valve's rating it still pushes (Pneumatics reports it, nothing clips it)
        a.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
    a.gaintype = mujoco.mjtGain.mjGAIN_FIXED
    a.biastype = mujoco.mjtBias.mjBIAS_NONE
    if lag:
        # filterexact integrates the lag exactly under Euler and implicit(fast); under RK4 MuJoCo
        # 4.0.1 mixes its exact update into the RK stages (3 % off after one time constant at
        # 1 ms), while plain filter is integrated by RK4 itself to 5e-7.
        exact = opts.integrator != "rk4"
        a.dyntype = mujoco.mjtDyn.mjDYN_FILTEREXACT if exact else mujoco.mjtDyn.mjDYN_FILTER
        a.dynprm = [params.valve.lag_time_constant_s] + [0.0] * 9
    else:
        a.dyntype = mujoco.mjtDyn.mjDYN_NONE
    return c


def _materials(spec: mujoco.MjSpec) -> None:
    for name, rgba in (
        ("trunk", [0.25, 0.3, 0.35, 1.0]),
        ("link", [0.75, 0.75, 0.78, 1.0]),
        ("tube", [0.2, 0.45, 0.75, 1.0]),
        ("rod", [0.85, 0.85, 0.85, 1.0]),
        ("foot", [0.1, 0.1, 0.1, 1.0]),
    ):
        spec.add_material(name=name, rgba=rgba)


def _inertial(body: mujoco.MjsBody, mass: float, com, inertia) -> None:
    body.explicitinertial = True
    body.mass = float(mass)
    body.ipos = [float(x) for x in com]
    body.inertia = [float(x) for x in inertia]


def _cylinder(
    parent: mujoco.MjsBody,
    leg: str,
    joint: str,
    joint_origin: list[float],
    theta2_ref: float,
    *, params: Params,
    c: dict,
) -> None:
    """Tube hinged at O2 on ``parent``, rod sliding in it; sites at O2 (parent) and the rod's end."""
    cyl = params.cylinder
    pend = params.pendulum(joint)
    o2 = [a + b for a, b in zip(joint_origin, to_mj(pend.r2_m))]
    name = f"{leg}_{joint}"
    parent.add_site(name=f"{name}_cyl_base", pos=o2)
    tube_radius = cyl.bore_m / 2.0 + cyl.tube_wall_m
    # The tube frame is turned by theta2 at home: its -x axis points from O2 to O3 there, and with
    # ref = theta2 the hinge's qpos is theta2 itself in every pose.
    tube = parent.add_body(name=f"{name}_tube", pos=o2, quat=quat_y(theta2_ref))
    _inertial(tube, cyl.tube_mass_kg, [-cyl.tube_com_m, 0.0, 0.0], tube_inertia(cyl.tube_mass_kg, cyl.tube_inertia_kg_m2, tube_radius))
    tube.add_joint(name=f"{name}_tube", type=mujoco.mjtJoint.mjJNT_HINGE, ref=theta2_ref, default=c["cylinder_tube"])
    tube_len = 2.0 * cyl.tube_com_m
    tube.add_geom(
        name=f"{name}_tube", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0.0, 0.0, 0.0, -tube_len, 0.0, 0.0],
        size=[tube_radius, 0.0, 0.0], material="tube", default=c["visual"],
    )
    tube.add_geom(
        name=f"{name}_tube_part", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0.0, 0.0, 0.0, -tube_len, 0.0, 0.0],
        size=[tube_radius, 0.0, 0.0], default=c["part"],
    )
    # The rod's frame sits at its pin O3 when the cylinder is retracted (slide qpos 0).
    rod = tube.add_body(name=f"{name}_rod", pos=[-cyl.length_min_m, 0.0, 0.0])
    _inertial(rod, cyl.rod_mass_kg, [cyl.rod_com_m, 0.0, 0.0], tube_inertia(cyl.rod_mass_kg, cyl.rod_inertia_kg_m2, cyl.rod_diameter_m / 2.0))
    rod.add_joint(name=f"{name}_stroke", default=c["cylinder_rod"])
    rod.add_geom(
        name=f"{name}_rod", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0.0, 0.0, 0.0, 2.0 * cyl.rod_com_m, 0.0, 0.0],
        size=[cyl.rod_diameter_m / 2.0, 0.0, 0.0], material="rod", default=c["visual"],
    )
    rod.add_geom(
        name=f"{name}_rod_part", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0.0, 0.0, 0.0, 2.0 * cyl.rod_com_m, 0.0, 0.0],
        size=[cyl.rod_diameter_m / 2.0, 0.0, 0.0], default=c["part"],
    )
    rod.add_site(name=f"{name}_rod_end", pos=[0.0, 0.0, 0.0])


def _leg(trunk: mujoco.MjsBody, leg: str, *, params: Params, c: dict, theta2: dict[str, float]) -> None:
    th, sh = params.thigh, params.shank
    hip = hip_position(leg, params=params)
    trunk.add_site(name=f"{leg}_hip", pos=hip)
    thigh = trunk.add_body(name=f"{leg}_thigh", pos=hip)
    _inertial(thigh, th.mass_kg, to_mj(th.com_m), tube_inertia(th.mass_kg, th.inertia_kg_m2, th.radius_m))
    thigh.add_joint(name=f"{leg}_thigh", type=mujoco.mjtJoint.mjJNT_HINGE, default=c["thigh"])
    thigh.add_geom(
        name=f"{leg}_thigh", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0.0, 0.0, 0.0] + to_mj((th.length_m, 0.0)),
        size=[th.radius_m, 0.0, 0.0], material="link", default=c["visual"],
    )
    thigh.add_geom(
        name=f"{leg}_thigh_part", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0.0, 0.0, 0.0] + to_mj((th.length_m, 0.0)),
        size=[th.radius_m, 0.0, 0.0], default=c["part"],
    )
    thigh.add_site(name=f"{leg}_thigh_cyl_end", pos=to_mj(params.thigh_pendulum.r1_m))
    knee = to_mj((th.length_m, 0.0))
    thigh.add_site(name=f"{leg}_knee", pos=knee)
    shank = thigh.add_body(name=f"{leg}_shank", pos=knee)
    _inertial(shank, sh.mass_kg, to_mj(sh.com_m), tube_inertia(sh.mass_kg, sh.inertia_kg_m2, sh.radius_m))
    shank.add_joint(name=f"{leg}_shank", type=mujoco.mjtJoint.mjJNT_HINGE, default=c["shank"])
    tip = to_mj((sh.length_m, 0.0))
    shank.add_geom(
        name=f"{leg}_shank", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0.0, 0.0, 0.0] + tip,
        size=[sh.radius_m * 0.8, 0.0, 0.0], material="link", default=c["visual"],
    )
    shank.add_geom(
        name=f"{leg}_shank_part", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0.0, 0.0, 0.0] + tip,
        size=[sh.radius_m * 0.8, 0.0, 0.0], default=c["part"],
    )
    shank.add_site(name=f"{leg}_shank_cyl_end", pos=to_mj(params.shank_pendulum.r1_m))
    shank.add_geom(name=f"{leg}_foot", pos=tip, material="foot", default=c["foot"])
    # The foot tip (kinematics.foot_position) is the sphere's centre; the site's sphere, a little
    # larger than the foot, holds the touch sensor's contacts.
    shank.add_site(name=f"{leg}_foot", pos=tip, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[1.25 * params.foot.radius_m, 0.0, 0.0])
    _cylinder(thigh, leg, "shank", knee, theta2["shank"], params=params, c=c)
    _cylinder(trunk, leg, "thigh", hip, theta2["thigh"], params=params, c=c)


def build(
    *, params: Params = DEFAULT,
    rig: str = "free",
    lag: bool = True,
    legs: tuple[str, ...] | None = None,
    options: Options | None = None,
) -> mujoco.MjSpec:
    """The hexapod as an :class:`mujoco.MjSpec` (no floor: see :func:`add_scene`).

    ``rig="free"``: the trunk on a free joint, all six legs, a ``home`` keyframe standing on the
    floor. ``rig="single_leg"``: the trunk welded to the world with its hips
    ``trunk.rig_hip_height_m`` up and only ``legs`` (default ``("lf",)``), for stage-by-stage
    checks. ``rig="stance"``: the analytic stance model's mechanism (``dynamics.stance_model``): one
    leg (default ``("lf",)``) whose foot tip is pinned to the world (connect ``{leg}_foot_pin`` to
    site ``{leg}_foot_pivot``, the foot's home position; the foot does not touch the floor), its knee
    locked on the stance stop (``{leg}_shank_lock`` active), under a trunk that only translates in
    the leg's plane (slides ``root_x``, ``root_z``) with :func:`stance_trunk_mass`. ``lag=False`` drops the actuators' first-order pressure lag: ``ctrl`` is then the
    chamber pressure itself.
    """
    if rig not in RIGS:
        raise ParameterError("unknown rig", value=rig, allowed=", ".join(RIGS))
    legs = (LEGS if rig == "free" else ("lf",)) if legs is None else tuple(legs)
    for leg in legs:
        if leg not in LEGS or legs.count(leg) > 1:
            raise ParameterError("legs must be distinct leg names", value=leg, allowed=", ".join(LEGS))
    if rig == "stance" and len(legs) != 1:
        raise ParameterError("the stance rig carries one leg", value=legs, allowed="one leg name, e.g. ('lf',)")
    opts = Options() if options is None else options
    cyl = params.cylinder

    spec = mujoco.MjSpec()
    spec.modelname = {"free": "phr", "single_leg": "phr_single_leg", "stance": "phr_stance"}[rig]
    spec.comment = header_comment(params=params, rig=rig)
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    spec.option.timestep = opts.timestep_s
    spec.option.integrator = _INTEGRATORS[opts.integrator]
    spec.option.cone = _CONES[opts.cone]
    spec.option.jacobian = _JACOBIANS[opts.jacobian]
    if not opts.islands:
        spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
    # A link collides with its parent body too (a thigh with the trunk), less part_excludes' pairs.
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_FILTERPARENT)
    spec.option.gravity = [0.0, 0.0, -params.gravity_m_s2]
    c = _defaults(spec, params=params, opts=opts, lag=lag)
    _materials(spec)

    lt, ls = home_lengths(params=params)
    home = leg_pose(lt, ls, params=params)
    theta2 = {j: home[f"{j}_tube"] for j in JOINTS}
    z0 = params.trunk.rig_hip_height_m if rig == "single_leg" else hip_height(params=params)
    trunk = spec.worldbody.add_body(name="trunk", pos=[0.0, 0.0, z0], childclass="phr")
    if rig == "free":
        trunk.add_freejoint(name="root")
    elif rig == "stance":
        # translation in the leg's plane only: the trunk of eq. (12) does not rotate
        for axis, vec in (("x", [1.0, 0.0, 0.0]), ("z", [0.0, 0.0, 1.0])):
            trunk.add_joint(name=f"root_{axis}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=vec)
    tr = params.trunk
    a, b, h = tr.size_m
    m = stance_trunk_mass(params=params) if rig == "stance" else tr.mass_kg
    _inertial(trunk, m, [tr.com_forward_m, 0.0, tr.com_height_m], [m * (b * b + h * h) / 12.0, m * (a * a + h * h) / 12.0, m * (a * a + b * b) / 12.0])
    trunk.add_geom(name="trunk", type=mujoco.mjtGeom.mjGEOM_BOX, size=[a / 2.0, b / 2.0, h / 2.0], material="trunk", default=c["visual"])
    trunk.add_geom(name="trunk_part", type=mujoco.mjtGeom.mjGEOM_BOX, size=[a / 2.0, b / 2.0, h / 2.0], default=c["part"])
    trunk.add_site(name="imu", pos=[0.0, 0.0, 0.0])
    for leg in legs:
        _leg(trunk, leg, params=params, c=c, theta2=theta2)

    for leg in legs:
        for body1, body2 in part_excludes(leg):
            spec.add_exclude(bodyname1=body1, bodyname2=body2)
    for leg in legs:
        for joint in JOINTS:
            n = f"{leg}_{joint}"
            spec.add_equality(
                name=f"{n}_pin", type=mujoco.mjtEq.mjEQ_CONNECT, objtype=mujoco.mjtObj.mjOBJ_SITE,
                name1=f"{n}_rod_end", name2=f"{n}_cyl_end", default=c["phr"],
            )
    if rig == "stance":
        _stance_pivot(spec, legs[0], params=params, z0=z0, home=home)
    for leg in legs:
        for joint in JOINTS:
            n = f"{leg}_{joint}"
            for target in (n, f"{n}_stroke"):
                # Holds the joint at qpos0 + data[0] (polycoef a0) while active: see Twin.lock.
                eq = spec.add_equality(name=f"{target}_lock", type=mujoco.mjtEq.mjEQ_JOINT, name1=target, default=c["lock"])
                if rig == "stance" and target == f"{leg}_shank":
                    # the stance model's knee is locked on its stance stop (qpos0 of a link hinge is 0)
                    eq.active = True
                    eq.data = [home["shank"]] + list(eq.data[1:])

    for leg in legs:
        for joint in JOINTS:
            n = f"{leg}_{joint}"
            for chamber, area in (("cap", cyl.cap_area_m2), ("rod", -cyl.rod_area_m2)):
                spec.add_actuator(name=f"{n}_{chamber}", target=f"{n}_stroke", gainprm=[area] + [0.0] * 9, default=c["cylinder"])

    _sensors(spec, legs)

    if rig == "free":
        _home_key(spec, params=params, legs=legs, z0=z0, home=home, lag=lag)
    else:
        _home_key(spec, params=params, legs=legs, z0=None, home=home, lag=lag, pressures=False)
    return spec


def _stance_pivot(spec: mujoco.MjSpec, leg: str, *, params: Params, z0: float, home: dict[str, float]) -> None:
    """The stance rig's foot: pinned at its home position (site ``{leg}_foot_pivot`` on the world).

    The pin is a connect between the foot site and the pivot, with the cylinder pins' softness: a
    hinge at a fixed point, as the stance model's foot. The foot geom is taken off the floor's
    contacts: the pinned sphere turns about its centre, and floor friction would brake it.
    """
    foot = kinematics.foot_position(home["thigh"], home["shank"], params=params)
    hip = hip_position(leg, params=params)
    pivot = [h + f for h, f in zip(hip, to_mj(foot))]
    pivot[2] += z0
    spec.worldbody.add_site(name=f"{leg}_foot_pivot", pos=pivot, group=4, size=[0.005, 0.0, 0.0])
    spec.geom(f"{leg}_foot").contype = 0
    spec.add_equality(
        name=f"{leg}_foot_pin", type=mujoco.mjtEq.mjEQ_CONNECT, objtype=mujoco.mjtObj.mjOBJ_SITE,
        name1=f"{leg}_foot", name2=f"{leg}_foot_pivot", default=spec.find_default("phr"),
    )


def _sensors(spec: mujoco.MjSpec, legs) -> None:
    S, O = mujoco.mjtSensor, mujoco.mjtObj
    for leg in legs:
        for joint in JOINTS:
            n = f"{leg}_{joint}"
            spec.add_sensor(name=f"{n}_angle", type=S.mjSENS_JOINTPOS, objtype=O.mjOBJ_JOINT, objname=n)
            spec.add_sensor(name=f"{n}_rate", type=S.mjSENS_JOINTVEL, objtype=O.mjOBJ_JOINT, objname=n)
            spec.add_sensor(name=f"{n}_extension", type=S.mjSENS_JOINTPOS, objtype=O.mjOBJ_JOINT, objname=f"{n}_stroke")
            for chamber in CHAMBERS:
                spec.add_sensor(name=f"{n}_{chamber}_force", type=S.mjSENS_ACTUATORFRC, objtype=O.mjOBJ_ACTUATOR, objname=f"{n}_{chamber}")
    for leg in legs:
        spec.add_sensor(name=f"{leg}_foot_touch", type=S.mjSENS_TOUCH, objtype=O.mjOBJ_SITE, objname=f"{leg}_foot")
    spec.add_sensor(name="trunk_pos", type=S.mjSENS_FRAMEPOS, objtype=O.mjOBJ_SITE, objname="imu")
    spec.add_sensor(name="trunk_quat", type=S.mjSENS_FRAMEQUAT, objtype=O.mjOBJ_SITE, objname="imu")
    spec.add_sensor(name="trunk_linvel", type=S.mjSENS_FRAMELINVEL, objtype=O.mjOBJ_SITE, objname="imu")
    spec.add_sensor(name="trunk_angvel", type=S.mjSENS_FRAMEANGVEL, objtype=O.mjOBJ_SITE, objname="imu")


def _home_key(spec, *, params, legs, z0, home, lag, pressures=True) -> None:
    """The ``home`` keyframe: every leg at the start-of-step stance, the holding pressures applied."""
    model = spec.compile()
    qpos = model.qpos0.copy()
    if z0 is not None:
        adr = model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "root")]
        qpos[adr : adr + 7] = [0.0, 0.0, z0, 1.0, 0.0, 0.0, 0.0]
    for leg in legs:
        for key, value in home.items():
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{leg}_{key}")
            qpos[model.jnt_qposadr[jid]] = value
    ctrl = np.zeros(model.nu)
    if pressures:
        hold = holding_pressures(params=params)
        for i in range(model.nu):
            ctrl[i] = hold[mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i)]
    act = ctrl.copy() if lag else np.zeros(0)
    spec.add_key(name="home", qpos=qpos.tolist(), ctrl=ctrl.tolist(), act=act.tolist())


FLOOR_SIZE_M = 10.0
#: The floor's render grid (m): the plane is drawn as squares this size (no effect on contacts).
#: Its lights are directional, so coarse squares light it as fine ones do, and a software renderer
#: draws a frame in half the time of a 0.05 m grid.
FLOOR_GRID_M = 0.5


def add_scene(spec: mujoco.MjSpec) -> mujoco.MjSpec:
    """Floor, light and sky added to ``spec``: the same elements as :func:`scene_xml`."""
    spec.add_texture(
        name="skybox", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.3, 0.5, 0.7], rgb2=[0.0, 0.0, 0.0], width=512, height=3072,
    )
    spec.add_texture(
        name="groundplane", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        mark=mujoco.mjtMark.mjMARK_EDGE, rgb1=[0.2, 0.3, 0.4], rgb2=[0.1, 0.2, 0.3], markrgb=[0.8, 0.8, 0.8],
        width=300, height=300,
    )
    mat = spec.add_material(name="groundplane", texrepeat=[5.0, 5.0], texuniform=True, reflectance=0.2)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "groundplane"
    spec.worldbody.add_light(pos=[0.0, 0.0, 3.0], dir=[0.0, 0.0, -1.0], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[FLOOR_SIZE_M, FLOOR_SIZE_M, FLOOR_GRID_M], material="groundplane")
    return spec


def scene_xml() -> str:
    """``models/scene.xml``: the robot file included, with floor, light and sky (as :func:`add_scene`)."""
    return f"""<mujoco model="phr scene">
  <!-- The pneumatic hexapod of phr-sim on a flat floor. Generated by scripts/build_model.py
       from phr_sim/twin/model.py (add_scene): edit those, not this file. -->
  <include file="phr.xml"/>

  <statistic center="0 0 0.3" extent="1.2"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
    <global azimuth="120" elevation="-20"/>
  </visual>

  <asset>
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="3072"/>
    <texture name="groundplane" type="2d" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4" rgb2="0.1 0.2 0.3"
      markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5" reflectance="0.2"/>
  </asset>

  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" type="directional"/>
    <geom name="floor" size="{FLOOR_SIZE_M:g} {FLOOR_SIZE_M:g} {FLOOR_GRID_M:g}" type="plane" material="groundplane"/>
  </worldbody>
</mujoco>
"""


def robot_xml(*, params: Params = DEFAULT, **kw) -> str:
    """``models/phr.xml``: :func:`build` written as MJCF (MuJoCo writes 6 significant digits)."""
    xml = build(params=params, **kw).to_xml()
    # MuJoCo's writer leaves out attributes at their default (state autolimits, as Menagerie does)
    # and sizes the keyframes explicitly (the compiler counts them itself).
    xml = xml.replace('<compiler angle="radian"/>', '<compiler angle="radian" autolimits="true"/>', 1)
    return re.sub(r'\n  <size nkey="\d+"/>\n', "", xml, count=1)


_RIG_TITLES = {
    "free": "free trunk, six legs",
    "single_leg": "single-leg rig, trunk welded",
    "stance": "stance rig, one leg's foot pinned, trunk translating",
}


def header_comment(*, params: Params, rig: str) -> str:
    cyl = params.cylinder
    lt, ls = home_lengths(params=params)
    hold = ""
    if rig == "free":
        p = holding_pressures(params=params)
        hold = (
            f"\n  ctrl = act = holding pressures: cap {p['lf_shank_cap'] / 1e6:g} MPa on the knees (the load retracts"
            f"\n  them), cap {p['lf_thigh_cap'] / 1e6:g} MPa on the thighs (the load presses them onto the stop), rods vented."
        )
    return f"""
  phr-sim: the pneumatic hexapod robot ({_RIG_TITLES[rig]}).
  Generated by scripts/build_model.py from phr_sim/mjcf.py and phr_sim/params.py: edit those,
  not this file (tests/twin/test_model.py fails when it is stale).

  Frames. Paper (X, Y), Y up, the robot walks towards -X. Paper X -> MuJoCo -x, paper Y -> MuJoCo z:
  the robot walks towards +x, left legs at +y. A paper vector (px, py) in a leg's plane is the local
  MuJoCo vector (-px, 0, py). Every hinge axis is +y, so a counter-clockwise paper rotation is a
  positive rotation and each hinge's qpos IS the paper's signed angle (thigh -62.200 deg at cylinder
  length 198 mm, -85.557 deg at 248 mm; knee -60.145 deg at 248 mm). Links have the identity
  orientation at qpos 0 (the thigh along paper +X = MuJoCo -x). The foot tip is the foot sphere's
  centre (site leg_foot).

  Cylinders. leg_joint_tube hinges on the parent (trunk for the thigh, thigh for the shank) at O2 =
  r2 (site leg_joint_cyl_base); its qpos is theta2, the direction O2 -> O3 (ref = theta2 at home).
  leg_joint_rod slides in it on leg_joint_stroke, qpos = extension beyond {cyl.length_min_m * 1e3:g} mm, range
  [0, {cyl.stroke_m * 1e3:g}] mm (the end stops); its end (site leg_joint_rod_end) is pinned to the driven link at
  O3 = r1 (site leg_joint_cyl_end) by the connect leg_joint_pin. Actuators leg_joint_cap (+A_cap)
  and leg_joint_rod (-A_rod) take gauge pressure in Pa; the activation is the chamber pressure.

  Numbers. Sec. 6: r1, r2 of both pendulums, thigh {params.thigh.length_m * 1e3:g} mm, shank {params.shank.length_m * 1e3:g} mm, stroke
  {cyl.stroke_m * 1e3:g} mm from {cyl.length_min_m * 1e3:g} mm. Sec. 7: shank {params.shank.mass_kg:g} kg, J 0.0492 kg m^2 about the knee; tube
  {cyl.tube_mass_kg:g} kg, J {cyl.tube_inertia_kg_m2:g}, com {cyl.tube_com_m * 1e3:g} mm from O2; rod {cyl.rod_mass_kg:g} kg, J {cyl.rod_inertia_kg_m2:g}, com {cyl.rod_com_m * 1e3:g} mm
  from O3; trunk {params.trunk.mass_kg:g} kg; bore {cyl.bore_m * 1e3:g} mm (conclusion 3); pressures 0.15-0.8 MPa.
  Not in the paper (params.py gives the reasons): thigh mass, rod diameter, hip layout, trunk box,
  foot, valve lag; the axial inertias (m r^2 / 2) and the soft-constraint settings (mjcf.py).
  home: thigh cylinders at {lt * 1e3:g} mm, knee cylinders at {ls * 1e3:g} mm, trunk {hip_height(params=params) * 1e3:.1f} mm up;{hold}
"""
