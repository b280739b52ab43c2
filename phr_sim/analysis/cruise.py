"""Cruising ability: the walk's gas from the chamber model, the bottle, and the range three ways.

* :func:`walk`: ``steps`` steps of the tripod gait in MuJoCo through the valve and the chamber
  model (:func:`walk.gait_replay`), every chamber's draw debited from one bottle frame by frame; the range is the
  bottle's usable mass over the gas drawn per metre actually walked.
* :func:`cruise`: the paper's figure (:func:`supply.paper_range`, its arithmetic as printed), the
  corrected analytic count (:func:`supply.corrected_range`) fed with the *optimised* stage
  pressures and the kinematic step length, and the simulated walk, compared per step and per
  chamber kind.
* :func:`sensitivity`: the corrected analytic range against body mass (stage 4 re-optimised per
  mass), bore (all stages re-optimised) and the supply (bottle fill, regulator outlet);
  :func:`plot_range_vs_mass` draws the first.

Pure apart from the logs passed in (``mcap_path``) and the figure path given to the plot.
``docs/cruising.md`` has the numbers and the commands that made them.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from phr_sim.analysis import acceptance
from phr_sim.analysis.acceptance import (
    BALANCE_RTOL,
    GAS_TOLERANCE,
    MIN_STEP_FRACTION,
    RANGE_TOLERANCE,
)
from phr_sim.errors import ParameterError
from phr_sim.gait import gas as gait_gas
from phr_sim.gait import layout as gait_layout
from phr_sim.optimal import stages as optimal_stages
from phr_sim.params import DEFAULT, Params
from phr_sim.pneumatics import chamber as pneumatics_chamber
from phr_sim.pneumatics import supply as pneumatics_supply
from phr_sim.robot import actions, statics
from phr_sim.twin import walk as twin_walk
from phr_sim.twin import loop as twin_loop
from phr_sim.twin.loop import Recorder

STEPS_RANGE = (1, 1000)

#: The steady steps of a walk start with this one (0-based): the first two start from the home
#: pose, where the tripods have not yet swapped their roles once each.
STEADY_FROM = 2


KINDS = ("thigh_cap", "thigh_rod", "shank_cap", "shank_rod")


def _mpa(x):
    return None if x is None else x / 1e6


def stage_means_Pa(results: dict[int, optimal_stages.StageResult]) -> tuple[float, float, float, float]:
    """The time-averaged optimised driving pressure of each stage (gauge Pa), stages 1-4."""
    return tuple(results[n].mean_pressure_Pa for n in (1, 2, 3, 4))


class _Frames:
    """The walk's recorder: the cylinders, every chamber's draw and the gas all chambers have pushed
    back to the regulator per frame (the trunk's path is the gait replay's own), and the bottle debited with each frame's draws (so
    the bottle is an account of its own, not a sum taken at the end). Fans out to ``inner`` (e.g.
    a TwinRecorder writing MCAP)."""

    def __init__(self, inner=None, m0_kg: float = 0.0, floors_kg: dict | None = None, step_s: float = math.inf):
        self.inner = inner
        self.positions_only = inner is None or not twin_loop.needs_forward(inner)  # reads positions alone
        self.step_s = step_s
        self.t, self.ext, self.drawn, self.pushed = [], [], [], []
        self.bottle_kg = m0_kg
        self._last = None
        self.floors_kg = floors_kg or {}  # discharge -> the mass left in the bottle at the regulator's floor
        self.empty = {}  # discharge -> (t, trunk position) of the first frame at or below that floor

    def is_empty(self) -> bool:
        """Has the bottle reached every floor, and has the step it happened in ended (the walk can
        stop: the gas and the distance then cover whole steps, to the frame after the step's end
        where a step is not a whole number of frames)?"""
        if not self.floors_kg or len(self.empty) < len(self.floors_kg):
            return False
        t_empty = max(t for t, _ in self.empty.values())
        end = math.ceil(t_empty / self.step_s - 1e-6) * self.step_s
        return self.t[-1] >= end - 1e-6 * self.step_s

    def _debit(self, drawn: np.ndarray) -> None:
        prev = np.zeros_like(drawn) if self._last is None else self._last
        for d in (drawn - prev).tolist():  # one debit per chamber: what it drew since the last frame
            self.bottle_kg -= d
        self._last = drawn

    def frame(self, t, twin, pn, prediction) -> None:
        drawn = pn.drawn_kg()
        self.t.append(t)
        self.ext.append(twin.data.qpos[pn.stroke_qpos])  # a copy (an index array's)
        self.drawn.append(drawn)
        self.pushed.append(float(np.sum(pn.bank.m_pushed)))
        self._debit(drawn)
        for discharge, floor in self.floors_kg.items():
            if discharge not in self.empty and self.bottle_kg <= floor:
                self.empty[discharge] = (t, twin.trunk_pose()[0])
        if self.inner is not None:
            self.inner.frame(t, twin, pn, prediction)


@dataclass(frozen=True)
class WalkResult:
    """A simulated walk and its bottle (SI; the ``as_dict`` keys carry units)."""

    steps: int
    chamber: str
    step_time_s: float
    distance_m: float
    step_length_m: float
    step_displacement_m: tuple
    heading_drift_deg: float
    gas_kg: float
    gas_per_step_kg: float
    gas_per_m_kg: float | None
    range_m: float | None  # isothermal bottle
    range_adiabatic_m: float | None
    note: str
    gas_by_chamber_kg: dict
    gas_by_kind_kg: dict  # chamber kind -> per step
    gas_by_role_kg: dict  # action or "hold:<kind>" -> per step
    strokes_at_stop: dict  # action -> fraction of its strokes that reached the stop within the window
    bottle: dict  # the bottle's account: m0, loss, end pressures
    balance_rel_error: float  # mass_balance: the bottle's loss against stored + vented + pushed back - air drawn in
    gas_account_kg: dict  # all chambers: drawn, air, vented, pushed, stored (Pneumatics.accounts)
    push_back_per_step: tuple  # per step: gas pushed back to the regulator / gas drawn
    kinematic_step_m: float
    levels_Pa: tuple
    #: the gait quality of the walk (:class:`phr_sim.twin.walk.GaitReplay`), as ``phr run`` reports it
    trunk_drop_mm: float = math.nan  # the largest fall of the trunk at a tripod swap
    stance_slip_mm: float = math.nan  # the largest horizontal travel of a stance foot in its push
    touchdown_speed_m_s: float = math.nan  # the largest downward trunk speed after a swap
    max_roll_deg: float = math.nan
    max_pitch_deg: float = math.nan
    push: str = "thigh"  # [gait] push: how the stance tripod moved the body
    formulation: str = "paper"  # whose program walked: the paper's shaped pressures or the valve-true one
    #: gas per steady step (from the third on): the twin's count, and the optimiser's model's for the
    #: same program (:func:`phr_sim.gait.gas.predicted_gas_per_step`; NaN where not asked for)
    gas_per_step_steady_kg: float = math.nan
    gas_predicted_per_step_kg: float = math.nan
    trunk_clearance_m: float = math.nan  # the lowest the trunk's box came to the floor
    #: regulators set within the valve's range that delivered below its minimum (the valve then does not act)
    regulators_below_valve_min: int = 0
    #: the regulator settings the walk's valve program commands (gauge Pa, sorted; one regulator each)
    regulators_Pa: tuple = ()
    wall_s: float = math.nan
    files: dict = field(default_factory=dict)
    # discharge -> where the bottle reached the regulator's floor ({"t_s", "steps", "distance_m"}), or None
    bottle_empty: dict = field(default_factory=dict)
    # chambers above the valve's rating or their regulator's level (twin.chambers.Excursion)
    excursions: tuple = ()

    @property
    def over_valve_rating(self) -> tuple:
        """The chambers that went above the valve's rating (which would damage the valve)."""
        return tuple(e for e in self.excursions if e.limit == "valve_rating")

    @property
    def push_back_share(self) -> float:
        """The gas pushed back to the relieving regulators over the walk, a share of the gas drawn."""
        a = self.gas_account_kg
        return a["pushed"] / a["drawn"] if a["drawn"] > 0.0 else math.nan

    def as_dict(self) -> dict:
        d = {k: getattr(self, k) for k in ("steps", "distance_m", "step_length_m", "heading_drift_deg", "gas_kg",
                                           "gas_per_m_kg", "range_m")}
        d.update({
            "range_adiabatic_m": self.range_adiabatic_m,
            "note": self.note,
            "chamber": self.chamber,
            "step_time_s": self.step_time_s,
            "step_displacement_m": list(self.step_displacement_m),
            "gas_per_step_kg": self.gas_per_step_kg,
            "gas_by_kind_per_step_kg": self.gas_by_kind_kg,
            "gas_by_role_per_step_kg": self.gas_by_role_kg,
            "strokes_at_stop": self.strokes_at_stop,
            "kinematic_step_m": self.kinematic_step_m,
            "push": self.push,
            "formulation": self.formulation,
            "gas_per_step_steady_kg": self.gas_per_step_steady_kg,
            "gas_predicted_per_step_kg": self.gas_predicted_per_step_kg,
            "gas_predicted_rel_error": self.gas_predicted_per_step_kg / self.gas_per_step_steady_kg - 1.0,
            "trunk_drop_mm": self.trunk_drop_mm,
            "stance_slip_mm": self.stance_slip_mm,
            "touchdown_speed_m_s": self.touchdown_speed_m_s,
            "max_roll_deg": self.max_roll_deg,
            "max_pitch_deg": self.max_pitch_deg,
            "trunk_clearance_mm": 1e3 * self.trunk_clearance_m,
            "fell": acceptance.fell(self),
            "regulators_below_valve_min": self.regulators_below_valve_min,
            "regulators_MPa": [x / 1e6 for x in self.regulators_Pa],
            "valve_levels_MPa": [x / 1e6 for x in self.levels_Pa],
            "bottle": self.bottle,
            "mass_balance_rel_error": self.balance_rel_error,
            "gas_account_kg": self.gas_account_kg,
            "push_back_share": self.push_back_share,
            "push_back_share_per_step": list(self.push_back_per_step),
            "bottle_empty": self.bottle_empty,
            "chambers_over_valve_rating": len(self.over_valve_rating),
            "over_pressure": [e.as_dict() for e in self.excursions],
            "wall_s": self.wall_s,
            "files": self.files,
        })
        return d


