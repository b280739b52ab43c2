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


def timed_together(fns: dict[str, Callable[[], object]], repeat: int = 7) -> dict[str, float]:
    """Fewest CPU seconds per call of each of ``fns`` (``time.process_time``: every thread of this
    process, the writers' own threads included, and none of the other work on a shared machine),
    the calls interleaved round by round so that what changes between rounds reaches all alike."""
    samples: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(repeat):
        for name, fn in fns.items():
            start = time.process_time()
            fn()
            samples[name].append(time.process_time() - start)
    return {name: min(ts) for name, ts in samples.items()}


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


#: The commit whose MCAP writer (hand-written JSON schemas) the records section compares with.
JSON_WRITER_COMMIT = "4198d97"


def _module_at(commit: str, path: str, name: str):
    """``path`` as it was at ``commit`` of this checkout, imported as module ``name``."""
    import importlib.util
    import subprocess
    import tempfile
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    source = subprocess.run(["git", "-C", str(root), "show", f"{commit}:{path}"], capture_output=True, text=True, check=True).stdout
    file = Path(tempfile.mkdtemp()) / f"{name}.py"
    file.write_text(source)
    spec = importlib.util.spec_from_file_location(name, file)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


class _Discard:
    """A log that keeps nothing: what the recorder and the prediction cost by themselves."""

    def __init__(self):
        from phr_sim.records.common import Sources

        self.sources = Sources()

    def block(self):
        import contextlib

        return contextlib.nullcontext()

    def __getattr__(self, name):
        return lambda *args: None


class _Forward:
    """A recorder that reads nothing but is handed the twin after ``mj_forward``, as a
    ``TwinRecorder`` is: what that forward costs alone."""

    def frame(self, t, twin, pneumatics, prediction) -> None:
        pass


def _load() -> str:
    """The 1-minute load average, for the line of a timing (the machine is shared)."""
    import os

    return f"load {os.getloadavg()[0]:.2f}"


def bench_run() -> None:
    """The main job and the cost of its records: the gait replay bare, with MCAP + Rerun at 100 Hz
    (issue #18: at most 15 % more), and with each writer alone (fastest of rounds run together)."""
    import tempfile

    from phr_sim import pipeline
    from phr_sim.gait import layout
    from phr_sim.optimal import stages as optimal_stages
    from phr_sim.records import McapLog, RerunLog
    from phr_sim.records.recorder import TwinRecorder
    from phr_sim.twin import walk as twin_walk

    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        pipeline.run(tmp, progress=lambda message: None)
        total = time.perf_counter() - start
        results = {n: optimal_stages.optimise(n) for n in (1, 2, 3, 4)}
        windows = layout.action_windows(layout.gait_layout(results), 4)

        def logged(mcap: bool, rrd: bool):
            logs = [McapLog(f"{tmp}/b.mcap") if mcap else None, RerunLog(f"{tmp}/b.rrd") if rrd else None]
            twin_walk.gait_replay(results, 4, recorder=TwinRecorder(*logs, stages=windows))
            for log in logs:
                if log is not None:
                    log.close()

        t = timed_together({"bare": lambda: twin_walk.gait_replay(results, 4), "both": lambda: logged(True, True),
                            "mcap": lambda: logged(True, False), "rrd": lambda: logged(False, True),
                            "recorder": lambda: twin_walk.gait_replay(results, 4, recorder=TwinRecorder(_Discard(), stages=windows))})
        bare, both, mcap, rrd = t["bare"], t["both"], t["mcap"], t["rrd"]
    print("phr run (4 stages optimised and replayed, 4 gait steps, MCAP + Rerun + report)")
    print(f"  wall time         {total:8.2f} s   (target <= 60 s, aim 5 s)")
    print(f"  gait replay, bare {bare:8.2f} s for 4 steps (CPU time, as below)")
    print(f"  with records      {both:8.2f} s   (overhead {100 * (both / bare - 1):.0f} %, target <= 15 %); "
          f"MCAP alone +{100 * (mcap / bare - 1):.0f} %, Rerun alone +{100 * (rrd / bare - 1):.0f} %, "
          f"the recorder and the prediction with no log +{100 * (t['recorder'] / bare - 1):.0f} %")


