"""The valve-true stage: the optimiser's decision variables are what the valve and its regulators
can do, so its answer is the valve program the twin replays (issue 15; ``docs/gpm.md``).

States ``x = [theta, omega, p_d, m_d, p_b, m_b]``: the joint, and the driving and braking
chambers' absolute pressure (MPa) and gas mass (g) of one of the stage's cylinders, both evolving
by the shared chamber law (:mod:`phr_sim.robot.chamber_law`: ISO 6358 flow, polytropic energy
balance) with volumes ``V = A x + V_dead`` following the piston. The joint model is the stage's
(:func:`phr_sim.robot.strokes.stage`) driven by the net gauge pressure
``(p_d - p_atm) - (A_b / A_d) (p_b - p_atm)``, as the twin's actuators apply it (a chamber below
atmosphere pulls).

A stroke that ends on its stop is split where the physics changes: a *stroke* phase (joint free;
it ends when theta reaches the stop, an event constraint, with the rod's arrival speed at most
``[gait] max_impact_m_s``) and an *at-stop* phase (joint held, chambers still filling or venting).
A valve action (port to a regulator level, to atmosphere) spans phases; its duration, a sum of
phase durations, is at least ``[valve] min_action_time_s``, and the supply level is a static
parameter in ``[p_min, p_max]``.

The topology (the discrete choice of port and level per action) is ``hold``: the driving port on
one regulator from 0 to the action's end (>= the minimum action time and past the stop), the
braking port to atmosphere throughout. Single-acting. The braking chamber starts with the charge
the walk's program leaves in it (:func:`brake_charge_Pa`; the push's stance thigh caps, the shank
lift's knee cap at the stance hold, the swinging leg's rods), so a stroke first vents it. No
other topology is enumerated (docs/gpm.md, "Topology search", says why a second level cannot draw
less gas).

The push (stage 4) may leave ``passive`` legs of its tripod out (``valve_gait.PUSH_KINDS``): their thigh
cylinders vent both chambers, and the feet that carry little load are not asked for a push they
cannot transmit (the paper's robot's front foot; docs/gpm.md). The joint model is the same one
angle (the three feet planted, the trunk translating, the legs' torques adding up). A passive
leg's driving chamber is taken at atmosphere and draws nothing: vented through the valve, it
stays within :data:`PASSIVE_CHAMBER_PA` of it (docs/gpm.md gives the measurement; with its own
states the NLP's laminar-stretch kink at atmosphere stopped IPOPT converging). :func:`push_slip`
tells whether the driving feet stay planted within ``[foot] friction`` (:func:`foot_traction`,
each leg's own cylinder torque).

Objective: ``"gas"`` (default), the supply gas drawn per stroke (kg, all the stage's cylinders),
the physical cost; ``"pressure"``, the paper's ``int p_d^2 dt`` (MPa^2 s, gauge) over the stroke.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field, replace
from typing import Literal

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicHermiteSpline

from phr_sim.errors import Infeasible, NotConverged, ParameterError
from phr_sim.optimal import gpm
from phr_sim.optimal.nodes import Mesh, lg_nodes
from phr_sim.params import DEFAULT, MPA, Params
from phr_sim.robot import chamber_law as law
from phr_sim.robot import kinematics, statics
from phr_sim.robot.actions import TRIPOD_A
from phr_sim.robot.strokes import Stage, stage

Objective = Literal["gas", "pressure"]


#: The at-stop phase lasts at least this (s): the chambers settle on the stop before the next action.
SETTLE_S = 0.02


#: The least level the NLP may set, relative to the valve's minimum: a command below p_min does not open the valve.
LEVEL_FLOOR = 1.0 + 1e-6


#: The NLP's minimum action time exceeds the valve's by this (s), IPOPT's bound relaxation.
DWELL_MARGIN_S = 1e-6


_G = 1e-3  # kg per state unit of mass (the states carry grams)


#: The stance tripod's legs by hip position (the second letter of a leg's name: ``lf``, ``rm``, ``lr``).
ROLES = ("f", "m", "r")


@dataclass(frozen=True)
class ValveAction:
    """One valve action: ``port`` (``"cap"`` or ``"rod"``) connected over ``[start_s, end_s]`` to
    ``level_Pa`` (gauge; 0 = atmosphere), from regulator ``regulator`` (None for atmosphere), on
    the stage's legs of ``roles`` (:data:`ROLES`; empty: all of them)."""

    port: str
    start_s: float
    end_s: float
    level_Pa: float
    regulator: int | None
    roles: tuple[str, ...] = ()

    def serves(self, role: str) -> bool:
        """Does this action command the cylinder of the stage's leg at ``role`` (:data:`ROLES`)?"""
        return not self.roles or role in self.roles

    def applies_to(self, leg: str) -> bool:
        """Does this action command ``leg``'s cylinder (e.g. ``"lf"``: its role is its second letter)?"""
        return self.serves(leg[1])

    def as_dict(self) -> dict:
        return {"port": self.port, "start_s": self.start_s, "end_s": self.end_s, "level_MPa": self.level_Pa / MPA,
                "regulator": self.regulator, "roles": list(self.roles)}


@dataclass(frozen=True)
class ValveProgram:
    """A stage's valve program: per chamber port its actions in time order (the last action of each
    port stays on after its end: the valve holds the joint on its stop), the regulator settings it
    uses (gauge Pa), the minimum action time it respects and the valves it needs."""

    actions: tuple[ValveAction, ...]
    regulators_Pa: tuple[float, ...]
    min_dwell_s: float
    valves: tuple[str, ...]

    def dwell_ok(self) -> bool:
        """Every action lasts at least the minimum action time (to 1e-9 s)."""
        return all(a.end_s - a.start_s >= self.min_dwell_s - 1e-9 for a in self.actions)

    def as_dict(self) -> dict:
        return {"actions": [a.as_dict() for a in self.actions],
                "regulators_MPa": [p / MPA for p in self.regulators_Pa],
                "min_dwell_s": self.min_dwell_s, "valves": list(self.valves)}


