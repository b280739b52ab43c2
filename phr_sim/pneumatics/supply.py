"""Gas use per stroke and per step, the bottle, and the cruising range (paper Sec. 7, conclusion 3).

The paper's count (:func:`paper_range`) is reproduced as printed; :func:`corrected_range` corrects
it one step at a time, each step a :class:`Correction` line with its effect on the range.
Everything is SI; pressures are gauge unless a name says ``abs``; gas is nitrogen
(``params.supply``). ``docs/cruising.md`` has the numbers and the command that made them.

A stroke fills one chamber of one cylinder from the end of its stroke (volume ``V_dead``, at
atmospheric pressure after the previous exhaust) to the end of the stroke (``V_swept + V_dead``)
at the supply level ``p``, the valve staying open until the chamber reaches it (the swing strokes
end on the cylinder's stop well within the valve's 0.1 s). Isothermal at the supply temperature
``T``, the gas it draws is::

    m = (p_abs (V_swept + V_dead) - p_atm V_dead) / (R T)

(``p_abs = p + p_atm``); the paper's count is the same with gauge pressure and no dead volume.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from phr_sim.errors import ParameterError
from phr_sim.params import DEFAULT, Params
from phr_sim.pneumatics.chamber import ChamberSim
from phr_sim.robot import kinematics, statics
from phr_sim.robot.actions import ACTIONS, TRIPOD_A
from phr_sim.robot.statics import STANCE_LEGS


@dataclass(frozen=True)
class SupplyAccount:
    """Gas drawn from the regulator (kg), to debit a bottle (``gas.bottle_pressure``)."""

    drawn_kg: float = 0.0
    regulator_Pa: float = field(default=DEFAULT.supply.regulator_Pa)

    def debit(self, kg: float) -> "SupplyAccount":
        if not (math.isfinite(kg) and kg >= 0.0):
            raise ParameterError("gas drawn must be a non-negative mass", value=kg, allowed=">= 0 kg")
        return SupplyAccount(self.drawn_kg + kg, self.regulator_Pa)

    @staticmethod
    def of(chambers, *, params: Params = DEFAULT) -> "SupplyAccount":
        """The account of all ``chambers`` (ChamberSim or ChamberState): the sum of their draws."""
        total = 0.0
        for c in chambers:
            total += c.m_drawn if isinstance(c, ChamberSim) else c.m_drawn_kg
        return SupplyAccount(total, params.supply.regulator_Pa)


# Sec. 7, conclusion (1): 0.15 MPa for each swing stroke (stages 1-3), 0.5 MPa for the push
# (stage 4). Inputs, not parameters: the optimiser's stage pressures replace them.
DEFAULT_STAGE_PRESSURES_PA = (0.15e6, 0.15e6, 0.15e6, 0.5e6)


# Sec. 6 conclusion (4) and Sec. 7 conclusion (3), as printed.
PAPER_STEP_LENGTH_M = 0.2


PAPER_GAS_PER_STEP_MPA_L = 0.04


def _pa_to_mpa_l(pv_J: float) -> float:
    """Pa m^3 (= J) in the paper's unit MPa L (1 MPa L = 1000 J)."""
    return pv_J / 1000.0


def _rt(*, params: Params) -> float:
    return params.supply.gas_constant_J_kg_K * params.supply.temperature_K


def swept_volume(side: str, *, params: Params = DEFAULT) -> float:
    """The volume one stroke sweeps (m^3): the piston area of ``side`` times the stroke."""
    return params.cylinder.area_m2(side) * params.cylinder.stroke_m


def _check_pressure(p_gauge: float, *, params: Params) -> float:
    p = float(p_gauge)
    v = params.valve
    if not (math.isfinite(p) and v.p_min_Pa <= p <= v.p_max_Pa):
        raise ParameterError(
            "stage pressure outside the valve's range",
            value=p,
            allowed=f"[{v.p_min_Pa:g}, {v.p_max_Pa:g}] Pa gauge",
            hint="use a valve with a higher rating: set [valve] p_max_MPa in a parameter file" if p > v.p_max_Pa else None,
        )
    return p


