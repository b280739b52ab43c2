"""The gait's valve program: the four valve-true stages (:mod:`phr_sim.optimal.valve_stage`) on
``n`` shared regulators (issue 15; ``docs/gpm.md``, "The gait's valve program").

Every driven chamber of the gait connects, per action, to one of the ``n`` supply levels (the
paper's "at least two gas pressure stages", Sec. 7), and so do the stance holds
(:func:`stance_holds`: the tripod rule, the knees raised to what the planned push asks of them).
Which level serves which stage is a discrete choice; it is searched exactly, not relaxed. Each
stage starts from the charge the walk's program leaves in its braking chamber
(:func:`valve_stage.brake_charge_Pa`): the push from the stance thigh caps' hold, the shank lift
from the knees' hold, the thigh swing and the shank lower from the swinging leg's hold on the
lowest setting.

1. each stage is solved with its level free (:func:`valve_stage.optimise_valve`): ``L_k``, the
   lowest level whose stroke reaches its stop in time at a permitted impact speed (the shank lift
   from the free push's knee hold, the others from the least charge a gait can leave), and its gas;
2. a stage served by a level above ``L_k`` draws more gas (the chamber fills to a higher density;
   the gas objective is monotone in the level), and a hold needs at least its pressure, so an
   optimal set of settings is drawn from the candidates ``{L_k} U {holds}`` (any setting between
   two candidates can be lowered to the candidate below it without a loss) and holds the largest;
3. adding a setting to a set serves every stage and hold at the same or a lower one: no more gas,
   and no stroke made infeasible (a lower level arrives later but within the time its ``L_k``
   met, and slower; a lower hold brakes the next stroke less), so only the sets of ``min(n,
   #candidates)`` settings are enumerated;
4. each set is planned by the stages' simulations (:func:`valve_stage.simulated_stage`, no NLP): the
   push on the lowest setting at or above ``L_4`` at which it meets its limits from its start, the
   knees' hold from the push at that setting (a push served above ``L_4`` loads them more), which
   must be served too, then each swing stage likewise from its start; with the level fixed a stroke
   is determined, so its simulation is the NLP's answer to the collocation's error (a stroke too
   fast for ``[gait] max_impact_m_s`` or too slow is shown infeasible there);
5. best first: the sets are planned in the order of a lower bound of their gas (the push at its
   setting plus each swing stage at its own optimum) until the least planned gas is below the next
   bound, and the least planned set is solved (each stage not at its own optimum by its NLP at the
   set's level), the next one if a stage does not solve.

With ``levels_Pa`` the user fixes the settings instead (``--levels-MPa`` of ``phr optimise
--formulation valve --gait``, ``phr walk`` and ``phr run``; :func:`check_levels`); a stage or hold
no setting can serve is reported infeasible with what it needs.

Gas per step: the swing stages' gas per cylinder times the tripod's three legs, plus the push
(three cylinders, counted by its stage), plus the landing knees' charge from the shank lower's end
to their hold (:func:`knee_charge_kg`), the one hold the program fills every step; what goes on
filling after an action's end is left out (:mod:`phr_sim.gait.gas` counts it: 0.2 % of a step on
the closed-gait design).
"""

from __future__ import annotations

import functools
import heapq
import itertools
import math
import numbers
import time
from dataclasses import dataclass, field

from phr_sim.errors import ParameterError
from phr_sim.optimal.valve_stage import (Objective, SimulatedStage, ValveStageResult, charge_gas_kg, optimise_valve,
                                         push_knee_need_Pa, push_slip, simulated_push_slip, simulated_stage)
from phr_sim.params import DEFAULT, LEVEL_TOL_PA, MAX_REGULATORS, MPA, Params
from phr_sim.robot.actions import ACTIONS, TRIPOD_A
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
    candidates: tuple = ()  # ((settings in MPa), gas per step in g by its plan or None, why not), as searched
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
    return _step_gas({k: r.gas_kg for k, r in stages.items()})


