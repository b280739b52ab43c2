"""``phr paper``'s report: every row of :mod:`phr_sim.analysis.paper` with the MuJoCo overlays,
replays and figures, written as ``reproduction.md`` and PNG files.
"""

from __future__ import annotations

import math
import os
import textwrap
from pathlib import Path
from typing import Callable

import numpy as np

from phr_sim.analysis import acceptance, sec6
from phr_sim.analysis.claims import CLAIMS_PAPER, SECTION_ORDER
from phr_sim.analysis.paper import (
    FORMULATIONS,
    Report,
    _body_rows,
    _claim_rows,
    _conclusion_rows,
    _from_sec6,
    _parameter_rows,
    _sec6_extra_rows,
    _stage7_rows,
    _stage_results,
    _walk,
)
from phr_sim.analysis.verdict import Row
from phr_sim.errors import PhrError
from phr_sim.params import DEFAULT, MPA, Params
from phr_sim.report import figures as report_figures
from phr_sim.robot import kinematics
from phr_sim.twin import stage as twin_stage
from phr_sim.twin.kinematic_sweeps import (
    TWIN_LOCK_TIMECONST_S,
    TWIN_TIMESTEP_S,
    kinematic_sweeps,
)

FIG_DIR = "reproduction"


MARKDOWN = "reproduction.md"


def _joined(parts):
    """Curves of consecutive parts joined into one, NaN between them (one legend entry)."""
    xs, ys = [], []
    for x, y in parts:
        xs += [np.asarray(x, float), [np.nan]]
        ys += [np.asarray(y, float), [np.nan]]
    return np.concatenate(xs[:-1]), np.concatenate(ys[:-1])


def _overlay(sweeps) -> dict:
    """The twin's curves for figures.kinematics_figures, on the time axis of its swing sequence."""
    swing = ("shank_lift", "thigh_swing", "shank_lower")
    offsets, t0 = {}, 0.0
    for name in swing:
        offsets[name] = t0
        t0 += float(sweeps[name]["t"][-1])
    label = "MuJoCo twin (stroke driven along l(t))"
    # figures.kinematics_figures draws overlays with the next colour of the cycle; Figs. 9-13 give
    # their own curves explicit colours, so a blank first overlay moves the twin's off tab:blue.
    skip = ("_skip", [], [])

    def series(fn):
        return _joined((offsets[k] + sweeps[k]["t"], fn(sweeps[k])) for k in swing)

    tube_rate = lambda s: np.gradient(s["tube"], s["t"])  # noqa: E731
    foot = _joined((1e3 * sweeps[k]["foot"][:, 0], 1e3 * sweeps[k]["foot"][:, 1]) for k in swing)
    push = sweeps["thigh_push"]
    hip = -1e3 * push["foot"]
    v = np.gradient(-push["foot"], push["t"], axis=0)
    return {
        9: [skip, (f"foot, {label}", *foot)],
        10: [skip, (label, *series(lambda s: np.degrees(s["theta"])))],
        11: [skip, (label, *series(lambda s: np.degrees(kinematics.cylinder_inclination(s["tube"]))))],
        12: [skip, (label, *series(lambda s: s["omega"]))],
        13: [skip, (f"{label}, d(tube angle)/dt", *series(tube_rate))],
        16: [(label, hip[:, 0], hip[:, 1])],
        17: [(f"x, {label}", push["t"], v[:, 0]), (f"y, {label}", push["t"], v[:, 1])],
    }


