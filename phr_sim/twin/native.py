"""The chamber bank and MuJoCo stepped together in compiled code: many physics steps per call.

:func:`_steps` (called by :meth:`phr_sim.twin.chambers.Pneumatics.advance`) advances the twin
``count`` physics steps in one compiled loop: per step, what :meth:`Pneumatics.step` does (each
chamber's piston travel and speed from the twin's state, the program's levels at the step's time,
the chamber bank of :func:`phr_sim.pneumatics.chamber_kernel._bank`, the pressures into ``ctrl``,
the excursion watch :func:`watch`), then libmujoco's ``mj_step`` on the twin's own ``mjModel`` and
``mjData`` (the addresses the Python bindings hold). The arithmetic and its order are the per-step
path's, so a walk stepped here is the same walk bit for bit (``tests/twin/test_native.py``).

A run's first step after an ``mj_forward`` of the same state (a recorder's frame) need not compute
positions and velocities again: with ``posed``, it is ``mj_step``'s sequence (checks, forward,
integration) with the forward from the actuation on (``mj_forwardSkip`` past ``mjSTAGE_VEL``): the
chamber bank changes ``ctrl`` alone, which the skipped stages do not read. Only for the Euler
integrator (``mj_Euler`` integrates what the forward left) and without ``mjENBL_FWDINV``
(:func:`can_skip`); the same step to the bit (``tests/twin/test_native.py``).

:data:`AVAILABLE` says whether it can run: numba importable and libmujoco found beside the
``mujoco`` package; without it the twin steps one physics step per Python call.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from phr_sim.pneumatics import chamber_kernel

numba = chamber_kernel.numba


#: libmujoco's functions the compiled loop calls: name, the C types after ``(const mjModel*, mjData*)``.
_FUNCTIONS = {"mj_step": (), "mj_checkPos": (), "mj_checkVel": (), "mj_checkAcc": (), "mj_Euler": (),
              "mj_forwardSkip": ("int32", "int32")}


def _libmujoco() -> dict | None:
    """libmujoco's :data:`_FUNCTIONS` for compiled code, each taking the model's and the data's
    addresses as integers (on the C ABI a pointer and a ``size_t`` pass alike), or None where numba
    or the library is not found. The library the bindings loaded is loaded again by name (the same
    one, its symbols resolved at link time, so the compiled loop can be cached)."""
    found = sorted(Path(mujoco.__file__).parent.glob("libmujoco*"))
    if numba is None or not found:
        return None
    import llvmlite.binding

    llvmlite.binding.load_library_permanently(str(found[0]))
    types = numba.types
    return {name: types.ExternalFunction(name, types.void(types.uintp, types.uintp, *(getattr(types, a) for a in extra)))
            for name, extra in _FUNCTIONS.items()}


_LIB = _libmujoco()
#: Can the twin be stepped here (numba and libmujoco)?
AVAILABLE = _LIB is not None
if AVAILABLE:
    _MJ_STEP, _MJ_FORWARD_SKIP, _MJ_EULER = _LIB["mj_step"], _LIB["mj_forwardSkip"], _LIB["mj_Euler"]
    _MJ_CHECK_POS, _MJ_CHECK_VEL, _MJ_CHECK_ACC = _LIB["mj_checkPos"], _LIB["mj_checkVel"], _LIB["mj_checkAcc"]
_SKIP_VEL = int(mujoco.mjtStage.mjSTAGE_VEL)


def can_skip(model: mujoco.MjModel) -> bool:
    """Can a step after an ``mj_forward`` of its state skip the position and velocity stages
    (module docstring): the Euler integrator, and no forward-inverse comparison."""
    return (model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
            and not model.opt.enableflags & mujoco.mjtEnableBit.mjENBL_FWDINV)


def watch(gauge, t, dt, levels, p_max, margin, reached, last_levels, excess, peak, limit, t_peak, t_first, above_s):
    """Record which chambers are above a limit after a step ending at ``t`` (in place; rows of the
    2 x n arrays: the valve's rating ``p_max``, then the regulator level a chamber is connected to).

    A chamber is watched against its regulator once it has come down (or up) to the level it is
    connected to: one venting after a switch to a lower level is not above it, one the piston then
    compresses beyond it is; an exhausting chamber (level 0) has no regulator. Above a limit by
    more than ``margin``: the time above grows by ``dt``, the first time is set once, and the
    largest excess keeps its pressure, limit and time."""
    for i in range(gauge.shape[0]):
        reached[i] = (reached[i] and levels[i] == last_levels[i]) or (levels[i] > 0.0 and gauge[i] <= levels[i] + margin)
        last_levels[i] = levels[i]
        for k in range(2):
            lim = p_max if k == 0 else (levels[i] if reached[i] else math.inf)
            excess_i = gauge[i] - lim
            if excess_i > margin:
                above_s[k, i] += dt
                if math.isnan(t_first[k, i]):
                    t_first[k, i] = t
                if excess_i > excess[k, i]:
                    excess[k, i] = excess_i
                    peak[k, i] = gauge[i]
                    limit[k, i] = lim
                    t_peak[k, i] = t


def _steps(model, data, qpos, qvel, ctrl, sq, sv, sign, offset, p_atm, times, rows, k0, count, dt, posed, commands,
           consts, A, Vd, Vd_pow, p, m, x_state, m_drawn, m_air, m_vented, m_pushed, substeps, work,
           p_max, margin, reached, last_levels, excess, peak, limit, t_peak, t_first, above_s):
    """Physics steps ``k0 .. k0 + count - 1`` of a run (step k at ``t = k dt``, as the Python loop
    counts it); ``posed``: the first step's state has had its ``mj_forward`` (module docstring).
    Returns -1, or the index of a chamber whose level is above the regulator (the bank's refusal;
    nothing of that step has moved)."""
    n = p.shape[0]
    x = np.empty(n)
    xdot = np.empty(n)
    is_open = np.empty(n, dtype=np.bool_)
    for k in range(k0, k0 + count):
        t = k * dt
        for i in range(n):
            x[i] = offset[i] + sign[i] * qpos[sq[i]]
            xdot[i] = sign[i] * qvel[sv[i]]
        levels = rows[np.searchsorted(times, t, side="right")]
        for i in range(n):
            is_open[i] = levels[i] > 0.0
        bad = chamber_kernel._bank(consts, A, Vd, Vd_pow, p, m, x_state, m_drawn, m_air, m_vented, m_pushed, substeps, work,
                                   x, xdot, levels, is_open, dt)
        if bad >= 0:
            return bad
        for i in range(n):
            commands[i] = levels[i]
            ctrl[i] = p[i] - p_atm
        watch(ctrl, t + dt, dt, levels, p_max, margin, reached, last_levels, excess, peak, limit, t_peak, t_first, above_s)
        if posed and k == k0:  # mj_step's sequence, the forward's position and velocity stages kept
            _MJ_CHECK_POS(model, data)
            _MJ_CHECK_VEL(model, data)
            _MJ_FORWARD_SKIP(model, data, _SKIP_VEL, 0)
            _MJ_CHECK_ACC(model, data)
            _MJ_EULER(model, data)
        else:
            _MJ_STEP(model, data)
    return -1


if chamber_kernel.COMPILED:
    watch = numba.njit(cache=True)(watch)
if AVAILABLE:
    _steps = numba.njit(cache=True)(_steps)