def mass_balance(bottle_loss_kg: float, account: dict) -> float:
    """Relative error between the bottle's loss and what the chambers hold and let go of:
    ``stored + vented + pushed - air`` (kg, :meth:`Pneumatics.accounts` summed over the chambers).

    The bottle is debited with the chambers' draws; the other side leaves the draws out, so a flow
    counted on the wrong account, a stored mass that does not follow the flows, or a bottle debited
    with something else shows here."""
    held = math.fsum((account["stored"], account["vented"], account["pushed"], -account["air"]))
    if bottle_loss_kg == 0.0:
        return abs(held)
    return abs(bottle_loss_kg - held) / abs(bottle_loss_kg)


def check_mass_balance(result: WalkResult, rtol: float = BALANCE_RTOL) -> None:
    """Raise if the bottle's loss over the walk differs from stored + vented + pushed back - air
    drawn in by more than rtol."""
    if not result.balance_rel_error <= rtol:
        raise ParameterError("mass balance broken: the bottle's loss is not what the chambers stored and let go",
                             value=result.balance_rel_error, allowed=f"<= {rtol:g} relative")


def _check_steps(steps) -> int:
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or not STEPS_RANGE[0] <= steps <= STEPS_RANGE[1]:
        raise ParameterError("steps out of range", value=steps, allowed=f"{STEPS_RANGE[0]} to {STEPS_RANGE[1]}")
    return int(steps)