@dataclass(frozen=True)
class ValveStageResult:
    """What the valve-true optimiser found for one stage (SI inside)."""

    stage: Stage
    objective_kind: str
    feasible: bool
    reason: str
    topology: str = ""
    program: ValveProgram | None = None
    solution: gpm.ProblemSolution | None = None
    tf_s: float = math.nan  # the end of the last phase: the program's last switch or settle
    t_stop_s: float = math.nan  # the stroke phase's end: arrival at the stop
    omega_stop: float = math.nan
    gas_kg: float = math.nan  # supply gas drawn over [0, tf], all the stage's cylinders
    objective: float = math.nan
    iterations: int = 0
    solve_time_s: float = 0.0  # the whole optimise_valve call: guess, every mesh tried, the gas count
    candidates: dict = field(default_factory=dict)  # topology -> objective (None: infeasible or not tried)
    phase_kinds: tuple[tuple[str, int], ...] = ()  # per phase: ("held" | "stroke" | "stop", regulator)
    hold_Pa: float | None = None  # the braking chamber's start pressure it was asked for (None: the default)
    brake_start_Pa: float = math.nan  # the braking chamber's start pressure (gauge): hold_Pa or brake_charge_Pa()
    mesh: int | None = None  # the index in MESH_LADDER of the mesh that solved it
    #: "nlp", or "simulation": the level fixed and no mesh converged, the program's stroke read off
    #: its simulation (the stroke is then determined; :func:`_from_simulation`)
    solved_by: str = "nlp"

    formulation = "valve"
    push = "thigh"  # the valve-true push moves the thigh alone, the knee on its stop
    actuation = "single"  # the braking port vents to atmosphere

    @property
    def passive(self) -> tuple[str, ...]:
        """The push's legs (:data:`ROLES`) whose cylinders vent instead of pushing; () for all pushing."""
        if self.program is None:
            return ()
        return next((a.roles for a in self.program.actions if a.port == self.stage.drive and a.regulator is None), ())

    def driving_action(self) -> ValveAction:
        """The action that connects the driving port to a regulator."""
        (drive,) = [a for a in self.program.actions if a.port == self.stage.drive and a.regulator is not None]
        return drive

    def state(self, t) -> np.ndarray:
        """The predicted state ``[theta, omega, p_d, m_d, p_b, m_b]`` (rad, rad/s, MPa abs, g) at
        ``t``, phase by phase, held at the last phase's end after ``tf``."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.empty((6, t.size))
        phases = self.solution.phases
        # each time to the last phase that has started by it (a link's round-off gap between one
        # phase's end and the next one's start falls to the first, at its end)
        which = np.clip(np.searchsorted([ph.t0 for ph in phases], t, side="right") - 1, 0, len(phases) - 1)
        for k, ph in enumerate(phases):
            sel = which == k
            if np.any(sel):
                out[:, sel] = ph.state(np.clip(t[sel], ph.t0, ph.tf))
        return out

    def joint_states(self, t) -> np.ndarray:
        """The driven joint's predicted ``(theta, omega)`` (rad, rad/s) at the times ``t``, one row
        each: on the stop, at rest, from the stroke's end on."""
        return self.state(t)[:2].T

    def arrival_speed(self) -> float:
        """The rod's speed at the stop (m/s)."""
        return abs(self.stage.lever(self.stage.theta_end) * self.omega_stop)

    def as_dict(self) -> dict:
        return {
            "stage": self.stage.number, "joint": self.stage.joint, "formulation": "valve",
            "objective_kind": self.objective_kind, "feasible": self.feasible, "reason": self.reason,
            "topology": self.topology, "candidates": self.candidates, "passive_legs": list(self.passive),
            "tf_s": self.tf_s, "t_stop_s": self.t_stop_s,
            "arrival_speed_m_s": self.arrival_speed() if self.feasible else None,
            "gas_kg": self.gas_kg if self.feasible else None,
            "brake_start_MPa": self.brake_start_Pa / MPA if self.feasible else None,
            "objective": self.objective if self.feasible else None,
            "iterations": self.iterations, "solve_time_s": self.solve_time_s, "solved_by": self.solved_by,
            "program": self.program.as_dict() if self.program else None,
        }


@dataclass(frozen=True)
class _Rig:
    """The numbers of a stage's chambers, unpacked once."""

    st: Stage
    legs: int
    A_d: float
    A_b: float
    Vd: float
    l_min: float
    l_max: float
    p_atm: float
    n: float
    R: float
    T_s: float
    C: float
    b: float
    x0: tuple[float, ...]
    passive: tuple[str, ...] = ()  # the push's legs that vent (ROLES)

    @property
    def driving(self) -> int:
        """How many of the stage's cylinders push (the others vent)."""
        return self.legs - len(self.passive)

    def volumes(self, l):
        """The driving and the braking chamber's volumes at the cylinder length ``l``
        (:func:`chamber_law.chamber_volume` at :func:`chamber_law.piston_travel`)."""
        cap = self.st.drive == "cap"
        return (law.chamber_volume(self.A_d, law.piston_travel(l, self.l_min, self.l_max, cap), self.Vd),
                law.chamber_volume(self.A_b, law.piston_travel(l, self.l_min, self.l_max, not cap), self.Vd))


def brake_charge_Pa(number: int, *, params: Params = DEFAULT) -> float:
    """What the gait's program leaves in stage ``number``'s braking chamber when the stage starts
    (gauge Pa; :func:`phr_sim.gait.layout.gait_program`), where no gait says otherwise: the shank
    lift's knee cap holds the stance until the lift (the tripod's knee hold, :func:`tripod_holds`);
    the thigh swing's thigh rod and the shank lower's shank rod hold the swinging leg at the lowest
    setting, the valve's minimum where that is a setting; the push's thigh caps hold the stance at
    the same preload (the tripod's thigh-cap hold). A gait passes its own (``hold_Pa`` of
    :func:`optimise_valve`): the settings that serve these holds."""
    if number == 1:
        return statics.tripod_holds(params=params)[f"{TRIPOD_A[0]}_shank_cap"]
    if number == 4:
        return statics.tripod_holds(params=params)[f"{TRIPOD_A[0]}_thigh_cap"]
    return params.valve.p_min_Pa


def _brake_Pa(number: int, hold_Pa: float | None, *, params: Params) -> float:
    """Stage ``number``'s braking start: ``hold_Pa``, or :func:`brake_charge_Pa` where it is None."""
    return brake_charge_Pa(number, params=params) if hold_Pa is None else float(hold_Pa)


#: How long a braking chamber is filled to its start pressure before a stage, as the twin's rigs
#: settle it (s): through the valve from atmosphere at the start volume, still.
BRAKE_FILL_S = 0.3


def _rig(st: Stage, *, params: Params, hold_Pa: float | None = None, passive: tuple[str, ...] = ()) -> _Rig:
    """Stage ``st``'s rig from its start state (its braking chamber filled to ``hold_Pa``, default
    :func:`brake_charge_Pa`), made once per arguments: a result's checks ask for the rig it was
    solved on, and the fill is simulated."""
    return _rig_of(st, hold_Pa, tuple(passive), params=params)


@functools.lru_cache(maxsize=64)
def _rig_of(st: Stage, hold_Pa: float | None, passive: tuple[str, ...], *, params: Params) -> _Rig:
    if passive and (st.number != 4 or not set(passive) < set(ROLES) or len(set(passive)) != len(passive)):
        raise ParameterError("passive legs are the push's (stage 4), some of its tripod's, each once",
                             value=f"stage {st.number}, passive {passive}", allowed=f"a proper subset of {ROLES} in stage 4")
    cyl, sup, ch, v = params.cylinder, params.supply, params.chamber, params.valve
    legs = 3 if st.number == 4 else 1
    l0 = float(st.model.length(st.theta_start))
    A_d, A_b = cyl.area_m2(st.drive), cyl.area_m2(st.brake)
    Vd, p_atm, R, T_s = ch.dead_volume_m3, sup.atmosphere_Pa, sup.gas_constant_J_kg_K, sup.temperature_K
    rig = _Rig(st, legs, A_d, A_b, Vd, cyl.length_min_m, cyl.length_max_m, p_atm, ch.polytropic_index,
               R, T_s, v.sonic_conductance_m3_s_Pa, v.critical_ratio, (), passive)
    V_d, V_b = rig.volumes(l0)
    # the braking chamber starts at what the action before leaves in it (the twin's rigs settle
    # it so): filled from atmosphere at the start volume through the valve
    hold = _brake_Pa(st.number, hold_Pa, params=params)
    p_b0, m_b0 = _filled(p_atm, p_atm * V_b / (R * T_s), V_b, hold + p_atm, BRAKE_FILL_S, params=params)
    return replace(rig, x0=(st.theta_start, 0.0, p_atm / MPA, p_atm * V_d / (R * T_s) / _G, p_b0 / MPA, m_b0 / _G))


def _filled(p0: float, m0: float, V: float, p_port: float, duration: float, *, params: Params) -> tuple[float, float]:
    """A still chamber of volume ``V`` after ``duration`` on a port at ``p_port`` (abs): (p, m)."""
    sup, v = params.supply, params.valve
    n, R, T_s = params.chamber.polytropic_index, sup.gas_constant_J_kg_K, sup.temperature_K

    def rhs(t, y):
        T_ch = y[0] * V / (y[1] * R)
        qi, qo = law.port_flows(law.NUMPY, p_port, y[0], T_s, T_ch, v.sonic_conductance_m3_s_Pa, v.critical_ratio)
        return law.chamber_rates(y[0], y[1], V, 0.0, qi, qo, n=n, R=R, T_supply=T_s)

    y = solve_ivp(rhs, (0.0, duration), [p0, m0], method="LSODA", rtol=1e-10, atol=[1e-3, 1e-15]).y[:, -1]
    return float(y[0]), float(y[1])


