"""``phr run``: the main job (optimise, replay in MuJoCo, log, report; :mod:`phr_sim.pipeline`)."""

from __future__ import annotations

import argparse
import math
import sys

from phr_sim import params as params_mod
from phr_sim.cli.common import (
    HelpFormatter,
    ProgressBar,
    add_common,
    add_quiet,
    add_regulators,
    add_video,
    check_mujoco_gl,
    check_valve_only,
    fmt,
    int_in,
    opt,
    print_json,
    print_over_pressure,
    print_table,
)


def add_parser(subs) -> None:
    """Register ``phr run`` on the subparsers ``subs``."""
    p = subs.add_parser("run", help="the main job: optimise the valve program, replay it in MuJoCo, log, report", description="The main job: optimise the gait's valve program (or, --formulation paper, the paper's pressures shaped through the valve), replay it in MuJoCo, log, report.",
                          epilog="examples:\n  phr run\n  phr run --out out --steps 10\n  phr run --levels-MPa 0.15,0.55\n  phr run --params phr_sim/designs/closed_gait.toml --json", formatter_class=HelpFormatter)
    add_common(p)
    p.add_argument("--out", default="out", metavar="DIR", help="folder for run.mcap, run.rrd, report.md and figures (default ./out)")
    p.add_argument("--steps", type=int_in("--steps", 1, 1000), default=4, help="steps of tripod gait (default 4)")
    p.add_argument("--formulation", choices=["valve", "paper", "rest-to-rest", "min-time"], default="valve",
                   help="valve: the gait's valve-true program (chamber pressures as states, valve actions and regulator "
                        "settings as the answer), replayed as optimised; paper: the paper's minimum-pressure inputs, "
                        "shaped through the valve (the reproduction)")
    add_regulators(p, applies="--formulation valve only")
    p.add_argument("--actuation", choices=["single", "double"], default="single")
    p.add_argument("--chamber", choices=["iso6358", "lag"], default="iso6358", help="chamber model between valve and cylinder")
    p.add_argument("--nodes", type=int_in("--nodes", 3, 200), default=20,
                   help="Legendre-Gauss points of the pressure formulations (the valve formulation sets its own meshes)")
    p.add_argument("--no-rrd", action="store_true", help="skip the Rerun recording")
    add_video(p, rrd=True)
    add_quiet(p)
    p.set_defaults(run=command)


#: What the table prints for a stroke that never reached its stop (its impact speed is not a number).
NO_STOP = "no stop"


def _impact(replay: dict) -> str:
    speed = replay.get("impact_speed_m_s", math.nan)
    if not replay:
        return ""
    return NO_STOP if speed is None or not math.isfinite(speed) else fmt(speed)