def walk(stages: dict[int, optimal_stages.StageResult] | None = None, steps: int = 10, *, params: Params = DEFAULT,
         chamber: str = "iso6358", recorder: Recorder | None = None, until_empty: bool = False,
         files: dict | None = None, progress: Callable[[float, float], None] | None = None,
         plan: Params | None = None, layout: gait_layout.GaitLayout | None = None,
         predict_gas: bool = False) -> WalkResult:
    """Walk ``steps`` steps of the tripod gait with the chamber model and debit one bottle.

    ``stages`` are the four optimised stages (:func:`phr_sim.optimal.stages.optimise_gait`,
    optimised here when not given). ``params`` is the robot that walks; ``plan`` the one the stages
    (when optimised here) and the valve program are planned for (default: the same), as
    :func:`twin_walk.gait_replay` takes it.

    The bottle's account records where it reaches the regulator's floor (``bottle_empty``, for an
    isothermal and an adiabatic discharge: the range walked, not extrapolated); ``until_empty``
    stops the walk there (``steps`` is then the most it may take). ``recorder`` (e.g. a
    :class:`phr_sim.records.recorder.TwinRecorder` writing MCAP) sees every frame; ``files`` names
    what it writes, for the result; ``progress(t, duration)`` is :func:`twin_walk.gait_replay`'s.
    ``layout`` is the step's (:func:`gait_layout.gait_layout` of ``stages`` when not given; a
    valve-true gait's is :func:`gait_layout.valve_gait_layout`). ``predict_gas`` adds the
    optimiser's model's gas per steady step for the same program (:mod:`phr_sim.gait.gas`, about 2 s).
    """
    steps = _check_steps(steps)
    if chamber not in pneumatics_chamber.CHAMBER_MODELS:
        raise ParameterError("unknown chamber model", value=chamber, allowed=", ".join(pneumatics_chamber.CHAMBER_MODELS))
    plan = params if plan is None else plan
    results = optimal_stages.optimise_gait(plan) if stages is None else stages
    tm = gait_layout.gait_layout(results, params=plan) if layout is None else layout
    budget = pneumatics_supply.bottle_budget(params=params)
    floors = {"isothermal": budget.left_isothermal_kg, "adiabatic": budget.left_adiabatic_kg}

    wall0 = time.perf_counter()
    rec = _Frames(recorder, budget.m0_kg, floors, tm.step_s)
    g = twin_walk.gait_replay(results, steps, params=params, chamber=chamber, layout=tm, recorder=rec,
                              stop=rec.is_empty if until_empty else None, progress=progress, plan=plan,
                              predict=recorder is not None)
    rec._debit(np.array(list(g.gas_by_chamber_kg.values())))  # what the chambers drew after the last frame
    wall = time.perf_counter() - wall0
    result = _evaluate(rec, g, tm, chamber, budget, params=params, wall=wall, files=dict(files or {}))
    if predict_gas:
        result = replace(result, gas_predicted_per_step_kg=gait_gas.predicted_gas_per_step(
            results, tm, params=plan, warmup=STEADY_FROM))
    return result