#: How far a passive leg's vented driving chamber strays from atmosphere in a push (Pa): the model
#: takes it at atmosphere (the twin in the paper's robot's 0.3 s push at 0.79 MPa: 2.2 kPa below,
#: 0.3 % of the pushing legs' net pressure; docs/gpm.md, tests/optimal/test_valve_stage.py).
PASSIVE_CHAMBER_PA = 2.5e3


def _net_pressures(rig: _Rig, x) -> tuple:
    """Each kind of cylinder's net gauge pressure in the driving sense, ``(p_d - p_atm) - (A_b /
    A_d) (p_b - p_atm)`` (Pa): a pushing one's, a passive one's (its driving chamber at
    atmosphere), and the legs' mean, which drives the joint model (their torques add up)."""
    brake = rig.A_b / rig.A_d * (MPA * x[4] - rig.p_atm)
    pushing, passive = MPA * x[2] - rig.p_atm - brake, -brake
    return pushing, passive, (rig.driving * pushing + len(rig.passive) * passive) / rig.legs


def _rates(rig: _Rig, x, p_port_d, *, free: bool, dl):
    """``(x', drawn)``, CasADi expressions: the state derivative and the supply draw (kg/s, all
    cylinders) at ``x`` with the driving port at ``p_port_d`` (Pa abs), the braking port and the
    passive legs' driving chambers to atmosphere (single-acting); ``dl`` the stroke's lever
    ``dl/dtheta``. ``free``: the joint moves (the stroke phase), else it is held on its stop."""
    st = rig.st
    theta, omega = x[0], x[1]
    p_d, m_d, p_b, m_b = MPA * x[2], _G * x[3], MPA * x[4], _G * x[5]
    ldot = dl(theta) * omega if free else 0.0
    sd = 1.0 if st.drive == "cap" else -1.0
    V_d, V_b = rig.volumes(st.model.length(theta))

    def chamber(p, mass, V, dV, port):
        """The chamber's ``(dp, dm)`` in the states' units, and the flow it draws from ``port``."""
        qi, qo = law.port_flows(law.CASADI, port, p, rig.T_s, p * V / (mass * rig.R), rig.C, rig.b)
        dp, dmass = law.chamber_rates(p, mass, V, dV, qi, qo, n=rig.n, R=rig.R, T_supply=rig.T_s)
        return [dp / MPA, dmass / _G], qi

    driving, drawn = chamber(p_d, m_d, V_d, rig.A_d * sd * ldot, p_port_d)
    braking, _ = chamber(p_b, m_b, V_b, -rig.A_b * sd * ldot, rig.p_atm)
    if free:
        xd = st.model.f(ca.vertcat(theta, omega), _net_pressures(rig, x)[2])
        dtheta, domega = xd[0], xd[1]
    else:
        dtheta, domega = 0.0 * omega, 0.0 * omega
    return [dtheta, domega, *driving, *braking], rig.driving * drawn


def _law(rig: _Rig) -> _Rig:
    """The rig less its start state: what the rates, the integrators and the NLP's functions read,
    so that they are made once per stage and shared by every start (a braking chamber's charge)."""
    return replace(rig, x0=())


def starts_held(rig: _Rig) -> bool:
    """Whether the joint, chambers at their start state, is pushed onto its start stop (gravity
    against the stroke): the program then starts with an at-start phase."""
    d = np.asarray(_compiled_rates(_law(rig))[0](rig.x0, rig.p_atm), float).ravel()  # the driving port vented
    return float(d[1]) * rig.st.direction < 0.0


def _dl_function(st: Stage) -> ca.Function:
    th = ca.SX.sym("theta")
    return ca.Function("dl", [th], [ca.jacobian(st.model.length(th), th)])


# ----- a simulation of a program: the guess, and the independent check -----


@functools.lru_cache(maxsize=32)
def _compiled_rates(rig: _Rig, drawn: bool = False) -> tuple[ca.Function, ca.Function]:
    """The state derivative of the free and of the held joint, ``f(x, p_port_d)`` (Pa abs), as
    CasADi functions of the expressions the NLP collocates (the braking port to atmosphere);
    ``drawn``: the supply draw (kg/s, all the stage's cylinders) instead."""
    x, port = ca.SX.sym("x", 6), ca.SX.sym("p_port")
    dl = _dl_function(rig.st)

    def output(free: bool):
        rates, q = _rates(rig, x, port, free=free, dl=dl)
        return q if drawn else ca.vertcat(*rates)

    return tuple(ca.Function(name, [x, port], [output(free)]) for name, free in (("free", True), ("held", False)))


#: The simulation's output times as fractions of its span: dense at the start, where the dead
#: volume fills (a time constant of about 0.1 ms); between them the solution is the cubic Hermite
#: interpolant of the states and their rates.
SIM_GRID = np.linspace(0.0, 1.0, 2001) ** 2


#: The output times, as fractions of twice the output interval the stop falls in (the re-integration
#: reaches past it whatever the two integrations' differences), on which the stroke's arrival is
#: located (a Hermite interpolant, then its root).
STOP_GRID = np.linspace(0.0, 1.0, 65)


#: CVODES's tolerances (the states' units: rad, rad/s, MPa, g), as the scipy LSODA simulation
#: they replace had them.
SIM_OPTIONS = {"reltol": 1e-9, "abstol": 1e-10, "max_num_steps": 100_000, "disable_internal_warnings": True}


#: CVODES's options for a run that failed with :data:`SIM_OPTIONS`: steps of at most a thousandth of
#: the span. Near the stop, where the stroke's rates switch to the held joint's, the corrector can
#: fail to converge (about 1 level in 100 of a stage's range, e.g. the paper's shank lower at 0.1975
#: MPa); with the shorter steps every such level of both robots' stages runs
#: (``test_a_stroke_whose_integration_fails_runs_again_with_shorter_steps``).
CAREFUL_SIM_OPTIONS = {**SIM_OPTIONS, "max_step_size": 1e-3}


@dataclass(frozen=True)
class _Simulators:
    """A rig's CVODES integrators over a span ``T`` (the parameters ``[p_port_d, T]``, the time
    scaled onto [0, 1]) and the rates they integrate, made once per rig (:func:`_simulators`)."""

    stroke: ca.Function  # on SIM_GRID, the joint held on its stop once it reaches it
    to_stop: ca.Function  # on STOP_GRID, the stroke's law throughout
    settle: ca.Function  # on SIM_GRID, the joint held
    rates: ca.Function  # the stroke's law, f(x, p_port_d)
    held: ca.Function


@functools.lru_cache(maxsize=16)
def _simulators(rig: _Rig, careful: bool = False) -> _Simulators:
    """The stroke's law: the free joint's rates, held (:func:`_rates` with ``free=False``) while
    the joint is on its start stop and pushed against it (the twin's cylinder sits on its end
    stop). The stroke's integrator holds the joint once it reaches its end stop, so that a span
    longer than the stroke stays within the cylinder. ``careful``: :data:`CAREFUL_SIM_OPTIONS`."""
    st = rig.st
    free_f, held_f = _compiled_rates(_law(rig))
    x, port, span = ca.SX.sym("x", 6), ca.SX.sym("p_port"), ca.SX.sym("T")
    free, held = free_f(x, port), held_f(x, port)
    on_start = ca.logic_and((x[0] - st.theta_start) * st.direction <= 0.0, free[1] * st.direction <= 0.0)
    stroke = ca.if_else(on_start, held, free)
    past = (x[0] - st.theta_end) * st.direction >= 0.0

    def integrator(name: str, rhs, grid: np.ndarray) -> ca.Function:
        dae = {"x": x, "p": ca.vertcat(port, span), "ode": span * rhs}
        return ca.integrator(name, "cvodes", dae, 0.0, grid[1:], CAREFUL_SIM_OPTIONS if careful else SIM_OPTIONS)

    return _Simulators(integrator("stroke", ca.if_else(past, held, stroke), SIM_GRID),
                       integrator("to_stop", stroke, STOP_GRID), integrator("settle", held, SIM_GRID),
                       ca.Function("stroke_rates", [x, port], [stroke]), held_f)


