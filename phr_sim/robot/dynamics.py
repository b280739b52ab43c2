"""Lagrange dynamics of leg swing (paper Sec. 4.1) and of the body moving (Sec. 4.2), via CasADi.

Each model has one generalised coordinate, the driven joint's angle ``theta``. We write every
moving part's centre of mass ``c_i(theta)`` and absolute angle ``phi_i(theta)`` with the matrix
operators of :mod:`phr_sim.robot.so2`, so that

    T = 1/2 M(theta) omega^2,  M = sum_i m_i |dc_i/dtheta|^2 + J_i (dphi_i/dtheta)^2,
    V = g sum_i m_i e2^T c_i(theta),

and Lagrange's equation (22) gives ``M alpha + 1/2 M' omega^2 + V' = Q`` with the cylinder's
generalised force ``Q = F dl/dtheta`` (virtual work; eq. 40 is the same lever arm, see
:func:`paper_torque`). The derivatives are CasADi's: the paper's printed expansions (23), (24),
(33) are garbled and are not transcribed.

The cylinder force is ``F = pi d^2 p / 4`` (Sec. 4.3) on the cap side; a model's ``chamber`` says
which pressure its input ``p`` is: ``"cap"`` (extends), ``"rod"`` (the annulus, retracts), or
``"net"``, a signed cap-equivalent net pressure of a double-acting cylinder (``F = A_cap p``;
:func:`chamber_pressures` splits it into the two chambers).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Literal

import casadi as ca
import numpy as np

from phr_sim.errors import ParameterError
from phr_sim.params import DEFAULT, Params
from phr_sim.robot import kinematics, so2
from phr_sim.robot.mass import leg_mass

ChamberSide = Literal["cap", "rod", "net"]


Inertia = Literal["links", "paper"]


@dataclass(frozen=True)
class Part:
    """A rigid part of a model: mass, inertia about its centre, centre ``c(theta)``, angle ``phi(theta)``."""

    name: str
    mass: ca.SX
    inertia: ca.SX
    com: ca.SX  # (2, 1) in the world (paper) frame, function of the model's theta
    angle: ca.SX


@dataclass(frozen=True)
class _Shape:
    """A model structure's functions, each with the model's numbers ``c`` as its last input
    (built once per structure: the symbolic work of a model is the same for all its numbers)."""

    f: ca.Function  # (x[2], p, c) -> x'[2]
    energy: ca.Function  # (x[2], c) -> T + V
    mass: ca.Function  # (theta, c) -> M(theta)
    generalized_force: ca.Function  # (theta, p, c) -> Q = F dl/dtheta (all driving cylinders)
    gravity: ca.Function  # (theta, c) -> -dV/dtheta
    length: ca.Function  # (theta, c) -> cylinder length l
    f_c: ca.Function  # f with its common terms shared, for the optimiser's NLP


class _Bound:
    """A :class:`JointModel` function: its shape's function of the same name with the model's
    numbers put in for ``c`` (constants folded), made on first use and kept."""

    def __init__(self, doc: str):
        self.__doc__ = doc

    def __set_name__(self, owner, name: str) -> None:
        self.name = name

    def __get__(self, model, owner=None):
        if model is None:
            return self
        bound = _folded(getattr(model.shape, self.name), model.constants, f"{model.name}_{self.name}")
        model.__dict__[self.name] = bound
        return bound


def _folded(general: ca.Function, values, name: str) -> ca.Function:
    """``general`` with ``values`` put in for its last input ``c`` (constants folded), as ``name``."""
    inputs = general.sx_in()[:-1]
    at = general(*inputs, ca.DM(list(values)))
    return ca.Function(name, inputs, [at], general.name_in()[:-1], general.name_out())


@dataclass(frozen=True)
class JointModel:
    """One-degree-of-freedom dynamics ``x' = f(x, p)``, ``x = [theta, omega]``, ``p`` in Pa.

    ``f``, ``energy``, ``mass``, ``generalized_force`` (``Q = F dl/dtheta``, all driving cylinders),
    ``gravity`` (``-dV/dtheta``) and ``length`` (the cylinder's pin-to-pin length) are CasADi
    functions of the state or the angle with this model's numbers folded in, made on first use.
    ``f_c(x, p, c)`` is the same dynamics with every number the model reads (masses, inertias,
    geometry, the driving area, gravity, the held joints' angles) as the input ``c``, whose values
    for this model are ``constants`` (named in ``constant_names``): models with equal ``structure``
    share one ``f_c`` expression, so an optimiser built on it serves any of their parameters.
    """

    name: str
    joint: str
    chamber: ChamberSide
    parts: tuple[str, ...]
    constants: tuple[float, ...]
    constant_names: tuple[str, ...]
    structure: tuple  # what fixes f_c: the builder and its structural arguments
    shape: _Shape = field(repr=False)

    @property
    def f_c(self) -> ca.Function:
        return self.shape.f_c

    f = _Bound("(x[2], p) -> x'[2]")
    energy = _Bound("x[2] -> T + V")
    mass = _Bound("theta -> M(theta)")
    generalized_force = _Bound("(theta, p) -> Q = F dl/dtheta")
    gravity = _Bound("theta -> -dV/dtheta")
    length = _Bound("theta -> cylinder length l")

    def rhs(self, x, p) -> np.ndarray:
        """``f`` evaluated on numbers: the state derivative as a numpy array (through one CasADi
        buffer per model: a call costs about a microsecond instead of fifty; not thread-safe)."""
        _, evaluate, x_in, p_in, out = self._buffer
        x_in[:] = x
        p_in[0] = p
        evaluate()
        return out.copy()

    def __getstate__(self) -> dict:
        """The model without its CasADi call buffer (not picklable; rebuilt on the first ``rhs``
        after unpickling), so stage results travel to sweep workers."""
        state = dict(self.__dict__)
        state.pop("_buffer", None)
        return state

    @cached_property
    def _buffer(self):
        buffer, evaluate = self.f.buffer()
        x_in, p_in, out = np.zeros(2), np.zeros(1), np.zeros(2)
        buffer.set_arg(0, memoryview(x_in))
        buffer.set_arg(1, memoryview(p_in))
        buffer.set_res(0, memoryview(out))
        return buffer, evaluate, x_in, p_in, out


class _Numbers:
    """The numbers a model reads, each as a CasADi symbol: ``c(name, value)`` returns a new symbol
    (a column for a vector value) standing for ``value`` and records both, in call order."""

    def __init__(self) -> None:
        self.symbols: list[ca.SX] = []
        self.values: list[float] = []
        self.names: list[str] = []

    def __call__(self, name: str, value) -> ca.SX:
        v = np.atleast_1d(np.asarray(value, float)).ravel()
        self.symbols.append(ca.SX.sym(name, v.size))
        self.values.extend(float(a) for a in v)
        self.names.extend([name] if v.size == 1 else [f"{name}[{i}]" for i in range(v.size)])
        return self.symbols[-1]

    def along(self, name: str, value) -> ca.SX:
        """``(value, 0)``: a length along a link's own x axis, the zero kept structural."""
        return ca.vertcat(self(name, value), 0.0)

    @property
    def vector(self) -> ca.SX:
        return ca.vertcat(*self.symbols)

    def function(self, name: str, inputs: list, names: list[str], out, out_name: str) -> ca.Function:
        """``out`` as a function of ``inputs`` with the recorded values put in for the symbols
        (constants folded)."""
        return _folded(self.general(f"{name}_c", inputs, names, out, out_name), self.values, name)

    def general(self, name: str, inputs: list, names: list[str], out, out_name: str) -> ca.Function:
        """``out`` as a function of ``inputs`` and, last, the symbols (``c``)."""
        return ca.Function(name, [*inputs, self.vector], [out], [*names, "c"], [out_name])


def drive_area(chamber: ChamberSide, *, params: Params = DEFAULT) -> float:
    """The signed area the driving pressure acts on (Sec. 4.3): the cap's (``"cap"``, ``"net"``)
    or minus the rod-side annulus's (``"rod"``: it pulls)."""
    cyl = params.cylinder
    if chamber in ("cap", "net"):
        return cyl.cap_area_m2
    if chamber == "rod":
        return -cyl.rod_area_m2
    raise ParameterError("unknown chamber", value=chamber, allowed="'cap', 'rod' or 'net'")


def cylinder_force(p, chamber: ChamberSide = "cap", *, params: Params = DEFAULT):
    """The cylinder's push force for gauge pressure ``p`` (Sec. 4.3: ``F = pi d^2 p / 4``).

    ``"rod"`` pressure acts on the annulus and pulls (negative force); ``"net"`` is the signed
    cap-equivalent net pressure of a double-acting cylinder.
    """
    return drive_area(chamber, params=params) * p


def chamber_pressures(p_net, *, params: Params = DEFAULT) -> tuple[np.ndarray, np.ndarray]:
    """Split a signed cap-equivalent net pressure into (cap, rod) gauge pressures, one of them 0."""
    p_net = np.asarray(p_net, float)
    ratio = params.cylinder.cap_area_m2 / params.cylinder.rod_area_m2
    return np.maximum(p_net, 0.0), np.maximum(-p_net, 0.0) * ratio


def _R(theta) -> ca.SX:
    return ca.vertcat(ca.horzcat(ca.cos(theta), -ca.sin(theta)), ca.horzcat(ca.sin(theta), ca.cos(theta)))


def _cylinder_parts(prefix: str, pivot: ca.SX, pin: ca.SX, c: _Numbers, *, params: Params) -> tuple[list[Part], ca.SX]:
    """Tube (hinged at O2 = ``pivot``) and rod (pinned at O3 = ``pin``); returns the parts and ``l``."""
    cyl = params.cylinder
    n = pin - pivot  # eq. (5): l R2 e1 = O3 - O2
    l = ca.norm_2(n)
    e = n / l
    phi = ca.atan2(n[1], n[0])
    tube = Part(f"{prefix}_tube", c(f"{prefix}.tube_mass_kg", cyl.tube_mass_kg),
                c(f"{prefix}.tube_inertia_kg_m2", cyl.tube_inertia_kg_m2),
                pivot + c(f"{prefix}.tube_com_m", cyl.tube_com_m) * e, phi)
    rod = Part(f"{prefix}_rod", c(f"{prefix}.rod_mass_kg", cyl.rod_mass_kg),
               c(f"{prefix}.rod_inertia_kg_m2", cyl.rod_inertia_kg_m2),
               pin - c(f"{prefix}.rod_com_m", cyl.rod_com_m) * e, phi)
    return [tube, rod], l


def _link_part(name: str, link, origin: ca.SX, angle, c: _Numbers) -> Part:
    return Part(name, c(f"{name}.mass_kg", link.mass_kg), c(f"{name}.inertia_kg_m2", link.inertia_kg_m2),
                origin + _R(angle) @ c(f"{name}.com_m", link.com_m), angle)


def _lumped_part(name: str, mass: float, inertia_about_pivot: float, com, angle, c: _Numbers) -> Part:
    """One of the paper's lumped bodies (Sec. 7): its inertia is given about the pivot, the part's about its centre."""
    j_com = inertia_about_pivot - mass * float(np.dot(com, com))
    return Part(name, c(f"{name}.mass_kg", mass), c(f"{name}.inertia_kg_m2", j_com), _R(angle) @ c(f"{name}.com_m", com),
                angle)


def _assemble(
    name: str,
    joint: str,
    theta: ca.SX,
    parts: list[Part],
    length: ca.SX,
    chamber: ChamberSide,
    c: _Numbers,
    structure: tuple,
    *, params: Params,
    cylinders: int = 1,
) -> JointModel:
    """Lagrange's equation for ``parts`` driven by ``cylinders`` cylinders of pin-to-pin ``length`` (eq. 22).

    The expressions are built on the symbols of ``c`` once per ``structure`` (:class:`_Shape`); a
    model of a structure already built only records its numbers."""
    g = c("gravity_m_s2", params.gravity_m_s2)
    area = c("drive_area_m2", drive_area(chamber, params=params))
    if structure not in _SHAPES:
        _SHAPES[structure] = _shape(name, theta, parts, length, c, g, area, cylinders)
    return JointModel(name=name, joint=joint, chamber=chamber, parts=tuple(part.name for part in parts),
                      constants=tuple(c.values), constant_names=tuple(c.names), structure=structure,
                      shape=_SHAPES[structure])


_SHAPES: dict[tuple, _Shape] = {}


def _shape(name: str, theta: ca.SX, parts: list[Part], length: ca.SX, c: _Numbers, g: ca.SX, area: ca.SX,
           cylinders: int) -> _Shape:
    """Lagrange's equation (22) for ``parts`` on the symbols of ``c``, driven by ``cylinders``
    cylinders of ``area`` at the pressure ``p``; ``f_c`` with its common terms shared (that takes
    milliseconds, once per structure)."""
    omega = ca.SX.sym("omega")
    p = ca.SX.sym("p")
    M = ca.SX(0)
    V = ca.SX(0)
    for part in parts:
        dc = ca.jacobian(part.com, theta)
        dphi = ca.jacobian(part.angle, theta)
        M += part.mass * ca.dot(dc, dc) + part.inertia * dphi**2
        V += part.mass * g * part.com[1]
    Q = cylinders * (area * p) * ca.jacobian(length, theta)
    dM = ca.jacobian(M, theta)
    dV = ca.jacobian(V, theta)
    alpha = (Q - 0.5 * dM * omega**2 - dV) / M
    x = ca.vertcat(theta, omega)
    xdot = ca.vertcat(omega, alpha)
    return _Shape(
        f=c.general(f"{name}_f_c", [x, p], ["x", "p"], xdot, "xdot"),
        energy=c.general(f"{name}_energy_c", [x], ["x"], 0.5 * M * omega**2 + V, "E"),
        mass=c.general(f"{name}_mass_c", [theta], ["theta"], M, "M"),
        generalized_force=c.general(f"{name}_Q_c", [theta, p], ["theta", "p"], Q, "Q"),
        gravity=c.general(f"{name}_gravity_c", [theta], ["theta"], -dV, "tau"),
        length=c.general(f"{name}_length_c", [theta], ["theta"], length, "l"),
        f_c=ca.Function(f"{name}_f_c", [x, p, c.vector], [xdot], ["x", "p", "c"], ["xdot"], {"cse": True}),
    )


def _check(inertia: str, chamber: str) -> None:
    if inertia not in ("links", "paper"):
        raise ParameterError("unknown inertia model", value=inertia, allowed="'links' or 'paper'")
    if chamber not in ("cap", "rod", "net"):
        raise ParameterError("unknown chamber", value=chamber, allowed="'cap', 'rod' or 'net'")


def _carried_legs(legs, carried_legs) -> int:
    """The legs the stance carries (default: as many as stand, the other tripod), both counts checked."""
    if not (isinstance(legs, int) and 1 <= legs <= 6):
        raise ParameterError("stance legs must be a whole number", value=legs, allowed="1 to 6")
    carried = legs if carried_legs is None else carried_legs
    if not (isinstance(carried, int) and 0 <= carried <= 6 - legs):
        raise ParameterError("carried legs must be a whole number", value=carried, allowed=f"0 to {6 - legs}")
    return carried


def _shank_cylinder_on_thigh(theta_thigh, knee: ca.SX, origin: ca.SX, thigh: ca.SX, c: _Numbers, *,
                             params: Params) -> list[Part]:
    """The shank's cylinder with the knee locked at ``knee``: rigid with the thigh (hip to knee ``thigh``)."""
    pend = params.shank_pendulum
    R0 = _R(theta_thigh)
    knee_pos = origin + R0 @ thigh
    pivot = knee_pos + R0 @ c("shank_pendulum.r2_m", pend.r2_m)
    pin = knee_pos + R0 @ _R(knee) @ c("shank_pendulum.r1_m", pend.r1_m)
    parts, _ = _cylinder_parts("shank_cyl", pivot, pin, c, params=params)
    return parts


def swing_model(
    joint: str,
    *, params: Params = DEFAULT,
    chamber: ChamberSide = "cap",
    parent_angle: float = 0.0,
    knee_angle: float | None = None,
    inertia: Inertia = "links",
) -> JointModel:
    """Leg swing (Sec. 4.1, eqs. 17-22): one joint moves, its parent held, the foot in the air.

    ``joint="shank"``: the shank swings about the knee; ``parent_angle`` is the thigh's angle (the
    parent's orientation sets the direction of gravity). ``joint="thigh"``: thigh, shank and the
    shank's cylinder swing about the hip as one body, the knee locked at ``knee_angle`` (default:
    the shank lifted, its cylinder on the retracted stop). ``inertia="paper"`` uses the lumped
    bodies of Sec. 7 instead of the links of :mod:`phr_sim.params`.
    """
    _check(inertia, chamber)
    if joint not in ("thigh", "shank"):
        raise ParameterError("unknown joint", value=joint, allowed="'thigh' or 'shank'")
    c = _Numbers()
    theta = ca.SX.sym("theta")
    pend = params.pendulum(joint)
    origin = ca.DM.zeros(2)
    parent = c("parent_angle", parent_angle)
    Rp = _R(parent)
    pivot = Rp @ c(f"{joint}_pendulum.r2_m", pend.r2_m)
    pin = Rp @ _R(theta) @ c(f"{joint}_pendulum.r1_m", pend.r1_m)
    cylinder, l = _cylinder_parts(f"{joint}_cyl", pivot, pin, c, params=params)
    world = parent + theta
    if joint == "shank":
        if inertia == "paper":
            lumped = params.paper
            rocker = [_lumped_part("shank", lumped.shank_mass_kg, lumped.shank_inertia_knee_kg_m2, lumped.shank_com_m,
                                   world, c)]
        else:
            rocker = [_link_part("shank", params.shank, origin, world, c)]
    else:
        knee = c("knee_angle", kinematics.angle_range("shank", params=params)[0] if knee_angle is None else knee_angle)
        if inertia == "paper":
            lumped = params.paper
            rocker = [_lumped_part("leg", lumped.leg_mass_kg, lumped.leg_inertia_hip_kg_m2, lumped.leg_com_hip_m, world, c)]
        else:
            thigh = c.along("thigh.length_m", params.thigh.length_m)
            knee_pos = _R(world) @ thigh
            rocker = [
                _link_part("thigh", params.thigh, origin, world, c),
                _link_part("shank", params.shank, knee_pos, world + knee, c),
                *_shank_cylinder_on_thigh(world, knee, origin, thigh, c, params=params),
            ]
    return _assemble(f"{joint}_swing", joint, theta, rocker + cylinder, l, chamber, c,
                     ("swing", joint, inertia), params=params)


def stance_model(
    *, params: Params = DEFAULT,
    chamber: ChamberSide = "rod",
    legs: int = 3,
    knee_angle: float | None = None,
    inertia: Inertia = "links",
    carried_legs: int | None = None,
    foot_radius: float = 0.0,
) -> JointModel:
    """Body moving over ``legs`` stance legs (Sec. 4.2, eqs. 25-33), generalised coordinate ``theta_t``.

    Each stance foot is a fixed pivot; each leg unit (thigh, shank, shank cylinder, knee locked at
    ``knee_angle``, default the stance stop) turns about it; the trunk translates without rotation
    with the hip at ``-R0 (r01 + R1 r12)`` (eq. 12). The thigh cylinder's tube hinges on the trunk
    and its rod on the thigh, as in the swing. ``carried_legs`` swinging legs ride on the trunk
    as point masses (default: the other tripod, ``legs``, with either inertia: the machine weighs
    30 kg in all (Sec. 7, conclusions), so the m_b of the paper's eq. (30) is all of it that is not a
    stance leg, the trunk and the other tripod). Default chamber ``"rod"``: the push retracts the
    thigh cylinder.

    ``foot_radius`` > 0: each foot is a sphere of that radius rolling on the floor without slip
    (the free hexapod's feet) instead of a fixed point: its centre, the legs' pivot, advances
    ``-r`` per radian of the leg unit's turn, so eq. (12) becomes ``hip = -(r theta, 0) - R0 (r01
    + R1 r12)`` (a constant offset dropped). The paper's model is ``foot_radius = 0``.
    """
    _check(inertia, chamber)
    carried = _carried_legs(legs, carried_legs)
    c = _Numbers()
    knee = c("knee_angle", kinematics.stance_knee_angle(params=params) if knee_angle is None else knee_angle)
    theta = ca.SX.sym("theta")
    R0 = _R(theta)
    thigh = c.along("thigh.length_m", params.thigh.length_m)
    leg_vec = thigh + _R(knee) @ c.along("shank.length_m", params.shank.length_m)
    hip = -R0 @ leg_vec  # eq. (12), the stance foot at the origin
    roll = ca.vertcat(-c("foot.radius_m", foot_radius) * theta, 0.0) if foot_radius else None  # the feet's centres
    if roll is not None:
        hip = roll + hip
    trunk_mass = params.trunk.mass_kg + carried * leg_mass(params=params)
    trunk_com = hip + ca.vertcat(0.0, c("trunk.com_height_m", params.trunk.com_height_m))
    trunk = Part("trunk", c("trunk.mass_kg", trunk_mass), 0.0, trunk_com, ca.SX(0))
    pend = params.thigh_pendulum
    cylinder, l = _cylinder_parts("thigh_cyl", hip + c("thigh_pendulum.r2_m", pend.r2_m),
                                  hip + R0 @ c("thigh_pendulum.r1_m", pend.r1_m), c, params=params)
    if inertia == "paper":
        lumped = params.paper
        unit_angle = np.pi + theta + knee  # eq. (25), signed angles
        unit = _lumped_part("leg", lumped.leg_mass_kg, lumped.leg_inertia_foot_kg_m2, lumped.leg_com_foot_m, unit_angle, c)
        leg = [unit if roll is None else replace(unit, com=roll + unit.com)]
    else:
        knee_pos = hip + R0 @ thigh
        leg = [
            _link_part("thigh", params.thigh, hip, theta, c),
            _link_part("shank", params.shank, knee_pos, theta + knee, c),
            *_shank_cylinder_on_thigh(theta, knee, hip, thigh, c, params=params),
        ]
    # The stance legs move alike (the trunk does not rotate): one leg's parts, ``legs`` times heavier.
    parts = [trunk] + [Part(p.name, legs * p.mass, legs * p.inertia, p.com, p.angle) for p in leg + cylinder]
    return _assemble("stance", "thigh", theta, parts, l, chamber, c, ("stance", legs, carried, inertia, bool(foot_radius)),
                     params=params, cylinders=legs)


def paper_torque(joint: str, theta, force, *, params: Params = DEFAULT) -> np.ndarray:
    """The joint torque of eq. (40), ``tau = F/l (R0 r1)^T (n1 e2 - n2 e1)``, as printed.

    With our counter-clockwise angles this is ``-F dl/dtheta``: eqs. (36)-(40) measure angles and
    torques clockwise (``R0 = R(-theta0)``), so the printed sign is the paper's convention.
    """
    pend = params.pendulum(joint)
    r1, r2 = np.array(pend.r1_m), np.array(pend.r2_m)
    theta = np.asarray(theta, float)
    R0r1 = so2.apply(so2.R(theta), r1)
    n = R0r1 - r2.reshape((2,) + (1,) * theta.ndim)
    l = np.hypot(n[0], n[1])
    return force / l * np.einsum("i...,i...->...", R0r1, np.array([-n[1], n[0]]))


@dataclass(frozen=True)
class StanceKneeModel:
    """Two-degree-of-freedom body moving, ``x' = f(x, p)``: ``x = [theta_t, omega_t, theta_s,
    omega_s]`` (thigh and knee angles and rates), ``p = [p_thigh, p_knee]`` in Pa: the thigh's
    rod-side pressure (it retracts) and the knee's signed cap-equivalent net pressure."""

    f: ca.Function  # (x[4], p[2]) -> x'[4]
    energy: ca.Function  # x[4] -> T + V
    mass: ca.Function  # q[2] -> M(q), 2 x 2
    gravity: ca.Function  # q[2] -> -dV/dq
    hip: ca.Function  # q[2] -> the hip relative to the stance foot, eq. (12)
    lever: ca.Function  # q[2] -> (dl_t/dtheta_t, dl_s/dtheta_s)
    legs: int

    def rhs(self, x, p) -> np.ndarray:
        """``f`` evaluated on numbers: the state derivative as a numpy array."""
        return np.asarray(self.f(np.asarray(x, float), np.asarray(p, float))).ravel()


def stance_knee_model(*, params: Params = DEFAULT, legs: int = 3, carried_legs: int | None = None) -> StanceKneeModel:
    """Body moving over ``legs`` stance legs with thigh and knee driven together (Sec. 4.2 extended
    by the knee joint): generalised coordinates ``q = (theta_t, theta_s)``.

    The parts are :func:`stance_model`'s, the knee now free: the hip at ``-R0 (r01 + R1 r12)``
    (eq. 12), the trunk translating with it, thigh and shank links, the thigh cylinder between trunk
    and thigh, the shank cylinder between thigh and shank. With ``T = 1/2 q'^T M(q) q'``,
    ``M = sum_i m_i J_i^T J_i + J_i dphi_i^T dphi_i`` and ``V = g sum_i m_i e2^T c_i``,
    Lagrange's equations (22) read ``M q'' + (dM/dq q') q' - 1/2 d(q'^T M q')/dq + dV/dq = Q`` with
    ``Q = (F_t dl_t/dtheta_t, F_s dl_s/dtheta_s)`` by virtual work (each cylinder's length depends
    on its own joint only). ``legs`` stance legs move alike, each with its two cylinders.
    """
    carried = _carried_legs(legs, carried_legs)
    c = _Numbers()
    th_t, th_s = ca.SX.sym("theta_t"), ca.SX.sym("theta_s")
    w_t, w_s = ca.SX.sym("omega_t"), ca.SX.sym("omega_s")
    q, qd = ca.vertcat(th_t, th_s), ca.vertcat(w_t, w_s)
    p = ca.SX.sym("p", 2)
    R0 = _R(th_t)
    thigh = c.along("thigh.length_m", params.thigh.length_m)
    hip = -R0 @ (thigh + _R(th_s) @ c.along("shank.length_m", params.shank.length_m))  # eq. (12)
    trunk_mass = params.trunk.mass_kg + carried * leg_mass(params=params)
    trunk_com = hip + ca.vertcat(0.0, c("trunk.com_height_m", params.trunk.com_height_m))
    trunk = Part("trunk", c("trunk.mass_kg", trunk_mass), 0.0, trunk_com, ca.SX(0))
    tp, sp = params.thigh_pendulum, params.shank_pendulum
    thigh_cyl, l_t = _cylinder_parts("thigh_cyl", hip + c("thigh_pendulum.r2_m", tp.r2_m),
                                     hip + R0 @ c("thigh_pendulum.r1_m", tp.r1_m), c, params=params)
    knee_pos = hip + R0 @ thigh
    shank_cyl, l_s = _cylinder_parts("shank_cyl", knee_pos + R0 @ c("shank_pendulum.r2_m", sp.r2_m),
                                     knee_pos + R0 @ _R(th_s) @ c("shank_pendulum.r1_m", sp.r1_m), c, params=params)
    leg = [_link_part("thigh", params.thigh, hip, th_t, c), _link_part("shank", params.shank, knee_pos, th_t + th_s, c),
           *thigh_cyl, *shank_cyl]
    parts = [trunk] + [Part(x.name, legs * x.mass, legs * x.inertia, x.com, x.angle) for x in leg]
    g = c("gravity_m_s2", params.gravity_m_s2)
    M = ca.SX.zeros(2, 2)
    V = ca.SX(0)
    for part in parts:
        J = ca.jacobian(part.com, q)
        dphi = ca.jacobian(part.angle, q)
        M += part.mass * (J.T @ J) + part.inertia * (dphi.T @ dphi)
        V += part.mass * g * part.com[1]
    lever = ca.vertcat(ca.jacobian(l_t, th_t), ca.jacobian(l_s, th_s))
    areas = ca.vertcat(c("thigh_drive_area_m2", drive_area("rod", params=params)),
                       c("knee_drive_area_m2", drive_area("net", params=params)))
    Q = legs * (areas * p) * lever
    dV = ca.jacobian(V, q).T
    coriolis = ca.jacobian(M @ qd, q) @ qd - 0.5 * ca.jacobian(qd.T @ M @ qd, q).T
    qdd = ca.solve(M, Q - coriolis - dV)
    x = ca.vertcat(th_t, w_t, th_s, w_s)
    return StanceKneeModel(
        f=c.function("stance_knee_f", [x, p], ["x", "p"], ca.vertcat(w_t, qdd[0], w_s, qdd[1]), "xdot"),
        energy=c.function("stance_knee_energy", [x], ["x"], 0.5 * qd.T @ M @ qd + V, "E"),
        mass=c.function("stance_knee_mass", [q], ["q"], M, "M"),
        gravity=c.function("stance_knee_gravity", [q], ["q"], -dV, "tau"),
        hip=c.function("stance_knee_hip", [q], ["q"], hip, "hip"),
        lever=c.function("stance_knee_lever", [q], ["q"], lever, "dl"),
        legs=legs,
    )