def stroke_pv(side: str, p_gauge: float, *, params: Params = DEFAULT, absolute: bool = True,
              dead_volume: bool = True) -> float:
    """``m R T`` of one stroke (J = Pa m^3): ``p_abs (Vs + Vd) - p_atm Vd`` (module docstring).

    ``absolute=False`` counts gauge pressure (the paper's way), ``dead_volume=False`` leaves the
    dead volume out.
    """
    p = _check_pressure(p_gauge, params=params)
    p_atm = params.supply.atmosphere_Pa if absolute else 0.0
    vd = params.chamber.dead_volume_m3 if dead_volume else 0.0
    return (p + p_atm) * (swept_volume(side, params=params) + vd) - p_atm * vd


def stroke_mass(side: str, p_gauge: float, *, params: Params = DEFAULT, absolute: bool = True,
                dead_volume: bool = True) -> float:
    """Gas mass (kg) one stroke of the ``side`` chamber draws at gauge pressure ``p_gauge``."""
    return stroke_pv(side, p_gauge, params=params, absolute=absolute, dead_volume=dead_volume) / _rt(params=params)


def charge_mass(side: str, p_from_gauge: float, p_to_gauge: float, *, params: Params = DEFAULT) -> float:
    """Gas mass (kg) that raises a chamber at the end of its stroke (swept plus dead volume) from
    one gauge pressure to a higher one; 0 if ``p_to_gauge`` is not higher (a relieving regulator
    vents the excess, which the bottle does not get back)."""
    lo, hi = (float(p) for p in (p_from_gauge, p_to_gauge))
    if not all(math.isfinite(p) and p >= 0.0 for p in (lo, hi)):
        raise ParameterError("chamber pressures must be finite gauge pressures >= 0", value=(lo, hi), allowed="[0, inf) Pa")
    return max(0.0, hi - lo) * (swept_volume(side, params=params) + params.chamber.dead_volume_m3) / _rt(params=params)


@dataclass(frozen=True)
class GaitStroke:
    """One action of a gait step: ``legs`` cylinders of ``joint`` fill their ``side`` chamber at
    ``p_gauge_Pa``."""

    action: str
    joint: str
    side: str
    legs: int
    p_gauge_Pa: float


def tripod_step(stage_pressures=DEFAULT_STAGE_PRESSURES_PA, *, params: Params = DEFAULT) -> tuple[GaitStroke, ...]:
    """The strokes of one tripod step (:data:`phr_sim.robot.actions.ACTIONS`: each fires one
    cylinder per leg of its tripod) at the four stage pressures (shank lift, thigh swing, shank
    lower, thigh push; gauge Pa)."""
    pressures = tuple(stage_pressures)
    if len(pressures) != 4:
        raise ParameterError("four stage pressures are needed (stages 1-4)", value=pressures)
    return tuple(GaitStroke(a.name, a.joint, a.drive, len(TRIPOD_A), _check_pressure(pressures[a.stage - 1], params=params))
                 for a in ACTIONS)


def step_pv(strokes, *, params: Params = DEFAULT, absolute: bool = True, dead_volume: bool = True) -> float:
    """``m R T`` of one step (J): the sum over its strokes, each times the legs that fire it."""
    return sum(s.legs * stroke_pv(s.side, s.p_gauge_Pa, params=params, absolute=absolute, dead_volume=dead_volume)
               for s in strokes)


def step_mass(strokes, *, params: Params = DEFAULT, absolute: bool = True, dead_volume: bool = True) -> float:
    """Gas mass (kg) of one step."""
    return step_pv(strokes, params=params, absolute=absolute, dead_volume=dead_volume) / _rt(params=params)


def push_step_length(*, params: Params = DEFAULT) -> float:
    """The body's advance in one step: the hip's horizontal travel over the stance foot during the
    push, from kinematics.body_state: thigh cylinder 248 -> 198 mm with the knee on its stance stop
    (``[gait] push = "thigh"``, 195.6 mm on the paper's robot) or with the knee cylinder retracting
    from its stance stop to its other stop as well (``"thigh+knee"``, 110.2 mm)."""
    push = kinematics.sec6_motions(samples=2, params=params)["thigh_push"]
    theta = push.pendulum.theta1
    zero = np.zeros_like(theta)
    knee = kinematics.stance_knee_angle(params=params)
    if params.gait.push == "thigh+knee":
        knee = np.array([knee, kinematics.angle_range("shank", params=params)[0]])
    hip = kinematics.body_state(theta, zero, zero, knee, params=params).p
    return float(abs(hip[0, -1] - hip[0, 0]))


