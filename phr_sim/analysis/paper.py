"""The paper reproduction report: every number of Secs. 6-7 beside ours, with a verdict, and the figures.

``phr paper [--out DIR] [--json]`` (and ``scripts/reproduce_paper.py``) call :func:`build`, which

* takes the Sec. 6 rows of :func:`phr_sim.analysis.sec6.rows` (``match`` becomes ``reproduced``) and adds
  the rest: the Sec. 6 parameters, the Sec. 7 stage boundaries, bounds and results
  (:mod:`phr_sim.optimal.stages`), the lumped masses and inertias against our links, the gas count and the
  range (:mod:`phr_sim.pneumatics.supply`; the simulated walk from :mod:`phr_sim.analysis.cruise`);
* draws Figs. 9-18 with :func:`phr_sim.report.figures.kinematics_figures`, the MuJoCo twin's curves
  overlaid (the single-leg rig, each cylinder's stroke driven along the Sec. 6 profile ``l(t)`` and
  the joint following through the closed loop), and Figs. 19-22: each stage optimised in the
  ``paper`` formulation and in the feasible ones, replayed open loop in MuJoCo
  (:func:`phr_sim.twin.stage.stage_replay`);
* :func:`write_markdown` writes ``DIR/reproduction.md`` with the figures in ``DIR/reproduction/``;
  :func:`as_json` is the ``--json`` object.

Verdicts: ``reproduced`` (ours within the row's tolerance of the paper's value: half a unit of
its last printed digit unless the row states another), ``paper rounding`` (within what the
paper's rounded parameters or plot reading explain), ``paper error`` (the paper's number is wrong,
the reason says how), ``not reproduced``. :data:`CLAIMS` is the list of the paper's numbers,
extracted once from ``paper.txt``; ``tests/analysis/test_claims.py`` checks that every one has its row.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from phr_sim.analysis import acceptance, cruise
from phr_sim.analysis import claims as analysis_claims
from phr_sim.analysis.acceptance import STAGE_RTOL
from phr_sim.analysis.claims import _P6, _S7B, CLAIMS_PAPER
from phr_sim.analysis.verdict import Row, judge
from phr_sim.errors import PhrError
from phr_sim.optimal import stages
from phr_sim.params import MPA, Params
from phr_sim.pneumatics import supply
from phr_sim.robot import actions, kinematics, statics
from phr_sim.robot import strokes as robot_strokes
from phr_sim.robot.mass import leg_body, leg_mass, machine_mass
from phr_sim.robot.statics import round_pressure

VERDICTS = ("reproduced", "paper rounding", "paper error", "not reproduced")


#: The optimiser's formulations drawn in Figs. 19-22: the paper's and the two feasible ones.
FORMULATIONS = (("paper", "single"), ("rest-to-rest", "double"), ("min-time", "single"))


#: Steps of the simulated walk behind the simulated range (cruise.walk's default range study uses 10).
SIM_STEPS = 10




@dataclass
class Report:
    """The rows, the figures (``"Fig. 10" -> path``) and the tables behind them."""

    rows: list[Row]
    figures: dict[str, str]
    out_dir: str
    twin_tracking: list[tuple[str, float, float]] = field(default_factory=list)  # action, max |dtheta| deg, tube
    replays: list[dict] = field(default_factory=list)
    corrections: list = field(default_factory=list)
    walk: dict | None = None
    notes: list[str] = field(default_factory=list)

    def counts(self) -> dict[str, int]:
        return {v: sum(r.verdict == v for r in self.rows) for v in VERDICTS}


def _input(quantity, section, printed, ours, unit, where: str) -> Row:
    """A model input: reproduced when our parameter is the printed value."""
    return judge(quantity, section, printed, ours, unit, within=f"model input, taken as printed ({where})",
                reason=f"our parameter ({where}) differs from the paper's")


_SEC6_SECTION = {"step forward, foot": "Sec. 6, Fig. 9", "foot height change": "Sec. 6, Fig. 9",
                 "forward displacement of one push": "Sec. 6, Fig. 16",
                 "vertical displacement of one push": "Sec. 6, Fig. 16", "stroke time at 10 m/s^2": _P6}


def _from_sec6(r: Row) -> Row:
    section = _SEC6_SECTION.get(r.quantity) or (_S7B if r.section == "Sec. 7" else f"Sec. 6, {r.section}")
    verdict = "reproduced" if r.verdict == "match" else r.verdict
    return Row(r.quantity, section, r.paper, r.ours, r.unit, r.tolerance, verdict, r.reason)


def _parameter_rows(*, params: Params) -> list[Row]:
    mm = lambda x: 1e3 * x  # noqa: E731
    tp, sp, cyl = params.thigh_pendulum, params.shank_pendulum, params.cylinder
    out = []
    for joint, pend in (("thigh", tp), ("shank", sp)):
        for vec in ("r1", "r2"):
            v = getattr(pend, f"{vec}_m")
            for axis, x in zip("xy", v):
                printed = next(c.printed for c in CLAIMS_PAPER if c.quantity == f"{joint} {vec} {axis}")
                out.append(_input(f"{joint} {vec} {axis}", _P6, printed, mm(x), "mm", f"params.{joint}_pendulum.{vec}_m"))
        if joint == "thigh":
            out.append(_input("thigh length", _P6, "250", mm(params.thigh.length_m), "mm", "params.thigh.length_m"))
    rf = kinematics.hip_over_foot_vector(kinematics.stance_knee_angle(params=params), params=params) * 1e3
    why = "the stance knee from the rounded shank pivots is -60.145 deg, not -60: r_f turns by 0.145 deg"
    out += [
        judge("hip in the leg-unit frame r_f x", _P6, "463", rf[0], "mm", tol=1.0, kind="paper rounding", within=why, reason=why),
        judge("hip in the leg-unit frame r_f y", _P6, "216.5", rf[1], "mm", tol=1.0, kind="paper rounding", within=why, reason=why),
        _input("shank length", _P6, "338", mm(params.shank.length_m), "mm", "params.shank.length_m"),
        _input("thigh cylinder initial length", _P6, "198", mm(cyl.length_min_m), "mm", "params.cylinder.length_min_m"),
        _input("shank cylinder initial length", _P6, "248", mm(cyl.length_max_m), "mm", "params.cylinder: 198 + 50 mm"),
        _input("cylinder stroke", _P6, "50", mm(cyl.stroke_m), "mm", "params.cylinder.stroke_m"),
        _input("cylinder acceleration", _P6, "10000", 1e3 * params.stroke_profile.acceleration_m_s2, "mm/s^2",
               "params.stroke_profile.acceleration_m_s2"),
        _input("valve minimum action time", _P6, "0.1", params.valve.min_action_time_s, "s", "params.valve.min_action_time_s"),
    ]
    return out


def _sec6_extra_rows(*, params: Params) -> list[Row]:
    push = kinematics.sec6_motions(2001, params=params)["thigh_push"]
    ps = push.pendulum
    body = kinematics.body_state(ps.theta1, ps.omega1, ps.alpha1, kinematics.stance_knee_angle(params=params), params=params)
    vx, vy = float(np.max(np.abs(body.v[0]))), float(np.max(np.abs(body.v[1])))
    ratio = vx / vy
    steps = supply.tripod_step(params=params)
    swing = sum(1 for a in actions.ACTIONS if a.tripod == "swing")
    L = supply.push_step_length(params=params)
    return [
        judge("body velocity ratio x / y", "Sec. 6, Fig. 17", "10", ratio, "1", tol=1.0, kind="paper rounding",
             within="the paper's 10 is its own 4.48 / 0.461 = 9.7, rounded; ours from our maxima",
             reason=f"ours is {vx:.3g} / {vy:.3g} m/s: our y velocity is twice the paper's (row above); "
                    "the paper's own 4.48 / 0.461 is 9.7"),
        judge("step length", "Sec. 6, conclusion 4", "0.2", L, "m", tol=0.01, kind="paper rounding",
             within=f"the hip's travel over the stance foot in one push is {L * 1e3:.1f} mm (supply.push_step_length); "
                    "the paper rounds it", reason=f"the hip's travel in one push is {L * 1e3:.1f} mm"),
        judge("cylinder strokes per step", "Sec. 6, conclusion 4", "4", len(steps), "1",
             within="shank lift, thigh swing, shank lower, thigh push (robot.actions.ACTIONS)"),
        judge("low-pressure (swing) strokes per step", "Sec. 6, conclusion 4", "3", swing, "1",
             within="the three swing strokes (stages 1-3) move only the leg"),
    ]


def _stage_results(*, params: Params) -> dict[tuple[str, str], dict[int, stages.StageResult]]:
    return {(f, a): {n: stages.optimise(n, f, a, params=params) for n in (1, 2, 3, 4)} for f, a in FORMULATIONS}


def _stage7_rows(*, params: Params, results) -> list[Row]:
    deg = math.degrees
    paper = results[("paper", "single")]
    rest = results[("rest-to-rest", "double")]
    out = []
    lifted, stance = kinematics.angle_range("shank", params=params)
    retracted, extended = kinematics.angle_range("thigh", params=params)
    txt = "the text repeats Sec. 6's rounded values; ours from the kinematics"
    out += [
        judge("stage 1 start angle (text)", _S7B, "60", -deg(stance), "deg", tol=0.2, kind="paper rounding",
             within="the design value; the rounded pivot vectors give ours", reason=txt),
        judge("stage 1 end angle (text)", _S7B, "79.64", -deg(lifted), "deg", tol=0.2, kind="paper rounding",
             within="as Sec. 6's -79.64 deg: the rounded pivot vectors give ours", reason=txt),
        judge("stage 2 start angle (text)", _S7B, "62.2", -deg(retracted), "deg", reason=txt),
        judge("stage 2 end angle (text)", _S7B, "85.56", -deg(extended), "deg", reason=txt),
    ]
    out += [
        judge("stage 2/4 thigh bound, lower (0.34 pi)", _S7B, "61.2", -deg(retracted), "deg", bound="lower", tol=0.0,
             within=f"a bound: our retracted thigh ({-deg(retracted):.2f} deg) lies above it",
             reason="our retracted thigh lies outside the paper's bound"),
        judge("stage 2/4 thigh bound, upper (0.48 pi)", _S7B, "86.4", -deg(extended), "deg", bound="upper", tol=0.0,
             within=f"a bound: our extended thigh ({-deg(extended):.2f} deg) lies below it",
             reason="our extended thigh lies outside the paper's bound"),
    ]
    for n in (1, 2, 3, 4):
        r = paper[n]
        peak = float(np.max(np.abs(r.samples["omega"]))) if r.feasible else math.nan
        out.append(judge(f"stage {n} angular velocity bound", _S7B, "10", peak, "rad/s", bound="upper", tol=0.0,
                        within=f"a bound: the one-sided stroke peaks at {peak:.3g} rad/s",
                        reason=f"the slowest one-sided stroke (0.15 MPa, `paper` formulation) peaks at {peak:.3g} rad/s: "
                               "the bound excludes it"))
    for n in (1, 2, 3, 4):
        r, rr = paper[n], rest[n]
        w = r.omega_end() if r.feasible else math.nan
        hold = float(statics.static_pressure(r.stage, r.stage.theta_end)[0]) / MPA
        alt = f"; a double-acting cylinder can brake it (rest-to-rest solved at {rr.tf_s:.3g} s)" if rr.feasible else ""
        out.append(judge(f"stage {n} final angular velocity", _S7B, "0", w, "rad/s", tol=0.05,
                        within="at rest", reason=f"a one-sided p >= 0.15 MPa cannot stop the stroke (the pressure that balances "
                                                 f"gravity at the end angle is {hold:.3g} MPa): it reaches the stop at "
                                                 f"{abs(w):.3g} rad/s{alt}"))
    out += [
        _input("valve minimum pressure", _S7B, "0.15", params.valve.p_min_Pa / MPA, "MPa", "params.valve.p_min_Pa"),
        _input("valve maximum pressure", _S7B, "0.8", params.valve.p_max_Pa / MPA, "MPa", "params.valve.p_max_Pa"),
    ]
    return out


def _body_rows(*, params: Params) -> list[Row]:
    sec = "Sec. 7, bodies"
    lifted, stance = kinematics.angle_range("shank", params=params)
    m, j_hip, com, _, _ = leg_body(lifted, params=params)
    _, _, _, j_foot, com_unit = leg_body(stance, params=params)
    sh, cyl = params.shank, params.cylinder
    j_knee = sh.inertia_kg_m2 + sh.mass_kg * float(np.dot(sh.com_m, sh.com_m))
    links = "our links (thigh 0.4606 kg, its centre and inertia fitted by scripts/fit_links.py; the paper's shank, the shank cylinder's parts)"
    return [
        _input("shank mass m_s", sec, "0.8154", sh.mass_kg, "kg", "params.shank.mass_kg"),
        _input("shank inertia about the knee J_s", sec, "0.0492", j_knee, "kg m^2", "params.shank: J about the centre + m r^2"),
        _input("shank centre of mass r_ms x", sec, "0.223", sh.com_m[0], "m", "params.shank.com_m"),
        _input("shank centre of mass r_ms y", sec, "0", sh.com_m[1], "m", "params.shank.com_m"),
        judge("thigh+shank mass m_ts", sec, "1.576", m, "kg",
             within="by construction: our thigh is the remainder 1.576 - 0.8154 - 0.300 kg"),
        judge("thigh+shank inertia about the hip J_ts", sec, "0.1276", j_hip, "kg m^2",
             reason=f"{links}, knee lifted (stage 2); the paper's thigh alone is not given"),
        judge("thigh+shank centre of mass x", sec, "0.2", com[0], "m", reason=f"{links}, knee lifted"),
        judge("thigh+shank centre of mass y", sec, "0.133", com[1], "m",
             error=f"the sign: the bent shank hangs below the thigh axis, ours is {com[1]:.4f} m (|y| = {abs(com[1]):.4f})"),
        judge("body mass m_b", sec, "30", params.trunk.mass_kg + statics.STANCE_CARRIED_LEGS * leg_mass(params=params), "kg",
             error=(f"Sec. 7 prints the whole machine's 30 kg (its conclusions, twice) as m_b; the m_b of eq. (30), what the "
                    f"stance tripod carries, is the {params.trunk.mass_kg:.3f} kg trunk and the other tripod's "
                    f"{statics.STANCE_CARRIED_LEGS} x {leg_mass(params=params):.3f} kg, and with it the paper's own 0.3 s "
                    f"push at 0.5 MPa is reproduced (docs/paper-errata.md)") if abs(machine_mass(params=params) - 30.0) < 0.05 else "",
             reason=f"the m_b of eq. (30), what the stance tripod carries: the {params.trunk.mass_kg:.3f} kg trunk and the "
                    f"other tripod's {statics.STANCE_CARRIED_LEGS} x {leg_mass(params=params):.3f} kg; the conclusions' whole machine "
                    f"is 30 kg (its other reading, 30 kg the trunk alone, is the design trunk_30kg)"),
        judge("leg mass m_l", sec, "1.576", m, "kg", within="by construction, as m_ts"),
        judge("leg inertia about the foot tip J1", sec, "0.1247", j_foot, "kg m^2", reason=f"{links}, knee at its stance stop"),
        judge("leg centre of mass r_m1 x", sec, "0.227", com_unit[0], "m", reason=f"{links}, leg-unit frame (eq. 25)"),
        judge("leg centre of mass r_m1 y", sec, "0.059", com_unit[1], "m", reason=f"{links}, leg-unit frame (eq. 25)"),
        _input("cylinder tube mass m1", sec, "0.257", cyl.tube_mass_kg, "kg", "params.cylinder.tube_mass_kg"),
        _input("cylinder tube inertia J1", sec, "5.3e-4", cyl.tube_inertia_kg_m2, "kg m^2", "about its own centre"),
        _input("cylinder tube centre l_m1", sec, "0.069", cyl.tube_com_m, "m", "params.cylinder.tube_com_m"),
        _input("cylinder rod mass m2", sec, "0.043", cyl.rod_mass_kg, "kg", "params.cylinder.rod_mass_kg"),
        _input("cylinder rod inertia J2", sec, "2.15e-4", cyl.rod_inertia_kg_m2, "kg m^2", "about its own centre"),
        _input("cylinder rod centre l_m2", sec, "0.058", cyl.rod_com_m, "m", "params.cylinder.rod_com_m"),
    ]


def _claim_rows(*, params: Params, results) -> list[Row]:
    """The stage results of Sec. 7 (Figs. 19-22) beside our model (claims.paper_comparison's strokes)."""
    paper = results[("paper", "single")]
    claims = {(c.stage, c.claim): c for c in analysis_claims.paper_comparison(params=params)}
    st = {n: robot_strokes.stage(n, params=params) for n in (1, 2, 3, 4)}
    stroke = lambda n, p: robot_strokes.constant_stroke(st[n], p * MPA)  # noqa: E731
    p_for = lambda n, tf: robot_strokes.pressure_for_time(st[n], tf, 1e3, 20 * MPA) / MPA  # noqa: E731 - no valve bounds
    tol = lambda x: STAGE_RTOL * x  # noqa: E731
    within = f"within {STAGE_RTOL:.0%} (a value read off the paper's optimiser plots)"
    out = []
    for n, fig in ((1, "Fig. 19"), (2, "Fig. 20"), (3, "Fig. 21")):
        r = paper[n]
        p = r.mean_pressure_Pa / MPA if r.feasible else math.nan
        out.append(judge(f"stage {n} pressure", f"Sec. 7, {fig}", "0.15", p, "MPa", tol=tol(0.15),
                        within=f"{within}: our optimiser sits on the valve's 0.15 MPa minimum; any pressure above it finishes the stroke",
                        reason=r.reason or "the optimiser's mean pressure"))
    for n, fig, tf in ((1, "Fig. 19", 0.08), (2, "Fig. 20", 0.1)):
        c = claims[(n, f"0.15 MPa, {tf:g} s")]
        out.append(judge(f"stage {n} control time", f"Sec. 7, {fig}", f"{tf:g}", stroke(n, 0.15).t_s, "s", tol=tol(tf),
                        within=f"{within}: {c.ours}", reason=f"{c.ours}: {c.reason}"))
    c = claims[(1, "0.1 MPa if 0.1 s")]
    out += [
        judge("stage 1 pressure for a 0.1 s stroke", "Sec. 7, Fig. 19", "0.1", p_for(1, 0.1), "MPa", tol=tol(0.1), within=within,
             reason="the constant pressure whose stroke takes 0.1 s (no valve bounds); the valve does not act below 0.15 MPa"),
        judge("stage 1 time at 0.1 MPa", "Sec. 7, Fig. 19", "0.1", stroke(1, 0.1).t_s, "s", tol=tol(0.1), within=within,
             reason=f"{c.ours}; {c.reason}"),
    ]
    r4 = paper[4]
    p4 = r4.mean_pressure_Pa / MPA if r4.feasible else math.nan
    c4 = claims[(4, "0.5 MPa, 0.3 s")]
    c6 = claims[(4, "0.6 MPa in 0.1 s (not smooth)")]
    span = f"{r4.as_dict()['p_min_MPa']:.2f}-{r4.as_dict()['p_max_MPa']:.2f}" if r4.feasible else "?"
    p30 = p_for(4, 0.3)
    push_why = (f"the constant input pressure whose push takes the paper's 0.3 s, {p30:.3g} MPa "
                f"({round_pressure(p30, params.valve.level_step_Pa / MPA, 'up'):g} MPa on the regulator's "
                f"{params.valve.level_step_Pa / MPA:g} MPa step): Fig. 22 compares constant inputs (0.6 MPa for 0.1 s, "
                f"0.5 MPa for 0.3 s); our energy-optimal push (min integral p^2 dt) "
                + (f"front-loads it instead, ranging {span} MPa, time-mean {p4:.3g} MPa" if r4.feasible
                   else f"is infeasible here ({r4.reason})"))
    out += [
        judge("stage 4 pressure", "Sec. 7, Fig. 22", "0.5", p30, "MPa", tol=tol(0.5),
             within=f"{within}: {push_why}", reason=push_why),
        judge("stage 4 control time", "Sec. 7, Fig. 22", "0.3", stroke(4, 0.5).t_s, "s", tol=tol(0.3), within=within,
             reason=f"{c4.ours}: {c4.reason}; with the paper's lumped bodies "
                    f"{robot_strokes.constant_stroke(robot_strokes.stage(4, params=params, inertia='paper'), 0.5 * MPA).t_s:.3g} s"),
        judge("stage 4 pressure for a 0.1 s stroke", "Sec. 7, Fig. 22", "0.6", p_for(4, 0.1), "MPa", tol=tol(0.6), within=within,
             reason=f"a 0.1 s push needs a constant {p_for(4, 0.1):.3g} MPa, beyond the valve's 0.8 MPa"),
        judge("stage 4 time at 0.6 MPa", "Sec. 7, Fig. 22", "0.1", stroke(4, 0.6).t_s, "s", tol=tol(0.1), within=within,
             reason=f"{c6.ours}: {c6.reason}"),
    ]
    return out


def _conclusion_rows(*, params: Params, results, walk: dict | None, walk_reason: str) -> tuple[list[Row], list]:
    paper = results[("paper", "single")]
    whole = machine_mass(params=params)
    step = params.valve.level_step_Pa / MPA
    levels = sorted({round_pressure(paper[n].mean_pressure_Pa / MPA, step, "nearest") for n in (1, 2, 3, 4) if paper[n].feasible})
    pr = supply.paper_range(params=params)
    cr = supply.corrected_range(params=params)
    units, full = cr.line("units"), cr.line("mass_isothermal")
    sec = "Sec. 7, conclusion 3"
    rt = params.supply.gas_constant_J_kg_K * params.supply.temperature_K
    out = [
        judge("whole machine mass", "Sec. 7, conclusion 1", "30", whole, "kg",
             reason=f"the trunk {params.trunk.mass_kg:.3f} kg and 6 x {(whole - params.trunk.mass_kg) / 6:.3f} kg legs "
                    "(the default takes the conclusions' whole machine of 30 kg)"),
        judge("gas pressure stages needed", "Sec. 7, conclusion 2", "2", len(levels), "1",
             within="our optimised stage means, rounded to 0.05 MPa: " + ", ".join(f"{x:.2f}" for x in levels) + " MPa",
             reason="our optimised stage means, rounded to 0.05 MPa: " + ", ".join(f"{x:.2f}" for x in levels) + " MPa"),
        judge("pressure sum 0.15 x 3 x 3 + 0.5", sec, "1.85", pr.pressure_sum_MPa, "MPa", within="the paper's arithmetic (supply.paper_range)"),
        judge("gas per step, paper's own count", sec, "0.04", units.gas_per_step_MPa_L, "MPa L",
             error=f"1.85 MPa x (pi/4) d^2 is a force ({pr.force_N:.0f} N); with the 50 mm stroke the same count is "
                   f"{units.gas_per_step_MPa_L:.4f} MPa L"),
        judge("gas per step, corrected", sec, "0.04", full.gas_per_step_MPa_L, "MPa L",
             error="the count leaves out 2 of the 3 stance legs' pushes, uses gauge pressure and no dead volume "
                   "(supply.corrected_range)"),
        _input("cylinder bore", sec, "32", params.cylinder.bore_m * 1e3, "mm", "params.cylinder.bore_m"),
        _input("bottle volume", sec, "8", params.supply.bottle_volume_m3 * 1e3, "L", "params.supply.bottle_volume_m3"),
        _input("bottle pressure", sec, "15", params.supply.bottle_pressure_Pa / MPA, "MPa", "params.supply.bottle_pressure_Pa"),
        judge("steps per bottle, paper's arithmetic", sec, "3000", pr.steps, "1",
             within="120 MPa L / 0.04 MPa L: the arithmetic follows from the printed gas per step"),
        judge("steps per bottle, corrected", sec, "3000", full.steps, "1",
             error="with the corrected gas per step and the bottle emptied only to the regulator's need"),
        judge("step length", sec, "0.2", supply.push_step_length(params=params), "m", tol=0.01, kind="paper rounding",
             within="the kinematic push is 0.1956 m; the paper rounds it", reason="the kinematic push is 0.1956 m"),
        judge("cruising range, paper's arithmetic", sec, "600", pr.range_m, "m", within="3000 steps x 0.2 m (supply.paper_range)"),
        judge("cruising range, corrected", sec, "600", full.range_m, "m",
             error="every correction of the count lowers it (table below; supply.corrected_range)"),
    ]
    tol = STAGE_RTOL
    budget = supply.bottle_budget(params=params)
    if walk is None:
        sim = {"gas": math.nan, "steps": math.nan, "step": math.nan, "range": math.nan}
        why = {k: walk_reason for k in sim}
    else:
        per_step = walk["gas_per_step_kg"]
        sim = {"gas": per_step * rt / 1e3,  # m R T in J (= Pa m^3) -> MPa L
               "steps": budget.usable_isothermal_kg / per_step, "step": walk["step_length_m"],
               "range": math.nan if walk["range_m"] is None else walk["range_m"]}
        short = acceptance.short_landing(params=params)
        base = f"{walk['steps']} steps of the tripod gait in MuJoCo (cruise.walk)"
        range_why = ("no range: the mean step is below a tenth of the kinematic one" if walk["range_m"] is None
                     else "the usable gas over the gas per metre walked")
        why = {"gas": f"{base}: every chamber's draw, absolute pressure, dead volume",
               "steps": f"{base}: the bottle's usable gas (isothermal, to the regulator's need) over the gas per step",
               "step": f"{base}: the trunk's mean advance per step" + ("; the landing tripod is short of the ground" if short else ""),
               "range": f"{base}: {range_why}" + (f". {short}" if short else "")}
    out += [
        judge("gas per step, simulated walk", sec, "0.04", sim["gas"], "MPa L", tol=tol * 0.04, reason=why["gas"],
             within=why["gas"]),
        judge("steps per bottle, simulated walk", sec, "3000", sim["steps"], "1", tol=tol * 3000, reason=why["steps"],
             within=why["steps"]),
        judge("step length, simulated walk", sec, "0.2", sim["step"], "m", tol=tol * 0.2, reason=why["step"], within=why["step"]),
        judge("cruising range, simulated walk", sec, "600", sim["range"], "m", tol=tol * 600, reason=why["range"],
             within=why["range"]),
    ]
    return out, list(cr.lines)


def _walk(*, params: Params, results, progress=None) -> tuple[dict | None, str]:
    """The simulated walk of :mod:`phr_sim.analysis.cruise` (``progress(t, duration)`` per frame), or None and why it failed."""
    try:
        return cruise.walk(results, SIM_STEPS, params=params, progress=progress).as_dict(), ""
    except PhrError as exc:
        return None, f"the simulated walk failed: {exc}"


def as_json(report: Report) -> dict:
    """``{rows: [...], figures: [...], counts: {...}}``: paper and ours in the unit the paper prints."""
    return {"rows": [r.as_dict() for r in report.rows], "figures": list(report.figures.values()), "counts": report.counts()}
