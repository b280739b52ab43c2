"""The Sec. 6 kinematic sweeps in MuJoCo: each action's stroke held along ``l(t)`` on the single-leg
rig, the joint following, against the analytic pendulum (Figs. 9-18's twin overlays).
"""

from __future__ import annotations

import numpy as np

from phr_sim.params import Params
from phr_sim.robot import kinematics

#: The twin's kinematic sweep: a fine step and a stiff lock, so the joint lags the stroke by < 0.2 deg.
TWIN_TIMESTEP_S = 1e-4


TWIN_LOCK_TIMECONST_S = 2e-4


TWIN_RECORD_EVERY = 5


def kinematic_sweeps(*, params: Params):
    """Each Sec. 6 action on the single-leg rig: the stroke held along ``l(t)``, the joint following.

    Returns ``{action: dict(t, theta, omega, tube, foot)}`` (SI, paper frame, foot relative to hip).
    """
    from phr_sim.twin import model
    from phr_sim.twin.twin import Twin

    twin = Twin(params=params, rig="single_leg", lag=False, legs=("lf",),
                options=model.Options(timestep_s=TWIN_TIMESTEP_S, lock=model.Soft(timeconst_s=TWIN_LOCK_TIMECONST_S)))
    lo, hi = params.cylinder.length_min_m, params.cylinder.length_max_m
    plan = {  # action: (thigh length at start, shank length at start, driven joint, from, to)
        "shank_lift": (lo, hi, "shank", hi, lo),
        "thigh_swing": (lo, lo, "thigh", lo, hi),
        "shank_lower": (hi, lo, "shank", lo, hi),
        "thigh_push": (hi, hi, "thigh", hi, lo),
    }
    out = {}
    for action, (lt, ls, joint, a, b) in plan.items():
        twin.reset()
        twin.set_leg("lf", lt, ls)
        other = "shank" if joint == "thigh" else "thigh"
        twin.lock(f"lf_{other}_stroke", (ls if other == "shank" else lt) - lo)
        # The stroke's target moves every time step (a target held over several steps makes the
        # joint move in bursts); every TWIN_RECORD_EVERY-th step is recorded.
        duration = float(kinematics.stroke(a, b, 2, params=params).t[-1])
        fine = kinematics.stroke(a, b, int(round(duration / twin.timestep)) + 1, params=params)
        keep = np.arange(0, fine.t.size, TWIN_RECORD_EVERY)
        s = kinematics.ProfiledStroke(fine.t[keep], fine.l[keep], fine.v[keep], fine.a[keep])
        rec = {k: [] for k in ("theta", "omega", "tube", "foot")}
        for k, length in enumerate(fine.l):
            twin.lock(f"lf_{joint}_stroke", float(length) - lo)
            if k:
                twin.step()
            if k % TWIN_RECORD_EVERY:
                continue
            rec["theta"].append(twin.joint_angles()[f"lf_{joint}"])
            rec["omega"].append(twin.joint_velocities()[f"lf_{joint}"])
            rec["tube"].append(twin.tube_angles()[f"lf_{joint}"])
            rec["foot"].append(model.from_mj(twin.foot_positions()["lf"] - twin.hip_positions()["lf"]))
        out[action] = {"t": s.t, "joint": joint, **{k: np.array(v) for k, v in rec.items()},
                       "ref": kinematics.parallel_pendulum(joint, s.l, s.v, s.a, params=params)}
    return out