@dataclass(frozen=True, eq=False)
class Simulation:
    """A simulated stage: the times ``t`` (s) and states ``x`` (6 x len(t), read-only) from its
    start to the stop (its last time) or the end of the span; :meth:`sol` between them, the cubic
    Hermite interpolant of the states and their rates (``rates`` at ``p_port_d``, evaluated on the
    first call)."""

    t: np.ndarray
    x: np.ndarray
    rates: ca.Function
    port_Pa: float

    @functools.cached_property
    def dx(self) -> np.ndarray:
        """The states' rates at ``t``."""
        return np.asarray(self.rates.map(self.t.size)(self.x, self.port_Pa), float)

    @functools.cached_property
    def _spline(self) -> CubicHermiteSpline:
        return CubicHermiteSpline(self.t, self.x, self.dx, axis=1)

    def sol(self, t) -> np.ndarray:
        """The states at ``t`` (within ``[t[0], t[-1]]``): 6 values, or 6 x len(t)."""
        return self._spline(t)


def _run(rig: _Rig, name: str, x0, port: float, span: float) -> np.ndarray:
    """The states of the rig's integrator ``name`` (:class:`_Simulators`) over ``span`` from ``x0``
    (6 x its grid, ``x0`` first); run again with :data:`CAREFUL_SIM_OPTIONS` where CVODES fails,
    :class:`NotConverged` where that fails too."""
    x0 = np.asarray(x0, float)
    for careful in (False, True):
        try:
            out = getattr(_simulators(_law(rig), careful), name)(x0=x0, p=[port, span])["xf"]
            return np.column_stack([x0, np.asarray(out, float)])
        except RuntimeError as exc:
            why = str(exc).splitlines()[-1][-120:]
    raise NotConverged(f"stage {rig.st.number}'s simulation failed at {(port - rig.p_atm) / MPA:.4f} MPa",
                       status="cvodes", value=why)


@functools.lru_cache(maxsize=256)
def simulate(rig: _Rig, level_Pa: float, t_end: float) -> tuple[Simulation, float | None]:
    """Integrate the stage's ``hold`` program at ``level_Pa`` (gauge; the braking port to
    atmosphere) by CVODES (:data:`SIM_OPTIONS`) until ``t_end``, or the stop: the stop time is
    located within its output interval, integrated again on :data:`STOP_GRID`. Returns the
    simulation and the stop time (None if not reached). Kept per arguments: a level's search, the
    push's slip check and the NLP's guess ask for the same strokes."""
    st, sims = rig.st, _simulators(_law(rig))
    port = level_Pa + rig.p_atm
    t, x = SIM_GRID * t_end, _run(rig, "stroke", rig.x0, port, t_end)
    arrived = (x[0] - st.theta_end) * st.direction >= 0.0
    t_stop = None
    if arrived.any():
        i = int(np.argmax(arrived))
        span = 2.0 * (t[i] - t[i - 1])
        fine = Simulation(t[i - 1] + STOP_GRID * span, _run(rig, "to_stop", x[:, i - 1], port, span), sims.rates, port)
        t_stop = float(CubicHermiteSpline(fine.t, fine.x[0], fine.dx[0]).solve(st.theta_end, extrapolate=False)[0])
        t, x = np.append(t[:i], t_stop), np.column_stack([x[:, :i], fine.sol(t_stop)])
    x.flags.writeable = False
    return Simulation(t, x, sims.rates, port), t_stop


def _settle(rig: _Rig, x0, level_Pa: float, t0: float, t_end: float) -> Simulation:
    """The joint held on its stop from ``x0`` at ``t0`` to ``t_end``, the chambers on the program."""
    sims = _simulators(_law(rig))
    port = level_Pa + rig.p_atm
    return Simulation(t0 + SIM_GRID * (t_end - t0), _run(rig, "settle", x0, port, t_end - t0), sims.held, port)


# ----- the NLP of a topology -----


@dataclass(frozen=True)
class _Callables:
    """The NLP's functions of one rig and objective, made once (:func:`_callables`), so that
    problems of the same stage share their transcription (it is cached by its callables)."""

    stroke: object
    stop: object
    stroke_cost: object
    stop_cost: object
    impact: object
    release: object


@functools.lru_cache(maxsize=32)
def _callables(rig: _Rig, cheap: bool) -> _Callables:
    """The ``hold`` topology's dynamics, running costs (``cheap``: the gas drawn, else the paper's
    ``(p_d - p_atm)^2`` over the stroke) and events, the driving port on the level ``p[0]``."""
    dl = _dl_function(rig.st)

    def port(p):
        return MPA * p[0] + rig.p_atm

    def rates(x, p, free: bool):
        return _rates(rig, x, port(p), free=free, dl=dl)

    def gas(free: bool):
        return lambda x, u, p, t: rates(x, p, free)[1] / _G

    return _Callables(
        stroke=lambda x, u, p, t: rates(x, p, True)[0],
        stop=lambda x, u, p, t: rates(x, p, False)[0],
        stroke_cost=gas(True) if cheap else (lambda x, u, p, t: (x[2] - rig.p_atm / MPA) ** 2),
        stop_cost=gas(False) if cheap else None,
        impact=lambda x0, xf, t0, tf, p: [dl(xf[0]) * xf[1]],
        release=lambda x0, xf, t0, tf, p: [rates(xf, p, True)[0][1]],
    )


def _problem(rig: _Rig, objective: str, budget: float, p_guess, *, params: Params,
             level_fixed: float | None = None) -> gpm.Problem:
    """The ``hold`` topology's NLP: [held on the start stop,] stroke, at-stop; the level a parameter."""
    st = rig.st
    v = params.valve
    # IPOPT may relax an active bound by 1e-8 relative: the NLP asks for a microsecond more, so
    # every action of the answer lasts at least the minimum action time itself.
    T_min = v.min_action_time_s + DWELL_MARGIN_S
    lo, hi = sorted((st.theta_start, st.theta_end))
    fn = _callables(_law(rig), objective == "gas")
    vmax = params.gait.max_impact_m_s
    big = 10.0
    x_lb = [lo, -200.0, 0.5 * rig.p_atm / MPA, 1e-6, 0.5 * rig.p_atm / MPA, 1e-6]
    x_ub = [hi, 200.0, 2.0, 1.0, 2.0, 1.0]
    x_scale = [max(abs(lo), abs(hi)), 10.0, 0.5, 0.05, 0.5, 0.05]
    common = dict(n_x=6, n_u=0, x_lb=x_lb, x_ub=x_ub, x_scale=x_scale)
    end_stroke = dict(xf=[st.theta_end] + [None] * 5, events=fn.impact, n_events=1, event_lb=[-vmax], event_ub=[vmax])
    x_rest = [None, 0.0, None, None, None, None]
    phases = [
        gpm.Phase(dynamics=fn.stroke, t0=0.0, tf=(0.005, budget), x0=list(rig.x0),
                  running_cost=fn.stroke_cost, **end_stroke, **common),
        gpm.Phase(dynamics=fn.stop, t0=(0.005, budget), tf=(T_min, big), duration=(SETTLE_S, big),
                  x0=x_rest, running_cost=fn.stop_cost, **common),
    ]
    links = [gpm.PhaseLink(0, 1, states=(0, 2, 3, 4, 5))]
    if starts_held(rig):
        # held on the start stop while the driving chamber fills, until the net torque turns
        # towards the stroke (the event: the free joint's acceleration is zero there)
        held = gpm.Phase(dynamics=fn.stop, t0=0.0, tf=(0.0, budget), x0=list(rig.x0), running_cost=fn.stop_cost,
                         events=fn.release, n_events=1, **common)
        phases = [held, replace(phases[0], t0=(0.0, budget), x0=None)] + phases[1:]
        links = [gpm.PhaseLink(0, 1)] + [gpm.PhaseLink(ln.a + 1, ln.b + 1, ln.states) for ln in links]
    # the level sits a hair above p_min: a command below p_min does not open the valve
    p_lb, p_ub = [v.p_min_Pa * LEVEL_FLOOR / MPA], [v.p_max_Pa / MPA]
    if level_fixed is not None:
        p_lb = p_ub = [level_fixed / MPA]
    p_guess = tuple(np.clip(p_guess, p_lb, p_ub))
    return gpm.Problem(phases, n_p=1, p_lb=p_lb, p_ub=p_ub, p_scale=[0.5], p_guess=p_guess, links=links)


