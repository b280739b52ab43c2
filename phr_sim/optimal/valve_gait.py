"""The gait's valve program: the four valve-true stages (:mod:`phr_sim.optimal.valve_stage`) on
``n`` shared regulators (issue 15; ``docs/gpm.md``, "The gait's valve program").

Every driven chamber of the gait connects, per action, to one of the ``n`` supply levels (the
paper's "at least two gas pressure stages", Sec. 7), and so do the stance holds
(:func:`stance_holds`: the tripod rule, the knees raised to what the planned push asks of them).
Which level serves which stage is a discrete choice; it is searched exactly, not relaxed:

1. each stage is solved with its level free (:func:`valve_stage.optimise_valve`): ``L_k``, the
   lowest level whose stroke reaches its stop in time at a permitted impact speed, and its gas;
2. a stage served by a level above ``L_k`` draws more gas (the chamber fills to a higher density;
   the gas objective is monotone in the level), and a hold needs at least its pressure, so an
   optimal set of settings is drawn from the candidates ``{L_k} U {holds}`` (any setting between
   two candidates can be lowered to the candidate below it without a loss) and holds the largest;
3. adding a setting to a set serves every stage and hold at the same or a lower one: no more gas,
   and no stroke made infeasible (a lower level arrives later but within the time its ``L_k``
   met, and slower; a lower hold brakes the push less), so only the sets of ``min(n, #candidates)``
   settings are enumerated; each stage takes the lowest setting at or above its ``L_k``, solved
   with the level fixed (the stroke is then determined: a stroke too fast for ``[gait]
   max_impact_m_s`` or too slow is shown infeasible by its simulation, before any NLP); the
   knees' hold follows from the push at its setting (a push served above ``L_4`` loads them more)
   and must be served too; the set whose step draws the least gas wins.

With ``levels_Pa`` the user fixes the settings instead (``--levels-MPa`` of ``phr optimise
--formulation valve --gait``, ``phr walk`` and ``phr run``; :func:`check_levels`); a stage or hold
no setting can serve is reported infeasible with what it needs.

Gas per step: the swing stages' gas per cylinder times the tripod's three legs, plus the push
(three cylinders, counted by its stage). The holds' own fill is not in the objective: every
candidate set serves them at their pressure.
"""

from __future__ import annotations

import itertools
import math
import numbers
import time
from dataclasses import dataclass, field

from phr_sim.errors import ParameterError
from phr_sim.optimal.valve_stage import (Objective, ValveStageResult, level_fault, optimise_valve, push_knee_need_Pa,
                                         push_slip, simulated_push_slip)
from phr_sim.params import DEFAULT, LEVEL_TOL_PA, MAX_REGULATORS, MPA, Params
from phr_sim.robot.actions import ACTIONS, LEGS, TRIPOD_A
from phr_sim.robot.statics import round_pressure, tripod_holds


@dataclass(frozen=True)
class ValveGait:
    """The gait's valve program: its stages as the twin replays them, the regulator settings
    (gauge Pa, rising), which setting serves each stage and each hold, and the search."""

    feasible: bool
    reason: str
    regulators_Pa: tuple[float, ...] = ()
    #: stage number -> ValveStageResult at its setting (an infeasible gait: each stage at its own optimum)
    stages: dict = field(default_factory=dict)
    stage_regulator: dict = field(default_factory=dict)  # stage number -> index into regulators_Pa
    holds_Pa: dict = field(default_factory=dict)  # chamber -> the setting that holds it (gauge Pa)
    gas_per_step_kg: float = math.nan
    candidates: tuple = ()  # ((settings in MPa), gas per step in g or None, why not), as searched
    solve_time_s: float = 0.0
    objective_kind: str = "gas"

    def as_dict(self) -> dict:
        return {
            "feasible": self.feasible, "reason": self.reason, "objective_kind": self.objective_kind,
            "regulators_MPa": [p / MPA for p in self.regulators_Pa],
            "stage_regulator": {str(k): v for k, v in self.stage_regulator.items()},
            "holds_MPa": {k: v / MPA for k, v in self.holds_Pa.items()},
            "gas_per_step_g": self.gas_per_step_kg * 1e3 if self.feasible else None,
            "candidates": [{"regulators_MPa": list(c), "gas_per_step_g": g, "infeasible": why or None}
                           for c, g, why in self.candidates],
            "solve_time_s": self.solve_time_s,
            "stages": [self.stages[k].as_dict() for k in sorted(self.stages)],
        }


