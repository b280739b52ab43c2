"""Speed and timestep study of the MuJoCo twin (``phr_sim/twin.py``).

    python scripts/bench_twin.py            # steps/s and real-time factor of the full hexapod
    python scripts/bench_twin.py --study    # the timestep convergence study of docs/twin.md, swing and stance

``bench_twin()`` is the section the lead folds into ``scripts/bench.py``.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from phr_sim.robot import statics, strokes
from phr_sim.robot.actions import ACTIONS, action
from phr_sim.twin import model as twin_model
from phr_sim.twin.twin import Twin


def _rate(options: twin_model.Options, sim_seconds: float, repeat: int = 5) -> float:
    """Best-of-``repeat`` steps per second of one core (process time) for the hexapod holding ``home``."""
    twin = Twin(options=options)
    m, d = twin.model, twin.data
    n = int(round(sim_seconds / m.opt.timestep))
    best = 0.0
    for _ in range(repeat):
        twin.reset()
        mujoco.mj_step(m, d, nstep=50)  # warm up
        start = time.process_time()
        mujoco.mj_step(m, d, nstep=n)
        best = max(best, n / (time.process_time() - start))
    return best


def bench_twin() -> None:
    """Steps/s and real-time factor of the full hexapod (42 dof, 12 pinned cylinders, 6 feet on the floor)."""
    default = twin_model.Options()
    rows = [("default", default)]
    # the defaults before the speed pass: implicitfast, islands on (the same trajectory to 1e-15 rad)
    rows.append(("previous", twin_model.Options(integrator="implicitfast", islands=True)))
    rows.append(("dt 1 ms", twin_model.Options(timestep_s=0.001)))
    rows.append(("dt 2 ms", twin_model.Options(timestep_s=0.002)))
    print("twin (hexapod standing at home, one core, no logging)")
    for label, opts in rows:
        rate = _rate(opts, 2.0)
        rtf = rate * opts.timestep_s
        goal = "   (goal >= 50x)" if opts is default else ""
        print(f"  {label:8s} dt {opts.timestep_s * 1e3:5.2f} ms {opts.integrator:12s} {rate:9.0f} steps/s {rtf:7.1f}x real time{goal}")


# ----- timestep study -----

def twin_swing(stage: str, p: float, duration: float, options: twin_model.Options):
    """A swing action (:data:`phr_sim.robot.actions.ACTIONS`) on the single-leg rig, lag off, the parent (or the knee) locked."""
    act = action(stage)
    joint, chamber = act.joint, act.drive
    lt, ls = act.start_lengths()
    twin = Twin(rig="single_leg", lag=False, options=options)
    twin.set_leg("lf", lt, ls)
    twin.lock("lf_thigh" if joint == "shank" else "lf_shank")
    twin.set_pressure(f"lf_{joint}_{chamber}", p)
    return twin.trace(f"lf_{joint}", duration)


def timestep_study(p: float = 0.15e6, steps=(0.002, 0.001, 0.0005, 0.00025, 0.000125), t_end: float = 0.1) -> None:
    """Each swing stage at constant ``p`` for each timestep: the end angle (at ``t_end``, the valve's
    minimum action time), the angle just before the stop (``0.9 t_stop``), the time the stop is
    reached, and the RMS error against the analytic model until the stop."""
    for stage in (a.name for a in ACTIONS if a.tripod == "swing"):
        ana, th0, stop = strokes.swing(stage, p)
        t_stop = ana.t_stop
        span = abs(stop - th0)
        print(f"{stage}: {p / 1e6:g} MPa, analytic stop at {t_stop * 1e3:.2f} ms, swing {math.degrees(span):.3f} deg")
        print("   dt ms  end angle (d)         0.9 t_stop angle (d)    stop reached ms  RMS vs analytic")
        prev = None
        for dt in steps:
            t, th = twin_swing(stage, p, t_end, twin_model.Options(timestep_s=dt))
            end = float(th[-1])
            before = float(np.interp(0.9 * t_stop, t, th))
            crossed = np.nonzero(np.sign(th - stop) != np.sign(th0 - stop))[0]
            reach = float(t[crossed[0]]) if crossed.size else float("nan")
            inside = t <= t_stop
            rms = float(np.sqrt(np.mean((th[inside] - ana.angle(t[inside])) ** 2)))
            d_end = f"({math.degrees(end - prev[0]):+.4f})" if prev else " " * 9
            d_bef = f"({math.degrees(before - prev[1]):+.4f})" if prev else " " * 9
            print(
                f"  {dt * 1e3:6.3f}  {math.degrees(end):9.4f} {d_end}  {math.degrees(before):9.4f} {d_bef}"
                f"  {reach * 1e3:8.2f}        {math.degrees(rms):.4f} deg = {100 * rms / span:.2f} %"
            )
            prev = (end, before)


def stance_study(pressures=(0.5e6, 0.8e6), steps=(0.0005, 0.00025, 0.000125)) -> None:
    """The constant-pressure stance push on the stance rig against ``dynamics.stance_model`` (one leg's
    share of the tripod, ``statics.stance_trunk_mass``): RMS angle error until the analytic stop."""
    import dataclasses

    from phr_sim.params import Params
    from phr_sim.robot import dynamics, kinematics

    P = Params()
    share = dataclasses.replace(P, trunk=dataclasses.replace(P.trunk, mass_kg=statics.stance_trunk_mass(params=P)))
    model = dynamics.stance_model(params=share, legs=1, carried_legs=0)
    th0 = float(kinematics.joint_angle("thigh", P.cylinder.length_max_m))
    stop = float(kinematics.joint_angle("thigh", P.cylinder.length_min_m))
    for p in pressures:
        ana = strokes.integrate_stroke(model, [th0, 0.0], p, 2.0, stop)
        print(f"stance push: {p / 1e6:g} MPa rod side, analytic stop at {ana.t_stop * 1e3:.2f} ms, swing {math.degrees(stop - th0):.3f} deg")
        for dt in steps:
            twin = Twin(rig="stance", lag=False, options=twin_model.Options(timestep_s=dt))
            twin.set_pressure("lf_thigh_rod", p)
            t, th = twin.trace("lf_thigh", ana.t_stop + 0.002)
            inside = t <= ana.t_stop
            err = th[inside] - ana.angle(t[inside])
            rms = float(np.sqrt(np.mean(err**2)))
            reach = float(t[np.nonzero(th >= stop)[0][0]])
            print(
                f"  {dt * 1e3:6.3f} ms  stop reached {reach * 1e3:7.2f} ms  RMS {math.degrees(rms):.4f} deg = {100 * rms / (stop - th0):.3f} %"
                f"  max {math.degrees(float(np.abs(err).max())):.4f} deg"
            )


if __name__ == "__main__":
    if "--study" in sys.argv[1:]:
        timestep_study()
        stance_study()
    else:
        bench_twin()