#: Halvings of the valve's range for the guess's level (0.65 MPa / 2^6 = 10 kPa): the NLP refines it.
GUESS_BISECTIONS = 6


@functools.lru_cache(maxsize=32)
def _constant_level_for(rig: _Rig, budget: float, *, params: Params) -> float:
    """The lowest regulator level whose ``hold`` stroke reaches the stop within ``budget`` (a guess:
    :data:`GUESS_BISECTIONS` halvings on the simulation, a level that arrives, within 10 kPa
    above the lowest), or p_max when none does. Kept per arguments: the push's choice
    (:func:`simulated_push_slip`) and its NLP's guess ask for the same."""
    v = params.valve
    lo, hi = v.p_min_Pa, v.p_max_Pa
    arrives = lambda p: (simulate(rig, p, budget)[1] or math.inf) <= budget  # noqa: E731
    if arrives(lo):
        return lo
    if not arrives(hi):
        return hi
    for _ in range(GUESS_BISECTIONS):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if arrives(mid) else (mid, hi)
    return hi


#: The simulated check of a fixed-level stroke allows its time budget and impact limit this much
#: more (relative): the NLP's arrival and the simulation's agree to about 5e-5 (the collocation's
#: error), and a stroke solved with its level free ends on its budget.
CHECK_RTOL = 1e-3


def _span(budget: float) -> float:
    """How long the fixed-level check simulates a stroke with time ``budget``: :data:`CHECK_RTOL`
    more, its allowance (:func:`simulated_stage` reads the same simulation). The guess and the
    level's search simulate the budget itself: IPOPT is sensitive to the guess's round-off (the
    closed-gait design's push from the longer span's interpolant: 88 iterations, 22 from the
    budget's)."""
    return budget * (1.0 + CHECK_RTOL)


@functools.lru_cache(maxsize=64)
def _fixed_level_fault(rig: _Rig, level: float, budget: float, *, params: Params) -> str:
    """Why the ``hold`` stroke at ``level`` cannot meet the stage's limits ('' if it can): the
    stroke is then determined, and its simulation shows it. Kept per arguments: the gait search
    checks a set's strokes (:func:`level_fault`) before it solves them, and the solve checks
    again."""
    v = params.valve
    if not v.p_min_Pa <= level <= v.p_max_Pa:
        return f"level {level / MPA:.3f} MPa outside the valve's [{v.p_min_Pa / MPA:g}, {v.p_max_Pa / MPA:g}] MPa"
    sol, t_stop = simulate(rig, level, _span(budget))
    if t_stop is None:
        return f"at {level / MPA:.3f} MPa the stroke does not reach its stop within {budget:.3f} s (simulated)"
    speed = abs(float(rig.st.lever(rig.st.theta_end)) * float(sol.x[1, -1]))
    if speed > params.gait.max_impact_m_s * (1.0 + CHECK_RTOL):
        return (f"at {level / MPA:.3f} MPa the rod reaches its stop at {speed:.2f} m/s, above [gait] "
                f"max_impact_m_s = {params.gait.max_impact_m_s:g} (simulated)")
    return ""


def _budget(number: int, *, params: Params) -> float:
    """Stage ``number``'s time budget (s): ``[gait] stage_times_s``, or the valve's minimum action
    time where that is longer."""
    return max(params.gait.stage_times_s[number - 1], params.valve.min_action_time_s)


def _stage(number: int, *, params: Params, inertia: str) -> Stage:
    """The stage's joint model as the valve-true optimiser uses it: the twin's feet roll on the
    floor in the push (``docs/gpm.md``)."""
    return stage(number, params=params, inertia=inertia, feet="rolling")


def level_fault(number: int, level_Pa: float, *, params: Params = DEFAULT, hold_Pa: float | None = None,
                inertia: str = "links", passive: tuple[str, ...] = ()) -> str:
    """Why stage ``number`` cannot run its ``hold`` program at ``level_Pa`` within its time budget
    and impact limit ('' if it can): a simulation, no NLP (:func:`optimise_valve` checks it first)."""
    rig = _rig(_stage(number, params=params, inertia=inertia), params=params, hold_Pa=hold_Pa, passive=passive)
    return _fixed_level_fault(rig, float(level_Pa), _budget(number, params=params), params=params)


@dataclass(frozen=True)
class SimulatedStage:
    """A stage's ``hold`` program at a fixed level by its simulation (:func:`simulated_stage`)."""

    fault: str  # why it cannot meet the stage's limits ('' if it can)
    gas_kg: float = math.nan  # the supply gas it draws (all the stage's cylinders)
    knee_need_Pa: float = math.nan  # the push: the stance knees' need over its stroke (push_knee_need_Pa)
    end_state: tuple[float, ...] = ()  # the state at the action's end


def simulated_stage(number: int, level_Pa: float, *, params: Params = DEFAULT, hold_Pa: float | None = None,
                    inertia: str = "links", passive: tuple[str, ...] = ()) -> SimulatedStage:
    """Stage ``number``'s ``hold`` program at ``level_Pa`` from its braking chamber at ``hold_Pa``
    (:func:`optimise_valve`'s arguments), simulated: :func:`level_fault`'s verdict and, where it
    meets the limits, its gas (the stroke to the stop, then held on it until the action's earliest
    end, ``max(min_action_time_s, t_stop + SETTLE_S)``) and, for the push, the knees' need. With the
    level fixed the stroke is determined and the NLP's one decision, the action's end, is earliest
    for the least gas: these are the NLP's figures to its discretisation (docs/gpm.md)."""
    fault = level_fault(number, level_Pa, params=params, hold_Pa=hold_Pa, inertia=inertia, passive=passive)
    if fault:
        return SimulatedStage(fault)
    rig = _rig(_stage(number, params=params, inertia=inertia), params=params, hold_Pa=hold_Pa, passive=passive)
    return _simulated(rig, float(level_Pa), _budget(number, params=params), params=params)


@functools.lru_cache(maxsize=256)
def _simulated(rig: _Rig, level: float, budget: float, *, params: Params) -> SimulatedStage:
    # the fault check's stroke, then held until the action's earliest end, as _arcs has them (without
    # the release time it finds for a guess: a tenth of a gait search's time, measured)
    sol, t_stop = simulate(rig, level, _span(budget))
    rest = np.array(sol.x[:, -1], float)
    rest[1] = 0.0
    settle = _settle(rig, rest, level, t_stop, max(params.valve.min_action_time_s, t_stop + SETTLE_S))
    drawn = _compiled_rates(_law(rig), drawn=True)[0]  # the draw reads the chambers only: the same held
    gas = sum(float(np.trapezoid(np.asarray(drawn.map(s.t.size)(s.x, level + rig.p_atm)).ravel(), s.t)) for s in (sol, settle))
    knee = math.nan
    if rig.st.number == 4:
        knee = _knee_need_Pa(rig, *_stroke_samples(rig.st, sol.sol, t_stop), params=params)
    return SimulatedStage("", gas, knee, tuple(settle.x[:, -1].tolist()))


#: How long a driving chamber is charged to a hold after its stage (s): the landing knee until the
#: push, within 0.1 % of the hold by then.
CHARGE_S = 0.5