def _step_gas(gas: dict[int, float]) -> float:
    """:func:`step_gas_kg` of each stage's gas (kg, per stage number)."""
    return sum(g * (len(TRIPOD_A) if ACTIONS[k - 1].tripod == "swing" else 1) for k, g in gas.items())


def knee_charge_kg(x_end, knee_hold_Pa: float, *, params: Params = DEFAULT) -> float:
    """Gas drawn per step (kg) to charge the landing tripod's knee caps from the shank lower's end
    state ``x_end`` (stage 3's ``[theta, omega, p_d, m_d, p_b, m_b]``) to the stance hold
    ``knee_hold_Pa`` (:func:`valve_stage.charge_gas_kg`, times the tripod's legs): the one hold the
    gait's program fills every step (the others hold a chamber at the level its stroke left or
    vent it)."""
    return len(TRIPOD_A) * charge_gas_kg(3, x_end, knee_hold_Pa, params=params)


#: The stance hold chambers the search reads: a thigh cap (the push's start) and a knee cap (the lift's).
_THIGH, _KNEE = f"{TRIPOD_A[0]}_thigh_cap", f"{TRIPOD_A[0]}_shank_cap"


#: The push's kinds in the order they are tried (:func:`push_of`): every leg pushing; then the
#: tripod's front leg left out (its foot carries the least load on the paper's rectangle).
PUSH_KINDS = ((), ("f",))


def push_of(*, objective: Objective = "gas", params: Params = DEFAULT) -> ValveStageResult:
    """The gait's push (stage 4, its level free): the first of :data:`PUSH_KINDS` whose pushing
    feet stay planted (:func:`valve_stage.simulated_push_slip` before its NLP, then
    :func:`valve_stage.push_slip` of the answer), else every leg pushing, feasible or not (its
    slip is then for :func:`push_slip` to tell: the twin shows it). Every leg pushing
    is the one-angle model's own case (the closed-gait design: 0.15 % of its range against the
    twin; leaving its front leg out would draw 10 % less gas for the push and agree to 1.1 %,
    docs/gpm.md); a leg is left out where the whole tripod's push cannot keep its feet planted
    (the paper's robot: its front foot lifts, 27.9 % against the twin; without it 2.3 %)."""
    for kind in PUSH_KINDS:
        # the simulation at the level the budget needs tells which kind to solve
        if simulated_push_slip(kind, params=params):
            continue
        res = optimise_valve(4, objective=objective, params=params, passive=kind)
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
    return _holds_for(push_knee_need_Pa(push, params=params), params=params)


def _holds_for(need: float, *, params: Params) -> dict[str, float]:
    """:func:`stance_holds` of a push whose knees need ``need`` (gauge Pa)."""
    v = params.valve
    holds = {k: p for k, p in tripod_holds(params=params).items() if p > 0.0}
    knee = max(holds[_KNEE], round_pressure(need, v.hold_step_Pa))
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


def _unserved(needs: dict, settings: tuple[float, ...], what: str) -> list[str]:
    """What of ``needs`` (name -> gauge Pa) no setting serves, each ``"<what> <name> needs P MPa"``."""
    return [f"{what} {name} needs {p / MPA:.3f} MPa" for name, p in needs.items() if _served(p, settings) is None]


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