def step_gas_kg(stages: dict[int, ValveStageResult]) -> float:
    """Gas drawn per step (kg): each swing stage's gas per cylinder times the tripod's legs, plus
    the push's (all its cylinders)."""
    return sum(r.gas_kg * (len(TRIPOD_A) if ACTIONS[k - 1].tripod == "swing" else 1) for k, r in stages.items())


#: The push's kinds in the order they are tried (:func:`push_of`), each with the mesh of
#: :data:`valve_stage.MESH_LADDER` its ladder starts on: every leg pushing, from the first; then
#: the tripod's front leg left out (its foot carries the least load on the paper's rectangle), from
#: the second, which solves the paper's passive push (on the first it stalls: 150 IPOPT
#: iterations, 1.8 s with its transcription; docs/gpm.md).
PUSH_KINDS = (((), 0), (("f",), 1))


def push_of(*, objective: Objective = "gas", params: Params = DEFAULT) -> ValveStageResult:
    """The gait's push (stage 4, its level free): the first of :data:`PUSH_KINDS` whose pushing
    feet stay planted (:func:`valve_stage.simulated_push_slip` before its NLP, then
    :func:`valve_stage.push_slip` of the answer), else every leg pushing, feasible or not (its
    slip is then for :func:`push_slip` to tell: the twin shows it). Every leg pushing
    is the one-angle model's own case (the closed-gait design: 0.15 % of its range against the
    twin; leaving its front leg out would draw 10 % less gas for the push and agree to 1.2 %,
    docs/gpm.md); a leg is left out where the whole tripod's push cannot keep its feet planted
    (the paper's robot: its front foot lifts, 27.9 % against the twin; without it 2.3 %)."""
    for kind, mesh in PUSH_KINDS:
        # the simulation at the level the budget needs tells which kind to solve
        if simulated_push_slip(kind, params=params):
            continue
        res = optimise_valve(4, objective=objective, params=params, passive=kind, mesh_first=mesh)
        if res.feasible and not push_slip(res, params=params):
            return res
    return optimise_valve(4, objective=objective, params=params)  # kept (lru_cache) where it was solved


def stance_holds(push: ValveStageResult, *, params: Params = DEFAULT) -> dict[str, float]:
    """The stance holds (chamber -> gauge Pa) of a gait pushing with ``push``: the home keyframe's
    rule for a tripod (:func:`tripod_holds`: ``[valve] hold_margin`` times the static need
    of a foot carrying half the weight, rounded up to ``[valve] hold_step_MPa``; the thigh caps the
    valve's minimum as a preload), each knee cap raised to the push's own need over its predicted
    stroke where that is more (:func:`valve_stage.push_knee_need_Pa`, no margin: the plan knows
    its loads; the paper's robot's 0.555 MPa, above the rule's 0.55), the same on every knee, as
    a landing tripod's knees become the next stance's. A hold above the valve's maximum raises
    :class:`ParameterError`."""
    v = params.valve
    holds = {k: p for k, p in tripod_holds(params=params).items() if p > 0.0}
    need = push_knee_need_Pa(push, params=params)
    knee = max(holds[f"{LEGS[0]}_shank_cap"], round_pressure(need, v.hold_step_Pa))
    if knee > v.p_max_Pa + LEVEL_TOL_PA:
        raise ParameterError("holding the stance knees through the push needs more than the valve's maximum pressure",
                             value=f"{need / MPA:.3f} MPa", allowed=f"<= {v.p_max_Pa / MPA:g} MPa",
                             hint="a slower push ([gait] stage_times_s) or a lighter trunk")
    return {k: (knee if "_shank_" in k else p) for k, p in holds.items()}


