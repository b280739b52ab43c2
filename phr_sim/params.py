"""The robot's parameters: one source of truth, SI units, each number with its place in the paper.

The paper (``shared/reference/paper.txt``) gives its geometry in mm (Sec. 6) and its masses and
inertias in kg, kg m^2 and m (Sec. 7). Everything here is SI. Where the paper is ambiguous or
inconsistent, the comment says which reading we took; ``docs/paper-errata.md`` gives the reasons.

Parameter files are TOML. Sections are the fields of :class:`Params`, keys are the fields of each
section and carry their unit (``[trunk] mass_kg = 30.0``). A key may also be written in the unit
people use at the edges (``bore_mm``, ``p_max_MPa``, ``theta_deg``, ``volume_L``); it is converted
to SI on load. Unknown keys, wrong types and non-physical values raise :class:`ParameterError`.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from phr_sim.errors import ParameterError
from phr_sim.inputs import as_float, read_text

INF = math.inf

#: The most regulators a valve-true gait's program may use (``[valve] regulators``, ``--regulators``,
#: ``--levels-MPa``).
MAX_REGULATORS = 8

#: Two supply levels (regulator settings, valve commands) within this of each other are one (Pa):
#: CSV logs print MPa to a few digits, and an optimised setting is a float.
LEVEL_TOL_PA = 1.0


def _p(default, lo=-INF, hi=INF, *, open_lo=False):
    """A parameter field with its physically allowed range ``[lo, hi]`` (``(lo, hi]`` if open_lo)."""
    return field(default=default, metadata={"range": (lo, hi), "open_lo": open_lo})


class _Checked:
    """Mixin: checks every field against its declared range on construction."""

    def __post_init__(self) -> None:
        for f in fields(self):
            error = _range_error(f, getattr(self, f.name), f"{type(self).__name__.lower()}.{f.name}")
            if error is not None:
                raise error


def _range_error(f, value, name: str, factor: float = 1.0) -> ParameterError | None:
    """Why ``value`` (SI; a number or a tuple of them) breaks the declared range of field ``f``
    (None if it does not or ``f`` declares none), the value and the range shown in the units of
    ``name`` (SI divided by ``factor``: a file's ``p_min_MPa``)."""
    rng = f.metadata.get("range")
    if rng is None:
        return None
    lo, hi = rng
    values = value if isinstance(value, tuple) else (value,)
    allowed = _fmt_range((lo / factor, hi / factor), f.metadata["open_lo"])
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in values):
        return ParameterError(f"{name} must be a finite number", value=value, allowed=allowed)
    if any((v <= lo if f.metadata["open_lo"] else v < lo) or v > hi for v in values):
        shown = value if factor == 1.0 else tuple(v / factor for v in value) if isinstance(value, tuple) else value / factor
        return ParameterError(f"{name} is not physical", value=shown, allowed=allowed)
    return None


def _fmt_range(rng, open_lo: bool) -> str:
    """``[lo, hi]`` (``(lo, hi]``), whole numbers written out (a seed's 4294967295), others short."""
    def number(x: float) -> str:
        return f"{x:.0f}" if math.isfinite(x) and float(x).is_integer() and abs(x) < 1e16 else f"{x:g}"

    lo, hi = rng
    return f"{'(' if open_lo else '['}{number(lo)}, {number(hi)}]"


