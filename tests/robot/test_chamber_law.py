"""The chamber law shared by the twin (numpy) and the optimiser (CasADi): one expression, the twin's
fast paths equal to it."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from phr_sim.params import Params
from phr_sim.pneumatics import chamber as pneumatics_chamber
from phr_sim.pneumatics import chamber_kernel
from phr_sim.pneumatics.flow import T_ANR_K
from phr_sim.robot import chamber_law as law

P = Params()
C, B = P.valve.sonic_conductance_m3_s_Pa, P.valve.critical_ratio
R, T_S = P.supply.gas_constant_J_kg_K, P.supply.temperature_K
N = P.chamber.polytropic_index
M = pneumatics_chamber._model(params=P)
RNG = np.random.default_rng(15)


def _ratios(k: int) -> np.ndarray:
    """Pressure ratios over every branch: choked, subsonic, the laminar stretch and its edges."""
    edges = np.array([0.0, B, B * (1 + 1e-9), law.LAMINAR_RATIO, law.LAMINAR_RATIO * (1 + 1e-9), 1.0 - 1e-12])
    return np.concatenate((edges, RNG.uniform(0.0, 1.0, k), RNG.uniform(0.99, 1.0, k)))


def _rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300)))


def test_shared_flow_equals_the_twins_float_and_compiled_paths():
    """iso6358 with numpy equals chamber._qm (the twin's float path) and chamber_kernel._qm (its
    numba bank) to 1e-12 relative on every branch (no smoothing: the same branches)."""
    r = _ratios(400)
    p_up = RNG.uniform(1.1e5, 9e5, r.size)
    T = RNG.uniform(220.0, 340.0, r.size)
    shared = law.iso6358(law.NUMPY, p_up, p_up * r, T, C, B)
    fast = np.array([pneumatics_chamber._qm(M, a, a * rr, t) for a, rr, t in zip(p_up, r, T)])
    kernel = np.array([chamber_kernel._qm(C, B, M.g_lam, a, a * rr, math.sqrt(T_ANR_K / t)) for a, rr, t in zip(p_up, r, T)])
    assert _rel(shared, fast) < 1e-12 and _rel(shared, kernel) < 1e-12


def test_casadi_evaluates_the_same_expression():
    """The CasADi graph of iso6358, port_flows and chamber_rates gives numpy's numbers to 1e-12
    relative, in both flow directions and at reversal (p_port = p: both flows zero)."""
    pu, pd, T = ca.SX.sym("pu"), ca.SX.sym("pd"), ca.SX.sym("T")
    f = ca.Function("q", [pu, pd, T], [law.iso6358(law.CASADI, pu, pd, T, C, B)])
    r = _ratios(200)
    p_up = RNG.uniform(1.1e5, 9e5, r.size)
    T_up = RNG.uniform(220.0, 340.0, r.size)
    got = np.array([float(f(a, a * rr, t)) for a, rr, t in zip(p_up, r, T_up)])
    assert _rel(got, law.iso6358(law.NUMPY, p_up, p_up * r, T_up, C, B)) < 1e-12

    pp, p, m, V, dV, Tc = (ca.SX.sym(s) for s in ("pp", "p", "m", "V", "dV", "Tc"))
    qi, qo = law.port_flows(law.CASADI, pp, p, T_S, Tc, C, B)
    dp, dm = law.chamber_rates(p, m, V, dV, qi, qo, n=N, R=R, T_supply=T_S)
    g = ca.Function("g", [pp, p, m, V, dV, Tc], [qi, qo, dp, dm])
    for _ in range(300):
        port, pres = RNG.uniform(1e5, 9e5, 2)
        if RNG.uniform() < 0.1:
            pres = port
        vol = RNG.uniform(8e-6, 5e-5)
        mass = pres * vol / (R * RNG.uniform(230.0, 330.0))
        Tch, rate = pres * vol / (mass * R), RNG.uniform(-1e-3, 1e-3)
        a = [float(v) for v in g(port, pres, mass, vol, rate, Tch)]
        qi_n, qo_n = law.port_flows(law.NUMPY, port, pres, T_S, Tch, C, B)
        b = [float(qi_n), float(qo_n), *law.chamber_rates(pres, mass, vol, rate, qi_n, qo_n, n=N, R=R, T_supply=T_S)]
        for x, y in zip(a, b):
            assert abs(x - y) <= 1e-12 * max(abs(y), 1e-300)
        if port == pres:
            assert a[0] == a[1] == 0.0


def test_chamber_derivatives_agree_with_the_integrators_rates():
    """The twin's RK4 rates (chamber_kernel._rates, on w = p V^n) give dp/dt = (dw/dt) / V^n at a
    still piston; the shared law (chamber_derivatives) gives the same to 1e-12 relative, filling
    and venting."""
    area = P.cylinder.area_m2("cap")
    for _ in range(200):
        x = RNG.uniform(0.0, P.cylinder.stroke_m)
        vol = area * x + P.chamber.dead_volume_m3
        p = RNG.uniform(1.01e5, 8e5)
        mass = p * vol / (R * RNG.uniform(230.0, 330.0))
        level = RNG.uniform(0.15e6, 0.8e6)
        is_open = bool(RNG.uniform() < 0.7)
        s = pneumatics_chamber.ChamberState(p, mass, 0.0, 0.0, 0.0, 0.0, area, P.chamber.dead_volume_m3, x)
        d = pneumatics_chamber.chamber_derivatives(s, x, 0.0, level, is_open, params=P)
        port, p_port = pneumatics_chamber._port(M, level, is_open)
        Vd = P.chamber.dead_volume_m3
        dw, q_in, q_out, _ = chamber_kernel._rates(C, B, M.g_lam, N, R, math.sqrt(T_ANR_K / T_S), N * R * T_S, port, p_port,
                                                   p * vol**N, mass, vol, vol**N, vol ** (N - 1.0), Vd, Vd ** (N - 1.0))
        q_drawn = q_in if port == 1 else 0.0  # what the supply gives; from atmosphere it is air
        assert math.isclose(d.dp_dt, dw / vol**N, rel_tol=1e-12, abs_tol=1e-12 * abs(d.dp_dt) + 1e-300)
        for a, b in ((d.qm_in, q_in), (d.qm_out, q_out), (d.qm_drawn, q_drawn)):
            assert math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-300)


def test_the_volume_law_is_the_twins():
    """``chamber_volume`` at ``piston_travel`` is the twin's chamber volume at the travel the twin's
    bank reads off the cylinder (``x = l - l_min`` cap, ``l_max - l`` rod), bit for bit, for floats,
    arrays and CasADi alike."""
    p = Params()
    cyl, dead = p.cylinder, p.chamber.dead_volume_m3
    l_min, l_max = cyl.length_min_m, cyl.length_min_m + cyl.stroke_m
    lengths = np.linspace(l_min, l_max, 7)
    for side, cap in (("cap", True), ("rod", False)):
        area = cyl.area_m2(side)
        for l in lengths.tolist():
            x = law.piston_travel(l, l_min, l_max, cap)
            state = pneumatics_chamber.chamber_at_rest(side, x, params=p)
            assert law.chamber_volume(area, x, dead) == state.volume()
            sym = ca.SX.sym("l")
            f = ca.Function("V", [sym], [law.chamber_volume(area, law.piston_travel(sym, l_min, l_max, cap), dead)])
            assert float(f(l)) == state.volume()
        both = law.piston_travel(lengths[:, None], l_min, l_max, np.array([cap, not cap]))
        assert np.array_equal(both[:, 0], [law.piston_travel(l, l_min, l_max, cap) for l in lengths.tolist()])
    assert law.piston_travel(l_min, l_min, l_max, True) == 0.0 == law.piston_travel(l_max, l_min, l_max, False)
