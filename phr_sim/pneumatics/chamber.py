"""The solenoid valve, its supply and the chamber behind it (paper Sec. 2, 6, 7).

Three parts, all SI; pressures are gauge unless a name says ``abs`` (``docs/conventions.md``):

1. :func:`shape` turns a desired gauge pressure ``p(t)`` (the optimiser's output) into a
   :class:`Schedule` the hardware can apply: a finite set of regulator levels or exhaust, each held
   at least the valve's minimum action time, with a record of every place it differs from the wish.
2. The chamber: ISO 6358 flow through the valve, polytropic gas in a chamber whose volume follows
   the piston, and the gas mass in, out and drawn from the supply. :func:`chamber_derivatives` is
   the pure right-hand side, :func:`chamber_step` a pure step, :class:`ChamberSim` the fast
   stateful form the MuJoCo replay calls every physics step.
3. The first-order lag alternative, :func:`lag_step` / :func:`lag_chamber_step`, with the same
   interface so a caller can swap models (``ChamberSim(..., model="lag")``).

``docs/pneumatics.md`` derives the equations and lists what is not modelled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from phr_sim.errors import ParameterError
from phr_sim.params import DEFAULT, Params
from phr_sim.pneumatics.flow import LAMINAR_RATIO, RHO_ANR_KG_M3, T_ANR_K
from phr_sim.pneumatics.valve import _P_TOL
from phr_sim.robot import chamber_law

# RK4 sub-step: lambda * h at most this (RK4's real stability limit is 2.785; its stability
# function stays positive on the real axis, so the pressure does not oscillate either).
_LAMBDA_H = 2.0


@dataclass(frozen=True)
class ChamberState:
    """One chamber of one cylinder: absolute pressure, stored gas mass and the gas accounts.

    Four accounts, each integrated from its own flow: ``m_drawn_kg`` the gas that came from the
    supply (the debit on the bottle), ``m_air_kg`` the air drawn in from atmosphere (a chamber
    exhausting below it), ``m_vented_kg`` the gas let out to atmosphere, ``m_pushed_kg`` the gas
    pushed back through the valve to the relieving regulator (a chamber above its supply level).
    The stored mass is integrated from the net flow, so ``m - m(0) + vented + pushed - air = drawn``
    holds to rounding (:attr:`m_in_kg` = drawn + air, :attr:`m_out_kg` = vented + pushed).
    ``area_m2`` and ``dead_volume_m3`` are the chamber's geometry: volume ``area * x + dead``;
    ``x_m`` is the piston travel the state refers to (where the last step ended).
    """

    p_abs_Pa: float
    m_kg: float
    m_drawn_kg: float
    m_air_kg: float
    m_vented_kg: float
    m_pushed_kg: float
    area_m2: float
    dead_volume_m3: float
    x_m: float = 0.0

    @property
    def m_in_kg(self) -> float:
        """All gas that entered: from the supply and from atmosphere."""
        return self.m_drawn_kg + self.m_air_kg

    @property
    def m_out_kg(self) -> float:
        """All gas that left: to atmosphere and back to the regulator."""
        return self.m_vented_kg + self.m_pushed_kg

    def p_gauge_Pa(self, *, params: Params = DEFAULT) -> float:
        return self.p_abs_Pa - params.supply.atmosphere_Pa

    def volume(self, x: float | None = None) -> float:
        """The chamber's volume at travel ``x`` (default: its own ``x_m``)."""
        return self.area_m2 * max(self.x_m if x is None else x, 0.0) + self.dead_volume_m3

    def temperature_K(self, *, params: Params = DEFAULT) -> float:
        """The gas temperature ``p V / (m R)``."""
        return self.p_abs_Pa * self.volume() / (self.m_kg * params.supply.gas_constant_J_kg_K)


