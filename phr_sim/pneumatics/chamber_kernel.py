"""A bank of chambers advanced together: the compiled ISO 6358 kernel and the Python reference.

:func:`chamber_bank` builds the bank :class:`phr_sim.twin.chambers.Pneumatics` steps every physics
step. Model ``"iso6358"`` is :class:`CompiledBank` when numba is importable: one call advances all
chambers with :func:`phr_sim.pneumatics.chamber._advance`'s arithmetic in the same operation order
(no fast-math, so no reassociation or fused multiply-add), which makes it agree with the Python
path to rounding (``tests/pneumatics/test_chamber_kernel.py`` holds it to 1e-12 relative; in practice it is bit for
bit). ``"iso6358-python"`` (and ``"iso6358"`` without numba) and ``"lag"`` are
:class:`SimBank`, one :class:`~phr_sim.pneumatics.chamber.ChamberSim` per chamber: the reference.

Both banks have the same interface: ``step(x, xdot, level, is_open, dt)`` with NumPy arrays (float
travel m, speed m/s and supply level Pa gauge; bool port open to the supply) returns the absolute pressures; the
arrays ``p``, ``m``, the four accounts ``m_drawn``, ``m_air``, ``m_vented``, ``m_pushed``
(:class:`~phr_sim.pneumatics.chamber.ChamberState`; ``m_in``, ``m_out`` their sums; SI) and
``substeps`` hold the state.
"""

from __future__ import annotations

import math

import numpy as np

from phr_sim.errors import ParameterError
from phr_sim.params import DEFAULT, Params
from phr_sim.pneumatics import chamber as pneumatics_chamber
from phr_sim.pneumatics.chamber import _LAMBDA_H, ChamberSim
from phr_sim.pneumatics.flow import LAMINAR_RATIO, RHO_ANR_KG_M3, T_ANR_K
from phr_sim.pneumatics.valve import _P_TOL

try:
    import numba
except ImportError:  # the Python reference path still works
    numba = None

#: Is the compiled kernel available (numba importable)?
COMPILED = numba is not None


def _qm(C, b, g_lam, p_up, p_down, root_T):
    """:func:`chamber._qm`, operation for operation; ``root_T`` is its ``sqrt(T_ANR / T_up)``."""
    k = C * p_up * RHO_ANR_KG_M3 * root_T
    r = p_down / p_up
    if r <= b:
        return k
    if r <= LAMINAR_RATIO:
        s = (r - b) / (1.0 - b)
        return k * math.sqrt(1.0 - s * s)
    return k * g_lam * (1.0 - r) / (1.0 - LAMINAR_RATIO)


#: A power ``V**(n - 1)`` not computed yet (a power of a volume is positive).
_NOT_YET = -1.0


def _pow(V, Vd, Vd_pow, e):
    """``V**e``, where ``Vd_pow`` is ``Vd**e``: a piston at its stop leaves the dead volume ``Vd``,
    whose power is computed once (a third of the chamber steps of a walk)."""
    return Vd_pow if V == Vd else V**e


def _rates(C, b, g_lam, n, R, root_Ts, cn, port, p_port, w, mm, V, Vn, Vn1, Vd, Vdn1):
    """The ``rates`` closure of :func:`chamber._advance`: (dw/dt, qm_in, qm_out, ``V**(n - 1)``).
    ``Vn`` is ``V**n`` and ``root_Ts`` is ``sqrt(T_ANR / T_s)``: values the closure computes, here
    computed once per volume. ``Vn1`` is ``V**(n - 1)`` or :data:`_NOT_YET`; only an inflow needs
    it, so it is computed then (:func:`_pow`, ``Vdn1`` being ``Vd**(n - 1)``), once per volume
    (returned for the next call at ``V``)."""
    pp = w / Vn
    if port == 0:
        return 0.0, 0.0, 0.0, Vn1
    if p_port >= pp:
        q = _qm(C, b, g_lam, p_port, pp, root_Ts)
        if Vn1 == _NOT_YET:
            Vn1 = _pow(V, Vd, Vdn1, n - 1.0)
        return cn * Vn1 * q, q, 0.0, Vn1
    T_ch = pp * V / (mm * R)
    q = _qm(C, b, g_lam, pp, p_port, math.sqrt(T_ANR_K / T_ch))
    return -n * w * q / mm, 0.0, q, Vn1


def _vol(A, Vd, x, xdot, tau):
    xx = x + xdot * tau
    return A * xx + Vd if xx > 0.0 else Vd