def charge_gas_kg(number: int, x_end, hold_Pa: float, *, params: Params = DEFAULT) -> float:
    """The supply gas (kg, one cylinder) stage ``number``'s driving chamber draws after its action,
    from the state ``x_end`` (the stage's ``[theta, omega, p_d, m_d, p_b, m_b]`` at the action's end,
    on the stop) to the hold ``hold_Pa`` (gauge) it is switched to: the landing knee's charge to
    the stance hold after the shank lower (:func:`phr_sim.gait.layout.gait_program`), none where the
    hold is below the chamber (it vents). :data:`CHARGE_S` of the stage's law held on its stop
    (the braking chamber venting on)."""
    rig = _rig(_stage(number, params=params, inertia="links"), params=params)
    x_end = np.asarray(x_end, float)
    if hold_Pa + rig.p_atm <= MPA * x_end[2]:
        return 0.0
    return _G * (float(_settle(rig, x_end, hold_Pa, 0.0, CHARGE_S).x[3, -1]) - x_end[3])


def _arcs(rig: _Rig, level: float, budget: float, *, params: Params) -> list[tuple[float, float, Simulation]]:
    """The ``hold`` program's phases at ``level`` from its simulation over ``budget``, ``(t0, tf,
    simulation)``: [held,] the stroke up to the stop, then held on the stop until the action's
    earliest end, ``max(min_action_time_s, t_stop + SETTLE_S)``."""
    st = rig.st
    free_f, _ = _compiled_rates(_law(rig))
    # the stroke the level's search simulated, if it arrived; else a longer one
    sol, t_stop = simulate(rig, level, budget)
    if t_stop is None:
        sol, t_stop = simulate(rig, level, max(budget, 3.0))
    t_stop = t_stop if t_stop is not None else float(sol.t[-1])
    end = max(params.valve.min_action_time_s, t_stop + SETTLE_S)
    port = level + rig.p_atm
    t_release = 0.0
    if starts_held(rig):
        ts = np.linspace(0.0, t_stop, 400)
        free = np.asarray(free_f.map(ts.size)(sol.sol(ts), port), float)[1] * st.direction > 0.0
        t_release = float(ts[int(np.argmax(free))]) if free.any() else 0.0
    rest = np.array(sol.sol(t_stop), float)
    rest[1] = 0.0
    phases = [(t_release, t_stop, sol), (t_stop, end, _settle(rig, rest, level, t_stop, end))]
    return ([(0.0, max(t_release, 1e-4), sol)] if starts_held(rig) else []) + phases


def _guess(rig: _Rig, level: float, budget: float, *, params: Params) -> list[gpm.PhaseGuess]:
    """Per-phase guesses (times and states) from the simulation of the ``hold`` program at
    ``level`` (:func:`_arcs`), dense at each phase's start: the fill transient."""
    def arc(t0: float, tf: float, run: Simulation) -> gpm.PhaseGuess:
        t = t0 + (tf - t0) * np.linspace(0.0, 1.0, 200) ** 2
        return gpm.PhaseGuess(t, run.sol(t))

    return [arc(*a) for a in _arcs(rig, level, budget, params=params)]


@dataclass(frozen=True, eq=False)
class _SimulatedPhase:
    """A phase of a fixed-level stroke read off its simulation (:func:`_from_simulation`): what a
    result reads of a phase solution, its span, its states, its mesh (the gas's quadrature) and the
    mesh's LG points ``tau``."""

    t0: float
    tf: float
    mesh: Mesh
    run: Simulation

    def state(self, t) -> np.ndarray:
        return self.run.sol(np.clip(np.asarray(t, float), self.t0, self.tf))

    @property
    def x_f(self) -> np.ndarray:
        return self.state(self.tf)

    @property
    def tau(self) -> np.ndarray:
        return _lg_points(self.mesh)[0]


def _from_simulation(rig: _Rig, objective: str, level: float, budget: float, attempts: list[str], *,
                     params: Params) -> ValveStageResult:
    """The ``hold`` program at the fixed ``level`` as its simulation runs it (its stroke checked
    against the limits before): where no mesh's NLP converged, the result the NLP would reach to
    its discretisation, since with the level fixed the stroke is determined and the action's
    earliest end draws the least gas. Its gas by the same quadrature as a solved result's."""
    arcs = _arcs(rig, level, budget, params=params)
    phases = tuple(_SimulatedPhase(t0, tf, MESH_LADDER[0], run) for t0, tf, run in arcs)
    sol = gpm.ProblemSolution(objective=math.nan, phases=phases, parameters=np.array([level / MPA]), success=True,
                              status="simulated", iterations=0, solve_time=0.0, max_violation=0.0, attempts=tuple(attempts))
    kinds = ((("held", 0),) if len(phases) == 3 else ()) + (("stroke", 0), ("stop", 0))
    stroke = phases[-2]
    res = ValveStageResult(rig.st, objective, True, "", "hold", _program(rig, sol, params=params), sol,
                           float(phases[-1].tf), float(stroke.tf), float(stroke.x_f[1]), phase_kinds=kinds,
                           candidates={"hold": None}, solved_by="simulation")
    gas = _gas_of(rig, res)
    return replace(res, gas_kg=gas, objective=gas / _G, candidates={"hold": gas / _G})


def _program(rig: _Rig, sol: gpm.ProblemSolution, *, params: Params) -> ValveProgram:
    """The ``hold`` program of a solution: the driving port on the level from 0 to the last phase's
    end (the passive legs' to atmosphere), the braking port to atmosphere."""
    st = rig.st
    end, level = float(sol.phases[-1].tf), float(MPA * sol.parameters[0])
    pushing = tuple(r for r in ROLES if r not in rig.passive) if rig.passive else ()
    actions = ((ValveAction(st.drive, 0.0, end, level, 0, pushing),)
               + ((ValveAction(st.drive, 0.0, end, 0.0, None, rig.passive),) if rig.passive else ())
               + (ValveAction(st.brake, 0.0, end, 0.0, None),))
    valves = (f"{rig.legs} x 3/2 valve on the {st.drive} chamber (supply or exhaust), the {st.brake} chamber to atmosphere",)
    return ValveProgram(actions, (level,), params.valve.min_action_time_s, valves)


def _graded_mesh(fractions: tuple[float, ...], nodes: int) -> Mesh:
    """A phase mesh whose interval ends sit at ``fractions`` of the phase (0 < f < 1, rising) and
    carry ``nodes`` LG points each: short intervals at the start, where a chamber fills its dead
    volume (time constant about 0.1 ms against strokes of 40-300 ms)."""
    return Mesh(tuple([-1.0] + [2.0 * f - 1.0 for f in fractions] + [1.0]), (nodes,) * (len(fractions) + 1))


#: The meshes tried in turn (every phase on the same one) until one solves: each attempt gets
#: :data:`ATTEMPT_OPTIONS` and the simulated guess, no fallbacks. In this order the first solves
#: the six swing stages of both robots (from their braking chambers' charge), the second the
#: paper's push, the third the closed-gait design's (``docs/gpm.md``, measured per mesh); each mesh
#: tried costs its transcription once per stage and process (about 0.1 s).
MESH_LADDER = (
    _graded_mesh((0.005, 0.03, 0.15, 0.5), 5),
    _graded_mesh((0.01, 0.1, 0.4), 5),
    _graded_mesh((0.001, 0.005, 0.02, 0.08, 0.3), 4),
    _graded_mesh((0.003, 0.02, 0.1, 0.4), 5),
    _graded_mesh((0.005, 0.03, 0.15, 0.5), 4),
)


def first_mesh(number: int, passive: tuple[str, ...] = ()) -> int:
    """The mesh of :data:`MESH_LADDER` a stage's ladder starts on by default: the first for the
    swing stages, the second for a push with passive legs (the paper's), the third for a push of
    the whole tripod (the closed-gait design's; on the first both stall, docs/gpm.md)."""
    return 0 if number != 4 else 1 if passive else 2


#: IPOPT per attempt: the adaptive barrier (it converged more of the stages than the monotone one)
#: and few iterations, since from the simulated guess a solve takes 10-60; a stalled attempt gives
#: way to the next mesh.
ATTEMPT_OPTIONS = gpm.SolverOptions(max_iter=150, fallbacks=False, ipopt={"mu_strategy": "adaptive"})


