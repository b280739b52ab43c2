"""Tests of phr_sim.pneumatics.chamber: the ISO 6358 chamber and the lag model."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from phr_sim.errors import ParameterError
from phr_sim.params import Params
from phr_sim.pneumatics import chamber as pneumatics_chamber
from phr_sim.pneumatics import supply as pneumatics_supply
from phr_sim.pneumatics import valve as pneumatics_valve

P = Params()
R, T_S, P_ATM = P.supply.gas_constant_J_kg_K, P.supply.temperature_K, P.supply.atmosphere_Pa


def with_n(n: float) -> Params:
    return replace(P, chamber=replace(P.chamber, polytropic_index=n))


# ----- the chamber -----


def piston(t):
    """A piston going out and back: x = 20 mm (1 - cos(2 pi t / 0.4)), i.e. 0..40 mm."""
    w = 2 * np.pi / 0.4
    return 0.02 * (1 - math.cos(w * t)), 0.02 * w * math.sin(w * t)


def cycle(sim: pneumatics_chamber.ChamberSim, dt=1e-3, T=0.6):
    """Fill at 0.5 MPa for 0.15 s, exhaust 0.15 s, fill at 0.15 MPa, exhaust; piston moving."""
    states = []
    for k in range(int(round(T / dt))):
        t = k * dt
        x, xd = piston(t)
        phase = int(t / 0.15)
        supply = 0.5e6 if phase == 0 else 0.15e6
        sim.step(x, xd, supply, phase % 2 == 0, dt)
        states.append(sim.state)
    return states


@pytest.mark.parametrize("n", [1.0, 1.2, 1.4])
def test_mass_balance_closes_over_fill_exhaust_cycle(n):
    params = with_n(n)
    sim = pneumatics_chamber.ChamberSim("cap", 0.0, params=params)
    m0 = sim.m
    states = cycle(sim)
    for s in states:
        # 1e-9 relative: stored + vented + pushed back - air drawn in = drawn, each account from its
        # own accumulator (the stored mass from the net flow), so only rounding separates them; a
        # flow counted on the wrong side would miss by its whole size.
        closing = (s.m_kg - m0) + s.m_vented_kg + s.m_pushed_kg - s.m_air_kg
        assert abs(closing - s.m_drawn_kg) <= 1e-9 * max(s.m_in_kg, s.m_kg)
        assert s.m_in_kg == s.m_drawn_kg + s.m_air_kg and s.m_out_kg == s.m_vented_kg + s.m_pushed_kg
    last = states[-1]
    assert last.m_in_kg > 2 * m0 and last.m_out_kg > m0  # gas really went in and out
    # The piston retracts while exhausting: the chamber drops below atmosphere and draws air back.
    assert last.m_air_kg > 0.0
    # 0.5 MPa, then 0.15 MPa: the chamber above its new level pushes gas back to the regulator
    assert last.m_pushed_kg > 0.0 and last.m_vented_kg > 0.0


def test_pure_step_equals_chamber_sim():
    sim = pneumatics_chamber.ChamberSim("rod", 0.01)
    s = pneumatics_chamber.chamber_at_rest("rod", 0.01)
    for k in range(50):
        x, xd = 0.01 + 0.3 * k * 1e-3, 0.3
        sim.step(x, xd, 0.5e6, k < 30, 1e-3)
        s = pneumatics_chamber.chamber_step(s, x, xd, 0.5e6, k < 30, 1e-3)
    assert sim.state == s


def test_isothermal_limit_keeps_pv_equal_mrt():
    params = with_n(1.0)
    sim = pneumatics_chamber.ChamberSim("cap", 0.0, params=params)
    for s in cycle(sim):
        # n = 1: p V - m R T is a linear invariant of the integrated system, kept to rounding
        # (a relative 1e-10 after 600 steps; a wrong temperature in either flow term breaks it).
        # The cycle's positions are not x + xdot dt of the step before, so this also checks that
        # the gas follows such a jump at constant pV.
        assert s.p_abs_Pa * s.volume() == pytest.approx(s.m_kg * R * T_S, rel=1e-10)
        assert s.temperature_K(params=params) == pytest.approx(T_S, rel=1e-10)


@pytest.mark.parametrize("n", [1.2, 1.4])
def test_closed_chamber_follows_p_v_to_the_n(n):
    params = with_n(n)
    x0, x1, T = 0.04, 0.005, 0.05
    v = (x1 - x0) / T
    sim = pneumatics_chamber.ChamberSim("cap", x0, params=params, p_abs_Pa=300e3)
    A, Vd = sim.A, sim.Vd
    invariant = 300e3 * (A * x0 + Vd) ** n
    dt = 1e-3
    for k in range(50):
        sim.step(x0 + v * k * dt, v, 0.0, pneumatics_valve.CLOSED, dt)
        V = A * (x0 + v * (k + 1) * dt) + Vd
        # ChamberSim integrates w = p V^n itself: exact to rounding.
        assert sim.p * V**n == pytest.approx(invariant, rel=1e-12)
    assert sim.p == pytest.approx(300e3 * ((A * x0 + Vd) / (A * x1 + Vd)) ** n, rel=1e-12)

    # The pure right-hand side (dp/dt form), integrated independently by scipy, agrees:
    # 1e-8 relative, set by solve_ivp's rtol 1e-10 over the run.
    s0 = pneumatics_chamber.chamber_at_rest("cap", x0, params=params, p_abs_Pa=300e3)

    def f(t, y):
        s = replace(s0, p_abs_Pa=y[0])
        return [pneumatics_chamber.chamber_derivatives(s, x0 + v * t, v, 0.0, pneumatics_valve.CLOSED, params=params).dp_dt]

    sol = solve_ivp(f, (0, T), [300e3], method="DOP853", rtol=1e-10, atol=1e-6)
    assert sol.y[0, -1] * (A * x1 + Vd) ** n == pytest.approx(invariant, rel=1e-8)


def test_chamber_sim_matches_independent_ode_solution():
    """ChamberSim at the replay's 1 ms step against scipy's DOP853 on chamber_derivatives."""
    x0, vel, t_open, T = 0.0, 0.2, 0.12, 0.25
    dt = 1e-3
    s0 = pneumatics_chamber.chamber_at_rest("cap", x0)

    def f(t, y, is_open):
        s = replace(s0, p_abs_Pa=y[0], m_kg=y[1])
        r = pneumatics_chamber.chamber_derivatives(s, x0 + vel * t, vel, 0.5e6, is_open)
        return [r.dp_dt, r.dm_dt]

    a = solve_ivp(f, (0, t_open), [s0.p_abs_Pa, s0.m_kg], args=(True,), method="DOP853", rtol=1e-12,
                  atol=1e-14, dense_output=True)
    b = solve_ivp(f, (t_open, T), a.y[:, -1], args=(False,), method="DOP853", rtol=1e-12, atol=1e-14,
                  dense_output=True)
    sim = pneumatics_chamber.ChamberSim("cap", x0)
    worst = 0.0
    for k in range(int(round(T / dt))):
        t = k * dt
        sim.step(x0 + vel * t, vel, 0.5e6, k < round(t_open / dt), dt)
        te = (k + 1) * dt
        ref = a.sol(te) if te <= t_open + 1e-12 else b.sol(te)
        worst = max(worst, abs(sim.p / ref[0] - 1), abs(sim.m / ref[1] - 1))
    # 3e-4 relative: RK4 with lambda h <= 2 in the stiff laminar stretch near equilibrium and the
    # kinks of the flow law at r = b and r = LAMINAR_RATIO (measured 1.1e-4 at 1 ms).
    assert worst < 3e-4
    # Vented: near atmosphere (a little below it, as the piston keeps drawing the chamber out).
    assert 0.98 * P_ATM < sim.p < P_ATM


def test_fill_reaches_the_supply_level_and_exhaust_the_atmosphere():
    sim = pneumatics_chamber.ChamberSim("rod", 0.05)
    for _ in range(200):
        sim.step(0.05, 0.0, 0.5e6, True, 1e-3)
    assert sim.p == pytest.approx(0.5e6 + P_ATM, rel=1e-9)
    for _ in range(300):
        sim.step(0.05, 0.0, 0.5e6, False, 1e-3)
    assert sim.p == pytest.approx(P_ATM, rel=1e-9)


def test_command_below_p_min_exhausts():
    # Sec. 7: the valve does not act below 0.15 MPa: an "open" command at 0.1 MPa vents.
    sim = pneumatics_chamber.ChamberSim("cap", 0.02, p_abs_Pa=400e3)
    for _ in range(300):
        sim.step(0.02, 0.0, 0.1e6, True, 1e-3)
    assert sim.p == pytest.approx(P_ATM, rel=1e-9)
    assert sim.m_drawn == 0.0


def test_supply_above_regulator_is_refused():
    sim = pneumatics_chamber.ChamberSim("cap", 0.0)
    with pytest.raises(ParameterError, match="regulator"):
        sim.step(0.0, 0.0, 1.5e6, True, 1e-3)


def test_reverse_flow_is_not_credited_to_the_supply():
    sim = pneumatics_chamber.ChamberSim("cap", 0.04, p_abs_Pa=0.5e6 + P_ATM)
    for _ in range(100):  # compress the chamber against its 0.15 MPa supply
        sim.step(0.04 - 0.0003 * _, -0.3, 0.15e6, True, 1e-3)
    assert sim.m_out > 0 and sim.m_drawn == 0.0


def test_supply_account_sums_the_chambers():
    sims = [pneumatics_chamber.ChamberSim("cap", 0.0), pneumatics_chamber.ChamberSim("rod", 0.0)]
    for _ in range(50):
        for s in sims:
            s.step(0.0, 0.0, 0.5e6, True, 1e-3)
    acc = pneumatics_supply.SupplyAccount.of(sims)
    assert acc.drawn_kg == pytest.approx(sum(s.m_drawn for s in sims), rel=1e-15)
    assert acc.debit(1e-3).drawn_kg == pytest.approx(acc.drawn_kg + 1e-3, rel=1e-15)
    with pytest.raises(ParameterError):
        acc.debit(-1.0)


def test_bad_chamber_inputs():
    with pytest.raises(ParameterError):
        pneumatics_chamber.chamber_at_rest("middle")
    with pytest.raises(ParameterError):
        pneumatics_chamber.ChamberSim("cap", model="magic")
    with pytest.raises(ParameterError, match="chamber.dead_volume_m3 is not physical"):  # the model needs a volume at the stop
        replace(P.chamber, dead_volume_m3=0.0)
    with pytest.raises(ParameterError):
        pneumatics_chamber.chamber_step(pneumatics_chamber.chamber_at_rest("cap"), 0.0, 0.0, 0.5e6, True, -1e-3)


# ----- the lag model -----


def test_lag_step_is_the_exact_exponential():
    tau, p0, pc = 0.01, 1e5, 6e5
    # Two half steps equal one full step (exact solution, not an Euler step), and the value is
    # p_c + (p0 - p_c) e^(-dt/tau): 1e-12 relative, rounding only.
    half = pneumatics_chamber.lag_step(pneumatics_chamber.lag_step(p0, pc, 0.005, tau), pc, 0.005, tau)
    full = pneumatics_chamber.lag_step(p0, pc, 0.01, tau)
    assert half == pytest.approx(full, rel=1e-12)
    assert full == pytest.approx(pc + (p0 - pc) * math.exp(-1.0), rel=1e-12)
    np.testing.assert_allclose(pneumatics_chamber.lag_step(np.array([p0, pc]), pc, 0.01, tau), [full, pc], rtol=1e-12)


def test_lag_chamber_has_the_same_interface_and_accounts():
    sim = pneumatics_chamber.ChamberSim("cap", 0.0, model="lag")
    m0 = sim.m
    states = cycle(sim)
    for s in states:
        assert abs((s.m_kg - m0) - (s.m_in_kg - s.m_out_kg)) <= 1e-9 * max(s.m_in_kg, s.m_kg)
    # After 0.15 s open (15 time constants) the lag is at its level to e^-15 = 3e-7.
    assert states[149].p_abs_Pa == pytest.approx(0.5e6 + P_ATM, rel=1e-6)
    s = pneumatics_chamber.lag_chamber_step(pneumatics_chamber.chamber_at_rest("cap"), 0.0, 0.0, 0.5e6, True, 1e-3)
    assert s.p_abs_Pa == pytest.approx(float(pneumatics_chamber.lag_step(P_ATM, 0.5e6 + P_ATM, 1e-3, 0.01)), rel=1e-15)