#: Rows of a bank's scratch array (``work``, :data:`_WORK_ROWS` x chambers) that :func:`_bank`
#: keeps each chamber's step in while it advances all chambers stage by stage.
(_PORT, _P_PORT, _STEPS, _H, _W, _M, _DIN, _DOUT, _TAU, _VA, _VAN, _VAN1, _VM, _VMN, _VMN1, _V1, _V1N, _V1N1,
 _K1W, _K1I, _K1O, _K2W, _K2I, _K2O, _K3W, _K3I, _K3O) = range(27)
_WORK_ROWS = _K3O + 1


def _bank(consts, A, Vd, Vd_pow, p, m, x_state, m_drawn, m_air, m_vented, m_pushed, substeps, work, x, xdot, level,
          is_open, dt):
    """Advance every chamber by ``dt`` in place (:func:`chamber._advance` per chamber).

    ``consts``: C, b, g_lam, n, R, T_s, p_atm, p_min, p_reg, slope. ``Vd_pow``: ``Vd**n`` and
    ``Vd**(n - 1)`` per chamber (:attr:`CompiledBank.Vd_pow`). ``work``: scratch, rows as
    named above. Returns -1, or the index of the first chamber whose open port's level is above the
    regulator (then nothing has moved).

    Each chamber's arithmetic is :func:`chamber._advance`'s in its order; the chambers are taken
    together, one RK4 stage of every chamber after another, not one chamber's whole step after
    another: a stage is a chain of divisions and square roots each waiting on the last, and the
    chains of different chambers then overlap in the processor (a chamber's step alone is too long
    for it to look ahead to the next one).
    """
    C, b, g_lam, n, R, T_s, p_atm, p_min, p_reg, slope = (consts[0], consts[1], consts[2], consts[3], consts[4],
                                                         consts[5], consts[6], consts[7], consts[8], consts[9])
    count = p.shape[0]
    for i in range(count):
        if is_open[i] and level[i] >= p_min and level[i] > p_reg * (1.0 + _P_TOL):
            return i
    cn = n * R * T_s
    root_Ts = math.sqrt(T_ANR_K / T_s)
    most = 0
    for i in range(count):
        if is_open[i] and level[i] >= p_min:
            work[_PORT, i], work[_P_PORT, i] = 1.0, level[i] + p_atm
        else:
            work[_PORT, i], work[_P_PORT, i] = -1.0, p_atm
        Ai, Vdi, xi, vi = A[i], Vd[i], x[i], xdot[i]
        pi, mi = p[i], m[i]
        if xi != x_state[i]:
            ratio = (Ai * max(x_state[i], 0.0) + Vdi) / (Ai * max(xi, 0.0) + Vdi)
            if ratio != 1.0:  # 1**n is 1 (both at the stop)
                pi *= ratio**n
        x_end = xi + vi * dt
        V_lo = Ai * max(min(xi, x_end), 0.0) + Vdi
        T_hi = max(T_s, pi * (Ai * max(xi, 0.0) + Vdi) / (mi * R))
        lam = n * (R * slope * math.sqrt(T_ANR_K * T_hi) + abs(Ai * vi)) / V_lo
        steps = max(1, math.ceil(dt * lam / _LAMBDA_H))
        most = max(most, steps)
        work[_STEPS, i], work[_H, i] = steps, dt / steps
        Va = _vol(Ai, Vdi, xi, vi, 0.0)
        work[_VA, i], work[_VAN, i], work[_VAN1, i] = Va, _pow(Va, Vdi, Vd_pow[0, i], n), _NOT_YET
        work[_W, i], work[_M, i] = pi * work[_VAN, i], mi
        work[_DIN, i] = work[_DOUT, i] = work[_TAU, i] = 0.0
    for j in range(most):
        for i in range(count):
            if j < work[_STEPS, i]:
                # a sub-step's start volume is the one before it ended on (tau + h, then tau += h)
                tau, h = work[_TAU, i], work[_H, i]
                Vm, V1 = _vol(A[i], Vd[i], x[i], xdot[i], tau + 0.5 * h), _vol(A[i], Vd[i], x[i], xdot[i], tau + h)
                work[_VM, i], work[_VMN, i], work[_VMN1, i] = Vm, _pow(Vm, Vd[i], Vd_pow[0, i], n), _NOT_YET
                work[_V1, i], work[_V1N, i], work[_V1N1, i] = V1, _pow(V1, Vd[i], Vd_pow[0, i], n), _NOT_YET
        for i in range(count):
            if j < work[_STEPS, i]:
                r = _rates(C, b, g_lam, n, R, root_Ts, cn, work[_PORT, i], work[_P_PORT, i], work[_W, i], work[_M, i],
                           work[_VA, i], work[_VAN, i], work[_VAN1, i], Vd[i], Vd_pow[1, i])
                work[_K1W, i], work[_K1I, i], work[_K1O, i], work[_VAN1, i] = r
        for k in (_K1W, _K2W):  # the midpoint stages: k2 from k1, k3 from k2 (rows k + 3 ..)
            for i in range(count):
                if j < work[_STEPS, i]:
                    h = work[_H, i]
                    r = _rates(C, b, g_lam, n, R, root_Ts, cn, work[_PORT, i], work[_P_PORT, i],
                               work[_W, i] + 0.5 * h * work[k, i], work[_M, i] + 0.5 * h * (work[k + 1, i] - work[k + 2, i]),
                               work[_VM, i], work[_VMN, i], work[_VMN1, i], Vd[i], Vd_pow[1, i])
                    work[k + 3, i], work[k + 4, i], work[k + 5, i], work[_VMN1, i] = r
        for i in range(count):
            if j < work[_STEPS, i]:
                h = work[_H, i]
                k4 = _rates(C, b, g_lam, n, R, root_Ts, cn, work[_PORT, i], work[_P_PORT, i],
                            work[_W, i] + h * work[_K3W, i], work[_M, i] + h * (work[_K3I, i] - work[_K3O, i]),
                            work[_V1, i], work[_V1N, i], work[_V1N1, i], Vd[i], Vd_pow[1, i])
                work[_V1N1, i] = k4[3]
                m1, m2, m3 = work[_K1I, i] - work[_K1O, i], work[_K2I, i] - work[_K2O, i], work[_K3I, i] - work[_K3O, i]
                m4 = k4[1] - k4[2]
                c = h / 6.0
                work[_W, i] += c * (work[_K1W, i] + 2.0 * (work[_K2W, i] + work[_K3W, i]) + k4[0])
                work[_M, i] += c * (m1 + 2.0 * (m2 + m3) + m4)
                work[_DIN, i] += c * (work[_K1I, i] + 2.0 * (work[_K2I, i] + work[_K3I, i]) + k4[1])
                work[_DOUT, i] += c * (work[_K1O, i] + 2.0 * (work[_K2O, i] + work[_K3O, i]) + k4[2])
                work[_TAU, i] += h
                work[_VA, i], work[_VAN, i], work[_VAN1, i] = work[_V1, i], work[_V1N, i], work[_V1N1, i]
    for i in range(count):
        # the sub-steps' times summed to dt (always for one or two): the end volume is the last one's
        Vn = work[_VAN, i] if work[_TAU, i] == dt else _pow(_vol(A[i], Vd[i], x[i], xdot[i], dt), Vd[i], Vd_pow[0, i], n)
        p[i] = work[_W, i] / Vn
        m[i] = work[_M, i]
        x_state[i] = x[i] + xdot[i] * dt
        if work[_PORT, i] == 1.0:  # chamber._credit
            m_drawn[i] += work[_DIN, i]
            m_pushed[i] += work[_DOUT, i]
        else:
            m_air[i] += work[_DIN, i]
            m_vented[i] += work[_DOUT, i]
        substeps[i] += int(work[_STEPS, i])
    return -1