def push_back_per_step(t, drawn, pushed, step_s: float, steps: int) -> tuple[float, ...]:
    """Per step: the gas pushed back to the regulators over it, a share of the gas drawn over it.
    ``t`` the frame times from 0 (s), ``drawn`` and ``pushed`` the totals of all chambers at them
    (kg); each step runs from the frame nearest ``k step_s`` to the one nearest ``(k + 1) step_s``."""
    t, drawn, pushed = (np.asarray(v, dtype=float) for v in (t, drawn, pushed))
    marks = [int(np.argmin(np.abs(t - k * step_s))) for k in range(steps + 1)]
    out = []
    for a, b in zip(marks, marks[1:]):
        d = drawn[b] - drawn[a]
        out.append(float((pushed[b] - pushed[a]) / d) if d > 0.0 else math.nan)
    return tuple(out)


def _p_end(loss_kg: float, budget, *, params: Params, discharge: str) -> float | None:
    return float(pneumatics_supply.bottle_pressure(loss_kg, params=params, discharge=discharge)) / 1e6 if loss_kg < budget.m0_kg else None


def _evaluate(rec: _Frames, g, tm: gait_layout.GaitLayout, chamber: str, budget, *, params: Params, wall: float,
              files: dict) -> WalkResult:
    steps = g.steps
    disp = np.asarray(g.step_displacement_m)
    distance = g.distance_m
    heading = g.heading_drift_deg
    by_chamber = {k: float(v) for k, v in g.gas_by_chamber_kg.items()}
    names = list(by_chamber)
    total = math.fsum(by_chamber.values())
    loss = budget.m0_kg - rec.bottle_kg
    account = {k: math.fsum(v.tolist()) for k, v in g.gas_account_kg.items()}
    balance = mass_balance(loss, account)
    t = np.array([0.0] + rec.t)
    shares = push_back_per_step(t, [0.0] + [float(np.sum(x)) for x in rec.drawn], [0.0] + rec.pushed, tm.step_s, steps)
    per_step = total / steps
    kin_step = pneumatics_supply.push_step_length(params=params)

    # per chamber kind, and per role (the action whose window the draw falls in, or a hold)
    drawn = np.vstack([np.zeros(len(names))] + rec.drawn)  # (frames, chambers), from t = 0
    d = np.diff(drawn, axis=0)
    mid = 0.5 * (t[1:] + t[:-1])
    k = np.floor(mid / tm.step_s + 1e-12).astype(int)
    tau = mid - k * tm.step_s
    stance_a = (k % 2 == 0)
    kinds = {}
    roles = {}
    for i, name in enumerate(names):
        leg, kind = name.split("_", 1)
        kinds[kind] = kinds.get(kind, 0.0) + float(np.sum(d[:, i]))
        in_a = leg in actions.TRIPOD_A
        stance = stance_a == in_a
        role = np.full(len(mid), "hold:" + kind, dtype=object)
        for action, (a, b) in tm.windows.items():
            if actions.action(action).chamber != kind:
                continue
            sel = (tau >= a) & (tau < b) & (stance if action == "thigh_push" else ~stance)
            role[sel] = action
        for r in set(role.tolist()):
            roles[r] = roles.get(r, 0.0) + float(np.sum(d[role == r, i]))
    # the steady steps' gas, from the start of step STEADY_FROM to the walk's end
    frames_total = d.sum(axis=1).cumsum()
    at = int(np.searchsorted(t, STEADY_FROM * tm.step_s - 1e-9))
    steady = ((frames_total[-1] - (frames_total[at - 1] if at > 0 else 0.0)) / (steps - STEADY_FROM)
              if steps > STEADY_FROM and at < len(t) else math.nan)
    # residual after the last frame (none when the run ends on a frame) goes to holds
    rest = total - sum(kinds.values())
    kinds = {kd: v / steps for kd, v in kinds.items()}
    kinds["unattributed"] = rest / steps
    roles = {r: v / steps for r, v in sorted(roles.items())}
    roles["unattributed"] = rest / steps

    # did each stroke reach its stop by the end of its window? (the rod within 1 mm)
    ext = np.vstack([rec.ext[0]] + rec.ext)  # t = 0 as the first frame (only windows' ends are read)
    stroke = params.cylinder.stroke_m
    at_stop = {}
    for action, (a, b) in tm.windows.items():
        joint, side = actions.action(action).chamber.split("_")
        target = stroke if side == "cap" else 0.0
        hits = n = 0
        for s in range(steps):
            tb = s * tm.step_s + b
            j = int(np.argmin(np.abs(t - tb)))
            in_a_stance = s % 2 == 0
            for ci, name in enumerate(names):
                leg, kind = name.split("_", 1)
                if kind != f"{joint}_cap":
                    continue
                stance = (leg in actions.TRIPOD_A) == in_a_stance
                if stance != (action == "thigh_push"):
                    continue
                n += 1
                hits += abs(ext[j, ci] - target) < 1e-3
        at_stop[action] = hits / n if n else math.nan

    bottle = {
        "m0_kg": budget.m0_kg,
        "loss_kg": loss,
        "left_kg": rec.bottle_kg,
        # None once the walk has drawn more than the bottle holds (the model's regulator keeps supplying)
        "p_end_isothermal_MPa": _p_end(loss, budget, params=params, discharge="isothermal"),
        "p_end_adiabatic_MPa": _p_end(loss, budget, params=params, discharge="adiabatic"),
        "usable_isothermal_kg": budget.usable_isothermal_kg,
        "usable_adiabatic_kg": budget.usable_adiabatic_kg,
        "floor_MPa_abs": budget.floor_abs_Pa / 1e6,
        "fraction_used_isothermal": loss / budget.usable_isothermal_kg,
    }
    short = acceptance.short_landing(params=params)
    note = short
    if distance <= 0.0 or distance / steps < MIN_STEP_FRACTION * kin_step:
        gpm_, rng, rng_ad = None, None, None
        note = (f"no range: the walk advanced {distance * 1e3:.1f} mm in {steps} steps "
                f"({distance / steps * 1e3:.1f} mm per step, below {MIN_STEP_FRACTION:g} x the kinematic "
                f"{kin_step * 1e3:.1f} mm), so gas per metre is not a property of the gait "
                f"(steps of {', '.join(f'{x * 1e3:+.0f}' for x in disp[:6])}{', ...' if len(disp) > 6 else ''} mm). "
                f"At the kinematic step the same gas would give "
                f"{budget.usable_isothermal_kg / per_step * kin_step:.1f} m (isothermal bottle). " + short).strip()
    else:
        gpm_ = total / distance
        rng = budget.usable_isothermal_kg / gpm_
        rng_ad = budget.usable_adiabatic_kg / gpm_
    return WalkResult(
        steps=steps, chamber=chamber, step_time_s=tm.step_s, distance_m=distance,
        step_length_m=distance / steps, step_displacement_m=tuple(float(x) for x in disp),
        heading_drift_deg=heading, gas_kg=total, gas_per_step_kg=per_step, gas_per_m_kg=gpm_, range_m=rng,
        range_adiabatic_m=rng_ad, note=note, gas_by_chamber_kg=by_chamber, gas_by_kind_kg=kinds,
        gas_by_role_kg=roles, strokes_at_stop=at_stop, bottle=bottle, balance_rel_error=balance, excursions=g.excursions,
        gas_account_kg=account, push_back_per_step=shares,
        kinematic_step_m=kin_step, levels_Pa=tuple(tm.levels_Pa), wall_s=wall, files=files,
        bottle_empty={k: _empty_at(rec.empty.get(k), g.trunk_pos[0], tm.step_s) for k in rec.floors_kg},
        trunk_drop_mm=float(np.max(g.trunk_drop_mm)) if g.trunk_drop_mm.size else 0.0,
        stance_slip_mm=1e3 * g.foot_slip_m,
        touchdown_speed_m_s=float(np.max(g.touchdown_speed_m_s)) if g.touchdown_speed_m_s.size else 0.0,
        max_roll_deg=g.max_roll_deg, max_pitch_deg=g.max_pitch_deg, push=tm.push, formulation=tm.formulation,
        trunk_clearance_m=g.trunk_clearance_m,
        regulators_below_valve_min=sum(setting >= params.valve.p_min_Pa > outlet
                                       for setting, outlet in g.regulator_outlets_Pa.items()),
        regulators_Pa=tuple(sorted(g.regulator_outlets_Pa)), gas_per_step_steady_kg=steady,
    )


