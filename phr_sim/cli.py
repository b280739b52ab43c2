"""The ``phr`` command: it parses, calls the modules, and prints a table or ``--json``.

Errors of phr-sim become one line on stderr and an exit code: 2 bad input, 3 an infeasible
problem, 4 an unstable simulation, 130 interrupted. Anything else is a bug and says so.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import traceback
from typing import Any, Callable

from phr_sim import params as params_mod
from phr_sim.errors import (
    Infeasible,
    NotConverged,
    ParameterError,
    PhrError,
    RecordError,
    UnstableSimulation,
)

EXIT_CODES = {ParameterError: 2, RecordError: 2, Infeasible: 3, UnstableSimulation: 4, NotConverged: 5}


class _Parser(argparse.ArgumentParser):
    """argparse that raises ParameterError instead of printing usage and exiting."""

    def error(self, message: str):  # noqa: D401 - argparse's name
        raise ParameterError(f"{self.prog}: {message}", hint=f"see '{self.prog} --help'")


def finite_float(name: str, lo: float = -math.inf, hi: float = math.inf) -> Callable[[str], float]:
    """An argparse type: a finite number in [lo, hi], with a message naming the option."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a number (got {text!r})") from None
        if not math.isfinite(value) or not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"out of range (got {text!r}, allowed [{lo:g}, {hi:g}])")
        return value

    return parse