def chamber_at_rest(side: str, x: float = 0.0, *, params: Params = DEFAULT, p_abs_Pa: float | None = None) -> ChamberState:
    """A chamber at ``p_abs_Pa`` (default: atmosphere) and the supply temperature, piston at ``x``.

    ``x`` is the piston's travel from the chamber's closed end: ``l - l_min`` for the cap side,
    ``l_max - l`` for the rod side.
    """
    area = params.cylinder.area_m2(side)
    dead = params.chamber.dead_volume_m3  # > 0: [chamber] dead_volume_m3's range
    p = params.supply.atmosphere_Pa if p_abs_Pa is None else float(p_abs_Pa)
    if not (math.isfinite(p) and p > 0.0):
        raise ParameterError("chamber pressure must be positive (absolute)", value=p, allowed="> 0 Pa abs")
    V = area * max(float(x), 0.0) + dead
    m = p * V / (params.supply.gas_constant_J_kg_K * params.supply.temperature_K)
    return ChamberState(p, m, 0.0, 0.0, 0.0, 0.0, area, dead, float(x))


@dataclass(frozen=True)
class ChamberRates:
    """Right-hand side of the chamber: ``dp/dt`` (Pa/s, abs) and the mass flows (kg/s, >= 0)."""

    dp_dt: float
    dm_dt: float
    qm_in: float
    qm_out: float
    qm_drawn: float
    temperature_K: float


class _Model:
    """Constants of the chamber model, unpacked once for the float hot path."""

    __slots__ = ("C", "b", "g_lam", "k_lam", "n", "R", "T_s", "p_atm", "p_min", "p_reg", "slope")

    def __init__(self, *, params: Params):
        v, sup = params.valve, params.supply
        self.C, self.b = v.sonic_conductance_m3_s_Pa, v.critical_ratio
        s_lam = (LAMINAR_RATIO - self.b) / (1.0 - self.b)
        self.g_lam = math.sqrt(1.0 - s_lam * s_lam)
        self.k_lam = self.g_lam / (1.0 - LAMINAR_RATIO)
        self.n = params.chamber.polytropic_index
        self.R, self.T_s, self.p_atm = sup.gas_constant_J_kg_K, sup.temperature_K, sup.atmosphere_Pa
        self.p_min, self.p_reg = v.p_min_Pa, sup.regulator_Pa
        # Largest |d qm / d p| of the flow law (the laminar stretch) per unit sqrt(T0 / T_up).
        self.slope = self.C * RHO_ANR_KG_M3 * self.k_lam


_MODELS: dict[int, tuple[Params, _Model]] = {}


def _model(*, params: Params) -> _Model:
    hit = _MODELS.get(id(params))
    if hit is not None and hit[0] is params:
        return hit[1]
    m = _Model(params=params)
    if len(_MODELS) > 64:
        _MODELS.clear()
    _MODELS[id(params)] = (params, m)
    return m


def _qm(M: _Model, p_up: float, p_down: float, T_up: float) -> float:
    """ISO 6358 mass flow from ``p_up`` to ``p_down <= p_up`` (float fast path of mass_flow)."""
    k = M.C * p_up * RHO_ANR_KG_M3 * math.sqrt(T_ANR_K / T_up)
    r = p_down / p_up
    if r <= M.b:
        return k
    if r <= LAMINAR_RATIO:
        s = (r - M.b) / (1.0 - M.b)
        return k * math.sqrt(1.0 - s * s)
    return k * M.g_lam * (1.0 - r) / (1.0 - LAMINAR_RATIO)


def _port(M: _Model, supply_p: float, command_open) -> tuple[int, float]:
    """Where the chamber's port leads: (0 closed | 1 supply | -1 atmosphere, pressure abs)."""
    if command_open is None:
        return 0, 0.0
    if command_open and supply_p >= M.p_min:
        if supply_p > M.p_reg * (1.0 + _P_TOL):
            raise ParameterError(
                "supply level above the pressure regulator's outlet",
                value=supply_p,
                allowed=f"<= {M.p_reg:g} Pa gauge",
                hint="raise [supply] regulator_MPa",
            )
        return 1, supply_p + M.p_atm
    # Exhaust, or a command below p_min: the valve does not act and the chamber vents.
    return -1, M.p_atm