def _step_length(step_length_m: float | None, *, params: Params) -> float:
    """The given step length (m), checked, or the kinematic one when None."""
    if step_length_m is None:
        return push_step_length(params=params)
    L = float(step_length_m)
    if not (math.isfinite(L) and L > 0.0):
        raise ParameterError("step length must be positive", value=step_length_m, allowed="> 0 m")
    return L


#: The random stream of the regulators' errors (``numpy`` seed ``[valve.error_seed, this]``), apart
#: from the valves' (:data:`phr_sim.pneumatics.valve.JITTER_STREAM`).
REGULATOR_STREAM = 0


def regulator_outlets(settings, *, params: Params = DEFAULT) -> dict[float, float]:
    """What each regulator delivers (gauge Pa), by its setting: the setting plus a normal error of
    standard deviation ``valve.level_error_std_Pa``, one draw per regulator in the order of the
    sorted settings, from ``valve.error_seed``. A regulator delivers no more than its inlet (the
    main regulator, ``supply.regulator_Pa``) and no less than atmosphere. With no error every
    outlet is its setting exactly."""
    levels = sorted({float(x) for x in settings})
    std = params.valve.level_error_std_Pa
    if std == 0.0:
        return {lv: lv for lv in levels}
    error = np.random.default_rng([params.valve.error_seed, REGULATOR_STREAM]).normal(0.0, std, len(levels))
    return {lv: float(np.clip(lv + e, 0.0, params.supply.regulator_Pa)) for lv, e in zip(levels, error)}


@dataclass(frozen=True)
class BottleBudget:
    """The bottle's gas: what it holds and what the robot can use before the regulator drops out.

    The floor is absolute: ``p_atm + regulator + dropout``. Isothermal discharge (slow, the bottle
    stays at ambient temperature) leaves ``p_floor V / (R T)``; adiabatic discharge (fast: the gas
    left in the bottle expands and cools, ``p V^gamma`` per unit mass constant) leaves
    ``m0 (p_floor / p0)^(1 / gamma)``, more mass at the same floor pressure. The two are the
    bounds of a real discharge.
    """

    volume_m3: float
    p0_abs_Pa: float
    floor_abs_Pa: float
    m0_kg: float
    left_isothermal_kg: float
    left_adiabatic_kg: float

    @property
    def usable_isothermal_kg(self) -> float:
        return self.m0_kg - self.left_isothermal_kg

    @property
    def usable_adiabatic_kg(self) -> float:
        return self.m0_kg - self.left_adiabatic_kg


def bottle_budget(*, params: Params = DEFAULT, dropout_Pa: float | None = None,
                  floor: bool = True) -> BottleBudget:
    """The bottle of ``params.supply``; ``floor=False`` lets it empty to atmosphere."""
    s = params.supply
    p0 = s.bottle_pressure_Pa + s.atmosphere_Pa
    dropout_Pa = s.regulator_dropout_Pa if dropout_Pa is None else dropout_Pa
    p_floor = s.atmosphere_Pa + ((s.regulator_Pa + dropout_Pa) if floor else 0.0)
    if not (math.isfinite(dropout_Pa) and dropout_Pa >= 0.0):
        raise ParameterError("regulator dropout must be >= 0", value=dropout_Pa, allowed=">= 0 Pa")
    if p_floor >= p0:
        raise ParameterError(
            "the bottle's pressure is below what the regulator needs",
            value=s.bottle_pressure_Pa,
            allowed=f"> {p_floor - s.atmosphere_Pa:g} Pa gauge",
        )
    rt = _rt(params=params)
    m0 = p0 * s.bottle_volume_m3 / rt
    return BottleBudget(
        volume_m3=s.bottle_volume_m3,
        p0_abs_Pa=p0,
        floor_abs_Pa=p_floor,
        m0_kg=m0,
        left_isothermal_kg=p_floor * s.bottle_volume_m3 / rt,
        left_adiabatic_kg=m0 * (p_floor / p0) ** (1.0 / s.heat_capacity_ratio),
    )