def _empty_at(hit, start_pos, step_s: float) -> dict | None:
    """Where a floor was reached, from ``_Frames.empty``'s (t, trunk position); None if it was not."""
    if hit is None:
        return None
    t, pos = hit
    return {"t_s": t, "steps": t / step_s, "distance_m": float(pos[0] - start_pos[0])}


def _stroke_kind_mass(strokes, *, params):
    """Analytic gas per step by chamber kind (kg), from supply.tripod_step strokes."""
    out = {}
    for s_ in strokes:
        kind = f"{s_.joint}_{s_.side}"
        out[kind] = out.get(kind, 0.0) + s_.legs * pneumatics_supply.stroke_mass(s_.side, s_.p_gauge_Pa, params=params)
    return out


def holding_charge(layout: gait_layout.GaitLayout, *, params: Params = DEFAULT) -> tuple[float, float]:
    """The stance knees' holding pressure (gauge Pa) and the gas per step (kg) that raises the three
    landing knees' cap chambers to it from the last level of the shank-lower stroke
    (:func:`layout.gait_program`). The program's other holds sit at or below the level their
    chamber was filled at, so they draw nothing while their pistons stay on their stops."""
    hold = max(statics.tripod_holds(params=params)[f"{leg}_shank_cap"] for leg in actions.TRIPOD_A)
    lowered = float(layout.schedules[3].levels[-1])
    return hold, len(actions.TRIPOD_A) * pneumatics_supply.charge_mass("cap", lowered, hold, params=params)


