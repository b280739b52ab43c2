"""Benchmarks of phr-sim: speed is measured here, correctness in the tests.

Run ``python scripts/bench.py [section ...]``; each section prints its figures and, where a target
exists, the target and a ratio against a baseline measured in the same run.
"""

from __future__ import annotations

import statistics
import sys
import time
from typing import Callable

import numpy as np


def timed(fn: Callable[[], object], repeat: int = 7, number: int = 1) -> float:
    """Median seconds per call of ``fn`` over ``repeat`` rounds of ``number`` calls."""
    samples = []
    for _ in range(repeat):
        start = time.perf_counter()
        for _ in range(number):
            fn()
        samples.append((time.perf_counter() - start) / number)
    return statistics.median(samples)


def bench_kinematics() -> None:
    from phr_sim.robot import kinematics

    kinematics.parallel_pendulum("thigh", 0.22)
    scalar = timed(lambda: kinematics.parallel_pendulum("thigh", 0.22, 0.5, 10.0), repeat=7, number=2000)
    lengths = np.linspace(0.198, 0.248, 1_000_000)
    vector = timed(lambda: kinematics.parallel_pendulum("thigh", lengths, 0.5, 10.0), repeat=5)
    rate = lengths.size / vector
    print("kinematics.parallel_pendulum")
    print(f"  scalar call       {scalar * 1e6:8.2f} us   (target <= 20 us)")
    print(f"  vectorised        {rate / 1e6:8.2f} M lengths/s   (target >= 1 M/s; {scalar * rate:.0f}x the scalar rate)")


def bench_run() -> None:
    """The main job and the cost of its records: the gait replay with and without MCAP + Rerun."""
    import tempfile

    from phr_sim import pipeline
    from phr_sim.optimal import stages as optimal_stages
    from phr_sim.records import McapLog, RerunLog
    from phr_sim.records.recorder import TwinRecorder
    from phr_sim.twin import walk as twin_walk

    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        pipeline.run(tmp, progress=lambda message: None)
        total = time.perf_counter() - start
        results = {n: optimal_stages.optimise(n) for n in (1, 2, 3, 4)}
        bare = timed(lambda: twin_walk.gait_replay(results, 4), repeat=3)

        def logged():
            with McapLog(f"{tmp}/b.mcap") as mcap:
                rrd = RerunLog(f"{tmp}/b.rrd")
                twin_walk.gait_replay(results, 4, recorder=TwinRecorder(mcap, rrd))
                rrd.close()

        with_logs = timed(logged, repeat=3)
    print("phr run (4 stages optimised and replayed, 4 gait steps, MCAP + Rerun + report)")
    print(f"  wall time         {total:8.2f} s   (target <= 60 s, aim 5 s)")
    print(f"  gait replay, bare {bare:8.2f} s for 4 steps")
    print(f"  with records      {with_logs:8.2f} s   (overhead {100 * (with_logs / bare - 1):.0f} %, target <= 25 %)")


def bench_walk(steps: int = 100) -> None:
    """A 100-step walk with the chamber model (stages optimised beforehand, not timed), for the
    paper's robot and the closed-gait design; baseline: the same walk with the first-order lag."""

    from phr_sim import params
    from phr_sim.analysis import cruise
    from phr_sim.optimal import stages as optimal_stages

    design = params.design_path("closed_gait")
    print(f"phr walk --steps {steps} (one core; wall time of the walk, target <= 60 s)")
    for name, p in (("paper's robot", params.Params()), ("closed-gait design", params.load(design))):
        results = optimal_stages.optimise_gait(p)
        walks = {}
        for chamber in ("iso6358", "lag"):
            start = time.perf_counter()
            w = cruise.walk(results, steps, params=p, chamber=chamber)
            walks[chamber] = (time.perf_counter() - start, w)
        wall, w = walks["iso6358"]
        simulated = steps * w.step_time_s
        print(f"  {name:19s} {wall:6.1f} s for {simulated:5.1f} s simulated ({simulated / wall:.2f}x real time), "
              f"{w.distance_m:.2f} m; {wall / walks['lag'][0]:.2f}x the lag model's {walks['lag'][0]:.1f} s")


def bench_chambers(steps: int = 20, reference: bool = True) -> None:
    """Walks of ``steps`` steps with the compiled chamber bank against the Python chambers (the
    reference; left out with ``reference=False``) and a bare MuJoCo rollout: ``mj_step`` alone on
    the same model from the same state, one call per physics step, fed the walk's recorded ``ctrl``
    (the same contacts, so the same MuJoCo work). Both robots, all in this run; the stages are
    optimised beforehand, not timed."""

    import mujoco

    from phr_sim import params
    from phr_sim.analysis import cruise
    from phr_sim.gait import layout as gait_layout
    from phr_sim.optimal import stages as optimal_stages
    from phr_sim.twin import loop
    from phr_sim.twin.chambers import Pneumatics
    from phr_sim.twin.twin import Twin

    design = "closed_gait"
    print(f"chamber bank, {steps}-step walks (one core; issue #18 target: a walk within 1.3x of a bare rollout)")
    for name, p in (("paper's robot", params.Params()), ("closed-gait design", params.load(design))):
        results = optimal_stages.optimise_gait(p)
        cruise.walk(results, 1, params=p)  # compile (or load the cached kernel) untimed
        wall = {ch: timed(lambda ch=ch: cruise.walk(results, steps, params=p, chamber=ch), repeat=3)
                for ch in (("iso6358-python", "iso6358") if reference else ("iso6358",))}
        layout = gait_layout.gait_layout(results, params=p)
        twin = Twin(params=p, rig="free", lag=False)
        qpos, qvel = twin.data.qpos.copy(), twin.data.qvel.copy()
        ctrls = []
        loop.run(twin, Pneumatics(twin), gait_layout.gait_program(layout, steps, params=p), steps * layout.step_s,
                 lambda t: ctrls.append(twin.data.ctrl.copy()), None, None)
        n = len(ctrls)

        def bare():
            d = mujoco.MjData(twin.model)
            d.qpos[:], d.qvel[:] = qpos, qvel
            for c in ctrls:
                d.ctrl[:] = c
                mujoco.mj_step(twin.model, d)

        rollout = timed(bare, repeat=3)
        fast = wall["iso6358"]
        line = (f"  {name:19s} walk {fast * 1e6 / n:6.1f} us/step compiled; bare mj_step {rollout * 1e6 / n:5.1f} us/step: "
                f"the walk is {fast / rollout:.2f}x a bare rollout (target <= 1.3x)")
        if reference:
            ref = wall["iso6358-python"]
            line += (f"; Python chambers {ref * 1e6 / n:6.1f} us/step ({ref / fast:.2f}x slower, "
                     f"{ref / rollout:.2f}x a bare rollout)")
        print(line)


def _script(name: str):
    """A sibling benchmark script (scripts/bench_*.py) as a module."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).with_name(f"{name}.py")
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


SECTIONS = {
    "kinematics": bench_kinematics,
    "gpm": lambda: _script("bench_gpm").bench_gpm(),
    "twin": lambda: _script("bench_twin").bench_twin(),
    "run": bench_run,
    "walk": bench_walk,
    "chambers": bench_chambers,
    "rollout": lambda: [bench_chambers(steps, reference=False) for steps in (10, 100)],
}


def main(argv: list[str]) -> int:
    names = argv or list(SECTIONS)
    unknown = [n for n in names if n not in SECTIONS]
    if unknown:
        print(f"unknown section(s) {unknown}; choose from {list(SECTIONS)}", file=sys.stderr)
        return 2
    for name in names:
        SECTIONS[name]()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
