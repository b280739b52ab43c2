"""``phr replay``: one stage or the tripod gait replayed open loop in MuJoCo, from the optimiser or a valve log."""

from __future__ import annotations

import argparse
import math
import sys

from phr_sim import params as params_mod
from phr_sim.cli.common import (
    HelpFormatter,
    add_common,
    add_video,
    check_mujoco_gl,
    fmt,
    int_in,
    print_json,
    print_over_pressure,
    print_table,
)
from phr_sim.errors import Infeasible, ParameterError
from phr_sim.inputs import read_text


def add_parser(subs) -> None:
    """Register ``phr replay`` on the subparsers ``subs``."""
    p = subs.add_parser("replay", help="replay one stage or the gait open loop in MuJoCo, from the optimiser or a schedule file", description="Replay one stage or the gait open loop in MuJoCo, from the optimiser or a schedule file.",
                          epilog="examples:\n  phr replay --stage 4\n  phr replay --gait --steps 4 --mcap gait.mcap\n  phr replay --stage 2 --schedule valve_log.csv\n  phr replay --stage 2 --formulation valve\n  phr replay --gait --steps 4 --formulation valve", formatter_class=HelpFormatter)
    add_common(p)
    p.add_argument("--stage", type=int_in("--stage", 1, 4), help="replay stage 1-4 on its rig")
    p.add_argument("--gait", action="store_true", help="replay the tripod gait on the free hexapod")
    p.add_argument("--steps", type=int_in("--steps", 1, 1000), help="with --gait: tripod steps (default 4)")
    p.add_argument("--schedule", metavar="FILE", help="CSV: time_s,<actuator>_MPa,... (a valve controller's log), instead of the optimiser's pressures")
    p.add_argument("--chamber", choices=["iso6358", "lag"], default="iso6358")
    p.add_argument("--formulation", choices=["paper", "valve"], default="paper",
                   help="valve: replay the stage's or (--gait) the gait's valve-true program (phr optimise --formulation valve [--gait]) as it is")
    p.add_argument("--mcap", metavar="FILE", help="write an MCAP log")
    p.add_argument("--rrd", metavar="FILE", help="write a Rerun recording")
    add_video(p, rrd=True)
    p.set_defaults(run=command)


def _cell(value):
    """A table cell: numbers at four digits; a number that is not one (a stroke that never reached
    its stop has no stop time and no arrival speed) says so."""
    if not isinstance(value, float):
        return value
    return fmt(value) if math.isfinite(value) else "not reached (no stop within the replay)"


def command(args: argparse.Namespace, *, params: params_mod.Params) -> int:
    if args.video:
        check_mujoco_gl()  # a bad MUJOCO_GL fails MuJoCo's import
    from phr_sim.analysis import acceptance
    from phr_sim.gait.layout import action_windows, gait_layout
    from phr_sim.optimal import stages as optimal_stages
    from phr_sim.pneumatics import program as pneumatics_program
    from phr_sim.records import check_writable, exit_on_signal, run_log
    from phr_sim.records.recorder import TwinRecorder
    from phr_sim.twin import stage as twin_stage
    from phr_sim.twin import walk as twin_walk
    from phr_sim.twin.loop import FanOut

    if (args.stage is None) == (not args.gait):
        raise ParameterError("choose one of --stage N and --gait", hint="e.g. phr replay --stage 4, or phr replay --gait --steps 4")
    if args.steps is not None and not args.gait:
        raise ParameterError("--steps counts the steps of --gait; a stage replay is one stroke", value=f"--steps {args.steps}",
                             hint="phr replay --gait --steps N")
    args.steps = 4 if args.steps is None else args.steps
    if args.formulation == "valve" and args.schedule:
        raise ParameterError("--formulation valve replays the optimiser's own program, not a schedule", value="--schedule",
                             hint="phr replay --stage N --formulation valve, or --gait --formulation valve")
    if args.video_in_rrd and not (args.video and args.rrd):
        raise ParameterError("--video-in-rrd puts the video's frames into the Rerun recording",
                             hint="give both: --video FILE.mp4 --rrd FILE.rrd")
    for path in (args.mcap, args.rrd):
        if path:
            check_writable(path)
    video = None
    if args.video:
        from phr_sim.twin import render

        video = render.VideoRecorder(args.video)  # the path and OpenGL, before the optimiser
    program = None
    if args.schedule:
        program = pneumatics_program.Program.from_csv(read_text(args.schedule, "schedule"), params=params)
    numbers = [args.stage] if args.stage is not None else [1, 2, 3, 4]
    layout = valve_gait = None
    if args.formulation == "valve" and args.gait:
        from phr_sim.gait.layout import step_program, valve_gait_plan

        valve_gait, layout = valve_gait_plan(params=params)
        results = valve_gait.stages
    elif args.formulation == "valve":
        from phr_sim.optimal import valve_stage

        results = {n: valve_stage.optimise_valve(n, params=params) for n in numbers}
    else:
        results = {n: optimal_stages.optimise(n, params=params) for n in numbers}
    infeasible = [r for r in results.values() if not r.feasible]
    if infeasible:
        raise Infeasible(f"stage {infeasible[0].stage.number} has no solution to replay: {infeasible[0].reason}")
    mcap = run_log(args.mcap, params=params, argv=["phr", *sys.argv[1:]]) if args.mcap else None
    rrd = None
    if args.rrd:
        from phr_sim.records import RerunLog

        rrd = RerunLog(args.rrd)
    if args.stage is not None:
        stage = results[args.stage]
        windows = [(f"stage {args.stage}: {stage.stage.name}", 0.0, stage.tf_s)]
    else:
        layout = gait_layout(results, params=params) if layout is None else layout
        windows = action_windows(layout, args.steps)
    if args.video_in_rrd:
        video.also = rrd.image
    recorder = FanOut(TwinRecorder(mcap, rrd, stages=windows) if (mcap or rrd) else None, video)
    try:
        with exit_on_signal(*(log for log in (mcap, rrd) if log is not None)):  # Ctrl-C keeps the logs readable
            if video is not None and args.stage is not None:
                video.label = lambda t: windows[0][0]
            elif video is not None:
                video.label = render.gait_label(layout)
            if args.stage is not None:
                rep = twin_stage.stage_replay(results[args.stage], params=params, chamber=args.chamber, recorder=recorder, program=program)
                data = {"stage": args.stage, "replay": acceptance.stage_metrics(rep)}
            else:
                rep = twin_walk.gait_replay(results, args.steps, params=params, chamber=args.chamber, recorder=recorder,
                                            program=program, layout=layout)
                data = {"gait": rep.metrics()}
            if valve_gait is not None:
                data["program"] = step_program(layout, valve_gait, params=params)
            elif args.formulation == "valve":
                data["program"] = results[args.stage].program.as_dict()
            if mcap is not None:
                mcap.over_pressure([e.as_dict() for e in rep.excursions])
                if "program" in data:
                    mcap.valve_program(data["program"])
    finally:
        for log in (mcap, rrd, video):
            if log is not None:
                log.close()
    data["files"] = {k: v for k, v in (("mcap", args.mcap), ("rrd", args.rrd), ("video", args.video)) if v}
    if args.json:
        print_json(data)
    else:
        body = data.get("replay") or data.get("gait")
        print_table(["quantity", "value"], [[k, _cell(v)] for k, v in body.items() if k != "over_pressure"])
        print_over_pressure("replay", body["over_pressure"])
    return 0