def compare_gas(sim: WalkResult, results, *, params: Params = DEFAULT) -> dict:
    """Analytic gas per step (optimised stage means, and the valve's applied levels) against the
    simulated one, per action and per chamber kind, with the reasons when they differ by > 5 %."""
    means = stage_means_Pa(results)
    strokes = pneumatics_supply.tripod_step(means, params=params)
    analytic = pneumatics_supply.step_mass(strokes, params=params)
    tm = gait_layout.gait_layout(results, params=params, levels=sim.levels_Pa)
    # each stroke at the highest level its shaped schedule applies (an upper bound of one fill)
    applied = tuple(max(tm.stage_levels_Pa[a]) for a in actions.ACTION_NAMES)
    analytic_applied = pneumatics_supply.step_mass(pneumatics_supply.tripod_step(applied, params=params), params=params)
    per_action = {}
    for s_ in strokes:
        per_action[s_.action] = {
            "analytic_kg": s_.legs * pneumatics_supply.stroke_mass(s_.side, s_.p_gauge_Pa, params=params),
            "analytic_at_applied_level_kg": s_.legs * pneumatics_supply.stroke_mass(s_.side, applied[actions.ACTION_NAMES.index(s_.action)], params=params),
            "simulated_kg": sim.gas_by_role_kg.get(s_.action, 0.0),
            "stage_mean_MPa": s_.p_gauge_Pa / 1e6,
            "applied_levels_MPa": [x / 1e6 for x in tm.stage_levels_Pa[s_.action]],
            "strokes_at_stop": sim.strokes_at_stop.get(s_.action),
        }
    holds = {r: v for r, v in sim.gas_by_role_kg.items() if r.startswith("hold:") or r == "unattributed"}
    hold_total = sum(holds.values())
    knee_hold, knee_charge = holding_charge(tm, params=params)
    ratio = sim.gas_per_step_kg / analytic
    reasons = []
    if abs(ratio - 1.0) > GAS_TOLERANCE:
        reasons.append(
            f"valve levels: the optimised stage means ({', '.join(f'{m / 1e6:.3f}' for m in means)} MPa) are applied "
            f"at the regulator levels rounded up to 0.05 MPa over each 0.1 s window "
            f"({', '.join('/'.join(f'{x / 1e6:.2f}' for x in tm.stage_levels_Pa[a]) for a in actions.ACTION_NAMES)} MPa): "
            f"the strokes alone, at their highest level, take {analytic_applied * 1e3:.3f} g instead of "
            f"{analytic * 1e3:.3f} g")
        reasons.append(
            f"holding chambers: {hold_total * 1e3:.3f} g per step ({100 * hold_total / sim.gas_per_step_kg:.0f} % of the "
            f"simulated draw) goes to chambers that are not stroking: stance knees re-charged to their holding "
            f"pressure, swing legs' last-stroke chambers held at {min(tm.levels_Pa) / 1e6:.2f} MPa and the stance "
            f"thighs' cap chambers held before the push, each exhausted and refilled once per step ("
            + ", ".join(f"{r.removeprefix('hold:')} {v * 1e3:.3f} g" for r, v in holds.items()) + ")")
        short = {a: f for a, f in sim.strokes_at_stop.items() if f < 1.0}
        if short:
            reasons.append(
                "strokes that do not reach their stop within their window (fill less swept volume than counted): "
                + ", ".join(f"{a} {100 * (1 - f):.0f} % of strokes" for a, f in short.items()))
        reasons.append("chamber gas temperature: the simulation's fills are polytropic (n = "
                       f"{params.chamber.polytropic_index:g}), the count isothermal")
    kinds_analytic = _stroke_kind_mass(strokes, params=params)
    return {
        "analytic_per_step_kg": analytic,
        "analytic_at_applied_levels_per_step_kg": analytic_applied,
        "simulated_per_step_kg": sim.gas_per_step_kg,
        "simulated_strokes_per_step_kg": sum(v["simulated_kg"] for v in per_action.values()),
        "simulated_holds_per_step_kg": hold_total,
        "analytic_holds_per_step_kg": knee_charge,
        "as_applied_per_step_kg": analytic_applied + knee_charge,
        "knee_hold_MPa": knee_hold / 1e6,
        "ratio_simulated_to_analytic": ratio,
        "within_5_percent": abs(ratio - 1.0) <= GAS_TOLERANCE,
        "per_action": per_action,
        "per_kind": {k: {"analytic_kg": kinds_analytic.get(k, 0.0), "simulated_kg": sim.gas_by_kind_kg.get(k, 0.0)}
                     for k in KINDS},
        "reasons": reasons,
    }