def _stage_figures(results, replays, out: Path) -> dict[str, str]:
    import matplotlib.pyplot as plt

    files = {}
    for n in (1, 2, 3, 4):
        fig, axes = plt.subplots(3, len(FORMULATIONS), figsize=(14.5, 8.6), sharex="col")
        st = results[FORMULATIONS[0]][n].stage
        fig.suptitle(f"{report_figures.PAPER_FIGURE[n]}: stage {n}, {st.name}: optimiser (GPM, solid) and MuJoCo replay (dashed)")
        for j, key in enumerate(FORMULATIONS):
            r = results[key][n]
            a, b, c = axes[:, j]
            a.set_title(f"{key[0]}, {key[1]}-acting" + (f": tf = {r.tf_s:.3g} s" if r.feasible else ": infeasible"), fontsize=9)
            if not r.feasible:
                a.text(0.02, 0.5, textwrap.fill(r.reason, 55), transform=a.transAxes, fontsize=7, va="center")
            else:
                s = r.samples
                a.plot(s["t"], s["theta"], label="optimiser")
                b.plot(s["t"], s["omega"], label="optimiser")
                t_nodes = r.solution.t[1:-1]
                c.plot(s["t"], r.pressure(s["t"]) / MPA, label="optimiser, polynomial (eq. 50)")
                c.plot(t_nodes, s["p_Pa"] / MPA, "o", ms=3, color="tab:blue", label="optimiser, Legendre-Gauss nodes")
                rep = replays.get((key, n))
                if rep is not None:
                    a.plot(rep.t, rep.theta, "--", color="tab:orange", label="MuJoCo replay")
                    b.plot(rep.t, np.gradient(rep.theta, rep.t), "--", color="tab:orange", label="MuJoCo replay")
                    sched = rep.schedule
                    c.step(sched.switch_times, np.append(sched.levels, sched.levels[-1]) / MPA, where="post", ls="--",
                           color="tab:orange", label="MuJoCo replay: valve command")
                a.axhline(st.theta_end, color="grey", ls=":", lw=0.8, label="end of stroke (stop)")
                for bound in r.p_bounds_Pa:
                    c.axhline(bound / MPA, color="grey", ls=":", lw=0.8)
            a.set_ylabel(f"{st.joint} angle (rad)")
            b.set_ylabel("angular velocity (rad/s)")
            drive = f"{st.drive}-side" if key[1] == "single" else f"net ({st.drive}-side +)"
            c.set_ylabel(f"{drive} pressure (MPa)")
            c.set_xlabel("time (s)")
            for ax in (a, b, c):
                ax.grid(alpha=0.3)
            if r.feasible:
                a.legend(fontsize=7)
                c.legend(fontsize=7)
        fig.tight_layout()
        path = out / f"fig{18 + n}_stage{n}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        files[report_figures.PAPER_FIGURE[n]] = str(path)
    return files


def _range_figure(corrections, walk: dict | None, out: Path) -> str:
    import matplotlib.pyplot as plt

    labels = [f"{i + 1}. {c.key}" for i, c in enumerate(corrections)]
    values = [c.range_m for c in corrections]
    colors = ["tab:red"] + ["tab:blue"] * (len(corrections) - 1)
    texts = [f"{v:.0f} m" for v in values]
    if walk is not None:
        labels.append(f"simulated walk ({walk['steps']} steps)")
        rng = walk.get("range_m")
        values.append(0.0 if rng is None else rng)
        texts.append(f"{rng:.0f} m" if rng is not None else
                     f"no range: the twin walked {walk['distance_m'] * 1e3:.0f} mm in {walk['steps']} steps")
        colors.append("tab:green")
    fig, ax = plt.subplots(figsize=(7.6, 4.6))
    y = np.arange(len(values))[::-1]
    ax.barh(y, values, color=colors)
    ax.set_yticks(y, labels, fontsize=8)
    for yy, v, text in zip(y, values, texts):
        ax.text(v + 5, yy, text, va="center", fontsize=8)
    ax.axvline(600, color="grey", ls=":", lw=0.8, label="paper: 600 m")
    ax.set_xlabel("cruising range on one 8 L x 15 MPa bottle (m)")
    ax.set_title("Sec. 7, conclusion 3: cruising range, the paper's count corrected step by step", fontsize=10)
    ax.set_xlim(0, 700)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    path = out / "cruise_range.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)