def chamber_derivatives(state: ChamberState, x: float, xdot: float, supply_p: float, command_open,
                        *, params: Params = DEFAULT) -> ChamberRates:
    """The chamber's right-hand side at piston travel ``x`` (m) and speed ``xdot`` (m/s).

    ``state``'s pressure and mass are taken at ``x`` (its ``x_m`` is not used: an ODE solver
    evolving p, m and x together passes its own x).

    ``command_open``: True connects the chamber to the supply level ``supply_p`` (gauge Pa; below
    ``p_min`` the valve does not act, so this is exhaust), False to atmosphere, None blocks the
    port. With volume ``V = A x + V_dead`` and the net mass flow ``qm = qm_in - qm_out``::

        dp/dt = n (R (T_s qm_in - T_ch qm_out) - p dV/dt) / V
        dm/dt = qm,    T_ch = p V / (m R)

    Inflow comes at the supply temperature ``T_s``; outflow leaves at the chamber's ``T_ch``
    (which is also the ISO 6358 upstream temperature). ``n = 1`` is isothermal (``T_ch = T_s``,
    the form ``n (R T_s qm - p dV/dt) / V``), ``n = gamma`` the exact energy balance of an
    adiabatic chamber; ``docs/pneumatics.md`` derives it. The flows and rates are the shared law of
    :mod:`phr_sim.robot.chamber_law` (the optimiser's expressions), evaluated with numpy.
    Flow back from a chamber above its supply level goes to the relieving regulator: counted in
    ``qm_out``, never credited to the supply.
    """
    M = _model(params=params)
    V = state.area_m2 * max(x, 0.0) + state.dead_volume_m3
    dV = state.area_m2 * xdot if x > 0.0 or xdot > 0.0 else 0.0
    p, mass = state.p_abs_Pa, state.m_kg
    T_ch = p * V / (mass * M.R)
    port, p_port = _port(M, float(supply_p), command_open)
    if port == 0:
        q_in = q_out = 0.0
    else:
        q_in, q_out = (float(q) for q in chamber_law.port_flows(chamber_law.NUMPY, p_port, p, M.T_s, T_ch, M.C, M.b))
    dp, dm = chamber_law.chamber_rates(p, mass, V, dV, q_in, q_out, n=M.n, R=M.R, T_supply=M.T_s)
    return ChamberRates(dp, dm, q_in, q_out, q_in if port == 1 else 0.0, T_ch)