def _distinct(levels) -> tuple[float, ...]:
    """The levels, rising, those within :data:`LEVEL_TOL_PA` of each other as one setting: the
    highest of them, which serves them all."""
    out: list[float] = []
    for p in sorted(levels):
        if out and p - out[-1] <= LEVEL_TOL_PA:
            out[-1] = float(p)
        else:
            out.append(float(p))
    return tuple(out)


def _served(need: float, settings: tuple[float, ...]) -> int | None:
    """The lowest setting at or above ``need`` (its index), None if none is."""
    return next((i for i, p in enumerate(settings) if p >= need - LEVEL_TOL_PA), None)


def check_levels(levels_Pa, *, params: Params = DEFAULT) -> tuple[float, ...]:
    """The user's regulator settings (gauge Pa) as :func:`optimise_valve_gait` takes them: one to
    :data:`MAX_REGULATORS` finite numbers, each within the valve's ``[p_min_Pa, p_max_Pa]``; returned
    rising, those within :data:`LEVEL_TOL_PA` of each other as one. :class:`ParameterError` otherwise."""
    levels = tuple(levels_Pa)
    if not 1 <= len(levels) <= MAX_REGULATORS:
        raise ParameterError("wrong number of regulator settings", value=len(levels), allowed=f"1 to {MAX_REGULATORS}")
    lo, hi = params.valve.p_min_Pa, params.valve.p_max_Pa
    number = lambda p: isinstance(p, numbers.Real) and not isinstance(p, bool)  # noqa: E731
    bad = [p for p in levels if not (number(p) and lo <= p <= hi)]
    if bad:
        raise ParameterError("regulator setting outside the valve's range",
                             value=", ".join(f"{p / MPA:g} MPa" if number(p) else repr(p) for p in bad),
                             allowed=f"[{lo / MPA:g}, {hi / MPA:g}] MPa ([valve] p_min_MPa, p_max_MPa)")
    return _distinct(float(p) for p in levels)