if COMPILED:
    _qm = numba.njit(cache=True)(_qm)
    _rates = numba.njit(cache=True)(_rates)
    _vol = numba.njit(cache=True)(_vol)
    _pow = numba.njit(cache=True)(_pow)
    _bank = numba.njit(cache=True)(_bank)


class CompiledBank:
    """The ISO 6358 chambers of a bank as arrays, advanced by one compiled call per step."""

    model = "iso6358"

    def __init__(self, sides, x, *, params: Params = DEFAULT, p_abs_Pa):
        states = [pneumatics_chamber.chamber_at_rest(s, float(xi), params=params, p_abs_Pa=float(pa))
                  for s, xi, pa in zip(sides, x, p_abs_Pa)]
        M = pneumatics_chamber._model(params=params)
        self._consts = np.array([M.C, M.b, M.g_lam, M.n, M.R, M.T_s, M.p_atm, M.p_min, M.p_reg, M.slope])
        self._p_reg = M.p_reg
        self.A = np.array([s.area_m2 for s in states])
        self.Vd = np.array([s.dead_volume_m3 for s in states])
        #: Each chamber's ``Vd**n`` and ``Vd**(n - 1)`` (the same libm ``pow`` as the compiled code's).
        self.Vd_pow = np.array([[float(v) ** M.n for v in self.Vd], [float(v) ** (M.n - 1.0) for v in self.Vd]])
        self.x = np.array([s.x_m for s in states])
        self.p = np.array([s.p_abs_Pa for s in states])
        self.m = np.array([s.m_kg for s in states])
        self.m_drawn, self.m_air, self.m_vented, self.m_pushed = (np.zeros(len(states)) for _ in range(4))
        self.substeps = np.zeros(len(states), dtype=np.int64)
        self._work = np.zeros((_WORK_ROWS, len(states)))

    def arrays(self) -> tuple:
        """The constants and state arrays :func:`_bank` advances, in its order (a compiled caller
        passes them on)."""
        return (self._consts, self.A, self.Vd, self.Vd_pow, self.p, self.m, self.x, self.m_drawn, self.m_air, self.m_vented,
                self.m_pushed, self.substeps, self._work)

    def step(self, x: np.ndarray, xdot: np.ndarray, level: np.ndarray, is_open: np.ndarray, dt: float) -> np.ndarray:
        if not dt > 0.0:
            pneumatics_chamber._check_dt(dt)
        bad = _bank(*self.arrays(), x, xdot, level, is_open, float(dt))
        if bad >= 0:
            self.refuse(float(level[bad]))
        return self.p

    def refuse(self, level: float) -> None:
        """The error of a level above the regulator, which :func:`_bank` refuses."""
        raise ParameterError("supply level above the pressure regulator's outlet", value=level,
                             allowed=f"<= {self._p_reg:g} Pa gauge", hint="raise [supply] regulator_MPa")

    @property
    def m_in(self) -> np.ndarray:
        return self.m_drawn + self.m_air

    @property
    def m_out(self) -> np.ndarray:
        return self.m_vented + self.m_pushed


