"""Tests of phr_sim.valve: the ISO 6358 chamber, the lag model and the valve-command shaper."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from phr_sim.errors import ParameterError
from phr_sim.params import Params
from phr_sim.pneumatics import chamber as pneumatics_chamber
from phr_sim.pneumatics import chamber_kernel
from phr_sim.pneumatics import flow
from phr_sim.pneumatics import supply as pneumatics_supply
from phr_sim.pneumatics import valve as pneumatics_valve

P = Params()
R, T_S, P_ATM = P.supply.gas_constant_J_kg_K, P.supply.temperature_K, P.supply.atmosphere_Pa


def with_n(n: float) -> Params:
    return replace(P, chamber=replace(P.chamber, polytropic_index=n))


# ----- ISO 6358 flow -----


def test_choked_flow_matches_iso6358_by_hand():
    # C = 1e-8 m^3/(s Pa), p_up = 600 kPa abs, b = 0.3: choked for p_down = 150 kPa (r = 0.25).
    # qm = C p_up rho_0 = 1e-8 * 6e5 * 1.185 = 7.11e-3 kg/s at T_up = T0; at 330 K times
    # sqrt(293.15 / 330) = 0.9425143677 -> 6.701277154e-3. Tolerance 1e-12: pure arithmetic.
    assert flow.mass_flow(600e3, 150e3, 293.15) == pytest.approx(7.11e-3, rel=1e-12)
    assert flow.mass_flow(600e3, 150e3, 330.0) == pytest.approx(6.701277154393781e-3, rel=1e-12)
    # Every p_down below b p_up gives the same (choked) flow.
    assert flow.mass_flow(600e3, 0.0, 293.15) == pytest.approx(7.11e-3, rel=1e-12)


def test_subsonic_flow_matches_iso6358_by_hand():
    # p_down = 450 kPa: r = 0.75, (r - b) / (1 - b) = 0.642857, sqrt(1 - 0.413265) = 0.7659861
    # -> 7.11e-3 * 0.7659861 = 5.446161e-3 kg/s.
    assert flow.mass_flow(600e3, 450e3, 293.15) == pytest.approx(5.446161117554946e-3, rel=1e-12)
    # p_up = 300 kPa at 250 K, p_down = 200 kPa: k = 1e-8 * 3e5 * 1.185 * sqrt(293.15/250)
    # = 3.5556e-3 * 1.0828666; r = 2/3 -> s = 0.5238095, sqrt(1 - s^2) = 0.8518354 -> 3.279218e-3.
    assert flow.mass_flow(300e3, 200e3, 250.0) == pytest.approx(3.27921766180127e-3, rel=1e-12)


def test_flow_continuous_at_critical_and_laminar_ratios():
    b = P.valve.critical_ratio
    p_up = 700e3
    eps = 1e-9
    lo, at, hi = flow.mass_flow(p_up, p_up * b * np.array([1 - eps, 1.0, 1 + eps]), T_S)
    # The subsonic factor is 1 - O(eps^2) at r = b, so the two sides agree to rounding.
    assert hi == pytest.approx(lo, rel=1e-12) and at == pytest.approx(lo, rel=1e-12)
    r = flow.LAMINAR_RATIO
    lo, hi = flow.mass_flow(p_up, p_up * r * np.array([1 - 1e-12, 1 + 1e-12]), T_S)
    # Slope there is about 53 qm_choked per unit r: a 1e-12 step moves it by ~1e-9 relative.
    assert hi == pytest.approx(lo, rel=1e-6)
    assert flow.mass_flow(p_up, p_up, T_S) == 0.0
    assert flow.mass_flow(p_up, 2 * p_up, T_S) == 0.0


def test_fast_flow_path_equals_vectorised_formula():
    M = pneumatics_chamber._model(params=P)
    rng = np.random.default_rng(1)
    p_up = rng.uniform(1e5, 1e6, 200)
    r = np.concatenate((rng.uniform(0, 1, 190), [P.valve.critical_ratio, flow.LAMINAR_RATIO, 0.9995, 0, 1e-3,
                                                    0.29999, 0.30001, 0.998, 0.9999, 0.99999]))
    T = rng.uniform(200, 350, 200)
    ref = flow.mass_flow(p_up, p_up * r, T)
    fast = np.array([pneumatics_chamber._qm(M, a, a * rr, tt) for a, rr, tt in zip(p_up, r, T)])
    np.testing.assert_allclose(fast, ref, rtol=1e-13, atol=0.0)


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
        # 1e-9 relative: the three accounts are integrated with the same RK4 weights, so only
        # rounding separates them; a flow counted on the wrong side would miss by its whole size.
        assert abs((s.m_kg - m0) - (s.m_in_kg - s.m_out_kg)) <= 1e-9 * max(s.m_in_kg, s.m_kg)
        assert s.m_drawn_kg <= s.m_in_kg * (1 + 1e-12)
    last = states[-1]
    assert last.m_in_kg > 2 * m0 and last.m_out_kg > m0  # gas really went in and out
    # The piston retracts while exhausting: the chamber drops below atmosphere and draws air back,
    # which is m_in but not m_drawn.
    assert last.m_in_kg > last.m_drawn_kg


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
    with pytest.raises(ParameterError):
        pneumatics_chamber.chamber_at_rest("cap", params=replace(P, chamber=replace(P.chamber, dead_volume_m3=0.0)))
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


# ----- shaping a desired pressure -----


def test_valid_schedule_is_reproduced_exactly():
    # A trace that is already a valid command (levels held >= 0.1 s; jumps as 1 ns ramps).
    knots = [(0.0, 0.0), (0.2, 0.5e6), (0.35, 0.15e6), (0.6, 0.0), (0.8, 0.5e6)]
    t, p = [], []
    for (ta, pa), (tb, _) in zip(knots, knots[1:] + [(1.0, None)]):
        t += [ta + 1e-9 if ta > 0 else ta, tb]
        p += [pa, pa]
    s = pneumatics_valve.shape(np.array(t), np.array(p))
    np.testing.assert_array_equal(s.levels, [0.0, 0.5e6, 0.15e6, 0.0, 0.5e6])
    # Switches at the middle of each 1 ns ramp: within 1e-9 s of the knots.
    np.testing.assert_allclose(s.switch_times, [0.0, 0.2, 0.35, 0.6, 0.8, 1.0], atol=1e-9)
    # Only the ramps differ: at most 0.5 MPa x 1 ns per ramp.
    assert s.iae_Pa_s < 4 * 0.5e6 * 1e-9


def test_short_pulse_is_held_for_the_minimum_action_time():
    t = np.linspace(0.0, 1.0, 1001)
    p = np.where(t < 0.03, 0.5e6, 0.0)
    s = pneumatics_valve.shape(t, p)
    # The 0.03 s pulse becomes 0.1 s at the level nearest its mean over [0, 0.1] (0.15 MPa).
    assert s.levels[0] == 0.15e6 and s.switch_times[1] == pytest.approx(0.1, abs=1e-12)
    assert {c.kind for c in s.changes} >= {"held"}


def test_clipped_and_exhausted_are_recorded():
    t = np.linspace(0.0, 1.0, 201)
    p = np.where(t < 0.5, 0.7e6, 0.05e6)
    s = pneumatics_valve.shape(t, p, levels=(0.15e6, 0.5e6))
    kinds = {c.kind for c in s.changes}
    assert "clipped" in kinds and "exhausted" in kinds
    clipped = [c for c in s.changes if c.kind == "clipped"]
    assert all(c.applied == 0.5e6 and c.desired > 0.5e6 for c in clipped)


def test_rounding_up_never_applies_less_than_desired_below_the_top_level():
    t = np.linspace(0.0, 1.0, 101)
    p = np.full_like(t, 0.2e6)
    s_near = pneumatics_valve.shape(t, p, levels=(0.15e6, 0.5e6))
    s_up = pneumatics_valve.shape(t, p, levels=(0.15e6, 0.5e6), rounding="up")
    assert s_near.levels.tolist() == [0.15e6] and s_up.levels.tolist() == [0.5e6]
    with pytest.raises(ParameterError):
        pneumatics_valve.shape(t, p, rounding="sideways")


def test_command_evaluation():
    s = pneumatics_valve.shape(np.array([0.5, 0.7, 1.0]), np.array([0.5e6, 0.5e6, 0.5e6]))
    np.testing.assert_array_equal(s.command([0.0, 0.5, 0.75, 1.0, 1.5]), [0.0, 0.5e6, 0.5e6, 0.5e6, 0.0])
    np.testing.assert_array_equal(s.active([0.0, 0.6]), [False, True])


@pytest.mark.parametrize(
    "t, p, match",
    [
        ([0.0, 0.1, 0.2], [0.5e6, 0.81e6, 0.5e6], "p_max_MPa"),
        ([0.0, 0.1, 0.2], [0.5e6, np.nan, 0.5e6], "not finite"),
        ([0.0, np.nan, 0.2], [0.5e6, 0.5e6, 0.5e6], "not finite"),
        ([-0.1, 0.1, 0.2], [0.5e6, 0.5e6, 0.5e6], "non-negative"),
        ([0.0, 0.2, 0.2], [0.5e6, 0.5e6, 0.5e6], "strictly increasing"),
        ([0.0, 0.3, 0.2], [0.5e6, 0.5e6, 0.5e6], "strictly increasing"),
        ([0.0], [0.5e6], "length"),
        ([0.0, 0.1], [0.5e6], "length"),
    ],
)
def test_bad_traces_are_refused(t, p, match):
    with pytest.raises(ParameterError, match=match):
        pneumatics_valve.shape(np.array(t), np.array(p))


def test_too_high_pressure_names_value_range_and_hint():
    with pytest.raises(ParameterError) as e:
        pneumatics_valve.shape([0.0, 0.1], [0.9e6, 0.9e6])
    text = str(e.value)
    assert "900000" in text and "800000" in text and "150000" in text
    assert "use a valve with a higher rating: set [valve] p_max_MPa in a parameter file" in text


@pytest.mark.parametrize("levels", [(0.1e6,), (0.15e6, 0.9e6), (), (0.3e6, 0.3e6), (float("nan"),)])
def test_bad_levels_are_refused(levels):
    with pytest.raises(ParameterError):
        pneumatics_valve.shape([0.0, 0.1], [0.2e6, 0.2e6], levels=levels)


# Random desired traces: piecewise constant with ramps, or smooth, within 0-0.8 MPa.
_levels = st.sampled_from([(0.15e6, 0.5e6), (0.15e6,), (0.2e6, 0.35e6, 0.8e6), (0.15e6, 0.3e6, 0.45e6, 0.6e6)])


@st.composite
def traces(draw):
    t0 = draw(st.floats(0.0, 2.0))
    if draw(st.booleans()):
        n = draw(st.integers(1, 12))
        durs = draw(st.lists(st.floats(0.003, 0.4), min_size=n, max_size=n))
        vals = draw(st.lists(st.floats(0.0, 0.8e6), min_size=n, max_size=n))
        ramp = draw(st.floats(1e-3, 0.02))
        t, p, tc = [t0], [vals[0]], t0
        for d, a, b in zip(durs, vals, vals[1:] + [vals[-1]]):
            tc += d
            t += [tc, tc + ramp]
            p += [a, b]
            tc += ramp
        t, p = np.array(t), np.array(p)
    else:
        T = draw(st.floats(0.05, 1.5))
        k = draw(st.integers(1, 4))
        amp = draw(st.lists(st.floats(0.0, 0.4e6), min_size=k, max_size=k))
        freq = draw(st.lists(st.floats(0.2, 12.0), min_size=k, max_size=k))
        phase = draw(st.lists(st.floats(0.0, 6.3), min_size=k, max_size=k))
        t = t0 + np.linspace(0.0, T, draw(st.integers(3, 400)))
        p = 0.4e6 + sum(a * np.sin(2 * np.pi * f * (t - t0) + ph) for a, f, ph in zip(amp, freq, phase))
        p = np.clip(p, 0.0, 0.8e6)
    return t, p


def _fine_integral(t, p, s: pneumatics_valve.Schedule, a_start, a_end):
    """Independent check: int |p - cmd| and int p over [a_start, a_end] on a fine grid that holds
    every sample and switch time (so the only error is where p crosses the command inside a grid
    interval, at most |dp/dt| h^2 / 4 each)."""
    grid = np.union1d(np.linspace(a_start, a_end, 20001), np.concatenate((t, s.switch_times)))
    grid = grid[(grid >= a_start) & (grid <= a_end)]
    mid = 0.5 * (grid[1:] + grid[:-1])
    cmd = s.command(mid)
    d0, d1 = np.interp(grid[:-1], t, p), np.interp(grid[1:], t, p)
    h = np.diff(grid)
    return float(np.sum(h * (np.abs(d0 - cmd) + np.abs(d1 - cmd)) / 2)), float(np.sum(h * (d0 + d1) / 2))


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(traces(), _levels, st.sampled_from(["nearest", "up"]))
def test_shaped_command_obeys_every_constraint(trace, levels, rounding):
    t, p = trace
    s = pneumatics_valve.shape(t, p, levels=levels, rounding=rounding)
    v = P.valve
    cand = (0.0,) + tuple(levels)
    # Limits: every level a supply level in [p_min, p_max], or exhaust.
    for lv in s.levels:
        assert lv in cand
        assert lv == 0.0 or v.p_min_Pa <= lv <= v.p_max_Pa
    # Boundaries: from the trace's start to its end, strictly increasing, and a switch changes level.
    assert s.switch_times[0] == t[0] and s.switch_times[-1] == t[-1]
    assert np.all(np.diff(s.switch_times) > 0)
    assert np.all(s.levels[1:] != s.levels[:-1])
    # The 0.1 s rule: every segment but the last (which the trace's end may cut) lasts at least
    # min_action_time; 1e-12 s allows the rounding of s + 0.1 in floating point.
    assert np.all(s.durations[:-1] >= v.min_action_time_s - 1e-12)

    # The change record: ordered, inside the trace, each with the command it states, and together
    # they hold the whole difference between desired and applied.
    prev_end = t[0]
    for c in s.changes:
        assert c.kind in pneumatics_valve.CHANGE_KINDS
        assert prev_end <= c.t_start < c.t_end <= t[-1]
        prev_end = c.t_end
        assert s.command(0.5 * (c.t_start + c.t_end)) == c.applied
        assert c.iae > 0.0
        if c.kind == "exhausted":
            assert c.applied == 0.0
        if c.kind == "clipped":
            assert c.applied == max(levels) and c.desired > c.applied
        if c.kind in ("quantised", "clipped"):
            assert c.applied != 0.0
    assert sum(c.iae for c in s.changes) == pytest.approx(s.iae_Pa_s, rel=1e-9, abs=1e-9)
    iae, _ = _fine_integral(t, p, s, t[0], t[-1])
    # Ramps in these traces are >= 1 ms, so |dp/dt| <= 8e8 Pa/s; with h <= 1e-4 s each crossing
    # errs by <= 2 Pa s; 1e-3 relative + 50 Pa s covers the crossings of a 12-piece trace.
    assert iae == pytest.approx(s.iae_Pa_s, rel=1e-3, abs=50.0)
    for c in s.changes[:5]:
        c_iae, c_int = _fine_integral(t, p, s, c.t_start, c.t_end)
        assert c_iae == pytest.approx(c.iae, rel=1e-3, abs=50.0)
        assert c_int / (c.t_end - c.t_start) == pytest.approx(c.desired, rel=1e-3, abs=50.0 / (c.t_end - c.t_start))


# ----- the compiled bank -----


@pytest.mark.parametrize("n", [1.0, 1.2, 1.4])
def test_compiled_bank_equals_the_python_chambers(n):
    """The compiled bank against one ChamberSim per chamber: random strokes, commands and levels
    (some below p_min), 1e-12 relative: the kernel is the same arithmetic in the same order, so
    only a libm difference in pow could separate them (none is seen: they agree bit for bit)."""
    params = with_n(n)
    rng = np.random.default_rng(7)
    sides = ["cap", "rod"] * 6
    x = rng.uniform(0.0, 0.05, len(sides))
    p0 = rng.uniform(P_ATM, P_ATM + 0.6e6, len(sides))
    compiled = chamber_kernel.chamber_bank(sides, x, params=params, p_abs_Pa=p0)
    python = chamber_kernel.chamber_bank(sides, x, params=params, model="iso6358-python", p_abs_Pa=p0)
    assert isinstance(compiled, chamber_kernel.CompiledBank) and isinstance(python, chamber_kernel.SimBank)
    for _ in range(300):
        xdot = rng.uniform(-0.3, 0.3, len(sides))
        x = np.maximum(x + rng.normal(0.0, 1e-5, len(sides)), -1e-4)  # off where the last step ended
        level = rng.choice([0.0, 0.1e6, 0.3e6, 0.6e6], len(sides))
        is_open = level > 0.0
        a = compiled.step(x, xdot, level, is_open, 1e-3)
        b = python.step(x, xdot, level, is_open, 1e-3)
        x = x + xdot * 1e-3
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=0.0)
    for name in ("m", "m_in", "m_out", "m_drawn"):
        np.testing.assert_allclose(getattr(compiled, name), getattr(python, name), rtol=1e-12, atol=1e-30)
    np.testing.assert_array_equal(compiled.substeps, python.substeps)
    assert np.max(compiled.m_drawn) > 0.0 and np.max(compiled.m_out) > 0.0


def test_compiled_bank_checks_like_the_python_chambers():
    bank = chamber_kernel.chamber_bank(["cap"], [0.0], p_abs_Pa=[P_ATM])
    too_high = np.array([P.supply.regulator_Pa * 1.1])
    with pytest.raises(ParameterError, match="regulator"):
        bank.step(np.zeros(1), np.zeros(1), too_high, np.ones(1, bool), 1e-3)
    assert bank.p[0] == P_ATM and bank.substeps[0] == 0  # nothing moved
    with pytest.raises(ParameterError, match="time step"):
        bank.step(np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1, bool), 0.0)
    with pytest.raises(ParameterError, match="unknown chamber model"):
        chamber_kernel.chamber_bank(["cap"], [0.0], model="magic", p_abs_Pa=[P_ATM])


def test_the_compiled_chamber_bank_is_the_default():
    """numba is a dependency: iso6358 runs the compiled bank, and the Python path stays as the reference."""
    assert chamber_kernel.COMPILED
    assert {"iso6358", "iso6358-python", "lag"} <= set(pneumatics_chamber.CHAMBER_MODELS)