def build(out_dir: str | os.PathLike, *, params: Params = DEFAULT, simulate: bool = True,
          progress: Callable[[float, float], None] | None = None) -> Report:
    """Every row and figure of the report; figures go to ``out_dir/reproduction/``.

    ``simulate=False`` leaves MuJoCo out (no twin overlays, replays or simulated walk).
    ``progress(t, duration)`` follows the simulated walk frame by frame.
    """
    out = Path(out_dir)
    fig_dir = report_figures.check_output_dir(out / FIG_DIR)
    for old in fig_dir.glob("*.png"):
        old.unlink()
    results = _stage_results(params=params)
    walk, walk_reason = (_walk(params=params, results=results[("paper", "single")], progress=progress) if simulate else (None, "no simulated walk (simulate=False)"))
    rows = _parameter_rows(params=params) + [_from_sec6(r) for r in sec6.rows(params=params)] + _sec6_extra_rows(params=params)
    rows += _stage7_rows(params=params, results=results) + _body_rows(params=params) + _claim_rows(params=params, results=results)
    conclusion, corrections = _conclusion_rows(params=params, results=results, walk=walk, walk_reason=walk_reason)
    rows += conclusion
    order = {c.quantity + "|" + c.section: i for i, c in enumerate(CLAIMS_PAPER)}
    rows.sort(key=lambda r: order.get(r.quantity + "|" + r.section, len(order)))
    report = Report(rows, {}, str(out), corrections=corrections, walk=walk)
    overlay, replays = None, {}
    if simulate:

        sweeps = kinematic_sweeps(params=params)
        overlay = _overlay(sweeps)
        for name, s in sweeps.items():
            report.twin_tracking.append((name, float(np.degrees(np.max(np.abs(s["theta"] - s["ref"].theta1)))),
                                         float(np.degrees(np.max(np.abs(s["tube"] - s["ref"].theta2))))))
        for key in FORMULATIONS:
            for n, r in results[key].items():
                if not r.feasible:
                    continue
                try:
                    rep = twin_stage.stage_replay(r, params=params)
                except PhrError as exc:
                    report.notes.append(f"stage {n} ({key[0]}, {key[1]}): no replay ({exc})")
                    continue
                replays[(key, n)] = rep
                report.replays.append({"stage": n, "formulation": key[0], "actuation": key[1], "tf_s": r.tf_s,
                                       "p_mean_MPa": r.mean_pressure_Pa / MPA, "omega_end_rad_s": r.omega_end(),
                                       **acceptance.stage_metrics(rep)})
    report.figures.update(report_figures.kinematics_figures(fig_dir, params=params, overlay=overlay))
    report.figures.update(_stage_figures(results, replays, fig_dir))
    report.figures["Sec. 7, conclusion 3"] = _range_figure(corrections, walk, fig_dir)
    return report


def number_text(x: float, digits: int = 5) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    if x == 0:
        return "0"
    return f"{x:.{digits}g}"


def _tol(r: Row) -> str:
    if r.bound == "upper":
        return f"<= paper + {number_text(r.tolerance, 3)}" if r.tolerance else "<= paper"
    if r.bound == "lower":
        return f">= paper - {number_text(r.tolerance, 3)}" if r.tolerance else ">= paper"
    return f"+-{number_text(r.tolerance, 3)}"


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def markdown(report: Report) -> str:
    """The report as Markdown, figures linked relative to the report's folder."""
    counts = report.counts()
    inputs = sum(r.reason.startswith("model input") for r in report.rows)
    lines = [
        "# Paper reproduction report",
        "",
        "Generated by `phr paper --out docs` (`phr_sim/report/paper_report.py`; `python scripts/reproduce_paper.py` does the "
        "same). Do not edit by hand: `tests/report/test_paper_report.py` fails when this copy is stale.",
        "",
        f"Every number the paper prints in Secs. 6 and 7 is one row below ({len(report.rows)} rows, "
        f"{len(CLAIMS_PAPER)} claims in `claims.CLAIMS_PAPER`), in the unit the paper prints, beside ours. "
        "Verdicts: **reproduced** (ours within the row's tolerance: half a unit of the paper's last printed digit "
        "unless the row states another; for a bound, ours on its side), **paper rounding** (within what the paper's "
        "rounded parameters or plot reading explain, the tolerance in the row), **paper error** (the paper's number "
        "is wrong; the reason says how), **not reproduced**. Angles are the paper's signed Sec. 6 angles; Sec. 7 "
        "prints magnitudes (`docs/conventions.md`).",
        "",
        "| verdict | rows |",
        "|---|---|",
        *(f"| {v} | {n} |" for v, n in counts.items()),
        f"| total | {len(report.rows)} (of which {inputs} model inputs taken as printed) |",
        "",
    ]
    groups: dict[str, list[Row]] = {}
    for r in report.rows:
        groups.setdefault(r.section, []).append(r)
    sections = [s for s in SECTION_ORDER if s in groups or s.split(", ")[-1] in report.figures]
    sections += [s for s in groups if s not in sections]
    current = None
    for sec in sections:
        head = sec.split(",")[0]
        if head != current:
            current = head
            title = {"Sec. 6": "Sec. 6: the kinematics analysis", "Sec. 7": "Sec. 7: the optimal control analysis"}[head]
            lines += [f"## {title}", ""]
        lines += [f"### {sec}", ""]
        fig_key = sec.split(", ")[-1] if sec.split(", ")[-1] in report.figures else sec if sec in report.figures else None
        if fig_key:
            rel = Path(report.figures[fig_key]).relative_to(Path(report.out_dir)).as_posix()
            lines += [f"![{sec}]({rel})", ""]
        lines += _section_notes(report, sec)
        if sec in groups:
            lines += ["| quantity | paper | ours | diff | unit | tolerance | verdict | reason |", "|---|---|---|---|---|---|---|---|"]
            for r in groups[sec]:
                lines.append(f"| {_cell(r.quantity)} | {number_text(r.paper)} | {number_text(r.ours)} | {number_text(r.difference, 3)} | {r.unit} | "
                             f"{_tol(r)} | {r.verdict} | {_cell(r.reason)} |")
            lines.append("")
    if report.notes:
        lines += ["## Notes", "", *(f"- {n}" for n in report.notes), ""]
    return "\n".join(lines)


