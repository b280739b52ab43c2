"""The robustness study's tables (Markdown), as ``docs/robustness.md`` prints them, from the
summaries of :mod:`phr_sim.analysis.robustness`."""

from __future__ import annotations

import math

from phr_sim.analysis.robustness import FACTORS, METRICS, Summary, metric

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
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for robot, (nom, s) in summaries.items():
        cells = [robot, str(s.cases), str(s.failed), str(s.fell), str(s.stalled), str(s.valve_min)]
        for m in METRICS:
            sp = s.spread[m]
            cells.append(f"{_number(metric(nom, m), m)} / {_number(sp.median, m)} [{_number(sp.p5, m)}, {_number(sp.p95, m)}]")
        lines.append("| " + " | ".join(cells) + " |")
    corr_head = ["robot", "measure"] + list(FACTORS.values())
    lines += ["", "| " + " | ".join(corr_head) + " |", "|" + "---|" * len(corr_head)]
    for robot in correlated:
        s = summaries[robot][1]
        for m, (name, _, _) in METRICS.items():
            cells = [robot, name] + [_rho(s.rank_correlation[f][m]) if f in s.rank_correlation else "-" for f in FACTORS]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _rho(value: float) -> str:
    return "-" if not math.isfinite(value) else f"{value:+.2f}"