def bench_records(steps: tuple[int, ...] = (10, 100), repeat: int = 3) -> None:
    """Issue #18's records target as it states it: walks of ``steps`` steps of both robots
    (``cruise.walk``, as ``phr walk --mcap`` runs it: ``run_log`` and a ``TwinRecorder`` with the
    gait's action windows) bare, with MCAP + Rerun at 100 Hz, with each alone, and with the
    recorder writing to a log that keeps nothing (the ``mj_forward`` and the prediction a recorder
    brings), and with a recorder that only makes the loop run ``mj_forward``; and the fixed part, what files with no frame cost (opened, the scene written, closed),
    against the rest per frame. CPU time, fewest of ``repeat`` rounds run in turn
    (:func:`timed_together`); the stages are optimised and the chamber kernel compiled untimed."""
    import tempfile

    from phr_sim import params
    from phr_sim.analysis import cruise
    from phr_sim.gait import layout as gait_layout
    from phr_sim.gait.layout import FRAME_S
    from phr_sim.optimal import stages as optimal_stages
    from phr_sim.records import RerunLog, run_log
    from phr_sim.records.recorder import TwinRecorder
    from phr_sim.twin.twin import Twin

    argv = ["phr", "walk", "--mcap", "walk.mcap"]
    print(f"records of phr walk (MCAP + Rerun at 100 Hz; issue #18 target: at most 15 % more than the bare walk; "
          f"CPU time, {_load()})")
    with tempfile.TemporaryDirectory() as tmp:
        for name, p in (("paper's robot", params.Params()), ("closed-gait design", params.load(params.design_path("closed_gait")))):
            results = optimal_stages.optimise_gait(p)
            layout = gait_layout.gait_layout(results, params=p)
            cruise.walk(results, 1, params=p)  # compile (or load the cached kernel) untimed
            model = Twin(params=p, rig="free", lag=False).model

            def logs(mcap: bool, rrd: bool) -> list:
                return [log for log, on in ((run_log(f"{tmp}/w.mcap", params=p, argv=argv), mcap), (RerunLog(f"{tmp}/w.rrd"), rrd)) if on]

            def empty(mcap: bool, rrd: bool) -> None:
                for log in logs(mcap, rrd):
                    log.scene(model)
                    log.close()

            for n in steps:
                windows = gait_layout.action_windows(layout, n)

                def walked(mcap: bool, rrd: bool, n=n, windows=windows) -> None:
                    opened = logs(mcap, rrd)
                    cruise.walk(results, n, params=p, recorder=TwinRecorder(*opened, stages=windows))
                    for log in opened:
                        log.close()

                t = timed_together({
                    "bare": lambda n=n: cruise.walk(results, n, params=p), "both": lambda: walked(True, True),
                    "mcap": lambda: walked(True, False), "rrd": lambda: walked(False, True),
                    "recorder": lambda n=n, windows=windows: cruise.walk(results, n, params=p, recorder=TwinRecorder(_Discard(), stages=windows)),
                    "forward": lambda n=n: cruise.walk(results, n, params=p, recorder=_Forward()),
                }, repeat=repeat)
                fixed = timed_together({"both": lambda: empty(True, True), "mcap": lambda: empty(True, False),
                                        "rrd": lambda: empty(False, True)})
                frames = round(n * layout.step_s / FRAME_S)
                bare = t["bare"]

                def share(key: str) -> str:
                    return f"+{100 * (t[key] / bare - 1):.0f} %"

                def part(key: str) -> str:
                    return f"{fixed[key] * 1e3:.0f} ms + {(t[key] - bare - fixed[key]) / frames * 1e6:.0f} us/frame"

                print(f"  {name:19s} {n:3d} steps ({frames} frames): bare {bare:6.2f} s, with records {t['both']:6.2f} s "
                      f"({share('both')}, target <= +15 %); MCAP alone {share('mcap')}, Rerun alone {share('rrd')}, "
                      f"recorder and prediction with no log {share('recorder')}")
                print(f"  {'':19s} fixed (files with no frame) + per frame: both {part('both')}, MCAP {part('mcap')}, "
                      f"Rerun {part('rrd')}, recorder with no log {(t['recorder'] - bare) / frames * 1e6:.0f} us/frame "
                      f"(of which mj_forward {(t['forward'] - bare) / frames * 1e6:.0f}) ({_load()})")


