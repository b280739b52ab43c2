"""The main job, ``phr run``: optimise the gait's valve program (``formulation="valve"``; or the
four stages of the paper's formulation, shaped through the valve), replay each stage and N steps of
gait in MuJoCo, record the gait to MCAP and Rerun, and write a report.

This is an edge module: it writes files and reports progress through a callback; the numerics it
calls live in :mod:`phr_sim.optimal.valve_gait`, :mod:`phr_sim.optimal.stages`,
:mod:`phr_sim.pneumatics.valve` and :mod:`phr_sim.twin.stage`.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Callable

from phr_sim.analysis.run_result import RunResult
from phr_sim.errors import ParameterError
from phr_sim.gait import gas as gait_gas
from phr_sim.gait import layout
from phr_sim.optimal import stages as optimal_stages
from phr_sim.optimal import valve_gait
from phr_sim.params import MPA, Params
from phr_sim.records import check_writable, exit_on_signal, run_log
from phr_sim.records.recorder import TwinRecorder
from phr_sim.report import figures
from phr_sim.twin import render, walk
from phr_sim.twin import stage as twin_stage
from phr_sim.twin.loop import FanOut


def regulators_phrase(levels_Pa, regulators: int | None, *, params: Params) -> str:
    """What a valve-true gait is searched on, in words: the user's settings (gauge Pa) where
    given, else at most ``regulators`` regulators (default ``[valve] regulators``)."""
    if levels_Pa is not None:
        return f"on the settings {' / '.join(f'{p / MPA:.4g}' for p in levels_Pa)} MPa"
    return f"on at most {regulators or params.valve.regulators} regulators"


def _progress_stderr(message: str) -> None:
    print(f"phr run: {message}", file=sys.stderr, flush=True)


def run(
    out_dir: str | Path,
    *, params: Params | None = None,
    steps: int = 4,
    formulation: str = "paper",
    actuation: str = "single",
    chamber: str = "iso6358",
    nodes: int = 20,
    rrd: bool = True,
    argv: list[str] | None = None,
    progress: Callable[[str], None] = _progress_stderr,
    video: str | Path | None = None,
    gait_progress: Callable[[float, float], None] | None = None,
    video_in_rrd: bool = False,
    regulators: int | None = None,
    levels_Pa: tuple[float, ...] | None = None,
) -> RunResult:
    """The whole chain on ``params`` (the paper's robot by default); files go to ``out_dir``.

    ``video``: an MP4 of the gait (:class:`render.VideoRecorder`; path and OpenGL checked first).
    ``gait_progress(t, duration)``: called every frame of the gait (:func:`walk.gait_replay`).
    ``video_in_rrd``: the video's frames also into ``run.rrd`` (needs ``video`` and ``rrd``).
    ``formulation="valve"``: the gait's valve-true program (:func:`valve_gait.optimise_valve_gait`,
    on at most ``regulators`` settings, default ``[valve] regulators``, or on the fixed ``levels_Pa``);
    each stage replays its program as optimised and the gait walks it. The gait's gas is also predicted by the optimiser's model for the same steps from the same
    start (:func:`gait_gas.predicted_gas_kg` from ``"home"``; ``RunResult.gas_predicted_kg``).
    """
    if formulation == "valve" and (actuation != "single" or nodes != 20):
        raise ParameterError("the valve-true formulation sets its own meshes and vents the braking port",
                             value=f"actuation={actuation}, nodes={nodes}", allowed="actuation single, nodes 20 (the default)")
    if formulation != "valve" and (regulators is not None or levels_Pa is not None):
        raise ParameterError("regulators and levels_Pa apply to the valve-true formulation only", value=formulation,
                             allowed="valve")
    params = params or Params()
    if levels_Pa is not None:
        valve_gait.check_levels(levels_Pa, params=params)  # before any file is written
    out = figures.check_output_dir(out_dir)
    paths = {"mcap": out / "run.mcap", "rrd": out / "run.rrd", "report": out / "report.md"}
    for key in ("mcap", "rrd", "report"):
        check_writable(paths[key])
    if video_in_rrd and (video is None or not rrd):
        raise ParameterError("the video's frames go into the Rerun recording only with a video and the recording",
                             value="video_in_rrd", hint="phr run --video FILE.mp4 --video-in-rrd (without --no-rrd)")
    if video is not None:
        render.VideoRecorder(video).close()  # the path and the OpenGL context, before any work
    result = RunResult(formulation=formulation)
    try:
        gait_layout = None
        if formulation == "valve":
            progress(f"optimising the gait's valve program (valve-true, {regulators_phrase(levels_Pa, regulators, params=params)})")
            gait, gait_layout = layout.valve_gait_plan(params=params, regulators=regulators, levels_Pa=levels_Pa,
                                                       require=False)
            result.stages = [gait.stages[n] for n in (1, 2, 3, 4)]
            result.valve_gait = gait
            feasible = dict(gait.stages) if gait.feasible else {}
            result.levels_Pa = gait.regulators_Pa
            if gait_layout is not None:
                result.program = layout.step_program(gait_layout, gait, params=params)
        else:
            progress(f"optimising the four stages ({formulation}, {actuation})")
            result.stages = [optimal_stages.optimise(n, formulation, actuation, nodes=nodes, params=params) for n in (1, 2, 3, 4)]
            feasible = {r.stage.number: r for r in result.stages if r.feasible}
            result.levels_Pa = layout.valve_levels(list(feasible.values()), params=params)
        for n, r in feasible.items():
            progress(f"replaying stage {n} ({r.stage.name}) in MuJoCo")
            result.replays[n] = twin_stage.stage_replay(r, params=params, chamber=chamber, levels=result.levels_Pa)
        if len(feasible) == 4:
            progress(f"walking {steps} steps of the tripod gait")
            with run_log(paths["mcap"], params=params, argv=argv if argv is not None else sys.argv) as mcap:
                rerun_log = None
                if rrd:
                    from phr_sim.records import RerunLog

                    rerun_log = RerunLog(paths["rrd"])
                movie = None
                try:
                    if gait_layout is None:
                        gait_layout = layout.gait_layout(feasible, params=params, levels=result.levels_Pa)
                    if video is not None:
                        movie = render.VideoRecorder(video, label=render.gait_label(gait_layout))
                        if video_in_rrd:
                            movie.also = rerun_log.image
                    with exit_on_signal(mcap, *( [rerun_log] if rerun_log else [])):
                        recorder = FanOut(TwinRecorder(mcap, rerun_log, stages=layout.action_windows(gait_layout, steps)), movie)
                        result.gait = walk.gait_replay(feasible, steps, params=params, chamber=chamber,
                                                         layout=gait_layout, recorder=recorder, progress=gait_progress)
                    mcap.over_pressure([e.as_dict() for e in result.gait.excursions])
                    if result.program is not None:
                        mcap.valve_program(result.program)
                finally:
                    if rerun_log is not None:
                        rerun_log.close()
                    if movie is not None:
                        movie.close()
            progress("predicting the gait's gas by the optimiser's model")
            result.gas_predicted_kg = gait_gas.predicted_gas_kg(feasible, gait_layout, params=params, steps=steps,
                                                                start="home")
            result.files["mcap"] = str(paths["mcap"])
            if rrd:
                result.files["rrd"] = str(paths["rrd"])
            if video is not None:
                result.files["video"] = str(video)
    except (KeyboardInterrupt, SystemExit):
        result.interrupted = True
        raise
    finally:
        from phr_sim.report import run_report

        run_report.write(result, out, paths["report"], params=params)
        result.files["report"] = str(paths["report"])
        progress(f"wrote {paths['report']}")
    return result