@dataclass(frozen=True)
class Cylinder(_Checked):
    """A double-acting pneumatic cylinder, pinned at O2 (tube) and O3 (rod end)."""

    bore_m: float = _p(0.032, 0.0, 0.5, open_lo=True)  # Sec. 7, conclusion (3): "inner diameter 32 mm"
    # Not in the paper: ISO 15552 pairs a 12 mm piston rod with the 32 mm bore (rod-side area).
    rod_diameter_m: float = _p(0.012, 0.0, 0.5, open_lo=True)
    stroke_m: float = _p(0.050, 0.0, 1.0, open_lo=True)  # Sec. 6: "The cylinder's stroke is 50 mm"
    # Sec. 6: thigh cylinder starts at 198 mm and the shank's at 248 mm = 198 + 50, so both cylinders
    # run between the same pin-to-pin lengths 198 mm (retracted) and 248 mm (extended).
    length_min_m: float = _p(0.198, 0.0, 2.0, open_lo=True)
    # Not in the paper: the tube's wall, so its outer radius is bore / 2 + this.
    tube_wall_m: float = _p(0.004, 0.0, 0.1)
    # Sec. 7, "m1, J1, l_m1": the tube (the heavier part). J is about the part's own centre of mass
    # (J < m l_m^2; docs/paper-errata.md); l_m is the distance of that centre from the tube's pin O2.
    tube_mass_kg: float = _p(0.257, 0.0, 100.0)
    tube_inertia_kg_m2: float = _p(5.3e-4, 0.0, 10.0)
    tube_com_m: float = _p(0.069, 0.0, 2.0)
    # Sec. 7, "m2, J2, l_m2": the rod with its piston; l_m is measured from the rod's pin O3.
    # Eq. (29) writes m2, J2 where the rod's m3, J3 are meant (errata).
    rod_mass_kg: float = _p(0.043, 0.0, 100.0)
    rod_inertia_kg_m2: float = _p(2.15e-4, 0.0, 10.0)
    rod_com_m: float = _p(0.058, 0.0, 2.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.rod_diameter_m >= self.bore_m:
            raise ParameterError(
                "cylinder.rod_diameter_m must be smaller than the bore",
                value=self.rod_diameter_m,
                allowed=f"(0, {self.bore_m:g})",
            )

    @property
    def length_max_m(self) -> float:
        return self.length_min_m + self.stroke_m

    @property
    def cap_area_m2(self) -> float:
        """Piston area on the cap side, ``pi d^2 / 4`` (Sec. 4.3, after eq. 40)."""
        return math.pi * self.bore_m**2 / 4.0

    @property
    def rod_area_m2(self) -> float:
        """Annular piston area on the rod side."""
        return math.pi * (self.bore_m**2 - self.rod_diameter_m**2) / 4.0

    def area_m2(self, side: str) -> float:
        """Piston area of the ``cap`` (full bore) or ``rod`` (annulus) side."""
        if side == "cap":
            return self.cap_area_m2
        if side == "rod":
            return self.rod_area_m2
        raise ParameterError("unknown chamber side", value=side, allowed="'cap' or 'rod'")


@dataclass(frozen=True)
class Pendulum(_Checked):
    """The parallel pendulum of one joint (Fig. 5): rocker O1-O3, cylinder O2-O3 (eq. 2).

    ``r1`` is O3 in the rocker's (driven link's) frame, ``r2`` is O2 in the parent's frame; both
    relative to the joint O1. ``branch`` picks the root of eq. (4) the paper uses.
    """

    r1_m: tuple[float, float] = _p((0.0, 0.0))
    r2_m: tuple[float, float] = _p((0.0, 0.0))
    branch: int = _p(-1, -1, 1)

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("r1_m", "r2_m"):
            v = getattr(self, name)
            if len(v) != 2:
                raise ParameterError(f"pendulum.{name} must have 2 components", value=v, allowed="[x, y]")
        if self.branch not in (-1, 1):
            raise ParameterError("pendulum.branch must be -1 or +1", value=self.branch, allowed="{-1, 1}")


# Sec. 6: thigh r1 = [111.5; 58.25], r2 = [272.5; 31.75] mm; shank r1 = [155.5; -58.25],
# r2 = [-197.5; -58.25] mm. The branches are the ones giving the paper's -62.2 and -60 deg.
THIGH_PENDULUM = Pendulum(r1_m=(0.1115, 0.05825), r2_m=(0.2725, 0.03175), branch=-1)
SHANK_PENDULUM = Pendulum(r1_m=(0.1555, -0.05825), r2_m=(-0.1975, -0.05825), branch=1)


@dataclass(frozen=True)
class Link(_Checked):
    """A rigid link of the leg in its own frame: x from its joint to the next joint (or foot)."""

    length_m: float = _p(0.25, 0.0, 5.0, open_lo=True)
    mass_kg: float = _p(1.0, 0.0, 100.0, open_lo=True)
    com_m: tuple[float, float] = _p((0.0, 0.0), -5.0, 5.0)
    # Moment of inertia about the centre of mass, about the joint axis (the planar one).
    inertia_kg_m2: float = _p(1e-3, 0.0, 100.0, open_lo=True)
    # Not in the paper: the link's tube radius; sets the axial inertia m r^2 / 2 and the look.
    radius_m: float = _p(0.015, 0.0, 0.5, open_lo=True)


# Sec. 6: "the length of thigh is 250 mm"; the paper gives no mass for the thigh alone. The leg
# (thigh + shank + shank cylinder) is 1.576 kg (Sec. 7), so the thigh proper is
# 1.576 - 0.8154 - (0.257 + 0.043) = 0.4606 kg. Its distribution (centre, inertia) is not in the
# paper either: it is the least-squares fit of `scripts/fit_links.py`, which makes the links lumped
# as the paper's bodies reproduce J_ts, J1 and r_m1 (J1 +1.0 %, r_m1 +0.5 / +0.7 %; J_ts +5.1 %,
# which cannot come within 3 %: the shank and its cylinder alone already give 97.6 % of it; the
# inertia sits on its lower bound, 1 % above m r^2 / 4, the edge of the link body's triangle
# inequality). docs/twin.md gives the fit.
THIGH = Link(length_m=0.250, mass_kg=0.4606, com_m=(0.1423, -0.0233), inertia_kg_m2=2.62e-5)
# Sec. 6: shank 338 mm; Sec. 7: m_s = 0.8154 kg, J_s = 0.0492 kg m^2, r_ms = [0.223; 0] m. J_s
# enters eq. (20) as the rocker's J about its joint, so about the centre it is J_s - m r^2.
SHANK = Link(length_m=0.338, mass_kg=0.8154, com_m=(0.223, 0.0), inertia_kg_m2=0.0492 - 0.8154 * 0.223**2)


#: Sec. 7, conclusions 1 and 3: "with mass of whole machine being 30 kg" (twice); the trunk is what
#: the six legs leave of it (docs/paper-errata.md; `phr_sim/designs/trunk_30kg.toml`, the other
#: reading).
MACHINE_MASS_KG = 30.0


def leg_parts_mass(thigh: Link, shank: Link, cylinder: Cylinder) -> float:
    """One leg with both its cylinders (kg): the one sum, behind ``robot.mass.leg_mass`` and the
    default trunk."""
    return thigh.mass_kg + shank.mass_kg + 2.0 * (cylinder.tube_mass_kg + cylinder.rod_mass_kg)


@dataclass(frozen=True)
class PaperLumped(_Checked):
    """The lumped bodies the paper's Sec. 7 uses for its stages, kept as printed for comparison."""

    # Stage 1 and 3, Sec. 7: shank about the knee.
    shank_mass_kg: float = _p(0.8154, 0.0, 100.0, open_lo=True)
    shank_inertia_knee_kg_m2: float = _p(0.0492, 0.0, 100.0, open_lo=True)
    shank_com_m: tuple[float, float] = _p((0.223, 0.0), -5.0, 5.0)
    # Stage 2, Sec. 7: thigh + shank about the hip, in the thigh frame. The paper prints
    # [0.2; 0.133]; with the knee bent to -60 deg the shank hangs below the thigh axis, so the
    # centre has y < 0 (errata): we use -0.133.
    leg_mass_kg: float = _p(1.576, 0.0, 100.0, open_lo=True)
    leg_inertia_hip_kg_m2: float = _p(0.1276, 0.0, 100.0, open_lo=True)
    leg_com_hip_m: tuple[float, float] = _p((0.2, -0.133), -5.0, 5.0)
    # Stage 4, Sec. 7: the leg unit about the foot tip, in the leg-unit frame (x from the foot
    # towards the knee along the shank, eq. 25).
    leg_inertia_foot_kg_m2: float = _p(0.1247, 0.0, 100.0, open_lo=True)
    leg_com_foot_m: tuple[float, float] = _p((0.227, 0.059), -5.0, 5.0)


@dataclass(frozen=True)
class Trunk(_Checked):
    """The body carried by the legs."""

    # The conclusions, twice: "mass of whole machine being 30 kg"; the trunk is 30 kg less six legs
    # with their cylinders, 30 - 6 x 1.876 = 18.744 kg. Sec. 7's "mass of body m_b = 30 kg" is the
    # other reading (the trunk alone, 41.26 kg in all): `phr_sim/designs/trunk_30kg.toml`. The
    # paper's stage-4 time (0.5 MPa, 0.3 s) agrees with the whole machine (docs/paper-errata.md).
    mass_kg: float = _p(MACHINE_MASS_KG - 6 * leg_parts_mass(THIGH, SHANK, Cylinder()), 0.0, 1000.0, open_lo=True)
    # Not in the paper (Fig. 2 only): the hip pitch, half-width and box of the twin's trunk. At the
    # start of a push every stance foot stands 260 mm ahead of its hip, so a tripod (front, middle,
    # rear feet) holds the centre of mass above its support triangle only if the pitch exceeds
    # 2 x 260 mm; 650 mm leaves 65 mm of margin (docs/twin.md).
    # 2 x 300 mm across the hips: the trunk lands on each new tripod from 67 mm up (the gait does
    # not close), and at 2 x 200 mm those landings roll it over within four steps.
    hip_pitch_m: float = _p(0.65, 0.0, 5.0, open_lo=True)
    hip_half_width_m: float = _p(0.30, 0.0, 5.0, open_lo=True)
    # Not in the paper: the middle hips' half-width (the same as the others' on the paper's
    # rectangular trunk). A tripod (front, middle, rear) loads its three feet equally only if the
    # middle hip stands as far out as the front and rear hips together: 2 x hip_half_width_m.
    middle_hip_half_width_m: float = _p(0.30, 0.0, 5.0, open_lo=True)
    size_m: tuple[float, float, float] = _p((1.90, 0.56, 0.10), 0.0, 10.0, open_lo=True)
    # Height of the trunk's centre of mass above the hip axis (h_M of eq. 27).
    com_height_m: float = _p(0.0, -1.0, 1.0)
    # Not in the paper: how far ahead of the middle hips the trunk's centre of mass sits. The paper's
    # stance model (eq. 30) loads its three legs equally; that needs the centre of mass over the
    # stance feet, which stand 260 mm ahead of their hips at the start of a push and 64 mm at its
    # end: 160 mm is the middle. With 0 the front foot carries a fifth of the weight and slides.
    com_forward_m: float = _p(0.16, -1.0, 1.0)
    # Not in the paper: the height of the hips when the trunk is welded for the single-leg rig.
    rig_hip_height_m: float = _p(1.0, 0.0, 10.0, open_lo=True)


@dataclass(frozen=True)
class Foot(_Checked):
    """The foot tip's contact (not in the paper)."""

    radius_m: float = _p(0.015, 0.0, 0.2, open_lo=True)
    friction: float = _p(1.0, 0.0, 10.0, open_lo=True)


@dataclass(frozen=True)
class Valve(_Checked):
    """The solenoid valve and its pressure supply (Sec. 2, Sec. 7)."""

    # Sec. 7: "minimum and maximum valid pressures of magnetic valve are 0.15 MPa and 0.8 MPa"
    # (gauge, as a regulator reads).
    # Above 0: a level of 0 is the program's exhaust command, no regulator's setting.
    p_min_Pa: float = _p(0.15e6, 0.0, 10e6, open_lo=True)
    p_max_Pa: float = _p(0.8e6, 0.0, 10e6, open_lo=True)
    # Sec. 6: "magnetic valve's minimum action time is 0.1 s".
    min_action_time_s: float = _p(0.1, 0.0, 1.0)
    # Not in the paper: sonic conductance C and critical pressure ratio b (ISO 6358) of a
    # 1/8" 5/2 solenoid valve of the size that feeds a 32 mm cylinder (about 1 dm^3/(s bar)).
    sonic_conductance_m3_s_Pa: float = _p(1.0e-8, 0.0, 1e-5, open_lo=True)
    critical_ratio: float = _p(0.3, 0.0, 0.999)
    # Sec. 2's duplex regulators: the supply levels the valve can switch to. Sec. 7 names two stage
    # pressures (0.15 MPa swing, 0.5 MPa push; "at least two gas pressure stages"); the optimised
    # stages replace them in `phr run`.
    levels_Pa: tuple[float, ...] = _p((0.15e6, 0.5e6), 0.0, 10e6, open_lo=True)
    # Sec. 7's "at least two gas pressure stages": how many regulators the valve-true gait's
    # program may use (`phr optimise --gait --formulation valve`; the settings are optimised).
    # Three, not two: on two the push and the knees' hold share a setting (docs/gpm.md, "The
    # gait's valve program", measured): the paper's robot's knees are charged to its push's level
    # and its landings press chambers above the valve's rating; the closed-gait design's push runs
    # at the knees' level, too fast, and its stance feet slip.
    regulators: int = _p(3, 1, MAX_REGULATORS)
    # Not in the paper: time constant of the simple first-order chamber model.
    lag_time_constant_s: float = _p(0.010, 0.0, 10.0, open_lo=True)
    # Not in the paper: the regulators are set in steps of this (the optimised stages' levels are
    # rounded up to it).
    level_step_Pa: float = _p(0.05e6, 0.0, 10e6, open_lo=True)
    # Not in the paper: a stance cylinder's holding pressure is this factor times its static need,
    # rounded up to hold_step_Pa (a regulator's resolution).
    hold_margin: float = _p(1.5, 1.0, 10.0)
    hold_step_Pa: float = _p(0.01e6, 0.0, 10e6, open_lo=True)
    # Not in the paper: the hardware's errors, which the twin applies and the plan does not know of
    # (`pneumatics.program.delivered`; 0 = the hardware does what it is told, bit for bit). Each
    # regulator delivers its setting plus a normal error of this standard deviation, one draw per
    # regulator; each valve switch happens this much (standard deviation) late or early, one draw
    # per switch; both drawn from error_seed.
    level_error_std_Pa: float = _p(0.0, 0.0, 1e6)
    switch_jitter_std_s: float = _p(0.0, 0.0, 0.1)
    error_seed: int = _p(0, 0, 2**32 - 1)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.p_min_Pa >= self.p_max_Pa:
            raise ParameterError(
                "valve.p_min_Pa must be below valve.p_max_Pa", value=self.p_min_Pa, allowed=f"[0, {self.p_max_Pa:g})"
            )
        if not isinstance(self.regulators, int):
            raise ParameterError("valve.regulators must be an integer", value=self.regulators, allowed=f"1 to {MAX_REGULATORS}")
        if not self.levels_Pa or any(not self.p_min_Pa <= lv <= self.p_max_Pa for lv in self.levels_Pa):
            raise ParameterError(
                "valve.levels_Pa must lie within the valve's range", value=self.levels_Pa, allowed=f"[{self.p_min_Pa:g}, {self.p_max_Pa:g}] Pa"
            )


@dataclass(frozen=True)
class Chamber(_Checked):
    """A cylinder chamber as the gas sees it (not in the paper)."""

    # Dead volume per chamber: end cushion plus about 0.5 m of 4 mm tube to the valve.
    dead_volume_m3: float = _p(8.0e-6, 0.0, 1e-2, open_lo=True)
    # Polytropic exponent of the chamber's gas: 1 isothermal, 1.4 adiabatic (nitrogen).
    polytropic_index: float = _p(1.2, 1.0, 1.4)


@dataclass(frozen=True)
class Supply(_Checked):
    """The gas the robot carries (Sec. 2, Sec. 7 conclusion 3)."""

    bottle_volume_m3: float = _p(8e-3, 0.0, 1.0, open_lo=True)  # Sec. 7: "8 L x 15 MPa"
    bottle_pressure_Pa: float = _p(15e6, 0.0, 100e6, open_lo=True)  # Sec. 2: "maximum pressure can reach 15 MPa"
    regulator_Pa: float = _p(1e6, 0.0, 100e6, open_lo=True)  # Sec. 2: PRV "decompressed to 1 MPa"
    # Not in the paper: how far above its outlet a single-stage high-pressure regulator needs its
    # inlet to keep regulating (an assumption; moves the range about 1 % per 0.1 MPa).
    regulator_dropout_Pa: float = _p(0.2e6, 0.0, 100e6)
    atmosphere_Pa: float = _p(101325.0, 0.0, 1e6, open_lo=True)
    # Nitrogen (Sec. 2: "nitrogen gas bottle").
    gas_constant_J_kg_K: float = _p(296.8, 100.0, 5000.0)
    heat_capacity_ratio: float = _p(1.4, 1.0, 2.0, open_lo=True)
    temperature_K: float = _p(293.15, 100.0, 1000.0)


@dataclass(frozen=True)
class StrokeProfile(_Checked):
    """The kinematic analysis' cylinder motion (Sec. 6): constant acceleration from rest."""

    acceleration_m_s2: float = _p(10.0, 0.0, 1e4, open_lo=True)  # Sec. 6: "10000 mm/s^2"
    duration_s: float = _p(0.1, 0.0, 10.0, open_lo=True)  # Sec. 6: "action time of cylinder ... 0.1 s"


#: The two ways the stance tripod pushes the body (``[gait] push``).
PUSHES = ("thigh", "thigh+knee")


@dataclass(frozen=True)
class Gait(_Checked):
    """The tripod gait's timing."""

    # Sec. 7, Figs. 19-22: the control time of each stage (shank lift, thigh swing, shank lower, body
    # moving): 0.08, 0.1, 0.1 ("also 0.15 MPa" beside Fig. 20's 0.1 s) and 0.3 s. Each stage is
    # optimised at its time, or just inside its feasible window when the time lies outside it.
    stage_times_s: tuple[float, float, float, float] = _p((0.08, 0.1, 0.1, 0.3), 0.0, 10.0, open_lo=True)
    # How the stance tripod pushes the body (stage 4). "thigh": the thigh cylinders retract with the
    # knees on their stance stops, as the paper's Sec. 4.2 (the hips rise 67 mm on the paper's
    # mounting, docs/paper-errata.md). "thigh+knee": thigh and knee cylinders retract together, stop
    # to stop, the hips held within hip_band_m of their start height (docs/closed-gait.md; it walks
    # the paper's robot further but does not yet hold the hips level in the twin, issue 16).
    push: str = "thigh"
    # The coordinated push's path constraint: the hip height over the stance foot stays within this
    # of its start height (issue 16: both strokes 248 -> 198 mm end 10.3 mm low, so 10 mm leaves the
    # knee a little short of its stop).
    hip_band_m: float = _p(0.010, 0.0, 0.1, open_lo=True)
    # Not in the paper: the fastest rod speed a stroke may arrive at its stop with (the valve-true
    # stage's event constraint). 2 m/s lies above the swing strokes' measured arrivals at the lowest
    # valve pressure (1.8 m/s; a one-sided stroke cannot arrive slower), below a cushion's usual rating.
    max_impact_m_s: float = _p(2.0, 0.0, 100.0, open_lo=True)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.push not in PUSHES:
            raise ParameterError("unknown gait.push", value=self.push, allowed=", ".join(repr(p) for p in PUSHES))
        if len(self.stage_times_s) != 4:
            raise ParameterError("gait.stage_times_s must give the four stages' times", value=self.stage_times_s,
                                 allowed="[shank lift, thigh swing, shank lower, body moving] s")


@dataclass(frozen=True)
class Params:
    """The whole robot. ``Params()`` is the paper's robot; :func:`load` applies a TOML file."""

    cylinder: Cylinder = field(default_factory=Cylinder)
    thigh_pendulum: Pendulum = field(default_factory=lambda: THIGH_PENDULUM)
    shank_pendulum: Pendulum = field(default_factory=lambda: SHANK_PENDULUM)
    thigh: Link = field(default_factory=lambda: THIGH)
    shank: Link = field(default_factory=lambda: SHANK)
    paper: PaperLumped = field(default_factory=PaperLumped)
    trunk: Trunk = field(default_factory=Trunk)
    foot: Foot = field(default_factory=Foot)
    valve: Valve = field(default_factory=Valve)
    chamber: Chamber = field(default_factory=Chamber)
    supply: Supply = field(default_factory=Supply)
    stroke_profile: StrokeProfile = field(default_factory=StrokeProfile)
    gait: Gait = field(default_factory=Gait)
    gravity_m_s2: float = 9.81

    def __post_init__(self) -> None:
        if not (math.isfinite(self.gravity_m_s2) and 1.0 <= self.gravity_m_s2 <= 100.0):
            raise ParameterError("gravity_m_s2 is not physical", value=self.gravity_m_s2, allowed="[1, 100] m/s^2")
        for joint in ("thigh", "shank"):
            lo, hi = reach(self.pendulum(joint))
            cyl = self.cylinder
            if not (lo < cyl.length_min_m and cyl.length_max_m < hi):
                raise ParameterError(
                    f"the {joint} cylinder's stroke leaves the pendulum's reach",
                    value=(round(cyl.length_min_m, 6), round(cyl.length_max_m, 6)),
                    allowed=f"lengths inside ({lo:.6g}, {hi:.6g}) m",
                    hint="shorten cylinder.stroke_m or move the pivots",
                )

    @classmethod
    def load(cls, path: str | Path | None = None) -> "Params":
        """:func:`load`: the paper's robot with a TOML file (or a packaged design's name) applied."""
        return load(path)

    def pendulum(self, joint: str) -> Pendulum:
        """The parallel pendulum of ``joint`` ('thigh' or 'shank')."""
        if joint == "thigh":
            return self.thigh_pendulum
        if joint == "shank":
            return self.shank_pendulum
        raise ParameterError("unknown joint", value=joint, allowed="'thigh' or 'shank'")



def reach(pendulum: Pendulum) -> tuple[float, float]:
    """The cylinder lengths the pendulum can take, ``| |r1| - |r2| |`` to ``|r1| + |r2|`` (eq. 2)."""
    a = math.hypot(*pendulum.r1_m)
    b = math.hypot(*pendulum.r2_m)
    return abs(a - b), a + b


#: The paper's robot: the default of every ``params`` argument.
DEFAULT = Params()
#: Pa per MPa, for the edges where pressures are printed or read in MPa.
MPA = 1e6


# Units a key may carry at the edge, converted to the SI unit of the field's own suffix.
_EDGE_UNITS = {
    "_m": {"_mm": 1e-3, "_cm": 1e-2},
    "_Pa": {"_MPa": 1e6, "_kPa": 1e3, "_bar": 1e5},
    "_m3": {"_L": 1e-3, "_cm3": 1e-6},
    "_s": {"_ms": 1e-3},
    "_rad": {"_deg": math.pi / 180.0},
}


def _resolve_key(section: str, key: str, names: list[str]) -> tuple[str, float]:
    """The field a TOML key names and the factor that brings its value to SI."""
    if key in names:
        return key, 1.0
    for si, alternatives in _EDGE_UNITS.items():
        for alt, factor in alternatives.items():
            if key.endswith(alt) and key[: -len(alt)] + si in names:
                return key[: -len(alt)] + si, factor
    near = difflib.get_close_matches(key, names, n=1)
    raise ParameterError(
        f"unknown key [{section}] {key}",
        allowed=", ".join(names),
        hint=f"did you mean {near[0]!r}?" if near else None,
    )


def _convert(section: str, key: str, value: Any, template: Any, factor: float, *, any_length: bool = False) -> Any:
    """A file's ``value`` of ``[section] key`` as the field whose default is ``template`` holds it
    (SI: times ``factor``); an array has the default's length, or any (``any_length``) but none."""
    where = f"[{section}] {key}"
    if isinstance(template, tuple):
        if not isinstance(value, list) or (not value if any_length else len(value) != len(template)):
            raise ParameterError(f"{where} must be an array of {'one or more' if any_length else len(template)} numbers", value=value)
        return tuple(_convert(section, key, v, template[0], factor) for v in value)
    if isinstance(template, str):
        if not isinstance(value, str):
            raise ParameterError(f"{where} must be a string", value=value)
        return value
    if isinstance(template, bool) or not isinstance(value, (int, float)) or isinstance(value, bool):
        raise ParameterError(f"{where} must be a number", value=value)
    number = as_float(value, where)
    if isinstance(template, int) and not isinstance(template, bool) and factor == 1.0:
        if not number.is_integer():
            raise ParameterError(f"{where} must be a whole number", value=value)
        return int(value)
    return number * factor


def with_overrides(base: Params, overrides: dict[str, Any]) -> Params:
    """``base`` with a nested mapping of overrides applied (the parsed TOML), checked."""
    if not isinstance(overrides, dict):
        raise ParameterError("parameter overrides must be a table", value=type(overrides).__name__)
    changes: dict[str, Any] = {}
    sections = [f.name for f in fields(Params)]
    for section, table in overrides.items():
        name, _ = _resolve_key("top level", section, sections)
        current = getattr(base, name)
        if not dataclasses.is_dataclass(current):
            changes[name] = _convert("top level", section, table, current, 1.0)
            continue
        if not isinstance(table, dict):
            raise ParameterError(f"[{section}] must be a table of keys", value=table)
        by_name = {f.name: f for f in fields(current)}
        names = list(by_name)
        sub: dict[str, Any] = {}
        given: dict[str, str] = {}  # field -> the key that set it
        for key, value in table.items():
            field_name, factor = _resolve_key(section, key, names)
            if field_name in given:
                raise ParameterError(f"[{section}] sets {field_name} twice", value=f"{given[field_name]} and {key}",
                                     hint="keep one of the two keys (they name one parameter in other units)")
            given[field_name] = key
            sub[field_name] = _convert(section, key, value, getattr(current, field_name), factor,
                                       any_length="..." in str(by_name[field_name].type))  # tuple[float, ...]
            error = _range_error(by_name[field_name], sub[field_name], f"[{section}] {key}", factor)
            if error is not None:  # in the file's units, before the section's own check in SI
                raise error
        changes[name] = replace(current, **sub)
    return replace(base, **changes)


#: The design files that come with the package (``phr_sim/designs/NAME.toml``), loadable by name.
DESIGNS_DIR = Path(__file__).parent / "designs"


def designs() -> tuple[str, ...]:
    """The names of the design files that come with the package (e.g. ``closed_gait``)."""
    return tuple(sorted(p.stem for p in DESIGNS_DIR.glob("*.toml")))


def design_path(name: str | Path) -> Path:
    """The file ``name`` names: a path as given, or a bare name (no folder, no suffix) of a design
    that comes with the package (:func:`designs`)."""
    path = Path(name)
    if path.exists() or path.suffix or len(path.parts) > 1:
        return path
    if str(name) in designs():
        return DESIGNS_DIR / f"{name}.toml"
    raise ParameterError("no such parameter file or design", value=str(name),
                         allowed="a TOML file's path or one of: " + ", ".join(designs()))


def load(path: str | Path | None = None) -> Params:
    """The paper's robot, with the TOML file at ``path`` applied when given; ``path`` may also be
    the name of a design that comes with the package (``"closed_gait"``, :func:`designs`)."""
    if path is None:
        return Params()
    if not str(path).strip():
        raise ParameterError("the parameter file's name is empty", allowed="a TOML file's path or one of: " + ", ".join(designs()))
    path = design_path(path)
    text = read_text(path, "parameter file")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"parameter file {str(path)!r} is not valid TOML: {exc}") from None
    return with_overrides(Params(), data)


def as_dict(params: Params) -> dict[str, Any]:
    """The parameters as a nested plain mapping with SI keys (for logs and metadata)."""
    return dataclasses.asdict(params)