def cruise(*, params: Params = DEFAULT, steps: int = 10, chamber: str = "iso6358", results=None,
           walk_result: WalkResult | None = None) -> dict:
    """The range three ways (paper, corrected analytic with the optimised stages, simulated) and
    their comparison."""
    steps = _check_steps(steps)
    results = optimal_stages.optimise_gait(params) if results is None else results
    pr = pneumatics_supply.paper_range(params=params)
    means = stage_means_Pa(results)
    step_m = pneumatics_supply.push_step_length(params=params)
    cr = pneumatics_supply.corrected_range(means, step_m, params=params)
    adiab = cr.line("mass_adiabatic")
    sim = walk(results, steps, params=params, chamber=chamber) if walk_result is None else walk_result
    cmp_gas = compare_gas(sim, results, params=params)
    # the simulated range, and the range the simulated gas would give at the kinematic step
    sim_at_kin = sim.bottle["usable_isothermal_kg"] / sim.gas_per_step_kg * step_m
    ratio = None if sim.range_m is None else sim.range_m / cr.range_m
    applied_kg = cmp_gas["as_applied_per_step_kg"]
    applied_range = sim.bottle["usable_isothermal_kg"] / applied_kg * step_m
    ratio_applied = None if sim.range_m is None else sim.range_m / applied_range
    return {
        "paper": {
            "label": "the paper's arithmetic (Sec. 7, conclusion 3), as printed",
            "gas_per_step_MPa_L": pr.gas_per_step_MPa_L, "bottle_MPa_L": pr.bottle_MPa_L, "steps": pr.steps,
            "step_length_m": pr.step_length_m, "range_m": pr.range_m, "text": pr.text,
        },
        "corrected": {
            "label": "the count corrected (supply.corrected_range) with the optimised stage means and the kinematic step",
            "stage_pressures_MPa": [m / 1e6 for m in means],
            "gas_per_step_kg": cr.lines[-1].gas_per_step_kg,
            "gas_per_step_MPa_L": cr.lines[-1].gas_per_step_MPa_L,
            "step_length_m": step_m,
            "steps": cr.line("mass_isothermal").steps,
            "range_m": cr.line("mass_isothermal").range_m,
            "steps_adiabatic": adiab.steps,
            "range_adiabatic_m": adiab.range_m,
            "corrections": [{"what": c.key + ": " + c.what, "range_m": c.range_m, "gas_per_step_kg": c.gas_per_step_kg}
                            for c in cr.lines],
            "as_applied": {
                "label": "the same count with each stroke at the valve level the gait applies and the stance "
                         "knees' holding charge (what the valve program draws, counted analytically)",
                "strokes_kg": cmp_gas["analytic_at_applied_levels_per_step_kg"],
                "holds_kg": cmp_gas["analytic_holds_per_step_kg"],
                "gas_per_step_kg": applied_kg,
                "steps": sim.bottle["usable_isothermal_kg"] / applied_kg,
                "range_m": applied_range,
                "range_adiabatic_m": sim.bottle["usable_adiabatic_kg"] / applied_kg * step_m,
            },
        },
        "simulated": sim.as_dict(),
        "comparison": {
            "range_simulated_to_corrected": ratio,
            "within_20_percent": None if ratio is None else abs(ratio - 1.0) <= RANGE_TOLERANCE,
            "range_simulated_to_as_applied": ratio_applied,
            "within_20_percent_as_applied": None if ratio_applied is None else abs(ratio_applied - 1.0) <= RANGE_TOLERANCE,
            "range_at_kinematic_step_with_simulated_gas_m": sim_at_kin,
            "range_at_kinematic_step_to_corrected": sim_at_kin / cr.line("mass_isothermal").range_m,
            "note": sim.note if sim.range_m is None else "",
            "gas": cmp_gas,
        },
    }


def _range(means, step_m, *, params):
    return (pneumatics_supply.cruising_range(means, step_m, params=params, discharge="isothermal"),
            pneumatics_supply.cruising_range(means, step_m, params=params, discharge="adiabatic"))