def bench_mcap() -> None:
    """``phr run``'s MCAP record (the 4-step gait at 100 Hz) written by today's writer (Foxglove SDK)
    and by the JSON writer of :data:`JSON_WRITER_COMMIT`, each through its own recorder: file size
    and the time the log adds to the replay (target: no larger than the JSON file)."""
    import os
    import tempfile

    from phr_sim.gait import layout
    from phr_sim.optimal import stages as optimal_stages
    from phr_sim.records import McapLog
    from phr_sim.records.recorder import TwinRecorder
    from phr_sim.twin import walk as twin_walk

    old_mcap = _module_at(JSON_WRITER_COMMIT, "phr_sim/records/mcap.py", "json_mcap")
    old_recorder = _module_at(JSON_WRITER_COMMIT, "phr_sim/records/recorder.py", "json_recorder")
    results = {n: optimal_stages.optimise(n) for n in (1, 2, 3, 4)}
    windows = layout.action_windows(layout.gait_layout(results), 4)
    with tempfile.TemporaryDirectory() as tmp:
        writers = {
            "Foxglove SDK": lambda path: TwinRecorder(McapLog(path), stages=windows),
            f"JSON ({JSON_WRITER_COMMIT})": lambda path: old_recorder.TwinRecorder(old_mcap.McapLog(path)),
        }
        sizes: dict[str, int] = {}

        def replay(name: str):
            recorder = writers[name](f"{tmp}/{len(sizes)}.mcap")
            twin_walk.gait_replay(results, 4, recorder=recorder)
            recorder.logs[0].close()
            sizes[name] = os.path.getsize(recorder.logs[0].path)

        t = timed_together({"bare": lambda: twin_walk.gait_replay(results, 4),
                            **{name: lambda name=name: replay(name) for name in writers}})
        bare = t["bare"]
        costs = {name: t[name] - bare for name in writers}
    new, old = writers
    print(f"phr run's MCAP record (4 gait steps at 100 Hz; replay bare {bare:.3f} s of CPU)")
    for name in writers:
        print(f"  {name:18s} {sizes[name] / 1e3:8.1f} kB   writing adds {costs[name] * 1e3:6.1f} ms")
    print(f"  size {sizes[new] / sizes[old]:.2f}x the JSON file's (target <= 1), write time {costs[new] / costs[old]:.2f}x")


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


def bench_chambers(steps: int = 20, reference: bool = True, repeat: int = 5) -> None:
    """Walks of ``steps`` steps with the compiled chamber bank against the Python chambers (the
    reference; left out with ``reference=False``) and two bare MuJoCo rollouts of the same model
    from the same state, fed the walk's recorded ``ctrl`` (the same contacts, so the same MuJoCo
    work; checked: both end on the walk's state): ``mj_step`` called once per physics step from
    Python, and ``mujoco.rollout.rollout`` (MuJoCo's C loop, which also records each step's state).
    Issue #18's target is judged against both (the larger ratio). Both robots, all in this run; the stages are optimised and the
    model compiled beforehand, not timed. CPU time, fewest of ``repeat`` rounds run in turn
    (:func:`timed_together`)."""

    import mujoco
    from mujoco import rollout as mj_rollout

    from phr_sim import params
    from phr_sim.analysis import cruise
    from phr_sim.gait import layout as gait_layout
    from phr_sim.optimal import stages as optimal_stages
    from phr_sim.twin import loop
    from phr_sim.twin.chambers import Pneumatics
    from phr_sim.twin.twin import Twin

    design = "closed_gait"
    full = mujoco.mjtState.mjSTATE_FULLPHYSICS
    print(f"chamber bank, {steps}-step walks (one core; issue #18 target: a walk within 1.3x of a bare rollout, "
          f"of each of the two)")
    for name, p in (("paper's robot", params.Params()), ("closed-gait design", params.load(design))):
        results = optimal_stages.optimise_gait(p)
        cruise.walk(results, 1, params=p)  # compile (or load the cached kernel) untimed
        layout = gait_layout.gait_layout(results, params=p)
        twin = Twin(params=p, rig="free", lag=False)
        qpos, qvel = twin.data.qpos.copy(), twin.data.qvel.copy()
        state0 = np.empty(mujoco.mj_stateSize(twin.model, full))
        mujoco.mj_getState(twin.model, twin.data, state0, full)
        ctrls = []
        loop.run(twin, Pneumatics(twin), gait_layout.gait_program(layout, steps, params=p), steps * layout.step_s,
                 lambda t: ctrls.append(twin.data.ctrl.copy()), None, None)
        n = len(ctrls)
        control = np.array(ctrls)[None]
        end = np.empty_like(state0)
        mujoco.mj_getState(twin.model, twin.data, end, full)
        states = np.zeros((1, n, state0.size))  # the C rollout's output, allocated and touched once
        rollout_data = mujoco.MjData(twin.model)
        bare_data = []

        def bare():
            d = mujoco.MjData(twin.model)
            d.qpos[:], d.qvel[:] = qpos, qvel
            for c in ctrls:
                d.ctrl[:] = c
                mujoco.mj_step(twin.model, d)
            bare_data[:] = [d]

        fns = {"walk": lambda: cruise.walk(results, steps, params=p), "python": bare,
               "rollout": lambda: mj_rollout.rollout(twin.model, rollout_data, state0, control, state=states)}
        if reference:
            fns["reference"] = lambda: cruise.walk(results, steps, params=p, chamber="iso6358-python")
        t = timed_together(fns, repeat=repeat)
        bare_end = np.empty_like(state0)
        mujoco.mj_getState(twin.model, bare_data[0], bare_end, full)
        same = np.array_equal(states[0, -1], end) and np.array_equal(bare_end, end)
        fast, py, c = t["walk"], t["python"], t["rollout"]
        line = (f"  {name:19s} walk {fast * 1e6 / n:5.1f} us/step; mujoco.rollout {c * 1e6 / n:5.1f}, mj_step from Python "
                f"{py * 1e6 / n:5.1f} us/step (same end state: {'yes' if same else 'NO'}): the walk is {fast / c:.2f}x "
                f"mujoco.rollout, {fast / py:.2f}x the Python loop (target <= 1.3x of each)")
        if reference:
            ref = t["reference"]
            line += f"; Python chambers {ref * 1e6 / n:6.1f} us/step ({ref / fast:.2f}x slower, {ref / c:.2f}x mujoco.rollout)"
        print(line)