def bottle_pressure(drawn_kg, *, params: Params = DEFAULT, discharge: str = "isothermal"):
    """The bottle's gauge pressure after ``drawn_kg`` has left it (vectorised): isothermal
    ``p = m R T / V`` or adiabatic ``p = p0 (m / m0)^gamma`` (the bounds of a real discharge)."""
    s = params.supply
    drawn = np.asarray(drawn_kg, dtype=float)
    b = bottle_budget(params=params, floor=False)
    if np.any(~np.isfinite(drawn)) or np.any(drawn < 0.0) or np.any(drawn >= b.m0_kg):
        raise ParameterError("gas drawn must lie in [0, the bottle's mass)", value=drawn_kg,
                             allowed=f"[0, {b.m0_kg:.6g}) kg")
    m = b.m0_kg - drawn
    if discharge == "isothermal":
        p_abs = m * _rt(params=params) / s.bottle_volume_m3
    elif discharge == "adiabatic":
        p_abs = b.p0_abs_Pa * (m / b.m0_kg) ** s.heat_capacity_ratio
    else:
        raise ParameterError("unknown discharge", value=discharge, allowed="'isothermal' or 'adiabatic'")
    return p_abs - s.atmosphere_Pa


@dataclass(frozen=True)
class PaperRange:
    """Sec. 7 conclusion (3), as printed."""

    pressure_sum_MPa: float     # 0.15 x 3 x 3 + 0.5
    force_N: float              # what "1.85 MPa x (pi/4) d^2" is: a force, not a volume
    gas_per_step_MPa_L: float   # the printed 0.04 MPa L
    bottle_MPa_L: float         # 8 L x 15 MPa
    steps: float
    step_length_m: float
    range_m: float
    text: str


def paper_range(*, params: Params = DEFAULT) -> PaperRange:
    """The paper's own arithmetic, reproduced exactly as printed (3000 steps, 600 m)."""
    p_sum = 0.15 * 3 * 3 + 0.5
    force = p_sum * 1e6 * params.cylinder.cap_area_m2
    bottle = (params.supply.bottle_volume_m3 * 1e3) * (params.supply.bottle_pressure_Pa / 1e6)
    steps = bottle / PAPER_GAS_PER_STEP_MPA_L
    return PaperRange(
        pressure_sum_MPa=p_sum,
        force_N=force,
        gas_per_step_MPa_L=PAPER_GAS_PER_STEP_MPA_L,
        bottle_MPa_L=bottle,
        steps=steps,
        step_length_m=PAPER_STEP_LENGTH_M,
        range_m=steps * PAPER_STEP_LENGTH_M,
        text=(
            "The paper's arithmetic (Sec. 7, conclusion 3), as printed: 0.15 MPa x 3 x 3 + 0.5 MPa = "
            "1.85 MPa x (pi/4) d^2 = '0.04 MPa L' per step; 8 L x 15 MPa = 120 MPa L -> 3000 steps; "
            "x 0.2 m = 600 m. 1.85 MPa x (pi/4) d^2 is a force (%.0f N), not a gas quantity; "
            "see corrected_range()." % force
        ),
    )


@dataclass(frozen=True)
class Correction:
    """One line of the corrected count: the range after this correction and the ones before it.

    ``gas_per_step_MPa_L`` and ``bottle_MPa_L`` are pV at the supply temperature (so 1 MPa L of
    nitrogen at 293.15 K is 11.49 g); ``gas_per_step_kg`` is the same as mass.
    """

    key: str
    what: str
    range_m: float
    gas_per_step_kg: float
    gas_per_step_MPa_L: float
    bottle_MPa_L: float
    steps: float
    step_length_m: float


@dataclass(frozen=True)
class CorrectedRange:
    lines: tuple[Correction, ...]
    strokes: tuple[GaitStroke, ...]
    budget: BottleBudget

    @property
    def range_m(self) -> float:
        """The last line's (the full correction's) range."""
        return self.lines[-1].range_m

    def line(self, key: str) -> Correction:
        for c in self.lines:
            if c.key == key:
                return c
        raise ParameterError("no such correction", value=key, allowed=", ".join(c.key for c in self.lines))


def stance_hold_kg(p_landed_Pa: float, *, params: Params = DEFAULT) -> float:
    """Gas per step (kg) that raises the landed tripod's three knee cap chambers from ``p_landed_Pa``
    (stage 3's pressure) to the static need of a stance knee (:func:`statics.stance_knee_need_Pa`).
    :class:`ParameterError` (which joint, which pressure, the limit) when the valve cannot hold the
    stance (:func:`statics.tripod_holds`)."""
    statics.tripod_holds(params=params)
    return STANCE_LEGS * charge_mass("cap", p_landed_Pa, statics.stance_knee_need_Pa(params=params), params=params)