def command(args: argparse.Namespace, *, params: params_mod.Params) -> int:
    check_valve_only(args)
    if args.video:
        check_mujoco_gl()  # a bad MUJOCO_GL fails MuJoCo's import
    from phr_sim import pipeline
    from phr_sim.analysis import acceptance

    extra = {"progress": lambda message: None} if args.quiet else {}
    with ProgressBar(f"walking {args.steps} steps", quiet=args.quiet) as bar:
        result = pipeline.run(args.out, params=params, steps=args.steps, formulation=args.formulation,
                              actuation=args.actuation, chamber=args.chamber, nodes=args.nodes, rrd=not args.no_rrd,
                              argv=["phr", *sys.argv[1:]], video=args.video, gait_progress=bar,
                              video_in_rrd=args.video_in_rrd, regulators=args.regulators, levels_Pa=args.levels_Pa,
                              **extra)
    data = result.as_dict()
    verdict = acceptance.verdict(result.replays, result.gait)
    data["verdict"] = verdict.as_dict()
    if args.json:
        print_json(data)
    elif result.formulation == "valve":
        _valve_table(data)
    else:
        rows = []
        for s in data["stages"]:
            rep = s["replay"] or {}
            rows.append([s["stage"], s["joint"], "yes" if s["feasible"] else "NO", fmt(s["tf_s"]),
                         fmt(s["p_mean_MPa"]) if s["p_mean_MPa"] is not None else "",
                         opt(rep.get("theta_end_error_deg")), opt(rep.get("range_deg")),
                         _impact(rep), ("yes" if rep.get("within_2_percent") else "no") if rep else "-",
                         rep.get("chambers_over_valve_rating", "")])
        print_table(["stage", "joint", "feasible", "tf_s", "p_mean_MPa", "twin_end_error_deg", "range_deg",
                      "impact_m_s", "within_2%", "over_valve_rating"], rows)
        for s in data["stages"]:
            if not s["feasible"]:
                print(f"stage {s['stage']} infeasible: {s['reason']}")
        if any(_impact(s["replay"] or {}) == NO_STOP for s in data["stages"]):
            print(f"{NO_STOP}: the stroke did not reach its cylinder's stop within the replay (no arrival "
                  "speed; t_stop_s and impact_speed_m_s are null in --json)")
    if not args.json:
        g = data["gait"]
        if g:
            print(f"\ngait: {g['steps']} steps, {g['distance_m']:.3f} m, heading drift {g['heading_drift_deg']:.2f} deg, "
                  f"lateral {g['lateral_drift_m'] * 1e3:.1f} mm, trunk drop {g['trunk_drop_mm']:.1f} mm, "
                  f"touchdown {g['touchdown_speed_m_s']:.2f} m/s, gas {g['gas_kg'] * 1e3:.2f} g, "
                  f"{g['chambers_over_valve_rating']} chambers above the valve's rating")
            print(f"gait: gas predicted {g['gas_predicted_kg'] * 1e3:.2f} g by the optimiser's model for the same {g['steps']} steps "
                  f"from home, {100 * g['gas_predicted_rel_error']:+.1f} % against the twin's "
                  f"(target within {100 * acceptance.GAS_PREDICTED_TOLERANCE:g} %)")
        for s in data["stages"]:
            print_over_pressure(f"stage {s['stage']}", (s["replay"] or {}).get("over_pressure", []))
        if g:
            print_over_pressure("gait", g["over_pressure"])
        for key, path in data["files"].items():
            print(f"{key}: {path}")
        print(verdict.line)
    program_feasible = (data.get("program") or {}).get("feasible", True)  # a valve-true gait's set of settings
    return 0 if program_feasible and all(s["feasible"] for s in data["stages"]) else 3


def _valve_table(data: dict) -> None:
    """The stage table of a valve-true run: each stage's program and its replay over the whole stroke."""
    prog = data.get("program") or {}
    if prog.get("feasible", True):
        print(f"valve-true program: regulators {' / '.join(fmt(x) for x in prog.get('regulators_MPa', []))} MPa, "
              f"{opt(prog.get('gas_per_step_g'))} g of gas per step (the stages, the knees' charge)")
    else:
        print("valve-true program: none; each stage's own optimum, not replayed:")
    rows = []
    for s in data["stages"]:
        rep = s["replay"] or {}
        level = s["program"]["regulators_MPa"][0] if s.get("program") else None
        rows.append([s["stage"], s["joint"], "yes" if s["feasible"] else "NO", opt(level), opt(s["tf_s"]),
                     opt(rep.get("t_stop_predicted_s")), opt(rep.get("t_stop_s")),
                     opt(rep.get("max_error_deg")), opt(rep.get("range_deg")),
                     ("yes" if rep.get("passes") else "no") if rep else "-", rep.get("chambers_over_valve_rating", "")])
    print_table(["stage", "joint", "feasible", "level_MPa", "program_end_s", "t_stop_pred_s", "t_stop_twin_s",
                 "max_error_deg", "range_deg", "pass", "over_valve_rating"], rows)
    if not prog.get("feasible", True):
        print(f"\nthe gait has no valve program (nothing replayed): {prog['reason']}")