def _advance(M: _Model, A: float, Vd: float, p: float, m: float, x_state: float, x: float, xdot: float,
             port: int, p_port: float, dt: float):
    """RK4 on ``w = p V^n``, m and the mass that came in and went out.

    ``dw/dt = n V^(n-1) R (T_s qm_in - T_ch qm_out) = n R T_s V^(n-1) qm_in - n w qm_out / m``.
    ``w`` is the polytropic invariant: a closed chamber keeps it exactly; for n = 1 the deviation
    ``e = w - R T_s m`` obeys ``de/dt = -(qm_out / m) e``, so RK4 keeps pV = m R T_s to rounding.
    The piston moves linearly over the step; the sub-step keeps lambda h <= 2 for the stiffest
    linearisation of the flow law (the laminar stretch near equilibrium).
    Where the caller's ``x`` differs from where the last step ended (``x_state``; a physics
    engine's positions are not exactly ``x + xdot dt``), the gas first follows the piston without
    flow, ``w`` kept: ``p *= (V(x_state) / V(x))^n``. Returns (p, m, dm_in, dm_out, steps): the
    port is fixed over the step, so ``dm_in`` is drawn from the supply (port 1) or air from
    atmosphere (port -1), ``dm_out`` pushed back to the regulator (1) or vented (-1): :func:`_credit`.
    """
    n, R, T_s = M.n, M.R, M.T_s
    if x != x_state:
        p *= ((A * max(x_state, 0.0) + Vd) / (A * max(x, 0.0) + Vd)) ** n
    x_end = x + xdot * dt
    V_lo = A * max(min(x, x_end), 0.0) + Vd
    if port == 0:
        lam = n * abs(A * xdot) / V_lo
    else:
        # |d(dp/dt)/dp| <= n R slope sqrt(T0 T_up) / V, T_up the supply's or the chamber's.
        T_hi = max(T_s, p * (A * max(x, 0.0) + Vd) / (m * R))
        lam = n * (R * M.slope * math.sqrt(T_ANR_K * T_hi) + abs(A * xdot)) / V_lo
    steps = max(1, math.ceil(dt * lam / _LAMBDA_H))
    h = dt / steps
    cn = n * R * T_s

    def vol(tau):
        xx = x + xdot * tau
        return A * xx + Vd if xx > 0.0 else Vd

    def rates(w, mm, V):
        pp = w / V**n
        if port == 0:
            return 0.0, 0.0, 0.0
        if p_port >= pp:
            q = _qm(M, p_port, pp, T_s)
            return cn * V ** (n - 1.0) * q, q, 0.0
        T_ch = pp * V / (mm * R)
        q = _qm(M, pp, p_port, T_ch)
        # n R T_ch V^(n-1) q = n (w / m) q: the outflow leaves at the chamber's temperature.
        return -n * w * q / mm, 0.0, q

    V0 = vol(0.0)
    w = p * V0**n
    din = dout = 0.0
    tau = 0.0
    for _ in range(steps):
        Vm, V1 = vol(tau + 0.5 * h), vol(tau + h)
        Va = vol(tau)
        k1 = rates(w, m, Va)
        m1 = k1[1] - k1[2]
        k2 = rates(w + 0.5 * h * k1[0], m + 0.5 * h * m1, Vm)
        m2 = k2[1] - k2[2]
        k3 = rates(w + 0.5 * h * k2[0], m + 0.5 * h * m2, Vm)
        m3 = k3[1] - k3[2]
        k4 = rates(w + h * k3[0], m + h * m3, V1)
        m4 = k4[1] - k4[2]
        c = h / 6.0
        w += c * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
        m += c * (m1 + 2.0 * (m2 + m3) + m4)
        din += c * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
        dout += c * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
        tau += h
    return w / vol(dt) ** n, m, din, dout, steps


def _credit(port: int, din: float, dout: float) -> tuple[float, float, float, float]:
    """A step's gain ``din`` and loss ``dout`` as (drawn, air, vented, pushed): through a port
    open to the supply (``port`` 1) they are drawn and pushed back, else air and vented."""
    if port == 1:
        return din, 0.0, 0.0, dout
    return 0.0, din, dout, 0.0


def _check_dt(dt: float) -> float:
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0.0):
        raise ParameterError("time step must be positive", value=dt, allowed="> 0 s")
    return dt


def chamber_step(state: ChamberState, x: float, xdot: float, supply_p: float, command_open, dt: float,
                 *, params: Params = DEFAULT) -> ChamberState:
    """The chamber after ``dt`` with the piston moving from ``x`` at constant ``xdot`` (ISO 6358 model)."""
    M = _model(params=params)
    dt = _check_dt(dt)
    port, p_port = _port(M, float(supply_p), command_open)
    x, xdot = float(x), float(xdot)
    p, m, din, dout, _ = _advance(M, state.area_m2, state.dead_volume_m3, state.p_abs_Pa, state.m_kg,
                                  state.x_m, x, xdot, port, p_port, dt)
    return _accounted(state, p, m, _credit(port, din, dout), x + xdot * dt)


def _accounted(state: ChamberState, p: float, m: float, credit: tuple[float, float, float, float], x_end: float) -> ChamberState:
    drawn, air, vented, pushed = credit
    return ChamberState(p, m, state.m_drawn_kg + drawn, state.m_air_kg + air, state.m_vented_kg + vented,
                        state.m_pushed_kg + pushed, state.area_m2, state.dead_volume_m3, x_end)


def lag_step(p, p_cmd, dt, tau):
    """Exact step of ``dp/dt = (p_cmd - p) / tau`` over ``dt`` (vectorised)."""
    return p_cmd + (np.asarray(p, dtype=float) - p_cmd) * np.exp(-np.asarray(dt, dtype=float) / tau)


