"""The open-loop gait's robustness (``docs/robustness.md``): what a ``phr sweep`` of perturbed
twins running one nominal program says.

A study is a sweep spec with ``plan = "nominal"`` (:mod:`phr_sim.analysis.sweep`): the valve program
is planned once for the nominal robot, and each case perturbs the floor's friction, the trunk's
mass and the hardware's errors (regulator outlets, valve switch instants) of the twin that runs it.
:func:`summarise` reduces the sweep's rows (its Parquet table, one dict per case) to the counts of
failures and falls, the spread of distance per step, heading drift and gas per metre, and the rank
correlation of each with each perturbed factor; :func:`nominal` walks the unperturbed robot for
comparison. Pure apart from the walk.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from phr_sim.analysis import sweep

#: The perturbed factors of a robustness study: sweep key -> how tables and plots name it.
FACTORS = {"foot.friction": "floor friction", "trunk.mass_kg": "trunk mass (kg)",
           "valve.level_error_std_MPa": "regulator error std (MPa)", "valve.switch_jitter_std_ms": "switch jitter std (ms)"}
#: The walk's measures a study reports: output column -> (name, the unit it is printed in, the factor
#: from SI to it); heading drift as its magnitude.
METRICS = {"distance_per_step_m": ("distance per step", "mm", 1e3), "heading_drift_deg": ("heading drift, absolute", "deg", 1.0),
           "gas_per_m_kg": ("gas per metre", "g/m", 1e3)}
#: docs/robustness.md's robots and the file stem of each one's study (``docs/studies/<stem>.toml``, its
#: sweep's table ``<stem>.parquet`` beside it); then the controls (the floor's friction within 1e-4
#: of nominal, nothing else perturbed).
ROBOTS = {"paper's robot": "robustness-paper", "paper's robot, coordinated push": "robustness-paper-coordinated",
          "closed-gait design": "robustness-closed-gait"}
CONTROLS = {"paper's robot, control": "robustness-paper-control",
            "paper's robot, coordinated push, control": "robustness-paper-coordinated-control",
            "closed-gait design, control": "robustness-closed-gait-control"}
#: The quantiles a spread reports (5th, 50th, 95th percentile).
QUANTILES = (0.05, 0.5, 0.95)


@dataclass(frozen=True)
class Spread:
    """The 5th, 50th and 95th percentile of a measure over the cases that have it (``n`` of them)."""

    p5: float
    median: float
    p95: float
    n: int


@dataclass(frozen=True)
class Summary:
    """A robustness sweep in numbers: ``cases`` in all; ``failed``, the cases the twin could not
    finish (their ``error``); ``fell``, the finished walks that fell (:func:`acceptance.fell`);
    ``stalled``, those that advanced too little for a gas per metre (below
    ``acceptance.MIN_STEP_FRACTION`` of the kinematic step); ``valve_min``, those in which a
    regulator delivered below the valve's minimum (so the valves on it did not act); the spread of
    each of :data:`METRICS` over the finished walks; and Spearman's rank correlation of each metric
    with each factor the sweep perturbs."""

    cases: int
    failed: int
    fell: int
    stalled: int
    valve_min: int
    spread: dict[str, Spread]
    rank_correlation: dict[str, dict[str, float]]  # factor (of FACTORS, where perturbed) -> metric -> rho


def metric(row: dict, name: str) -> float:
    """A case's value of one of :data:`METRICS` (NaN where the case has none)."""
    value = row.get(name)
    if value is None:
        return math.nan
    return abs(value) if name == "heading_drift_deg" else float(value)


def spearman(x, y) -> float:
    """Spearman's rank correlation of ``x`` and ``y`` over the pairs where both are finite (NaN
    with fewer than three, or where either is constant)."""
    from scipy.stats import spearmanr

    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    keep = np.isfinite(x) & np.isfinite(y)
    if keep.sum() < 3 or np.ptp(x[keep]) == 0.0 or np.ptp(y[keep]) == 0.0:
        return math.nan
    return float(spearmanr(x[keep], y[keep]).statistic)


def _spread(values: np.ndarray) -> Spread:
    v = values[np.isfinite(values)]
    if v.size == 0:
        return Spread(math.nan, math.nan, math.nan, 0)
    p5, median, p95 = (float(q) for q in np.quantile(v, QUANTILES))
    return Spread(p5, median, p95, int(v.size))


def summarise(rows: list[dict]) -> Summary:
    """The :class:`Summary` of a robustness sweep's rows (one dict per case, as its Parquet table)."""
    finished = [r for r in rows if r.get("error") is None]
    values = {m: np.array([metric(r, m) for r in finished]) for m in METRICS}
    correlation = {f: {m: spearman([r[f] for r in finished], values[m]) for m in METRICS} for f in FACTORS
                   if all(f in r for r in rows)}
    return Summary(
        cases=len(rows), failed=len(rows) - len(finished), fell=sum(bool(r["fell"]) for r in finished),
        stalled=sum(r.get("gas_per_m_kg") is None for r in finished),
        valve_min=sum(r["regulators_below_valve_min"] > 0 for r in finished),
        spread={m: _spread(v) for m, v in values.items()}, rank_correlation=correlation,
    )


def summaries(studies: dict[str, tuple[list[dict], dict]], controls: dict[str, tuple[list[dict], dict]]
              ) -> dict[str, tuple[dict, Summary]]:
    """The rows of a study's tables (label -> (the robot's nominal walk's row, the :class:`Summary`)):
    each of ``studies`` (label -> (its sweep's rows, its nominal walk's row)); after it, where a
    regulator fell below the valve's minimum in some of its cases, those cases and the others apart
    (labelled so); then each of ``controls`` (the same form)."""
    out = {}
    for label, (rows, nom) in studies.items():
        out[label] = nom, summarise(rows)
        if out[label][1].valve_min:
            for below, name in ((True, "a regulator below"), (False, "every regulator at or above")):
                part = [r for r in rows if (r["regulators_below_valve_min"] > 0) == below]
                out[f"{label}, {name} the valve's minimum"] = nom, summarise(part)
    for label, (rows, nom) in controls.items():
        out[label] = nom, summarise(rows)
    return out


def read_table(path: str | Path) -> list[dict]:
    """A sweep's Parquet table as one dict per case."""
    import pyarrow.parquet as pq

    return pq.read_table(path).to_pylist()


def nominal(spec: sweep.Spec) -> dict:
    """The unperturbed robot of a study's ``spec`` walked as each case is (:func:`sweep.walk_case`):
    its row of outputs."""
    from phr_sim.optimal.stages import optimise_gait

    base = sweep.base_params(spec)
    return sweep.walk_case(optimise_gait(base), spec.steps, spec.chamber, params=base)