def _section_notes(report: Report, sec: str) -> list[str]:
    out = []
    if sec == "Sec. 6, Fig. 9" and report.twin_tracking:
        out += [
            "Figs. 9-13, 16 and 17 overlay the MuJoCo twin (single-leg rig, trunk welded): each cylinder's stroke is "
            f"held along the Sec. 6 profile l(t) by a stiff lock ({TWIN_TIMESTEP_S * 1e3:g} ms step, "
            f"{TWIN_LOCK_TIMECONST_S * 1e3:g} ms lock) and the joint follows through the closed loop. Its largest "
            "departure from the analytic kinematics:",
            "",
            "| action | joint angle (deg) | cylinder angle (deg) |",
            "|---|---|---|",
            *(f"| {a.replace('_', ' ')} | {number_text(j, 3)} | {number_text(c, 3)} |" for a, j, c in report.twin_tracking),
            "",
            "Figs. 14, 15 and 18 (accelerations) have no twin curve: a position-held stroke's constraint "
            "accelerations are not a kinematic check. Fig. 12 shows the hinges' own velocities; Figs. 13 and 17 "
            "differentiate the twin's tube angle and hip position.",
            "",
        ]
    if sec == "Sec. 7, Fig. 19" and report.replays:
        out += [
            "Figs. 19-22: each stage optimised in the paper's formulation (min integral p^2 dt, one-sided p in "
            "[0.15, 0.8] MPa, velocity free at the stop) and in the feasible ones (rest-to-rest with a double-acting "
            "cylinder; minimum time), and each solution replayed open loop in MuJoCo through the valve (0.1 s "
            "minimum action time) and the ISO 6358 chamber model (`stage.stage_replay`). A double-acting solution "
            "drives its braking chamber with the negative part of its signed pressure; the valve holds every level "
            "for 0.1 s, longer than a whole swing stroke, so the shaped brake cannot be timed as the optimiser "
            "planned and the twin stops short or stalls. Angles in rad (the paper's Sec. 7 unit), signed.",
            "",
            "| stage | formulation | tf (s) | mean p (MPa) | optimiser omega(tf) (rad/s) | twin end error (deg) | twin RMS error (deg) | impact (m/s) |",
            "|---|---|---|---|---|---|---|---|",
            *(f"| {d['stage']} | {d['formulation']}, {d['actuation']} | {number_text(d['tf_s'], 4)} | {number_text(d['p_mean_MPa'], 3)} | "
              f"{number_text(d['omega_end_rad_s'], 3)} | {number_text(d['theta_end_error_deg'], 3)} | {number_text(d['rms_error_deg'], 3)} | "
              f"{number_text(d['impact_speed_m_s'], 3)} |" for d in report.replays),
            "",
        ]
    if sec == "Sec. 7, conclusion 3":
        out += [
            "The paper's count corrected one step at a time (`supply.corrected_range`, `docs/cruising.md`):",
            "",
            "| # | correction | gas per step (MPa L) | steps | step (m) | range (m) |",
            "|---|---|---|---|---|---|",
            *(f"| {i + 1} | `{c.key}`: {c.what} | {c.gas_per_step_MPa_L:.4f} | {c.steps:.0f} | {c.step_length_m:.4f} | {c.range_m:.1f} |"
              for i, c in enumerate(report.corrections)),
            "",
        ]
        w = report.walk
        if w is not None:
            rng = "no range" if w.get("range_m") is None else f"range {w['range_m']:.1f} m"
            out += [f"Simulated walk (`cruise.walk`, {w['steps']} steps): {w['distance_m'] * 1e3:.1f} mm walked, "
                    f"{w['gas_kg'] * 1e3:.2f} g of nitrogen, {rng}.", ""]
        else:
            out += ["No simulated walk: `phr_sim.analysis.cruise` is not available.", ""]
    return out


def write_markdown(report: Report, path: str | os.PathLike | None = None) -> str:
    """Write the report (default ``out_dir/reproduction.md``); returns the path."""
    path = Path(report.out_dir) / MARKDOWN if path is None else Path(path)
    path.write_text(markdown(report) + "\n", encoding="utf-8")
    return str(path)