def lag_chamber_step(state: ChamberState, x: float, xdot: float, supply_p: float, command_open, dt: float,
                     *, params: Params = DEFAULT) -> ChamberState:
    """:func:`chamber_step`'s interface with the lag model: the pressure follows the port's
    pressure with ``params.valve.lag_time_constant_s`` (a blocked port holds it), whatever the
    piston does. The gas is isothermal, ``m = p V / (R T_s)`` at the new volume; a gain is drawn
    when the port leads to the supply, air otherwise, a loss pushed back or vented (:func:`_credit`).
    """
    M = _model(params=params)
    dt = _check_dt(dt)
    port, p_port = _port(M, float(supply_p), command_open)
    p = state.p_abs_Pa if port == 0 else float(lag_step(state.p_abs_Pa, p_port, dt, params.valve.lag_time_constant_s))
    x_end = float(x) + float(xdot) * dt
    V = state.area_m2 * max(x_end, 0.0) + state.dead_volume_m3
    m = p * V / (M.R * M.T_s)
    dm = m - state.m_kg
    gain, loss = (dm, 0.0) if dm >= 0.0 else (0.0, -dm)
    return _accounted(state, p, m, _credit(port, gain, loss), x_end)


class ChamberSim:
    """One chamber advanced in place, for the MuJoCo replay's physics loop.

    ``step(x, xdot, supply_p, command_open, dt)`` advances by ``dt`` and returns the absolute
    pressure; ``state`` gives the :class:`ChamberState`. ``model`` is ``"iso6358"`` (default) or
    ``"lag"``; both keep the same accounts. ``substeps`` counts the RK4 sub-steps taken so far.
    """

    __slots__ = ("_M", "_params", "model", "A", "Vd", "x", "p", "m", "m_drawn", "m_air", "m_vented", "m_pushed", "substeps")

    def __init__(self, side: str, x: float = 0.0, *, params: Params = DEFAULT, model: str = "iso6358",
                 p_abs_Pa: float | None = None):
        if model not in ("iso6358", "lag"):
            raise ParameterError("unknown chamber model", value=model, allowed="'iso6358' or 'lag'")
        s = chamber_at_rest(side, x, params=params, p_abs_Pa=p_abs_Pa)
        self._M, self._params, self.model = _model(params=params), params, model
        self.A, self.Vd, self.x = s.area_m2, s.dead_volume_m3, s.x_m
        self.p, self.m = s.p_abs_Pa, s.m_kg
        self.m_drawn = self.m_air = self.m_vented = self.m_pushed = 0.0
        self.substeps = 0

    @property
    def m_in(self) -> float:
        return self.m_drawn + self.m_air

    @property
    def m_out(self) -> float:
        return self.m_vented + self.m_pushed

    @property
    def state(self) -> ChamberState:
        return ChamberState(self.p, self.m, self.m_drawn, self.m_air, self.m_vented, self.m_pushed, self.A, self.Vd, self.x)

    def step(self, x: float, xdot: float, supply_p: float, command_open, dt: float) -> float:
        if not dt > 0.0:
            _check_dt(dt)
        if self.model == "lag":
            s = lag_chamber_step(self.state, x, xdot, supply_p, command_open, dt, params=self._params)
            self.p, self.m = s.p_abs_Pa, s.m_kg
            self.m_drawn, self.m_air, self.m_vented, self.m_pushed = s.m_drawn_kg, s.m_air_kg, s.m_vented_kg, s.m_pushed_kg
            self.x = s.x_m
            self.substeps += 1
            return self.p
        port, p_port = _port(self._M, supply_p, command_open)
        p, m, din, dout, k = _advance(self._M, self.A, self.Vd, self.p, self.m, self.x, x, xdot, port,
                                      p_port, dt)
        self.p, self.m, self.x = p, m, x + xdot * dt
        if port == 1:
            self.m_drawn += din
            self.m_pushed += dout
        else:
            self.m_air += din
            self.m_vented += dout
        self.substeps += k
        return p


#: The chamber models a bank can use (:func:`phr_sim.pneumatics.chamber_kernel.chamber_bank`):
#: ``iso6358`` compiled when numba is importable, ``iso6358-python`` its Python reference.
CHAMBER_MODELS = ("iso6358", "iso6358-python", "lag")