class SimBank:
    """The reference bank: one :class:`ChamberSim` per chamber, stepped one by one in Python."""

    def __init__(self, sides, x, *, params: Params = DEFAULT, model: str, p_abs_Pa):
        self.model = model
        self.sims = [ChamberSim(s, float(xi), params=params, model=model, p_abs_Pa=float(pa))
                     for s, xi, pa in zip(sides, x, p_abs_Pa)]

    def step(self, x: np.ndarray, xdot: np.ndarray, level: np.ndarray, is_open: np.ndarray, dt: float) -> np.ndarray:
        return np.array([sim.step(xi, vi, lv, op, dt) for sim, xi, vi, lv, op
                         in zip(self.sims, x.tolist(), xdot.tolist(), level.tolist(), is_open.tolist())])

    def _field(self, name: str) -> np.ndarray:
        return np.array([getattr(s, name) for s in self.sims])

    p = property(lambda self: self._field("p"))
    m = property(lambda self: self._field("m"))
    m_in = property(lambda self: self._field("m_in"))
    m_out = property(lambda self: self._field("m_out"))
    m_drawn = property(lambda self: self._field("m_drawn"))
    m_air = property(lambda self: self._field("m_air"))
    m_vented = property(lambda self: self._field("m_vented"))
    m_pushed = property(lambda self: self._field("m_pushed"))
    substeps = property(lambda self: self._field("substeps"))


def chamber_bank(sides, x, *, params: Params = DEFAULT, model: str = "iso6358", p_abs_Pa) -> CompiledBank | SimBank:
    """A bank of chambers (``sides``: ``"cap"``/``"rod"`` each, at travel ``x`` and absolute
    pressure ``p_abs_Pa``) with the named model of :data:`chamber.CHAMBER_MODELS`."""
    if model not in pneumatics_chamber.CHAMBER_MODELS:
        raise ParameterError("unknown chamber model", value=model, allowed=", ".join(pneumatics_chamber.CHAMBER_MODELS))
    if model == "iso6358" and COMPILED:
        return CompiledBank(sides, x, params=params, p_abs_Pa=p_abs_Pa)
    return SimBank(sides, x, params=params, model="iso6358" if model == "iso6358-python" else model, p_abs_Pa=p_abs_Pa)