@dataclass(frozen=True, eq=False)
class _Search:
    """The search over sets of settings (module docstring, steps 4 and 5), from each stage's own
    optimum (``free``) and the holds of the free push."""

    free: dict
    holds: dict
    objective: str
    params: Params

    @functools.cached_property
    def needs(self) -> dict[int, float]:
        """Each stage's own optimum's level, ``L_k``."""
        return {k: r.program.regulators_Pa[0] for k, r in self.free.items()}

    @property
    def passive(self) -> tuple[str, ...]:
        return self.free[4].passive

    def own(self, k: int, level: float, brake: float) -> bool:
        """Is stage k at ``level`` from ``brake`` its own optimum (solved already)?"""
        r = self.free[k]
        return level == r.program.regulators_Pa[0] and abs(brake - r.brake_start_Pa) <= LEVEL_TOL_PA

    def simulated(self, k: int, level: float, brake: float) -> SimulatedStage:
        return simulated_stage(k, level, params=self.params, hold_Pa=self.free[k].hold_Pa if self.own(k, level, brake) else brake,
                               passive=self.passive if k == 4 else ())

    def served(self, k: int, settings: tuple[float, ...], brake: float) -> tuple[float | None, SimulatedStage | str]:
        """Stage k's level among ``settings``: the lowest at or above its own optimum's at which its
        simulation from ``brake`` meets the stage's limits (its start may be more charged than its
        optimum's), and that simulation; or None and why not."""
        need = self.needs[k]
        first = _served(need, settings)
        if first is None:
            return None, f"no setting serves stage {k}: it needs {need / MPA:.3f} MPa"
        for level in settings[first:]:
            sim = self.simulated(k, level, brake)
            if not sim.fault:
                return level, sim
        return None, f"stage {k}: {sim.fault}"

    def push_start(self, settings: tuple[float, ...]) -> float:
        """The push's braking start on ``settings``: the stance thigh caps' hold on the setting that
        serves it (every setting does: the hold is the valve's minimum)."""
        return settings[_served(self.holds[_THIGH], settings)]

    def plan(self, settings: tuple[float, ...]) -> tuple[tuple[dict, dict, float] | None, str]:
        """The gait on ``settings`` by the stages' simulations: each stage's (level, braking start),
        the holds and the gas per step; or None and why not. The push runs from the stance thigh
        caps' hold, the knees' hold follows from the push at its setting (a push served above its
        own level loads them more), the shank lift runs from that knee hold, the thigh swing and the
        shank lower from the swinging leg's hold at the lowest setting: what
        :func:`phr_sim.gait.layout.gait_program` leaves in each braking chamber."""
        missing = _unserved(self.holds, settings, "hold") + _unserved(self.needs, settings, "stage")
        if missing:
            return None, "no setting serves " + ", ".join(missing)
        starts = {4: self.push_start(settings)}
        level, sim = self.served(4, settings, starts[4])
        if level is None:
            return None, sim
        try:
            held = self.holds if self.own(4, level, starts[4]) else _holds_for(sim.knee_need_Pa, params=self.params)
        except ParameterError as e:
            return None, str(e)
        short = _unserved(held, settings, "hold")
        if short:
            return None, "no setting serves " + ", ".join(short)
        stages, sims = {4: (level, starts[4])}, {4: sim}
        knee = settings[_served(held[_KNEE], settings)]
        starts |= {1: knee, 2: settings[0], 3: settings[0]}
        for k in (1, 2, 3):
            level, sims[k] = self.served(k, settings, starts[k])
            if level is None:
                return None, sims[k]
            stages[k] = (level, starts[k])
        gas = _step_gas({k: sim.gas_kg for k, sim in sims.items()}) + knee_charge_kg(sims[3].end_state, knee, params=self.params)
        return (dict(sorted(stages.items())), held, gas), ""

    def solved(self, stages: dict) -> tuple[dict | None, str]:
        """The plan's stages solved (their own optima as they were), or None and why not."""
        chosen = {}
        for k, (level, brake) in stages.items():
            chosen[k] = self.free[k] if self.own(k, level, brake) else optimise_valve(
                k, objective=self.objective, params=self.params, level_Pa=level, hold_Pa=brake,
                passive=self.passive if k == 4 else (), mesh_first=self.free[k].mesh)
            if not chosen[k].feasible:
                return None, f"stage {k} at {level / MPA:.3f} MPa: {chosen[k].reason}"
        return chosen, ""

    def best_first(self, sets: list[tuple[float, ...]]) -> tuple[tuple | None, tuple, list[str]]:
        """The least-gas set of ``sets`` whose stages solve: ``(settings, stages, holds)`` or None,
        every set as searched (settings in MPa, planned gas in g or None, why not) and the reasons.
        A set's step gas is at least its push's at the setting that serves it plus every swing
        stage's at its own optimum (each from the least charged start a gait can give it), so the
        sets are planned in the order of that bound until the least planned gas is below the next
        bound; then the least planned set is solved, the next if its stages do not."""
        floor = _step_gas({k: self.simulated(k, self.needs[k], self.free[k].brake_start_Pa).gas_kg for k in (1, 2, 3)})

        def bound(settings: tuple[float, ...]) -> float:
            level, sim = self.served(4, settings, self.push_start(settings))
            return floor + (sim.gas_kg if level is not None else 0.0)

        order = sorted(((bound(s), s) for s in sets), key=lambda b: b[0])
        plans, outcome, reasons, best, i = [], {}, [], None, 0
        while best is None and (plans or i < len(order)):
            while i < len(order) and (not plans or order[i][0] < plans[0][0]):
                settings = order[i][1]
                i += 1
                planned, why = self.plan(settings)
                outcome[settings] = (planned[2] if planned else None, why)
                if planned is None:
                    reasons.append(f"{[round(p / MPA, 3) for p in settings]} MPa: {why}")
                else:
                    heapq.heappush(plans, (planned[2], settings, planned))
            if not plans:
                break
            _, settings, (stages, held, _) = heapq.heappop(plans)
            chosen, why = self.solved(stages)
            if chosen is not None:
                best = (settings, chosen, held)  # the holds the plan served, the shank lift's start among them
            else:
                outcome[settings] = (outcome[settings][0], why)
                reasons.append(f"{[round(p / MPA, 3) for p in settings]} MPa: {why}")
        searched = tuple((tuple(p / MPA for p in s), outcome[s][0] * 1e3 if outcome[s][0] is not None else None, outcome[s][1])
                         if s in outcome else (tuple(p / MPA for p in s), None, f"not planned: at least {b * 1e3:.4f} g a step")
                         for b, s in order)
        return best, searched, reasons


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
    free = {4: push_of(objective=objective, params=params)}
    try:
        holds = stance_holds(free[4], params=params) if free[4].feasible else {}  # at the push's own optimum: a candidate
    except ParameterError as e:
        return ValveGait(False, str(e), stages=free, solve_time_s=time.perf_counter() - start,
                         objective_kind=objective)
    # the shank lift starts from the knee cap's stance hold: the free push's, as a candidate
    free |= {a.stage: optimise_valve(a.stage, objective=objective, params=params,
                                     hold_Pa=holds.get(_KNEE) if a.stage == 1 else None)
             for a in ACTIONS if a.stage != 4}
    free = dict(sorted(free.items()))
    bad = [k for k, r in free.items() if not r.feasible]
    if bad:
        return ValveGait(False, "; ".join(f"stage {k}: {free[k].reason}" for k in bad), stages=free,
                         solve_time_s=time.perf_counter() - start, objective_kind=objective)
    search = _Search(free, holds, objective, params)
    if fixed is not None:
        sets = [fixed]
    else:
        # a superset of settings serves every stage and hold at the same or a lower one: no more gas,
        # and no stroke it makes infeasible (a lower level arrives later and slower, a lower hold
        # brakes the push less); so only the sets of the largest size need trying
        candidates = _distinct([*search.needs.values(), *holds.values()])
        size = min(regulators, len(candidates))
        sets = [s for s in itertools.combinations(candidates, size) if s[-1] == candidates[-1]]
    best, searched, reasons = search.best_first(sets)
    spent = time.perf_counter() - start
    if best is None:
        return ValveGait(False, "no set of settings serves the gait: " + "; ".join(reasons), stages=free,
                         candidates=searched, solve_time_s=spent, objective_kind=objective)
    settings, chosen, held = best
    holds_at = {c: settings[_served(p, settings)] for c, p in held.items()}
    gas = step_gas_kg(chosen) + knee_charge_kg(chosen[3].state(chosen[3].tf_s)[:, 0], holds_at[_KNEE], params=params)
    return ValveGait(True, "", settings, chosen, {k: _served(r.program.regulators_Pa[0], settings) for k, r in chosen.items()},
                     holds_at, gas, searched, spent, objective)