def optimise_valve_gait(*, params: Params = DEFAULT, regulators: int | None = None, objective: Objective = "gas",
                        levels_Pa: tuple[float, ...] | None = None) -> ValveGait:
    """The gait's valve program on at most ``regulators`` shared settings (default ``[valve]
    regulators``) chosen to draw the least gas per step (module docstring), or on the user's
    ``levels_Pa`` (:func:`check_levels`; they are the regulators, so not with ``regulators``).
    Never raises for an infeasible gait: ``reason`` says which stage or hold and why."""
    if params.gait.push != "thigh":
        raise ParameterError("the valve-true gait pushes with the thigh alone", value=f'[gait] push = "{params.gait.push}"',
                             hint="the coordinated push runs in the paper's formulation (--formulation paper)")
    if levels_Pa is not None and regulators is not None:
        raise ParameterError("fixed regulator settings are the regulators: give their number or their settings, not both",
                             value=f"regulators={regulators}, levels_Pa={tuple(levels_Pa)}")
    fixed = check_levels(levels_Pa, params=params) if levels_Pa is not None else None
    regulators = params.valve.regulators if regulators is None else regulators
    if isinstance(regulators, bool) or not isinstance(regulators, int) or not 1 <= regulators <= MAX_REGULATORS:
        raise ParameterError("regulators out of range", value=regulators, allowed=f"an integer in [1, {MAX_REGULATORS}]")
    start = time.perf_counter()
    free = {a.stage: optimise_valve(a.stage, objective=objective, params=params) for a in ACTIONS if a.stage != 4}
    free[4] = push_of(objective=objective, params=params)
    passive = free[4].passive
    bad = [k for k, r in free.items() if not r.feasible]
    if bad:
        return ValveGait(False, "; ".join(f"stage {k}: {free[k].reason}" for k in bad), stages=free,
                         solve_time_s=time.perf_counter() - start, objective_kind=objective)
    needs = {k: r.program.regulators_Pa[0] for k, r in free.items()}
    try:
        holds = stance_holds(free[4], params=params)  # at the push's own optimum: a candidate
    except ParameterError as e:
        return ValveGait(False, str(e), stages=free, solve_time_s=time.perf_counter() - start,
                         objective_kind=objective)
    push_hold = holds.get(f"{TRIPOD_A[0]}_thigh_cap")
    def at(k: int, level: float, hold: float | None) -> ValveStageResult:
        """Stage k at ``level`` (the push also with the thigh cap hold it starts from), solved once
        per arguments (``optimise_valve`` keeps its results)."""
        hold = hold if k == 4 and push_hold is not None and abs(hold - push_hold) > LEVEL_TOL_PA else None
        if level == needs[k] and hold is None:
            return free[k]  # its own optimum; any other setting, however close, is solved at it exactly
        return optimise_valve(k, objective=objective, params=params, level_Pa=level, hold_Pa=hold,
                              passive=passive if k == 4 else (), mesh_first=free[k].mesh)

    def evaluate(settings: tuple[float, ...]) -> tuple[tuple[dict, dict] | None, str]:
        """The stages at ``settings`` and the holds they need, or None and why not."""
        missing = [f"hold {c} needs {p / MPA:.3f} MPa" for c, p in holds.items() if _served(p, settings) is None]
        missing += [f"stage {k} needs {p / MPA:.3f} MPa" for k, p in needs.items() if _served(p, settings) is None]
        if missing:
            return None, "no setting serves " + ", ".join(missing)
        level = {k: settings[_served(p, settings)] for k, p in needs.items()}
        hold = settings[_served(push_hold, settings)] if push_hold is not None else None
        # the cheap check first: a stroke too fast or too slow at its setting (the push also from
        # the thigh-cap hold the set gives it), simulated
        moved = [k for k in needs if level[k] != needs[k] or (k == 4 and hold is not None and hold != push_hold)]
        faults = [f"stage {k}: {why}" for k in moved
                  if (why := level_fault(k, level[k], params=params, hold_Pa=hold if k == 4 else None,
                                         passive=passive if k == 4 else ()))]
        if faults:
            return None, "; ".join(faults)
        chosen = {k: at(k, level[k], hold) for k in needs}
        failed = [f"stage {k} at {level[k] / MPA:.3f} MPa: {r.reason}" for k, r in chosen.items() if not r.feasible]
        if failed:
            return None, "; ".join(failed)
        # the push at its setting loads the knees as it does: their hold follows from it
        try:
            held = holds if chosen[4] is free[4] else stance_holds(chosen[4], params=params)
        except ParameterError as e:
            return None, str(e)
        short = [f"hold {c} needs {p / MPA:.3f} MPa" for c, p in held.items() if _served(p, settings) is None]
        return (None, "no setting serves " + ", ".join(short)) if short else ((chosen, held), "")

    if fixed is not None:
        sets = [fixed]
    else:
        # a superset of settings serves every stage and hold at the same or a lower one: no more gas,
        # and no stroke it makes infeasible (a lower level arrives later and slower, a lower hold
        # brakes the push less); so only the sets of the largest size need trying
        candidates = _distinct([*needs.values(), *holds.values()])
        size = min(regulators, len(candidates))
        sets = [s for s in itertools.combinations(candidates, size) if s[-1] == candidates[-1]]
    searched, best, reasons = [], None, []
    for settings in sets:
        answer, why = evaluate(settings)
        gas = step_gas_kg(answer[0]) if answer is not None else None
        searched.append((tuple(p / MPA for p in settings), gas * 1e3 if gas is not None else None, why))
        if answer is None:
            reasons.append(f"{[round(p / MPA, 3) for p in settings]} MPa: {why}")
        elif best is None or gas < best[0]:
            best = (gas, settings, answer)
    spent = time.perf_counter() - start
    if best is None:
        return ValveGait(False, "no set of settings serves the gait: " + "; ".join(reasons), stages=free,
                         candidates=tuple(searched), solve_time_s=spent, objective_kind=objective)
    gas, settings, (chosen, held) = best
    return ValveGait(True, "", settings, chosen, {k: _served(needs[k], settings) for k in needs},
                     {c: settings[_served(p, settings)] for c, p in held.items()}, gas, tuple(searched), spent, objective)