def int_in(name: str, lo: int, hi: int) -> Callable[[str], int]:
    """An argparse type: a whole number in [lo, hi]."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a whole number (got {text!r})") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"out of range (got {text!r}, allowed {lo} to {hi})")
        return value

    return parse


def _print_table(headers: list[str], rows: list[list[Any]]) -> None:
    cells = [[str(c) for c in row] for row in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) if cells else len(h) for i, h in enumerate(headers)]
    print("  ".join(h.ljust(w) for h, w in zip(headers, widths)))
    print("  ".join("-" * w for w in widths))
    for row in cells:
        print("  ".join(c.ljust(w) for c, w in zip(row, widths)))


def _fmt(x: float) -> str:
    return f"{x:.4g}" if abs(x) < 1e4 else f"{x:.6g}"


# ----- phr kinematics -----


def cmd_kinematics(args: argparse.Namespace, robot: params_mod.Params) -> int:
    from phr_sim.robot import kinematics

    if args.length_mm is not None or args.joint is not None:
        if args.length_mm is None or args.joint is None:
            raise ParameterError("--joint and --length-mm go together", hint="e.g. --joint thigh --length-mm 223")
        state = kinematics.parallel_pendulum(args.joint, args.length_mm * 1e-3, args.rate_mm_s * 1e-3, args.accel_mm_s2 * 1e-3, robot)
        result = {
            "joint": args.joint,
            "length_mm": args.length_mm,
            "rate_mm_s": args.rate_mm_s,
            "accel_mm_s2": args.accel_mm_s2,
            "theta1_deg": math.degrees(float(state.theta1)),
            "omega1_rad_s": float(state.omega1),
            "alpha1_rad_s2": float(state.alpha1),
            "theta2_deg": math.degrees(float(state.theta2)),
            "cylinder_inclination_deg": math.degrees(float(kinematics.cylinder_inclination(state.theta2))),
            "omega2_rad_s": float(state.omega2),
            "alpha2_rad_s2": float(state.alpha2),
        }
        if args.json:
            print(json.dumps(result, indent=2))
        else:
            _print_table(["quantity", "value"], [[k, _fmt(v) if isinstance(v, float) else v] for k, v in result.items()])
        return 0
    from phr_sim.analysis import sec6

    table = sec6.rows(robot)
    if args.json:
        print(json.dumps({"rows": [r.as_dict() for r in table]}, indent=2))
    else:
        _print_table(
            ["quantity", "section", "paper", "ours", "diff", "unit", "verdict", "reason"],
            [[r.quantity, r.section, _fmt(r.paper), _fmt(r.ours), _fmt(r.difference), r.unit, r.verdict, r.reason] for r in table],
        )
    return 0


# ----- phr optimise -----


def cmd_optimise(args: argparse.Namespace, robot: params_mod.Params) -> int:
    from phr_sim.analysis import claims as analysis_claims
    from phr_sim.optimal import stages as optimal_stages

    numbers = [1, 2, 3, 4] if args.stage == "all" else [int(args.stage)]
    if args.plot:
        from phr_sim.report import figures as report_figures

        report_figures.check_output_dir(args.plot)
    results = [
        optimal_stages.optimise(n, args.formulation, args.actuation, tf=args.tf,
                      p_min=None if args.p_min is None else args.p_min * 1e6,
                      p_max=None if args.p_max is None else args.p_max * 1e6,
                      nodes=args.nodes, omega_limit=args.omega_limit, params=robot, inertia=args.inertia)
        for n in numbers
    ]
    claims = analysis_claims.paper_comparison(robot, args.inertia) if args.stage == "all" else []
    files = report_figures.stage_figures(results, args.plot) if args.plot else []
    if args.json:
        print(json.dumps({"stages": [r.as_dict() for r in results],
                          "paper": [vars(c) for c in claims], "figures": files}, indent=2))
    else:
        rows = []
        for r in results:
            d = r.as_dict()
            if r.feasible:
                rows.append([d["stage"], d["joint"], "yes", _fmt(d["tf_s"]), _fmt(d["p_min_MPa"]), _fmt(d["p_max_MPa"]),
                             _fmt(d["p_mean_MPa"]), _fmt(d["theta_end_deg"]), _fmt(d["omega_end_rad_s"]),
                             _fmt(d["arrival_speed_m_s"]), d["iterations"], d["note"]])
            else:
                rows.append([d["stage"], d["joint"], "NO", _fmt(d["tf_s"]), "", "", "", "", "", "", 0, d["reason"]])
        print(f"formulation {args.formulation}, actuation {args.actuation}, {args.nodes} nodes")
        _print_table(["stage", "joint", "feasible", "tf_s", "p_min_MPa", "p_max_MPa", "p_mean_MPa", "theta_end_deg",
                      "omega_end_rad_s", "arrival_m_s", "iter", "reason / note"], rows)
        if claims:
            print("\nthe paper's stage claims (Sec. 7)")
            _print_table(["stage", "paper", "ours", "verdict", "reason"], [[c.stage, c.claim, c.ours, c.verdict, c.reason] for c in claims])
        for f in files:
            print(f"wrote {f}")
    return 0 if all(r.feasible for r in results) else 3


# ----- phr run -----


def cmd_run(args: argparse.Namespace, robot: params_mod.Params) -> int:
    from phr_sim import pipeline

    result = pipeline.run(args.out, robot, steps=args.steps, formulation=args.formulation, actuation=args.actuation,
                          chamber=args.chamber, nodes=args.nodes, rrd=not args.no_rrd, argv=["phr", *sys.argv[1:]])
    data = result.as_dict()
    if args.json:
        print(json.dumps(data, indent=2))
    else:
        rows = []
        for s in data["stages"]:
            rep = s["replay"] or {}
            rows.append([s["stage"], s["joint"], "yes" if s["feasible"] else "NO", _fmt(s["tf_s"]),
                         _fmt(s["p_mean_MPa"]) if s["p_mean_MPa"] is not None else "",
                         _fmt(rep.get("theta_end_error_deg", math.nan)), _fmt(rep.get("range_deg", math.nan)),
                         _fmt(rep.get("impact_speed_m_s", math.nan)), "yes" if rep.get("within_2_percent") else "no"])
        _print_table(["stage", "joint", "feasible", "tf_s", "p_mean_MPa", "twin_end_error_deg", "range_deg",
                      "impact_m_s", "within_2%"], rows)
        g = data["gait"]
        if g:
            print(f"\ngait: {g['steps']} steps, {g['distance_m']:.3f} m, heading drift {g['heading_drift_deg']:.2f} deg, "
                  f"lateral {g['lateral_drift_m'] * 1e3:.1f} mm, trunk drop {g['trunk_drop_mm']:.1f} mm, "
                  f"touchdown {g['touchdown_speed_m_s']:.2f} m/s, gas {g['gas_kg'] * 1e3:.2f} g")
        for key, path in data["files"].items():
            print(f"{key}: {path}")
    return 0 if all(s["feasible"] for s in data["stages"]) else 3


# ----- phr replay -----


def cmd_replay(args: argparse.Namespace, robot: params_mod.Params) -> int:
    from phr_sim.optimal import stages as optimal_stages
    from phr_sim.pneumatics import program as pneumatics_program
    from phr_sim.records import McapLog, check_writable
    from phr_sim.records.recorder import TwinRecorder
    from phr_sim.twin import stage as twin_stage
    from phr_sim.twin import walk as twin_walk

    if (args.stage is None) == (not args.gait):
        raise ParameterError("choose one of --stage N and --gait", hint="e.g. phr replay --stage 4, or phr replay --gait --steps 4")
    for path in (args.mcap, args.rrd):
        if path:
            check_writable(path)
    program = None
    if args.schedule:
        try:
            text = open(args.schedule, encoding="utf-8").read()
        except OSError as exc:
            raise ParameterError(f"cannot read schedule {args.schedule!r}: {exc.strerror}") from None
        program = pneumatics_program.Program.from_csv(text, robot)
    numbers = [args.stage] if args.stage is not None else [1, 2, 3, 4]
    results = {n: optimal_stages.optimise(n, params=robot) for n in numbers}
    infeasible = [r for r in results.values() if not r.feasible]
    if infeasible:
        raise Infeasible(f"stage {infeasible[0].stage.number} has no solution to replay: {infeasible[0].reason}")
    mcap = McapLog(args.mcap) if args.mcap else None
    rrd = None
    if args.rrd:
        from phr_sim.records import RerunLog

        rrd = RerunLog(args.rrd)
    recorder = TwinRecorder(mcap, rrd) if (mcap or rrd) else None
    try:
        if args.stage is not None:
            rep = twin_stage.stage_replay(results[args.stage], robot, chamber=args.chamber, recorder=recorder, program=program)
            data = {"stage": args.stage, "replay": rep.metrics()}
        else:
            g = twin_walk.gait_replay(results, args.steps, robot, chamber=args.chamber, recorder=recorder, program=program)
            data = {"gait": g.metrics()}
    finally:
        for log in (mcap, rrd):
            if log is not None:
                log.close()
    data["files"] = {k: v for k, v in (("mcap", args.mcap), ("rrd", args.rrd)) if v}
    if args.json:
        print(json.dumps(data, indent=2))
    else:
        body = data.get("replay") or data.get("gait")
        _print_table(["quantity", "value"], [[k, _fmt(v) if isinstance(v, float) else v] for k, v in body.items()])
    return 0


# ----- phr view -----


def cmd_view(args: argparse.Namespace, robot: params_mod.Params) -> int:
    from phr_sim.twin.twin import Twin
    from phr_sim.twin.viewer import view

    view(Twin(robot, rig=args.rig))
    return 0


# ----- phr walk, phr cruise -----


def _add_cruise_parsers(subs, common) -> None:
    """Register ``walk`` and ``cruise`` on an argparse subparsers object; ``common(sub)`` adds
    --params and --json."""
    w = subs.add_parser("walk", help="walk N steps of the tripod gait with the chamber model; gas, bottle, range")
    common(w)
    w.add_argument("--steps", type=int_in("--steps", 1, 1000), default=None,
                   help="steps (1-1000; default 10, or 1000 with --until-empty)")
    w.add_argument("--until-empty", action="store_true",
                   help="walk until the bottle reaches the regulator's floor (both discharge bounds): the range walked")
    w.add_argument("--chamber", choices=["iso6358", "lag"], default="iso6358",
                   help="chamber model between valve and cylinder")
    w.add_argument("--mcap", metavar="FILE", help="write the walk as an MCAP log (Foxglove)")
    w.set_defaults(run=cmd_walk)
    c = subs.add_parser("cruise", help="the range on one bottle: the paper's, the corrected count, the simulated walk")
    common(c)
    c.add_argument("--steps", type=int_in("--steps", 1, 1000), default=10, help="steps of the simulated walk (default 10)")
    c.add_argument("--chamber", choices=["iso6358", "lag"], default="iso6358")
    c.add_argument("--sensitivity", action="store_true", help="add the sensitivity tables (re-optimises; ~10 s)")
    c.add_argument("--plot", metavar="PNG", help="with --sensitivity: write the range against body mass here")
    c.set_defaults(run=cmd_cruise)


def _opt(x, fmt=".4g"):
    return "-" if x is None else format(x, fmt)


def cmd_walk(args: argparse.Namespace, params: params_mod.Params) -> int:
    from phr_sim.analysis import cruise as analysis_cruise
    from phr_sim.records import jsonable

    steps = args.steps if args.steps is not None else (analysis_cruise.STEPS_RANGE[1] if args.until_empty else 10)
    r = analysis_cruise.walk(steps, params, args.chamber, args.mcap, argv=["phr", *sys.argv[1:]], until_empty=args.until_empty)
    d = r.as_dict()
    if args.json:
        print(json.dumps(jsonable(d), indent=2))
        return 0
    _print_table(["quantity", "value"], [
        ["steps", d["steps"]], ["distance_m", _opt(d["distance_m"])], ["step_length_m", _opt(d["step_length_m"])],
        ["heading_drift_deg", _opt(d["heading_drift_deg"])], ["gas_kg", _opt(d["gas_kg"])],
        ["gas_per_step_kg", _opt(d["gas_per_step_kg"])], ["gas_per_m_kg", _opt(d["gas_per_m_kg"])],
        ["range_m (isothermal)", _opt(d["range_m"])], ["range_m (adiabatic)", _opt(d["range_adiabatic_m"])],
        ["bottle loss_kg", _opt(d["bottle"]["loss_kg"])], ["mass balance (rel.)", _opt(d["mass_balance_rel_error"], ".2e")],
        *[[f"bottle empty ({k})", "not reached" if e is None else f"{e['distance_m']:.2f} m in {e['steps']:.1f} steps"]
          for k, e in d["bottle_empty"].items()],
        ["wall_s", _opt(d["wall_s"], ".3g")],
    ])
    if d["note"]:
        print("\n" + d["note"])
    for k, v in d["files"].items():
        print(f"{k}: {v}")
    return 0


def cmd_cruise(args: argparse.Namespace, params: params_mod.Params) -> int:
    from phr_sim.analysis import acceptance
    from phr_sim.analysis import cruise as analysis_cruise
    from phr_sim.records import jsonable
    from phr_sim.report import figures as report_figures

    if args.plot:
        from pathlib import Path

        from phr_sim.report.figures import check_output_dir

        check_output_dir(Path(args.plot).parent)
    results = analysis_cruise.stages(params)
    out = analysis_cruise.cruise(params, args.steps, chamber=args.chamber, results=results)
    if args.sensitivity:
        sens = analysis_cruise.sensitivity(params, results=results)
        out["sensitivity"] = sens
        if args.plot:
            out["figure"] = report_figures.plot_range_vs_mass(sens["mass"], args.plot)
    if args.json:
        print(json.dumps(jsonable(out), indent=2))
        return 0
    p, c, s, cmpd = out["paper"], out["corrected"], out["simulated"], out["comparison"]
    _print_table(["count", "gas per step", "steps", "step (m)", "range (m)"], [
        ["paper (its arithmetic, as printed)", f"{p['gas_per_step_MPa_L']:g} MPa L", _opt(p["steps"]), _opt(p["step_length_m"]),
         _opt(p["range_m"])],
        ["corrected, isothermal bottle", f"{c['gas_per_step_kg'] * 1e3:.3f} g", _opt(c["steps"]), _opt(c["step_length_m"]),
         _opt(c["range_m"])],
        ["corrected, adiabatic bottle", f"{c['gas_per_step_kg'] * 1e3:.3f} g", _opt(c["steps_adiabatic"]),
         _opt(c["step_length_m"]), _opt(c["range_adiabatic_m"])],
        ["corrected, as the valve applies it (levels + knee holds)", f"{c['as_applied']['gas_per_step_kg'] * 1e3:.3f} g",
         _opt(c["as_applied"]["steps"]), _opt(c["step_length_m"]), _opt(c["as_applied"]["range_m"])],
        [f"simulated walk, {s['steps']} steps", f"{s['gas_per_step_kg'] * 1e3:.3f} g", "-", _opt(s["step_length_m"]),
         _opt(s["range_m"])],
    ])
    print("\ncorrections (each keeps the ones above it)")
    _print_table(["correction", "range (m)"], [[x["what"], _opt(x["range_m"])] for x in c["corrections"]])
    g = cmpd["gas"]
    print(f"\ngas per step: analytic {g['analytic_per_step_kg'] * 1e3:.3f} g, simulated {g['simulated_per_step_kg'] * 1e3:.3f} g "
          f"(ratio {g['ratio_simulated_to_analytic']:.2f}); strokes {g['simulated_strokes_per_step_kg'] * 1e3:.3f} g, "
          f"holds {g['simulated_holds_per_step_kg'] * 1e3:.3f} g")
    for r in g["reasons"]:
        print(f"- {r}")
    print(f"analytic as applied {g['as_applied_per_step_kg'] * 1e3:.3f} g: strokes at the applied levels "
          f"{g['analytic_at_applied_levels_per_step_kg'] * 1e3:.3f} g, knee holds at {g['knee_hold_MPa']:.2f} MPa "
          f"{g['analytic_holds_per_step_kg'] * 1e3:.3f} g")
    ratios = [(k, cmpd[f"range_simulated_to_{k}"]) for k in ("corrected", "as_applied")]
    print("simulated range / analytic: " + ", ".join(f"{k.replace('_', ' ')} {_opt(r, '.2f')}" for k, r in ratios)
          + f" (agreement: within {acceptance.RANGE_TOLERANCE:.0%})")
    print(f"\nsimulated gas at the kinematic step: {cmpd['range_at_kinematic_step_with_simulated_gas_m']:.1f} m")
    if cmpd["note"]:
        print(cmpd["note"])
    if "sensitivity" in out:
        sm = out["sensitivity"]["mass"]
        print("\nrange vs trunk mass (stage 4 re-optimised)")
        _print_table(["mass_kg", "push_mean_MPa", "range_iso_m", "range_adiab_m"],
               [[_opt(a), _opt(b / 1e6), _opt(x, ".1f"), _opt(y, ".1f")] for a, b, x, y in
                zip(sm["mass_kg"], sm["push_mean_Pa"], sm["range_isothermal_m"], sm["range_adiabatic_m"])])
        sb = out["sensitivity"]["bore"]
        print("\nrange vs bore (all stages re-optimised)")
        _print_table(["bore_mm", "stage_means_MPa", "range_iso_m", "range_adiab_m"],
               [[_opt(a * 1e3), "/".join(f"{v / 1e6:.3f}" for v in b), _opt(x, ".1f"), _opt(y, ".1f")] for a, b, x, y in
                zip(sb["bore_m"], sb["stage_means_Pa"], sb["range_isothermal_m"], sb["range_adiabatic_m"])])
        su = out["sensitivity"]["supply"]
        print("\nrange vs supply")
        _print_table(["input", "MPa", "range_iso_m", "range_adiab_m"],
               [["bottle fill", _opt(a / 1e6), _opt(x, ".1f"), _opt(y, ".1f")] for a, x, y in
                zip(su["bottle_Pa"], su["bottle_range_isothermal_m"], su["bottle_range_adiabatic_m"])]
               + [["regulator outlet", _opt(a / 1e6), _opt(x, ".1f"), _opt(y, ".1f")] for a, x, y in
                  zip(su["regulator_Pa"], su["regulator_range_isothermal_m"], su["regulator_range_adiabatic_m"])])
        if out.get("figure"):
            print(f"wrote {out['figure']}")
    return 0


def _common(sub: argparse.ArgumentParser) -> None:
    sub.add_argument("--params", metavar="FILE", help="TOML parameter file (keys carry units, e.g. [trunk] mass_kg = 30)")
    sub.add_argument("--json", action="store_true", help="print one JSON object instead of a table")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="phr", description="Digital twin of a pneumatic hexapod robot.")
    subs = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    kin = subs.add_parser("kinematics", help="Sec. 6 kinematics beside the paper's numbers, or one pendulum state")
    _common(kin)
    kin.add_argument("--joint", choices=["thigh", "shank"], help="with --length-mm: one pendulum state")
    kin.add_argument("--length-mm", type=finite_float("--length-mm", 0.0), help="cylinder pin-to-pin length, mm")
    kin.add_argument("--rate-mm-s", type=finite_float("--rate-mm-s"), default=0.0, help="cylinder rate, mm/s")
    kin.add_argument("--accel-mm-s2", type=finite_float("--accel-mm-s2"), default=0.0, help="cylinder acceleration, mm/s^2")
    kin.set_defaults(run=cmd_kinematics)
    opt = subs.add_parser("optimise", help="minimum-pressure input of each gait stage (Sec. 7) by the Gauss pseudospectral method")
    _common(opt)
    opt.add_argument("--stage", choices=["1", "2", "3", "4", "all"], default="all")
    opt.add_argument("--formulation", choices=["paper", "rest-to-rest", "min-time"], default="paper")
    opt.add_argument("--actuation", choices=["single", "double"], default="single")
    opt.add_argument("--tf", type=finite_float("--tf", 1e-3, 10.0), help="final time, s (default: the paper's, moved into the feasible window)")
    opt.add_argument("--p-min", type=finite_float("--p-min", 0.0, 100.0), metavar="MPA", help="lowest valve pressure, MPa (default 0.15)")
    opt.add_argument("--p-max", type=finite_float("--p-max", 0.0, 100.0), metavar="MPA", help="highest valve pressure, MPa (default 0.8)")
    opt.add_argument("--nodes", type=int_in("--nodes", 3, 200), default=20, help="Legendre-Gauss points (3-200)")
    opt.add_argument("--omega-limit", type=finite_float("--omega-limit", 1e-3, 1e3), metavar="RAD_S", help="|omega| bound of Sec. 7 (off by default: it excludes every one-sided swing)")
    opt.add_argument("--inertia", choices=["links", "paper"], default="links", help="the twin's links or the paper's lumped Sec. 7 bodies")
    opt.add_argument("--plot", metavar="DIR", help="write the equivalents of Figs. 19-22 as PNG files into DIR")
    opt.set_defaults(run=cmd_optimise)
    run = subs.add_parser("run", help="the main job: optimise, shape through the valve, replay in MuJoCo, log, report")
    _common(run)
    run.add_argument("--out", default="out", metavar="DIR", help="folder for run.mcap, run.rrd, report.md and figures (default ./out)")
    run.add_argument("--steps", type=int_in("--steps", 1, 1000), default=4, help="steps of tripod gait (default 4)")
    run.add_argument("--formulation", choices=["paper", "rest-to-rest", "min-time"], default="paper")
    run.add_argument("--actuation", choices=["single", "double"], default="single")
    run.add_argument("--chamber", choices=["iso6358", "lag"], default="iso6358", help="chamber model between valve and cylinder")
    run.add_argument("--nodes", type=int_in("--nodes", 3, 200), default=20)
    run.add_argument("--no-rrd", action="store_true", help="skip the Rerun recording")
    run.set_defaults(run=cmd_run)
    rep = subs.add_parser("replay", help="replay one stage or the gait open loop in MuJoCo, from the optimiser or a schedule file")
    _common(rep)
    rep.add_argument("--stage", type=int_in("--stage", 1, 4), help="replay stage 1-4 on its rig")
    rep.add_argument("--gait", action="store_true", help="replay the tripod gait on the free hexapod")
    rep.add_argument("--steps", type=int_in("--steps", 1, 1000), default=4)
    rep.add_argument("--schedule", metavar="FILE", help="CSV: time_s,<actuator>_MPa,... (a valve controller's log), instead of the optimiser's pressures")
    rep.add_argument("--chamber", choices=["iso6358", "lag"], default="iso6358")
    rep.add_argument("--mcap", metavar="FILE", help="write an MCAP log")
    rep.add_argument("--rrd", metavar="FILE", help="write a Rerun recording")
    rep.set_defaults(run=cmd_replay)
    _add_cruise_parsers(subs, _common)
    from phr_sim.report import paper_report

    paper_report.add_parser(subs, _common)
    viewer = subs.add_parser("view", help="MuJoCo's viewer on the twin (needs a display)")
    viewer.add_argument("--params", metavar="FILE", help="TOML parameter file")
    viewer.add_argument("--rig", choices=["free", "single_leg"], default="free")
    viewer.set_defaults(run=cmd_view)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        robot = params_mod.load(args.params)
        return args.run(args, robot)
    except KeyboardInterrupt:
        print("phr: interrupted", file=sys.stderr)
        return 130
    except PhrError as exc:
        print(f"phr: error: {exc}", file=sys.stderr)
        return next((code for kind, code in EXIT_CODES.items() if isinstance(exc, kind)), 2)
    except Exception:
        traceback.print_exc()
        print("phr: internal error: this is a bug in phr-sim; please report it with the command line and the traceback above", file=sys.stderr)
        return 70


if __name__ == "__main__":
    sys.exit(main())