#: Timed in a fresh process: the valve-true gait's search, nothing cached (imports not counted).
_COLD_VALVE_GAIT = """
import sys, time
from phr_sim.params import load
from phr_sim.optimal.valve_gait import optimise_valve_gait
params = load(sys.argv[1] or None)
start = time.perf_counter()
gait = optimise_valve_gait(params=params)
print(time.perf_counter() - start, gait.feasible)
"""


def bench_gas(steps: int = 10) -> None:
    """Issue #15: the valve-true gait program against today's programs (the paper's optimised
    pressures shaped through the valve), side by side: 10-step walks of both robots, gas per metre
    walked (target: at least 15 % less); and the valve-true gait's search, cold, in a fresh process
    (target: 2 s)."""
    import subprocess

    from phr_sim.analysis import cruise
    from phr_sim.gait import layout
    from phr_sim.optimal import stages
    from phr_sim.optimal.valve_gait import optimise_valve_gait
    from phr_sim.params import DEFAULT, load

    print(f"gas per metre, {steps}-step walks: the paper's shaped programs against the valve-true gait")
    print(f"  {'robot':<20} {'program':<8} {'regulators (MPa)':<24} {'distance m':>10} {'g/step':>7} {'g/m':>6} "
          f"{'range m':>8} {'g/m change':>10}")
    for name, path in (("paper's robot", ""), ("closed-gait design", "phr_sim/designs/closed_gait.toml")):
        params = load(path) if path else DEFAULT
        shaped = stages.optimise_gait(params)
        gait = optimise_valve_gait(params=params)
        walks = {"paper": cruise.walk(shaped, steps, params=params),
                 "valve": cruise.walk(gait.stages, steps, params=params, layout=layout.valve_gait_layout(gait, params=params))}
        for kind, w in walks.items():
            change = "" if kind == "paper" else f"{100 * (w.gas_per_m_kg / walks['paper'].gas_per_m_kg - 1):+.1f} %"
            regs = " / ".join(f"{x / 1e6:.3g}" for x in w.regulators_Pa)
            print(f"  {name:<20} {kind:<8} {regs:<24} {w.distance_m:>10.3f} {1e3 * w.gas_per_step_kg:>7.3f} "
                  f"{1e3 * w.gas_per_m_kg:>6.2f} {w.range_m:>8.1f} {change:>10}")
    print("valve-true gait search, cold (fresh process, target <= 2 s)")
    for name, path in (("paper's robot", ""), ("closed-gait design", "phr_sim/designs/closed_gait.toml")):
        out = subprocess.run([sys.executable, "-c", _COLD_VALVE_GAIT, path], capture_output=True, text=True, check=True)
        seconds, feasible = out.stdout.split()
        print(f"  {name:<20} {float(seconds):6.2f} s ({'feasible' if feasible == 'True' else 'INFEASIBLE'})")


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
    "gpm": lambda: _script("bench_gpm").main([]),
    "twin": lambda: _script("bench_twin").bench_twin(),
    "run": lambda: (bench_run(), bench_records()),
    "records": bench_records,
    "mcap": bench_mcap,
    "walk": bench_walk,
    "chambers": bench_chambers,
    "rollout": lambda: [bench_chambers(steps, reference=False, repeat=r) for steps, r in ((10, 7), (100, 3))],
    "gas": bench_gas,
}


def main(argv: list[str]) -> int:
    names = argv or [n for n in SECTIONS if n != "records"]  # "run" prints the walks' records too
    unknown = [n for n in names if n not in SECTIONS]
    if unknown:
        print(f"unknown section(s) {unknown}; choose from {list(SECTIONS)}", file=sys.stderr)
        return 2
    for name in names:
        SECTIONS[name]()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
