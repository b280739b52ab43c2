"""``phr video``: an MP4 of N steps of a design's tripod gait, rendered headless."""

from __future__ import annotations

import argparse
import os
import time

from phr_sim import params as params_mod
from phr_sim.cli.common import (
    HelpFormatter,
    ProgressBar,
    add_common,
    add_quiet,
    check_mujoco_gl,
    int_in,
    print_json,
    print_table,
)


def add_parser(subs) -> None:
    """Register ``phr video`` on the subparsers ``subs``."""
    p = subs.add_parser("video", help="render N steps of the tripod gait to an MP4 (headless)",
                        description="Render N steps of the tripod gait of a design to an MP4, headless "
                                    "(MUJOCO_GL=egl, or osmesa without a GPU): 640x480, 30 frames per simulated "
                                    "second, the camera on the trunk, the time and the stage on each frame.",
                        epilog="examples:\n  MUJOCO_GL=egl phr video walk.mp4\n"
                               "  MUJOCO_GL=egl phr video --params closed_gait --steps 10 closed.mp4",
                        formatter_class=HelpFormatter)
    add_common(p)
    p.add_argument("--steps", type=int_in("--steps", 1, 1000), default=4, help="steps of tripod gait")
    p.add_argument("--chamber", choices=["iso6358", "lag"], default="iso6358", help="chamber model between valve and cylinder")
    add_quiet(p)
    p.add_argument("file", metavar="FILE.mp4", help="the video to write")
    p.set_defaults(run=command)


def command(args: argparse.Namespace, *, params: params_mod.Params) -> int:
    check_mujoco_gl()  # a bad MUJOCO_GL fails MuJoCo's import
    from phr_sim.gait.layout import gait_layout
    from phr_sim.optimal.stages import optimise_gait
    from phr_sim.twin import render
    from phr_sim.twin import walk as twin_walk

    video = render.VideoRecorder(args.file)  # the path and OpenGL, before the optimiser
    results = optimise_gait(params)
    layout = gait_layout(results, params=params)
    video.label = render.gait_label(layout)
    t0 = time.perf_counter()
    with video, ProgressBar(f"rendering {args.steps} steps", quiet=args.quiet) as bar:
        g = twin_walk.gait_replay(results, args.steps, params=params, chamber=args.chamber, layout=layout,
                                  recorder=video, progress=bar)
    data = {"video": str(args.file), "frames": video.frames, "size": [video.width, video.height], "fps": video.fps,
            "bytes": os.path.getsize(args.file), "steps": g.steps, "distance_m": g.distance_m,
            "wall_s": time.perf_counter() - t0, "render_s": video.render_s}
    if args.json:
        print_json(data)
    else:
        print_table(["quantity", "value"], [[k, f"{v:.4g}" if isinstance(v, float) else v] for k, v in data.items()])
    return 0