#: IPOPT per attempt with the level fixed: the guess is then the program's own stroke, and IPOPT's
#: default push of the start into the bounds' interior (1 %) moves it off that stroke (stage 2 of the
#: paper's robot at 0.56 MPa: 67 iterations, 7 without the push; the same answers, docs/gpm.md).
FIXED_ATTEMPT_OPTIONS = replace(ATTEMPT_OPTIONS, ipopt={**dict(ATTEMPT_OPTIONS.ipopt), "bound_push": 1e-8, "bound_frac": 1e-8})


def optimise_valve(number: int, *, objective: Objective = "gas", params: Params = DEFAULT,
                   level_Pa: float | None = None, inertia: str = "links", hold_Pa: float | None = None,
                   mesh_first: int | None = None, passive: tuple[str, ...] | list[str] = ()) -> ValveStageResult:
    """The valve program of stage ``number`` that draws the least gas (or, ``objective="pressure"``,
    the paper's cost), its stroke ending on the stop within the stage time (``[gait]
    stage_times_s``, or the minimum action time if that is longer) at no more than ``[gait]
    max_impact_m_s``. ``level_Pa`` fixes the regulator instead of optimising it; ``hold_Pa`` sets
    the braking chamber's pressure at the start (gauge; default :func:`brake_charge_Pa`: the knee
    cap's stance hold before the shank lift, the swinging leg's hold before the thigh swing and
    the shank lower, the stance thigh caps' before the push), as a gait whose holds share its
    regulators sets it; ``passive``, the push's
    legs that vent instead of pushing (stage 4, :data:`ROLES`; module docstring). Each mesh of
    :data:`MESH_LADDER` is tried until one solves, from ``mesh_first`` (default :func:`first_mesh`) on (then the others in
    order: a problem near one solved, the same stage at another level, starts on its mesh). Never raises for an infeasible stage. Results
    are immutable and kept (the last 128 calls), so a gait search or a second command in the same
    process solves each stage once per set of arguments."""
    if not isinstance(passive, (tuple, list)) or not all(isinstance(r, str) for r in passive):
        raise ParameterError("passive legs are given by their roles", value=passive, allowed=f"a tuple of {ROLES}")
    return _optimise_valve(number, objective=objective, params=params, level_Pa=level_Pa, inertia=inertia,
                           hold_Pa=hold_Pa, mesh_first=first_mesh(number, tuple(passive)) if mesh_first is None else mesh_first,
                           passive=tuple(passive))


@functools.lru_cache(maxsize=128)
def _optimise_valve(number: int, *, objective: Objective, params: Params, level_Pa: float | None, inertia: str,
                    hold_Pa: float | None, mesh_first: int, passive: tuple[str, ...]) -> ValveStageResult:
    """:func:`optimise_valve`, kept per arguments (``passive`` a tuple)."""
    if objective not in ("gas", "pressure"):
        raise ParameterError("unknown objective", value=objective, allowed="'gas' or 'pressure'")
    start = time.perf_counter()
    st = _stage(number, params=params, inertia=inertia)
    rig = _rig(st, params=params, hold_Pa=hold_Pa, passive=passive)
    budget = _budget(number, params=params)
    level = _constant_level_for(rig, budget, params=params) if level_Pa is None else float(level_Pa)
    if level_Pa is None and level >= params.valve.p_max_Pa and simulate(rig, level, _span(budget))[1] is None:
        # the hold stroke is fastest at the valve's maximum: where that does not arrive, no level does
        why = (f"even at the valve's maximum {level / MPA:g} MPa the stroke does not reach its stop within its "
               f"{budget:.3f} s (simulated; the budget is [gait] stage_times_s, at least [valve] min_action_time_s)")
        return ValveStageResult(st, objective, False, why, topology="hold", candidates={"hold": None},
                                solve_time_s=time.perf_counter() - start)
    if level_Pa is None and objective == "gas" and level <= params.valve.p_min_Pa:
        # the valve's least level meets the budget: it is the optimum (the gas drawn rises with
        # the level), and the problem is the fixed level's
        level_Pa = level = params.valve.p_min_Pa * LEVEL_FLOOR
    if level_Pa is not None:
        # with the level fixed the stroke is determined: its simulation shows whether it is feasible
        why = _fixed_level_fault(rig, level, budget, params=params)
        if why:
            return ValveStageResult(st, objective, False, why, topology="hold", candidates={"hold": None})
    problem = _problem(rig, objective, budget, [level / MPA], params=params, level_fixed=level_Pa)
    guesses = _guess(rig, level, budget, params=params)
    reasons = []
    if not (isinstance(mesh_first, int) and 0 <= mesh_first < len(MESH_LADDER)):
        raise ParameterError("mesh_first out of range", value=mesh_first, allowed=f"0 to {len(MESH_LADDER) - 1}")
    order = [mesh_first] + [k for k in range(len(MESH_LADDER)) if k != mesh_first]
    for k in order:
        mesh = MESH_LADDER[k]
        meshed = replace(problem, phases=tuple(replace(ph, mesh=mesh) for ph in problem.phases))
        try:
            sol = gpm.solve_problem(meshed, guess=guesses, options=ATTEMPT_OPTIONS if level_Pa is None else FIXED_ATTEMPT_OPTIONS)
        except (Infeasible, NotConverged) as exc:
            reasons.append(f"mesh {k + 1}: {exc.status}" + (f" (binding: {exc.binding})" if exc.binding else ""))
            continue
        stroke = sol.phases[-2]
        kinds = ((("held", 0),) if starts_held(rig) else ()) + (("stroke", 0), ("stop", 0))
        res = ValveStageResult(st, objective, True, "", "hold", _program(rig, sol, params=params), sol,
                               float(sol.phases[-1].tf), float(stroke.tf), float(stroke.x_f[1]), math.nan,
                               float(sol.objective), int(sol.iterations), math.nan,
                               {"hold": float(sol.objective)}, kinds)
        return replace(res, gas_kg=_gas_of(rig, res), hold_Pa=hold_Pa,
                       brake_start_Pa=_brake_Pa(number, hold_Pa, params=params),
                       mesh=k, solve_time_s=time.perf_counter() - start)
    if level_Pa is not None and objective == "gas":
        # the level fixed and its stroke checked: the simulation is the answer (_from_simulation)
        res = _from_simulation(rig, objective, level, budget, reasons, params=params)
        return replace(res, hold_Pa=hold_Pa, brake_start_Pa=_brake_Pa(number, hold_Pa, params=params),
                       solve_time_s=time.perf_counter() - start)
    return ValveStageResult(st, objective, False, "no solution: " + "; ".join(reasons), topology="hold",
                            candidates={"hold": None}, solve_time_s=time.perf_counter() - start)


def held_on_stop(res: ValveStageResult, *, params: Params = DEFAULT) -> bool:
    """Whether the chambers hold the joint on its stop over the at-stop phase, as that phase
    assumes: at each of its collocation points the free joint's acceleration points into the stop
    (a check of the solution; as a path constraint it slowed the solves tenfold without binding)."""
    rig = _rig(res.stage, params=params, hold_Pa=res.hold_Pa, passive=res.passive)
    ph = res.solution.phases[-1]
    level = res.program.regulators_Pa[0]
    xs = ph.state(ph.t0 + (ph.tau + 1.0) * 0.5 * (ph.tf - ph.t0))
    accel = np.asarray(_compiled_rates(_law(rig))[0].map(ph.tau.size)(xs, level + rig.p_atm))[1]
    return bool(np.all(accel * rig.st.direction >= 0.0))