def corrected_range(stage_pressures=DEFAULT_STAGE_PRESSURES_PA, step_length_m: float | None = None,
                    *, params: Params = DEFAULT, dropout_Pa: float | None = None) -> CorrectedRange:
    """The paper's count, corrected one step at a time (``docs/cruising.md``).

    ``stage_pressures``: gauge Pa of stages 1-4 (default Sec. 7's 0.15, 0.15, 0.15, 0.5 MPa).
    ``step_length_m``: the body's advance per step (default :func:`push_step_length`, the
    kinematic hip travel of one push).

    1. ``paper``: as printed (0.04 MPa L, 120 MPa L, 0.2 m).
    2. ``units``: a swept volume, ``(pi/4) d^2 x stroke``, instead of an area, in the paper's own
       count ``3 (p1 + p2 + p3) + p4``.
    3. ``step_length``: the kinematic step length instead of 0.2 m.
    4. ``all_cylinders``: each action fires one cylinder on each of 3 legs (the push too), and a
       retracting stroke fills the rod-side annulus.
    5. ``absolute``: absolute instead of gauge pressure. The bottle stays at ``V p0_gauge``: at best
       it empties to atmosphere.
    6. ``regulator_floor``: the bottle empties only to the regulator's inlet need.
    7. ``dead_volume``: each stroke also charges the chamber's dead volume from atmosphere.
    7b. ``stance_hold``: the tripod that lands with its knees at stage 3's pressure must hold the
       trunk: its three knee cap chambers are charged to the static need of a stance knee
       (:func:`statics.stance_knee_need_Pa`, no margin: the ideal holding charge). A parameter set
       whose stance the valve cannot hold is refused (:func:`statics.tripod_holds`).
    8. ``mass_isothermal``: the same count as mass of nitrogen, the bottle discharging
       isothermally (equal to 7 by construction: pV at one temperature is mass).
    9. ``mass_adiabatic``: the bottle discharging adiabatically (its gas cools, more is left).
    """
    rt = _rt(params=params)
    strokes = tripod_step(stage_pressures, params=params)
    L = _step_length(step_length_m, params=params)
    budget = bottle_budget(params=params, dropout_Pa=dropout_Pa)
    s = params.supply
    bottle_gauge_pv = s.bottle_volume_m3 * s.bottle_pressure_Pa
    bottle_floor_pv = s.bottle_volume_m3 * (budget.p0_abs_Pa - budget.floor_abs_Pa)

    lines: list[Correction] = []

    def add(key, what, gas_pv, bottle_pv, step):
        steps = bottle_pv / gas_pv
        lines.append(Correction(key, what, steps * step, gas_pv / rt, _pa_to_mpa_l(gas_pv), _pa_to_mpa_l(bottle_pv),
                                steps, step))

    pr = paper_range(params=params)
    add("paper", "the paper's arithmetic, as printed", pr.gas_per_step_MPa_L * 1e3, pr.bottle_MPa_L * 1e3,
        pr.step_length_m)

    p = [g.p_gauge_Pa for g in strokes]
    paper_sum = 3.0 * (p[0] + p[1] + p[2]) + p[3]
    v_cap = swept_volume("cap", params=params)
    add("units", "a swept volume (pi/4) d^2 x stroke instead of an area", paper_sum * v_cap, bottle_gauge_pv,
        PAPER_STEP_LENGTH_M)
    add("step_length", "the kinematic step length (hip travel of one push)", paper_sum * v_cap, bottle_gauge_pv, L)
    add("all_cylinders", "every cylinder that fires (3 legs per action), rod-side annulus on retracting strokes",
        step_pv(strokes, params=params, absolute=False, dead_volume=False), bottle_gauge_pv, L)
    add("absolute", "absolute instead of gauge pressure",
        step_pv(strokes, params=params, absolute=True, dead_volume=False), bottle_gauge_pv, L)
    add("regulator_floor", "the bottle empties only to the regulator's need (outlet + dropout)",
        step_pv(strokes, params=params, absolute=True, dead_volume=False), bottle_floor_pv, L)
    full_pv = step_pv(strokes, params=params, absolute=True, dead_volume=True)
    add("dead_volume", "each stroke also charges the chamber's dead volume", full_pv, bottle_floor_pv, L)
    full_pv += stance_hold_kg(strokes[2].p_gauge_Pa, params=params) * rt
    add("stance_hold", "the landed tripod's knees charged from stage 3's pressure to the static need of the stance",
        full_pv, bottle_floor_pv, L)
    add("mass_isothermal", "as nitrogen mass, bottle discharging isothermally", full_pv,
        budget.usable_isothermal_kg * rt, L)
    add("mass_adiabatic", "as nitrogen mass, bottle discharging adiabatically", full_pv,
        budget.usable_adiabatic_kg * rt, L)
    return CorrectedRange(tuple(lines), strokes, budget)


