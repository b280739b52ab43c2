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


def _rates(C, b, g_lam, n, R, root_Ts, cn, port, p_port, w, mm, V, Vn, Vn1):
    """The ``rates`` closure of :func:`chamber._advance`: (dw/dt, qm_in, qm_out). ``Vn`` and
    ``Vn1`` are ``V**n`` and ``V**(n - 1)``, ``root_Ts`` is ``sqrt(T_ANR / T_s)``: the values the
    closure computes, computed once per volume."""
    pp = w / Vn
    if port == 0:
        return 0.0, 0.0, 0.0
    if p_port >= pp:
        q = _qm(C, b, g_lam, p_port, pp, root_Ts)
        return cn * Vn1 * q, q, 0.0
    T_ch = pp * V / (mm * R)
    q = _qm(C, b, g_lam, pp, p_port, math.sqrt(T_ANR_K / T_ch))
    return -n * w * q / mm, 0.0, q


def _vol(A, Vd, x, xdot, tau):
    xx = x + xdot * tau
    return A * xx + Vd if xx > 0.0 else Vd


def _bank(consts, A, Vd, p, m, x_state, m_drawn, m_air, m_vented, m_pushed, substeps, x, xdot, level, is_open, dt):
    """Advance every chamber by ``dt`` in place (:func:`chamber._advance` per chamber).

    ``consts``: C, b, g_lam, n, R, T_s, p_atm, p_min, p_reg, slope. Returns -1, or the index of the
    first chamber whose open port's level is above the regulator (then nothing has moved).
    """
    C, b, g_lam, n, R, T_s, p_atm, p_min, p_reg, slope = (consts[0], consts[1], consts[2], consts[3], consts[4],
                                                         consts[5], consts[6], consts[7], consts[8], consts[9])
    count = p.shape[0]
    for i in range(count):
        if is_open[i] and level[i] >= p_min and level[i] > p_reg * (1.0 + _P_TOL):
            return i
    cn = n * R * T_s
    root_Ts = math.sqrt(T_ANR_K / T_s)
    for i in range(count):
        if is_open[i] and level[i] >= p_min:
            port, p_port = 1, level[i] + p_atm
        else:
            port, p_port = -1, p_atm
        Ai, Vdi, xi, vi = A[i], Vd[i], x[i], xdot[i]
        pi, mi = p[i], m[i]
        if xi != x_state[i]:
            pi *= ((Ai * max(x_state[i], 0.0) + Vdi) / (Ai * max(xi, 0.0) + Vdi)) ** n
        x_end = xi + vi * dt
        V_lo = Ai * max(min(xi, x_end), 0.0) + Vdi
        T_hi = max(T_s, pi * (Ai * max(xi, 0.0) + Vdi) / (mi * R))
        lam = n * (R * slope * math.sqrt(T_ANR_K * T_hi) + abs(Ai * vi)) / V_lo
        steps = max(1, math.ceil(dt * lam / _LAMBDA_H))
        h = dt / steps
        Va = _vol(Ai, Vdi, xi, vi, 0.0)
        Van, Van1 = Va**n, Va ** (n - 1.0)
        w = pi * Van
        din = dout = 0.0
        tau = 0.0
        for _ in range(steps):
            # a sub-step's start volume is the one before it ended on (tau + h, then tau += h)
            Vm, V1 = _vol(Ai, Vdi, xi, vi, tau + 0.5 * h), _vol(Ai, Vdi, xi, vi, tau + h)
            Vmn, Vmn1, V1n, V1n1 = Vm**n, Vm ** (n - 1.0), V1**n, V1 ** (n - 1.0)
            k1 = _rates(C, b, g_lam, n, R, root_Ts, cn, port, p_port, w, mi, Va, Van, Van1)
            m1 = k1[1] - k1[2]
            k2 = _rates(C, b, g_lam, n, R, root_Ts, cn, port, p_port, w + 0.5 * h * k1[0], mi + 0.5 * h * m1, Vm, Vmn, Vmn1)
            m2 = k2[1] - k2[2]
            k3 = _rates(C, b, g_lam, n, R, root_Ts, cn, port, p_port, w + 0.5 * h * k2[0], mi + 0.5 * h * m2, Vm, Vmn, Vmn1)
            m3 = k3[1] - k3[2]
            k4 = _rates(C, b, g_lam, n, R, root_Ts, cn, port, p_port, w + h * k3[0], mi + h * m3, V1, V1n, V1n1)
            m4 = k4[1] - k4[2]
            c = h / 6.0
            w += c * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
            mi += c * (m1 + 2.0 * (m2 + m3) + m4)
            din += c * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
            dout += c * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
            tau += h
            Va, Van, Van1 = V1, V1n, V1n1
        p[i] = w / _vol(Ai, Vdi, xi, vi, dt) ** n
        m[i] = mi
        x_state[i] = x_end
        if port == 1:  # chamber._credit
            m_drawn[i] += din
            m_pushed[i] += dout
        else:
            m_air[i] += din
            m_vented[i] += dout
        substeps[i] += steps
    return -1


if COMPILED:
    _qm = numba.njit(cache=True)(_qm)
    _rates = numba.njit(cache=True)(_rates)
    _vol = numba.njit(cache=True)(_vol)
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
        self.x = np.array([s.x_m for s in states])
        self.p = np.array([s.p_abs_Pa for s in states])
        self.m = np.array([s.m_kg for s in states])
        self.m_drawn, self.m_air, self.m_vented, self.m_pushed = (np.zeros(len(states)) for _ in range(4))
        self.substeps = np.zeros(len(states), dtype=np.int64)

    def arrays(self) -> tuple:
        """The constants and state arrays :func:`_bank` advances, in its order (a compiled caller
        passes them on)."""
        return (self._consts, self.A, self.Vd, self.p, self.m, self.x, self.m_drawn, self.m_air, self.m_vented,
                self.m_pushed, self.substeps)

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