def _lg_points(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    """A phase mesh's LG points in the phase's normalised time [-1, 1], interval by interval, and
    their Gauss weights."""
    b = mesh.boundaries
    halves = [0.5 * (b[k + 1] - b[k]) for k in range(len(mesh.nodes))]
    tau = np.concatenate([b[k] + h * (lg_nodes(n)[0] + 1.0) for k, (n, h) in enumerate(zip(mesh.nodes, halves))])
    return tau, np.concatenate([h * lg_nodes(n)[1] for n, h in zip(mesh.nodes, halves)])


def _gas_of(rig: _Rig, res: ValveStageResult) -> float:
    """The supply gas drawn over the program (kg, all the stage's cylinders): the drawn flow
    integrated by each mesh interval's Gauss quadrature, over every phase."""
    total = 0.0
    regs = res.program.regulators_Pa
    free_q, held_q = _compiled_rates(_law(rig), drawn=True)
    for ph, (kind, reg) in zip(res.solution.phases, res.phase_kinds):
        tau, w = _lg_points(ph.mesh)
        xs = ph.state(ph.t0 + (tau + 1.0) * 0.5 * (ph.tf - ph.t0))
        q = np.asarray((free_q if kind == "stroke" else held_q).map(tau.size)(xs, regs[reg] + rig.p_atm)).ravel()
        total += 0.5 * (ph.tf - ph.t0) * float(np.dot(w, q))
    return total


def push_foot_forces(rig: _Rig, xs: np.ndarray, *, params: Params = DEFAULT,
                     moving: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Stage 4: the floor's force on each stance foot, ``(forward F, up N)`` (N) of
    :func:`statics.tripod_foot_forces`, at the stroke's states ``xs`` (6 x n, e.g. ``res.state(t)``),
    each leg's cylinder torque its own (``A_d p_net |dl/dtheta|`` in the push's sense: a passive
    leg's from its vented chambers). ``moving`` (per state; default all): where false, the joint is
    held on a stop, at rest. The joint's acceleration is the stroke's rate of :func:`_rates` (the
    joint model driven by the legs' mean net pressure), evaluated for all states at once."""
    moving = np.ones(xs.shape[1], bool) if moving is None else np.asarray(moving, bool)
    pushing, passive, p_net = _net_pressures(rig, xs)
    rates = np.asarray(rig.st.model.f.map(xs.shape[1])(xs[:2], p_net[None, :]))
    alpha = np.where(moving, rates[1], 0.0)
    offsets = None
    if rig.passive:
        torque = rig.A_d * np.abs(kinematics.length_gradient(rig.st.joint, xs[0], params=rig.st.params))  # N m per Pa
        mean = torque * p_net
        offsets = {leg: torque * (passive if leg[1] in rig.passive else pushing) - mean for leg in TRIPOD_A}
    return statics.tripod_foot_forces(xs[0], xs[1], alpha, params=params, feet=rig.st.feet, torque_offsets=offsets)


def foot_traction(rig: _Rig, xs: np.ndarray, *, params: Params = DEFAULT,
                  moving: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Stage 4: the friction coefficient each stance foot needs (``|F| / N`` of
    :func:`push_foot_forces`, ``inf`` where the foot would lift, ``N <= 0``). The one-angle model,
    and so the prediction, holds where every pushing foot's is within ``[foot] friction``: a foot
    that needs more slips (the paper's 0.3 s push with every leg pushing, its front foot;
    docs/gpm.md)."""
    forces = push_foot_forces(rig, xs, params=params, moving=moving)
    return {leg: np.where(N > 0.0, np.abs(F) / np.where(N > 0.0, N, 1.0), np.inf) for leg, (F, N) in forces.items()}


#: How many points of the predicted stroke :func:`push_slip` checks.
SLIP_SAMPLES = 200


def push_slip(res: ValveStageResult, *, params: Params = DEFAULT) -> str:
    """Why the push ``res`` would not keep its driving feet planted ('' if it does): a pushing leg's
    foot that needs more than ``[foot] friction`` (:func:`foot_traction`) or lifts, somewhere on
    the predicted stroke (:data:`SLIP_SAMPLES` points from its start to the stop). A passive leg
    transmits no push: its foot may unload, and the check ends where it does (the statics of three
    planted feet end there; the twin's pushing feet then stay planted, docs/gpm.md). A check of
    the answer, by the model's statics."""
    rig, xs, moving = _sampled_push(res, params=params)
    return _slip(rig, xs, moving, params=params)


def _sampled_push(res: ValveStageResult, *, params: Params) -> tuple[_Rig, np.ndarray, np.ndarray]:
    """The push ``res``'s rig and its predicted stroke at :data:`SLIP_SAMPLES` points from its
    start to the stop: the states and where the joint is off its start stop."""
    rig = _rig(res.stage, params=params, hold_Pa=res.hold_Pa, passive=res.passive)
    return rig, *_stroke_samples(rig.st, res.state, res.t_stop_s)


def _stroke_samples(st: Stage, state, t_stop: float) -> tuple[np.ndarray, np.ndarray]:
    """A stroke's states ``state(t)`` at :data:`SLIP_SAMPLES` times from its start to ``t_stop``,
    and where the joint is off its start stop."""
    xs = state(np.linspace(0.0, t_stop, SLIP_SAMPLES))
    return xs, _off_start_stop(st, xs)


def _off_start_stop(st: Stage, xs: np.ndarray) -> np.ndarray:
    """Where the joint of the states ``xs`` has left its start stop (elsewhere it is held there, at rest)."""
    return (xs[0] - st.theta_start) * st.direction > 0.0


def push_knee_need_Pa(res: ValveStageResult, *, params: Params = DEFAULT) -> float:
    """The cap pressure (gauge Pa) that keeps every stance knee on its stop over the push ``res``:
    the largest of :func:`statics.knee_load_N`'s needs on the predicted stroke, each foot's floor
    force :func:`push_foot_forces` (the paper's robot: 447 N on the middle foot at 0.06 s, 0.555
    MPa; docs/gpm.md), over the cap's area. No margin: the plan knows these loads."""
    return _knee_need_Pa(*_sampled_push(res, params=params), params=params)


def _knee_need_Pa(rig: _Rig, xs: np.ndarray, moving: np.ndarray, *, params: Params) -> float:
    """:func:`push_knee_need_Pa` at the push's states ``xs`` (``moving``: off the start stop)."""
    forces = push_foot_forces(rig, xs, params=params, moving=moving)
    need = max(float(np.max(-statics.knee_load_N(xs[0], F, N, params=params))) for F, N in forces.values())
    return max(need, 0.0) / params.cylinder.cap_area_m2


def simulated_push_slip(passive: tuple[str, ...] = (), *, params: Params = DEFAULT, inertia: str = "links") -> str:
    """:func:`push_slip` of the push (stage 4) with ``passive`` legs at the lowest level that meets
    its time budget, on its simulation (no NLP; the level the NLP then refines): which kind of push
    to solve."""
    st = _stage(4, params=params, inertia=inertia)
    rig = _rig(st, params=params, passive=passive)
    budget = _budget(4, params=params)
    level = _constant_level_for(rig, budget, params=params)
    sol, t_stop = simulate(rig, level, budget)
    return _slip(rig, *_stroke_samples(st, sol.sol, t_stop if t_stop is not None else float(sol.t[-1])), params=params)


def _slip(rig: _Rig, xs: np.ndarray, moving: np.ndarray, *, params: Params) -> str:
    """:func:`push_slip`'s verdict on the stroke's states ``xs`` (``moving``: the joint off its stop)."""
    need = foot_traction(rig, xs, params=params, moving=moving)
    unloaded = np.zeros(xs.shape[1], bool)
    for leg, v in need.items():
        if leg[1] in rig.passive:
            unloaded |= np.cumsum(np.isinf(v)) > 0  # from the first sample it lifts on
    mu = params.foot.friction
    worst = {leg: float(np.max(v[~unloaded], initial=0.0)) for leg, v in need.items() if leg[1] not in rig.passive}
    slipping = {leg: v for leg, v in worst.items() if not v <= mu}
    if not slipping:
        return ""
    return "the push's " + ", ".join(f"{leg} foot needs {'a lift' if math.isinf(v) else f'friction {v:.2f}'}"
                                     for leg, v in slipping.items()) + f" ([foot] friction = {mu:g})"
