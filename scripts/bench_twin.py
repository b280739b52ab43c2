"""Speed and timestep study of the MuJoCo twin (``phr_sim/twin.py``).

    python scripts/bench_twin.py            # steps/s and real-time factor of the full hexapod
    python scripts/bench_twin.py --study    # the timestep convergence study of docs/twin.md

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

from phr_sim import dynamics, kinematics, mjcf  # noqa: E402
from phr_sim.params import Params  # noqa: E402
from phr_sim.twin import Twin  # noqa: E402

P = Params()
LO, HI = P.cylinder.length_min_m, P.cylinder.length_max_m


def _rate(options: mjcf.Options, sim_seconds: float, repeat: int = 5) -> float:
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
    default = mjcf.Options()
    rows = [("default", default)]
    rows.append(("dt 1 ms", mjcf.Options(timestep_s=0.001)))
    rows.append(("dt 2 ms", mjcf.Options(timestep_s=0.002)))
    print("twin (hexapod standing at home, one core, no logging)")
    for label, opts in rows:
        rate = _rate(opts, 2.0)
        rtf = rate * opts.timestep_s
        goal = "   (goal >= 50x)" if opts is default else ""
        print(f"  {label:8s} dt {opts.timestep_s * 1e3:5.2f} ms {opts.integrator:12s} {rate:9.0f} steps/s {rtf:7.1f}x real time{goal}")


# ----- timestep study -----

STAGES = {  # moving joint, driving chamber, thigh and knee cylinder lengths at the start
    "shank_lift": ("shank", "rod", LO, HI),
    "thigh_swing": ("thigh", "cap", LO, LO),
    "shank_lower": ("shank", "cap", HI, LO),
}


def analytic_swing(stage: str, p: float):
    """The stage under constant ``p`` in the analytic model (``dynamics.swing_model``), until its stop."""
    from scipy.integrate import solve_ivp

    joint, chamber, lt, ls = STAGES[stage]
    th_t, th_s = float(kinematics.joint_angle("thigh", lt)), float(kinematics.joint_angle("shank", ls))
    if joint == "shank":
        model, th0 = dynamics.swing_model("shank", chamber=chamber, parent_angle=th_t), th_s
    else:
        model, th0 = dynamics.swing_model("thigh", chamber=chamber, knee_angle=th_s), th_t
    lo, hi = kinematics.angle_range(joint)
    stop = hi if abs(th0 - lo) < 1e-9 else lo

    def hit(t, x):
        return x[0] - stop

    hit.terminal = True
    sol = solve_ivp(lambda t, x: model.rhs(x, p), (0.0, 1.0), [th0, 0.0], events=hit, rtol=1e-10, atol=1e-12, dense_output=True)
    return sol, th0, stop


def twin_swing(stage: str, p: float, duration: float, options: mjcf.Options):
    """The same stage on the single-leg rig, lag off, the parent (or the knee) locked."""
    joint, chamber, lt, ls = STAGES[stage]
    twin = Twin(rig="single_leg", lag=False, options=options)
    twin.set_leg("lf", lt, ls)
    twin.lock("lf_thigh" if joint == "shank" else "lf_shank")
    twin.set_pressure(f"lf_{joint}_{chamber}", p)
    t, th = [0.0], [twin.joint_angles()[f"lf_{joint}"]]
    for _ in range(int(round(duration / twin.timestep))):
        twin.step()
        t.append(twin.time)
        th.append(twin.joint_angles()[f"lf_{joint}"])
    return np.array(t), np.array(th)


def timestep_study(p: float = 0.15e6, steps=(0.002, 0.001, 0.0005, 0.00025, 0.000125), t_end: float = 0.1) -> None:
    """Each swing stage at constant ``p`` for each timestep: the end angle (at ``t_end``, the valve's
    minimum action time), the angle just before the stop (``0.9 t_stop``), the time the stop is
    reached, and the RMS error against the analytic model until the stop."""
    for stage in STAGES:
        sol, th0, stop = analytic_swing(stage, p)
        t_stop = float(sol.t_events[0][0])
        span = abs(stop - th0)
        print(f"{stage}: {p / 1e6:g} MPa, analytic stop at {t_stop * 1e3:.2f} ms, swing {math.degrees(span):.3f} deg")
        print("   dt ms  end angle (d)         0.9 t_stop angle (d)    stop reached ms  RMS vs analytic")
        prev = None
        for dt in steps:
            t, th = twin_swing(stage, p, t_end, mjcf.Options(timestep_s=dt))
            end = float(th[-1])
            before = float(np.interp(0.9 * t_stop, t, th))
            crossed = np.nonzero(np.sign(th - stop) != np.sign(th0 - stop))[0]
            reach = float(t[crossed[0]]) if crossed.size else float("nan")
            inside = t <= t_stop
            rms = float(np.sqrt(np.mean((th[inside] - sol.sol(t[inside])[0]) ** 2)))
            d_end = f"({math.degrees(end - prev[0]):+.4f})" if prev else " " * 9
            d_bef = f"({math.degrees(before - prev[1]):+.4f})" if prev else " " * 9
            print(
                f"  {dt * 1e3:6.3f}  {math.degrees(end):9.4f} {d_end}  {math.degrees(before):9.4f} {d_bef}"
                f"  {reach * 1e3:8.2f}        {math.degrees(rms):.4f} deg = {100 * rms / span:.2f} %"
            )
            prev = (end, before)


if __name__ == "__main__":
    if "--study" in sys.argv[1:]:
        timestep_study()
    else:
        bench_twin()
