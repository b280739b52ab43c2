"""The robustness study's tables (Markdown), as ``docs/robustness.md`` prints them, from the
summaries of :mod:`phr_sim.analysis.robustness`."""

from __future__ import annotations

import math

from phr_sim.analysis import robustness
from phr_sim.analysis.robustness import FACTORS, METRICS, Summary, metric
from phr_sim.report.doc_tables import table

#: The decimals each metric is printed with (in its unit of :data:`METRICS`).
_DIGITS = {"distance_per_step_m": 0, "heading_drift_deg": 2, "gas_per_m_kg": 1}


def _number(value: float, name: str) -> str:
    return "-" if not math.isfinite(value) else f"{value * METRICS[name][2]:.{_DIGITS[name]}f}"


def tables(summaries: dict[str, tuple[dict, Summary]], correlated: tuple[str, ...]) -> str:
    """Two Markdown tables of ``summaries`` (a row's label -> (its robot's nominal walk's row, its
    :class:`Summary`)): the counts and the spreads of every row, then each metric's rank correlation
    with each factor, of the rows ``correlated`` names."""
    head = ["robot", "cases", "failed", "fell", "stalled", "a regulator below the valve's minimum"]
    head += [f"{name} ({unit}): nominal / median [5 %, 95 %]" for name, unit, _ in METRICS.values()]
    rows = []
    for robot, (nom, s) in summaries.items():
        cells = [robot, str(s.cases), str(s.failed), str(s.fell), str(s.stalled), str(s.valve_min)]
        for m in METRICS:
            sp = s.spread[m]
            cells.append(f"{_number(metric(nom, m), m)} / {_number(sp.median, m)} [{_number(sp.p5, m)}, {_number(sp.p95, m)}]")
        rows.append(cells)
    corr_rows = []
    for robot in correlated:
        s = summaries[robot][1]
        for m, (name, _, _) in METRICS.items():
            corr_rows.append([robot, name] + [_rho(s.rank_correlation[f][m]) if f in s.rank_correlation else "-"
                                              for f in FACTORS])
    return table(head, rows) + "\n" + table(["robot", "measure"] + list(FACTORS.values()), corr_rows)


def study_tables(studies: dict[str, tuple[list[dict], dict]], controls: dict[str, tuple[list[dict], dict]]) -> str:
    """docs/robustness.md's tables of ``studies`` and ``controls`` (label -> (its sweep's rows, its
    nominal walk's row); :func:`phr_sim.analysis.robustness.summaries`), the rank correlations of
    every row but the controls (:data:`phr_sim.analysis.robustness.CONTROLS`)."""
    rows = robustness.summaries(studies, controls)
    return tables(rows, tuple(label for label in rows if label not in robustness.CONTROLS))


def _rho(value: float) -> str:
    return "-" if not math.isfinite(value) else f"{value:+.2f}"
