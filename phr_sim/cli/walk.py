"""``phr walk``: N steps of the tripod gait in MuJoCo with the chamber model, one bottle debited."""

from __future__ import annotations

import argparse
import contextlib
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
    int_in,
    opt,
    print_json,
    print_over_pressure,
    print_table,
)


def add_parser(subs) -> None:
    """Register ``phr walk`` on the subparsers ``subs``."""
    p = subs.add_parser("walk", help="walk N steps of the tripod gait with the chamber model; gas, bottle, range", description="Walk N steps of the tripod gait with the chamber model; gas, bottle, range.",
                          epilog="examples:\n  phr walk --steps 10\n  phr walk --steps 10 --params closed_gait\n  phr walk --steps 10 --formulation valve\n  phr walk --steps 10 --levels-MPa 0.15,0.55\n  phr walk --until-empty --params phr_sim/designs/closed_gait.toml", formatter_class=HelpFormatter)
    add_common(p)
    p.add_argument("--steps", type=int_in("--steps", 1, 1000), default=None,
                   help="steps (1-1000; default 10, or 1000 with --until-empty)")
    p.add_argument("--until-empty", action="store_true",
                   help="walk until the bottle reaches the regulator's floor (both discharge bounds): the range walked")
    p.add_argument("--chamber", choices=["iso6358", "lag"], default="iso6358",
                   help="chamber model between valve and cylinder")
    p.add_argument("--formulation", choices=["valve", "paper"], default="valve",
                   help="whose valve program walks: the valve-true gait program (phr optimise --formulation valve "
                        "--gait), or the paper's optimised pressures shaped through the valve (the reproduction)")
    add_regulators(p, applies="--formulation valve only")
    p.add_argument("--mcap", metavar="FILE", help="write the walk as an MCAP log (Foxglove)")
    add_video(p)
    add_quiet(p)
    p.set_defaults(run=command)


def command(args: argparse.Namespace, *, params: params_mod.Params) -> int:
    if args.video:
        check_mujoco_gl()  # a bad MUJOCO_GL fails MuJoCo's import
    from phr_sim.analysis import acceptance
    from phr_sim.analysis import cruise as analysis_cruise
    from phr_sim.gait.layout import action_windows
    from phr_sim.twin.loop import FanOut

    check_valve_only(args)
    if args.levels_Pa is not None:
        from phr_sim.optimal.valve_gait import check_levels

        check_levels(args.levels_Pa, params=params)  # before any file is written
    steps = args.steps if args.steps is not None else (analysis_cruise.STEPS_RANGE[1] if args.until_empty else 10)
    with contextlib.ExitStack() as stack:
        recorder, files, video = None, {}, None
        if args.video:
            from phr_sim.twin import render

            video = render.VideoRecorder(args.video)  # the path and OpenGL, before the optimiser
        if args.mcap:
            from phr_sim.records import (
                check_writable,
                exit_on_signal,
                run_log,
            )
            from phr_sim.records.recorder import TwinRecorder

            check_writable(args.mcap)
            log = stack.enter_context(run_log(args.mcap, params=params, argv=["phr", *sys.argv[1:]]))
            stack.enter_context(exit_on_signal(log))
            files = {"mcap": str(args.mcap)}
        results, layout = _gait(args, params=params)
        if args.mcap:
            recorder = TwinRecorder(log, stages=action_windows(layout, steps))
        if video is not None:
            stack.enter_context(video)
            video.label = render.gait_label(layout)
            files["video"] = str(args.video)
        what = "walking until the bottle is empty" if args.until_empty else f"walking {steps} steps"
        bar = stack.enter_context(ProgressBar(what, quiet=args.quiet))
        r = analysis_cruise.walk(results, steps, params=params, chamber=args.chamber, recorder=FanOut(recorder, video),
                                 files=files, until_empty=args.until_empty, progress=bar, layout=layout,
                                 predict_gas=True)
        if args.mcap:
            log.over_pressure([e.as_dict() for e in r.excursions])
    verdict = acceptance.verdict(None, r)  # a walk replays no stage on its rig; phr run does
    d = r.as_dict()
    d["verdict"] = verdict.as_dict()
    if args.json:
        print_json(d)
        return 0
    print_table(["quantity", "value"], [
        ["formulation", d["formulation"]], ["regulators_MPa", " / ".join(f"{x:.4g}" for x in d["regulators_MPa"])],
        ["steps", d["steps"]], ["distance_m", opt(d["distance_m"])], ["step_length_m", opt(d["step_length_m"])],
        ["heading_drift_deg", opt(d["heading_drift_deg"])], ["gas_kg", opt(d["gas_kg"])],
        ["gas_per_step_kg", opt(d["gas_per_step_kg"])],
        ["gas per steady step_kg (twin / optimiser's model)",
         f"{opt(d['gas_per_step_steady_kg'])} / {opt(d['gas_predicted_per_step_kg'])}" if d["steps"] > analysis_cruise.STEADY_FROM
         else f"- (steady from step {analysis_cruise.STEADY_FROM + 1} on) / {opt(d['gas_predicted_per_step_kg'])}"],
        ["gas_per_m_kg", opt(d["gas_per_m_kg"])],
        ["range_m (isothermal)", opt(d["range_m"])], ["range_m (adiabatic)", opt(d["range_adiabatic_m"])],
        ["bottle loss_kg", opt(d["bottle"]["loss_kg"])], ["mass balance (rel.)", opt(d["mass_balance_rel_error"], ".2e")],
        *[[f"bottle empty ({k})", "not reached" if e is None else f"{e['distance_m']:.2f} m in {e['steps']:.1f} steps"]
          for k, e in d["bottle_empty"].items()],
        ["chambers over the valve rating", d["chambers_over_valve_rating"]],
        ["wall_s", opt(d["wall_s"], ".3g")],
    ])
    print_over_pressure("walk", d["over_pressure"])
    if d["note"]:
        print("\n" + d["note"])
    for k, v in d["files"].items():
        print(f"{k}: {v}")
    print(verdict.line)
    return 0


def _gait(args: argparse.Namespace, *, params: params_mod.Params):
    """The four stages and the step's layout of ``--formulation``."""
    from phr_sim.gait.layout import gait_layout, valve_gait_plan

    if args.formulation == "paper":
        from phr_sim.optimal.stages import optimise_gait

        results = optimise_gait(params)
        return results, gait_layout(results, params=params)
    gait, layout = valve_gait_plan(params=params, regulators=args.regulators, levels_Pa=args.levels_Pa)
    return gait.stages, layout
