"""``report.md`` of a run: the paper's claim, the optimiser's prediction and the twin's result, side by side."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from phr_sim.analysis import acceptance
from phr_sim.analysis.run_result import RunResult
from phr_sim.optimal import stages
from phr_sim.params import Params  # noqa: E402
from phr_sim.pneumatics import supply
from phr_sim.report import figures as report_figures
from phr_sim.robot import statics

matplotlib.use("Agg")


def _stage_figure(r: stages.StageResult, rep, out: Path, *, params: Params) -> str:
    fig, (a, b) = plt.subplots(2, 1, figsize=(6.4, 5.6), sharex=True)
    fig.suptitle(f"{report_figures.PAPER_FIGURE[r.stage.number]}: stage {r.stage.number}, {r.stage.name}: optimiser vs MuJoCo")
    a.plot(rep.t, np.degrees(rep.theta_pred), label="optimiser (prediction)")
    a.plot(rep.t, np.degrees(rep.theta), "--", label="MuJoCo twin (open loop)")
    a.axvline(r.tf_s, color="grey", ls=":", lw=0.8)
    a.set_ylabel(f"{r.stage.joint} angle (deg)")
    a.legend(fontsize=8)
    t = np.linspace(0.0, r.tf_s, 200)
    if r.formulation == "valve":
        p_atm = params.supply.atmosphere_Pa
        b.plot(t, (1e6 * r.state(t)[2] - p_atm) / 1e6, label="predicted chamber pressure (gauge)")
        drive = r.driving_action()
        b.step([drive.start_s, drive.end_s], [drive.level_Pa / 1e6] * 2, where="post", label="valve command (the program)")
    else:
        b.plot(t, r.pressure(t) / 1e6, label="optimised pressure")
        b.step(rep.schedule.switch_times, np.append(rep.schedule.levels, rep.schedule.levels[-1]) / 1e6, where="post",
               label="valve command")
    b.set_ylabel(f"{r.stage.drive}-side pressure (MPa)")
    b.set_xlabel("time (s)")
    b.legend(fontsize=8)
    for ax in (a, b):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path = out / f"replay_stage{r.stage.number}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path.name


def _gait_figure(g, out: Path) -> str:
    fig, (a, b) = plt.subplots(2, 1, figsize=(6.4, 5.6), sharex=True)
    fig.suptitle(f"Tripod gait in MuJoCo, {g.steps} steps")
    a.plot(g.t, g.trunk_pos[:, 0], label="forward (x)")
    a.plot(g.t, g.trunk_pos[:, 1], label="lateral (y)")
    a.set_ylabel("trunk position (m)")
    a.legend(fontsize=8)
    b.plot(g.t, 1e3 * g.trunk_pos[:, 2])
    for k in range(1, g.steps + 1):
        for ax in (a, b):
            ax.axvline(k * g.step_time_s, color="grey", ls=":", lw=0.8)
    b.set_ylabel("trunk height (mm)")
    b.set_xlabel("time (s)")
    for ax in (a, b):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path = out / "gait.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path.name


def _over_pressure(excursions, prefix: str = "") -> list[str]:
    """Lines naming each chamber above the valve's rating (the verdict fails) or its regulator's
    level (reported), with when and how high; none when no chamber went above."""
    if not excursions:
        return []
    rows = [f"- {prefix}{e.chamber} above the {e.limit.replace('_', ' ')} ({e.limit_Pa / 1e6:.3g} MPa): "
            f"{e.peak_Pa / 1e6:.3f} MPa at t = {e.t_peak_s:.3f} s, {1e3 * e.time_above_s:.1f} ms above"
            for e in excursions]
    return rows + [""]


def _gait_verdict(m: dict, *, params: Params) -> str:
    """What the push geometry means for the walk: a rise the landing tripod cannot follow, or none."""
    rise = statics.push_rise_m(params=params)
    step = supply.push_step_length(params=params)
    short = acceptance.short_landing(params=params)
    if short:
        return (f"What limits the walk: {short} The trunk drops onto the landing tripod at every swap "
                f"({_f(m['trunk_drop_mm'], 3)} mm at {_f(m['touchdown_speed_m_s'], 3)} m/s), the landings roll it (up to "
                f"{_f(m['roll_max_deg'], 3)} deg) and the pushing feet slide (up to {_f(m['foot_slip_mm'], 3)} mm), so a "
                f"step covers less than the push's {1e3 * step:.0f} mm. The twin shows it as it is.")
    return (f"The gait closes: a push ends with the hips within {1e3 * abs(rise):.1f} mm of the height it started at, "
            "so the landing tripod meets the ground "
            f"(trunk drop {_f(m['trunk_drop_mm'], 3)} mm at {_f(m['touchdown_speed_m_s'], 3)} m/s; the push's kinematic "
            f"step is {1e3 * step:.0f} mm).")


def _f(x, digits=4) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.{digits}g}"


def _predicted_gas(result: RunResult) -> str:
    """The gait's predicted gas and its difference from the twin's, a table cell ("-" before it is predicted)."""
    if not math.isfinite(result.gas_predicted_kg):
        return "-"
    return (f"{_f(1e3 * result.gas_predicted_kg)} ({100 * result.gas_predicted_rel_error:+.1f} % against the twin; "
            f"target within {100 * acceptance.GAS_PREDICTED_TOLERANCE:g} %)")


def write(result: RunResult, out: Path, path: Path, *, params: Params) -> None:
    """Write ``report.md`` (and its PNG figures) for what ``result`` holds so far."""
    lines = ["# phr run report", ""]
    if result.interrupted:
        lines += ["**The run was interrupted; this report holds what was finished.**", ""]
    valve = result.formulation == "valve"
    levels = ", ".join(f"{lv / 1e6:.4g}" for lv in result.levels_Pa) or "-"
    if valve:
        lines += [f"Formulation: valve-true (the optimiser's answer is the valve program the twin replays). "
                  f"Regulators: {levels} MPa, at most {params.valve.regulators} ([valve] regulators), chosen to draw "
                  "the least gas per step (docs/gpm.md).", ""]
    else:
        lines += [f"Valve supply levels: {levels} MPa (each stage's pressure averaged over "
                  f"{params.valve.min_action_time_s:g} s windows, rounded up to 0.05 MPa).", ""]
    lines += ["## Stages: the paper, the optimiser, the twin", ""]
    if valve:
        lines += [f"Pass: the twin's angle within {100 * acceptance.VALVE_STAGE_TOLERANCE:g} % of the stage's range of "
                  f"the prediction over the whole stroke (stage 4, on the hexapod: "
                  f"{100 * acceptance.VALVE_HEXAPOD_TOLERANCE:g} %).", "",
                  "| stage | paper | level (MPa) | program end (s) | at the stop, predicted / twin (s) | impact, predicted / twin (m/s) | largest difference (deg) | RMS (deg) | pass |",
                  "|---|---|---|---|---|---|---|---|---|"]
    else:
        lines += [f"Pass: the twin's angle at the optimiser's tf within {100 * acceptance.STAGE_TOLERANCE:g} % of the stage's range.", "",
                  "| stage | paper | optimiser tf (s) | p mean (MPa) | arrival (m/s) | twin end error (deg) | RMS (deg) | twin t stop (s) | impact (m/s) | pass |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
    figures = []
    for r in result.stages:
        d = r.as_dict()
        rep = result.replays.get(r.stage.number)
        if rep is None:
            lines.append(f"| {r.stage.number} {r.stage.name} | {r.stage.claim.text} | infeasible: {r.reason} | | | | | | | no |")
            continue
        m = rep.metrics()
        passed = "yes" if result.stage_passes(r.stage.number) else "no"
        if valve:
            lines.append(
                f"| {r.stage.number} {r.stage.name} | {r.stage.claim.text} | {_f(d['program']['regulators_MPa'][0], 4)} | "
                f"{_f(r.tf_s, 3)} | {_f(m['t_stop_predicted_s'], 3)} / {_f(m['t_stop_s'], 3)} | "
                f"{_f(m['impact_speed_predicted_m_s'], 3)} / {_f(m['impact_speed_m_s'], 3)} | "
                f"{_f(m['max_error_deg'], 3)} of {_f(m['range_deg'], 4)} | {_f(m['rms_error_deg'], 3)} | {passed} |")
        else:
            lines.append(
                f"| {r.stage.number} {r.stage.name} | {r.stage.claim.text} | {_f(r.tf_s)} | {_f(d['p_mean_MPa'], 3)} | {_f(d['arrival_speed_m_s'], 3)} | "
                f"{_f(m['theta_end_error_deg'], 3)} of {_f(m['range_deg'], 4)} | {_f(m['rms_error_deg'], 3)} | {_f(m['t_stop_s'], 3)} | "
                f"{_f(m['impact_speed_m_s'], 3)} | {passed} |")
        figures.append((f"Stage {r.stage.number}", _stage_figure(r, rep, out, params=params)))
    notes = [r for r in result.stages if getattr(r, "note", "")]
    if notes:
        lines += [""] + [f"- Stage {r.stage.number}: {r.note}." for r in notes]
    causes = {
        "swing": "the chamber fills through the valve's sonic conductance (ISO 6358) while the optimiser "
                 "assumes the pressure at once; the fastest strokes feel it most",
        "push": "on the hexapod the three stance feet carry unequal loads and the trunk pitches, while the "
                "analytic model shares the load equally under a trunk that does not turn (the stance rig of "
                "tests/twin/test_twin.py agrees with it to 0.1 %)",
    }
    if valve:
        causes = {"swing": "the twin's stroke against the valve-true prediction of the same program",
                  "push": "a stance foot that slips or lifts (the one-angle push model holds every foot; "
                          "docs/gpm.md, the valve-true stage's factor table)"}
    for r in result.stages:
        if r.stage.number in result.replays and not result.stage_passes(r.stage.number):
            lines.append(f"- Stage {r.stage.number} misses the tolerance: "
                         f"{causes['push' if r.stage.number == 4 else 'swing']}.")
    for number, rep in sorted(result.replays.items()):
        lines += _over_pressure(rep.excursions, f"Stage {number}: ")
    if not valve:
        lines += ["", "Where the twin leads the prediction, the command was rounded up to a supply level and held for "
                  "the valve's minimum action time.", ""]
    else:
        lines += [""]
    g = result.gait
    lines += ["## Gait", ""]
    if g is None:
        lines += ["Not walked (a stage is infeasible or the run was interrupted).", ""]
    else:
        m = g.metrics()
        lo, hi = acceptance.GAIT_STEP_OF_KINEMATIC
        kin = g.kinematic_step_m
        lines += [
            "| quantity | value |", "|---|---|",
            f"| steps | {m['steps']} |",
            f"| distance (m) | {_f(m['distance_m'])} (target {lo * kin * g.steps:.3f}-{hi * kin * g.steps:.3f}: {lo:g}-{hi:g} x the kinematic step) |",
            f"| step length (m) | {_f(m['step_length_m'])} (kinematic push: {supply.push_step_length(params=params):.3f}) |",
            f"| heading drift (deg) | {_f(m['heading_drift_deg'], 3)} (target within {acceptance.GAIT_HEADING_DEG:g}) |",
            f"| lateral drift (m) | {_f(m['lateral_drift_m'], 3)} |",
            f"| max pitch / roll (deg) | {_f(m['pitch_max_deg'], 3)} / {_f(m['roll_max_deg'], 3)} |",
            f"| foot slip (mm) | {_f(m['foot_slip_mm'], 3)} |",
            f"| trunk drop at the tripod swap (mm) | {_f(m['trunk_drop_mm'], 3)} |",
            f"| touchdown speed (m/s) | {_f(m['touchdown_speed_m_s'], 3)} |",
            f"| gas drawn (g) | {_f(1e3 * m['gas_kg'], 4)} |",
            f"| gas predicted by the optimiser's model, the same steps from home (g) | {_predicted_gas(result)} |",
            f"| chambers above the valve's rating ({params.valve.p_max_Pa / 1e6:g} MPa) | {m['chambers_over_valve_rating']} |",
            f"| pass | {'yes' if result.gait_passes() else 'no'} |", "", _gait_verdict(m, params=params), "",
        ]
        lines += _over_pressure(g.excursions)
        figures.append(("Gait", _gait_figure(g, out)))
    lines += ["## Figures", ""] + [f"### {title}\n\n![{title}]({name})\n" for title, name in figures]
    if result.files:
        lines += ["## Files", ""] + [f"- {k}: `{Path(v).name}`" for k, v in result.files.items()]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