def cruising_range(stage_pressures=DEFAULT_STAGE_PRESSURES_PA, step_length_m: float | None = None,
                   *, params: Params = DEFAULT, discharge: str = "isothermal",
                   dropout_Pa: float | None = None) -> float:
    """The fully corrected range (m) for one bottle, under ``isothermal`` or ``adiabatic`` discharge:
    the strokes and the stance's holding charge (:func:`stance_hold_kg`)."""
    if discharge not in ("isothermal", "adiabatic"):
        raise ParameterError("unknown discharge", value=discharge, allowed="'isothermal' or 'adiabatic'")
    L = _step_length(step_length_m, params=params)
    budget = bottle_budget(params=params, dropout_Pa=dropout_Pa)
    usable = budget.usable_isothermal_kg if discharge == "isothermal" else budget.usable_adiabatic_kg
    strokes = tripod_step(stage_pressures, params=params)
    return usable / (step_mass(strokes, params=params) + stance_hold_kg(strokes[2].p_gauge_Pa, params=params)) * L


def range_vs_bore(bores_m, stage_pressures=DEFAULT_STAGE_PRESSURES_PA, step_length_m: float | None = None,
                  *, params: Params = DEFAULT, discharge: str = "isothermal",
                  dropout_Pa: float | None = None) -> np.ndarray:
    """Range (m) for each bore, the rod diameter scaled with it (the params' rod/bore ratio, as
    ISO 15552 roughly does) and the dead volume kept; the step length stays that of ``params``."""
    L = _step_length(step_length_m, params=params)
    ratio = params.cylinder.rod_diameter_m / params.cylinder.bore_m
    out = []
    for d in np.atleast_1d(np.asarray(bores_m, dtype=float)):
        cyl = replace(params.cylinder, bore_m=float(d), rod_diameter_m=float(d) * ratio)
        out.append(cruising_range(stage_pressures, L, params=replace(params, cylinder=cyl), discharge=discharge,
                                  dropout_Pa=dropout_Pa))
    return np.array(out)


def range_vs_bottle_pressure(pressures_Pa, stage_pressures=DEFAULT_STAGE_PRESSURES_PA,
                             step_length_m: float | None = None, *, params: Params = DEFAULT,
                             discharge: str = "isothermal", dropout_Pa: float | None = None) -> np.ndarray:
    """Range (m) for each bottle fill pressure (gauge Pa); ideal gas (Z = 1) throughout."""
    L = _step_length(step_length_m, params=params)
    return np.array([
        cruising_range(stage_pressures, L, params=replace(params, supply=replace(params.supply, bottle_pressure_Pa=float(p))),
                       discharge=discharge, dropout_Pa=dropout_Pa)
        for p in np.atleast_1d(np.asarray(pressures_Pa, dtype=float))
    ])


def range_vs_regulator(pressures_Pa, stage_pressures=DEFAULT_STAGE_PRESSURES_PA, step_length_m: float | None = None,
                       *, params: Params = DEFAULT, discharge: str = "isothermal",
                       dropout_Pa: float | None = None) -> np.ndarray:
    """Range (m) for each regulator outlet pressure (gauge Pa), which sets the bottle's floor.
    Each must be at least the highest stage pressure (the stages are fed from it)."""
    L = _step_length(step_length_m, params=params)
    top = max(stage_pressures)
    out = []
    for p in np.atleast_1d(np.asarray(pressures_Pa, dtype=float)):
        if p < top:
            raise ParameterError("regulator outlet below the highest stage pressure", value=float(p),
                                 allowed=f">= {top:g} Pa gauge")
        out.append(cruising_range(stage_pressures, L,
                                  params=replace(params, supply=replace(params.supply, regulator_Pa=float(p))),
                                  discharge=discharge, dropout_Pa=dropout_Pa))
    return np.array(out)