def range_vs_mass(masses_kg, *, params: Params = DEFAULT, results=None) -> dict:
    """Analytic range vs trunk mass: stage 4 re-optimised per mass (its mean pressure changes),
    stages 1-3 (the swinging leg) unchanged. Infeasible pushes, and masses whose stance the valve
    cannot hold (:func:`supply.stance_hold_kg`), give NaN with the reason in ``notes``."""
    results = optimal_stages.optimise_gait(params) if results is None else results
    base = stage_means_Pa(results)
    step_m = pneumatics_supply.push_step_length(params=params)
    p4, iso, ad, notes = [], [], [], []
    for m in np.atleast_1d(np.asarray(masses_kg, dtype=float)):
        p = replace(params, trunk=replace(params.trunk, mass_kg=float(m)))
        r4 = optimal_stages.optimise(4, params=p)
        if not r4.feasible:
            p4.append(math.nan), iso.append(math.nan), ad.append(math.nan), notes.append(r4.reason)
            continue
        means = (*base[:3], r4.mean_pressure_Pa)
        try:
            a, b = _range(means, step_m, params=p)
        except ParameterError as exc:  # the valve cannot hold the stance: no range to report
            p4.append(means[3]), iso.append(math.nan), ad.append(math.nan), notes.append(str(exc))
            continue
        p4.append(means[3]), iso.append(a), ad.append(b), notes.append(r4.note)
    return {"mass_kg": np.atleast_1d(np.asarray(masses_kg, dtype=float)), "push_mean_Pa": np.array(p4),
            "range_isothermal_m": np.array(iso), "range_adiabatic_m": np.array(ad), "notes": notes}


def range_vs_bore_reoptimised(bores_m, *, params: Params = DEFAULT) -> dict:
    """Analytic range vs bore (rod scaled with it): all four stages re-optimised per bore (the same
    torque needs less pressure on a larger piston), the step length kept. A bore whose stance the
    valve cannot hold gives NaN with the reason in ``notes``."""
    step_m = pneumatics_supply.push_step_length(params=params)
    ratio = params.cylinder.rod_diameter_m / params.cylinder.bore_m
    bores = np.atleast_1d(np.asarray(bores_m, dtype=float))
    means_out, iso, ad, notes = [], [], [], []
    for d in bores:
        p = replace(params, cylinder=replace(params.cylinder, bore_m=float(d), rod_diameter_m=float(d) * ratio))
        res = {n: optimal_stages.optimise(n, params=p) for n in (1, 2, 3, 4)}
        bad = [n for n, r in res.items() if not r.feasible]
        if bad:
            means_out.append([math.nan] * 4), iso.append(math.nan), ad.append(math.nan)
            notes.append("; ".join(f"stage {n}: {res[n].reason}" for n in bad))
            continue
        means = stage_means_Pa(res)
        try:
            a, b = _range(means, step_m, params=p)
        except ParameterError as exc:  # the valve cannot hold the stance on this bore
            means_out.append(list(means)), iso.append(math.nan), ad.append(math.nan), notes.append(str(exc))
            continue
        means_out.append(list(means)), iso.append(a), ad.append(b)
        notes.append("; ".join(f"stage {n}: {res[n].note}" for n in (1, 2, 3, 4) if res[n].note))
    return {"bore_m": bores, "stage_means_Pa": np.array(means_out), "range_isothermal_m": np.array(iso),
            "range_adiabatic_m": np.array(ad), "notes": notes}


def range_vs_supply(*, params: Params = DEFAULT, results=None, bottle_Pa=(10e6, 15e6, 20e6, 30e6),
                    regulator_Pa=(0.8e6, 1.0e6, 1.5e6)) -> dict:
    """Analytic range vs the bottle's fill pressure and the regulator's outlet (the optimised
    stages do not depend on either)."""
    results = optimal_stages.optimise_gait(params) if results is None else results
    means = stage_means_Pa(results)
    step_m = pneumatics_supply.push_step_length(params=params)
    out = {"bottle_Pa": np.array(bottle_Pa, dtype=float), "regulator_Pa": np.array(regulator_Pa, dtype=float)}
    for key, fn, vals in (("bottle", pneumatics_supply.range_vs_bottle_pressure, bottle_Pa), ("regulator", pneumatics_supply.range_vs_regulator, regulator_Pa)):
        for discharge in ("isothermal", "adiabatic"):
            out[f"{key}_range_{discharge}_m"] = fn(vals, means, step_m, params=params, discharge=discharge)
    return out


def sensitivity(*, params: Params = DEFAULT, masses_kg=(20.0, 25.0, 30.0, 35.0, 40.0),
                bores_m=(0.025, 0.028, 0.032, 0.036, 0.040), results=None, **supply) -> dict:
    """The three sensitivity tables as arrays (``range_vs_mass``, ``range_vs_bore_reoptimised``, ``range_vs_supply``)."""
    results = optimal_stages.optimise_gait(params) if results is None else results
    return {"mass": range_vs_mass(masses_kg, params=params, results=results), "bore": range_vs_bore_reoptimised(bores_m, params=params),
            "supply": range_vs_supply(params=params, results=results, **supply)}
