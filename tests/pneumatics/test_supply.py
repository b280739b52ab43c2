"""Tests of phr_sim.gas: gas per stroke and step, the bottle, the paper's range and its corrections."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from phr_sim.errors import ParameterError
from phr_sim.params import Params
from phr_sim.pneumatics import supply as pneumatics_supply

P = Params()
RT = P.supply.gas_constant_J_kg_K * P.supply.temperature_K


def test_paper_range_reproduces_3000_steps_and_600_m_exactly():
    pr = pneumatics_supply.paper_range()
    # Exact: the paper's arithmetic, 120 MPa L / 0.04 MPa L = 3000 and 3000 x 0.2 m = 600 m.
    assert pr.steps == 3000.0
    assert pr.range_m == 600.0
    assert pr.bottle_MPa_L == 120.0
    assert pr.gas_per_step_MPa_L == 0.04
    # 0.15 x 3 x 3 + 0.5 = 1.85 (rounding only), and 1.85 MPa x (pi/4) 32^2 mm^2 = 1487.86 N.
    assert pr.pressure_sum_MPa == pytest.approx(1.85, rel=1e-15)
    assert pr.force_N == pytest.approx(1487.858, abs=1e-3)
    assert "paper's arithmetic" in pr.text


def test_swept_volume_is_0_0402_L():
    # (pi/4) 32^2 mm^2 x 50 mm = 40212.39 mm^3 = 0.0402 L as docs/paper-errata.md prints it (4 digits).
    v = pneumatics_supply.swept_volume("cap")
    assert v == pytest.approx(math.pi / 4 * 0.032**2 * 0.050, rel=1e-12)
    assert round(v * 1e3, 4) == 0.0402
    # Rod side: the annulus, (pi/4)(32^2 - 12^2) mm^2 x 50 mm = 0.03456 L.
    assert pneumatics_supply.swept_volume("rod") == pytest.approx(math.pi / 4 * (0.032**2 - 0.012**2) * 0.050, rel=1e-12)
    with pytest.raises(ParameterError):
        pneumatics_supply.swept_volume("piston")


def test_units_line_is_1_85_MPa_times_0_0402_L():
    units = pneumatics_supply.corrected_range().line("units")
    # 1.85 MPa x 0.04021 L = 0.07439 MPa L; printed to the paper's 3 digits, 0.0744.
    assert units.gas_per_step_MPa_L == pytest.approx(1.85 * 0.04021238596594935, rel=1e-12)
    assert round(units.gas_per_step_MPa_L, 4) == 0.0744
    assert units.steps == pytest.approx(120.0 / 0.07439291403700629, rel=1e-12)


def test_stroke_gas_mass_by_hand():
    # Cap stroke at 0.5 MPa, full correction: (0.601325 MPa x (40.2124 + 8) mL - 0.101325 x 8) / RT
    # = (28.9907 - 0.8106) J / 87007 J/kg = 3.2388e-4 kg. Tolerance 1e-12: arithmetic only.
    pv = (0.601325e6 * (40.21238596594935e-6 + 8e-6) - 101325.0 * 8e-6)
    assert pneumatics_supply.stroke_mass("cap", 0.5e6) == pytest.approx(pv / RT, rel=1e-12)
    # The paper's way: gauge pressure, no dead volume: 0.5 MPa x 40.2124 mL.
    assert pneumatics_supply.stroke_pv("cap", 0.5e6, absolute=False, dead_volume=False) == pytest.approx(
        0.5e6 * 40.21238596594935e-6, rel=1e-12)
    with pytest.raises(ParameterError, match="p_max_MPa"):
        pneumatics_supply.stroke_mass("cap", 0.9e6)
    with pytest.raises(ParameterError):
        pneumatics_supply.stroke_mass("cap", 0.1e6)


def test_charge_mass_by_hand():
    # A cap chamber on its stop (40.2124 + 8 mL) from 0.2 to 0.55 MPa gauge: 0.35 MPa x 48.2124 mL / RT.
    assert pneumatics_supply.charge_mass("cap", 0.2e6, 0.55e6) == pytest.approx(0.35e6 * 48.21238596594935e-6 / RT, rel=1e-12)
    assert pneumatics_supply.charge_mass("cap", 0.55e6, 0.2e6) == 0.0  # venting down draws nothing
    assert pneumatics_supply.charge_mass("rod", 0.0, 0.2e6) == pytest.approx(0.2e6 * (pneumatics_supply.swept_volume("rod") + 8e-6) / RT, rel=1e-12)
    with pytest.raises(ParameterError, match="finite gauge pressures"):
        pneumatics_supply.charge_mass("cap", -1.0, 0.2e6)


def test_tripod_step_fires_the_right_chambers():
    strokes = pneumatics_supply.tripod_step()
    # Sec. 2: shank retracts (rod side), thigh extends (cap), shank extends (cap), thigh retracts
    # (rod) for the push; three legs each (the push on the three stance legs).
    assert [(s.action, s.joint, s.side, s.legs) for s in strokes] == [
        ("shank_lift", "shank", "rod", 3),
        ("thigh_swing", "thigh", "cap", 3),
        ("shank_lower", "shank", "cap", 3),
        ("thigh_push", "thigh", "rod", 3),
    ]
    assert [s.p_gauge_Pa for s in strokes] == [0.15e6, 0.15e6, 0.15e6, 0.5e6]
    assert pneumatics_supply.step_mass(strokes) == pytest.approx(
        3 * sum(pneumatics_supply.stroke_mass(s.side, s.p_gauge_Pa) for s in strokes), rel=1e-14)
    # By hand (MPa mL = J): 3 x [(0.251325 x 42.5575 - 0.8106) + 2 (0.251325 x 48.2124 - 0.8106)
    # + (0.601325 x 42.5575 - 0.8106)] = 171.8347 J = 0.17183 MPa L = 1.97495 g.
    assert pneumatics_supply.step_pv(strokes) == pytest.approx(171.83467362810347, rel=1e-12)
    assert pneumatics_supply.step_mass(strokes) == pytest.approx(1.9749541028242752e-3, rel=1e-12)
    with pytest.raises(ParameterError):
        pneumatics_supply.tripod_step((0.15e6, 0.5e6))


def test_push_step_length_is_the_kinematic_hip_travel():
    # The hip moves from x = 259.9 to 64.2 mm over the stance foot: 195.6 mm (the brief's 0.1956 m;
    # 5e-5 m is half its last digit).
    assert pneumatics_supply.push_step_length() == pytest.approx(0.1956, abs=5e-5)


def test_bottle_budget_by_hand_and_isothermal_above_adiabatic():
    b = pneumatics_supply.bottle_budget()
    # m0 = 15.101325 MPa x 8 L / (296.8 x 293.15) = 1.38852 kg; floor 1.301325 MPa abs
    # (0.101325 + 1 regulator + 0.2 dropout); isothermal left 0.11965 kg; adiabatic
    # 1.38852 x (1.301325 / 15.101325)^(1/1.4) = 0.24105 kg.
    assert b.m0_kg == pytest.approx(1.3885171432341246, rel=1e-12)
    assert b.floor_abs_Pa == pytest.approx(1.301325e6, rel=1e-15)
    assert b.left_isothermal_kg == pytest.approx(0.11965255177404281, rel=1e-12)
    assert b.left_adiabatic_kg == pytest.approx(0.24104701603031675, rel=1e-12)
    assert b.usable_isothermal_kg > b.usable_adiabatic_kg
    # Without the floor both would empty to atmosphere, and the isothermal bound still leads.
    b0 = pneumatics_supply.bottle_budget(floor=False)
    assert b0.usable_isothermal_kg > b0.usable_adiabatic_kg > b.usable_isothermal_kg - 1.0


def test_bottle_pressure_meets_the_floor_at_the_usable_mass():
    b = pneumatics_supply.bottle_budget()
    floor_gauge = b.floor_abs_Pa - P.supply.atmosphere_Pa
    # The debit model and the budget are the same gas law: 1e-9 relative (rounding).
    assert pneumatics_supply.bottle_pressure(b.usable_isothermal_kg) == pytest.approx(floor_gauge, rel=1e-9)
    assert pneumatics_supply.bottle_pressure(b.usable_adiabatic_kg, discharge="adiabatic") == pytest.approx(floor_gauge, rel=1e-9)
    assert pneumatics_supply.bottle_pressure(0.0) == pytest.approx(15e6, rel=1e-12)
    p = pneumatics_supply.bottle_pressure(np.linspace(0, 1.0, 5))
    assert np.all(np.diff(p) < 0)
    with pytest.raises(ParameterError):
        pneumatics_supply.bottle_pressure(2.0)
    with pytest.raises(ParameterError):
        pneumatics_supply.bottle_pressure(0.1, discharge="magic")


# Documented direction of each line relative to the one before it, at the default inputs
# (docs/cruising.md): -1 lowers the range, 0 leaves it.
DIRECTIONS = {
    "units": -1,
    "step_length": -1,
    "all_cylinders": -1,
    "absolute": -1,
    "regulator_floor": -1,
    "dead_volume": -1,
    "stance_hold": -1,
    "mass_isothermal": 0,
    "mass_adiabatic": -1,
}


def test_corrected_range_lines_move_in_the_documented_direction():
    cr = pneumatics_supply.corrected_range()
    keys = [c.key for c in cr.lines]
    assert keys == ["paper", *DIRECTIONS]
    assert cr.lines[0].range_m == 600.0
    for before, line in zip(cr.lines, cr.lines[1:]):
        want = DIRECTIONS[line.key]
        if want == 0:
            # Equal by construction (pV at one temperature is mass): rounding only.
            assert line.range_m == pytest.approx(before.range_m, rel=1e-12)
        else:
            # Every correction lowers the range by more than 1 % (the smallest, the step length,
            # by 2.2 %): none is a rounding effect.
            assert line.range_m < 0.99 * before.range_m
    # The gas per step and the bottle are consistent with the range.
    for c in cr.lines:
        assert c.range_m == pytest.approx(c.bottle_MPa_L / c.gas_per_step_MPa_L * c.step_length_m, rel=1e-12)
        assert c.gas_per_step_kg == pytest.approx(c.gas_per_step_MPa_L * 1e3 / RT, rel=1e-12)
    # The two ends: 600 m as printed, about 97-107 m corrected (docs/cruising.md). Issue 17: the
    # stance's holding charge (three knees from stage 3's 0.15 MPa to the static need) is counted;
    # before it 125.69 and 113.67 m. Issue 20: the need is 0.360 MPa for the whole machine of 30 kg
    # (0.500 MPa, 97.08 and 87.79 m, when the 30 kg was the trunk alone), so the charge is smaller.
    assert cr.line("mass_isothermal").range_m == pytest.approx(106.80, abs=0.01)
    assert cr.line("mass_adiabatic").range_m == pytest.approx(96.59, abs=0.01)


def test_corrected_range_inputs():
    base = pneumatics_supply.corrected_range()
    # Range is proportional to the step length.
    half = pneumatics_supply.corrected_range(step_length_m=base.lines[-1].step_length_m / 2)
    assert half.range_m == pytest.approx(base.range_m / 2, rel=1e-12)
    # Higher stage pressures use more gas.
    high = pneumatics_supply.corrected_range(stage_pressures=(0.3e6, 0.3e6, 0.3e6, 0.8e6))
    assert high.range_m < base.range_m
    with pytest.raises(ParameterError):
        pneumatics_supply.corrected_range(step_length_m=-0.1)
    for fn, arg in ((pneumatics_supply.cruising_range, ()), (pneumatics_supply.range_vs_bottle_pressure, ([15e6],)), (pneumatics_supply.range_vs_bore, ([0.032],))):
        with pytest.raises(ParameterError, match="step length must be positive"):
            fn(*arg, step_length_m=0.0)
    assert pneumatics_supply.cruising_range() == pytest.approx(base.line("mass_isothermal").range_m, rel=1e-12)
    assert pneumatics_supply.cruising_range(discharge="adiabatic") == pytest.approx(base.line("mass_adiabatic").range_m, rel=1e-12)


def test_sensitivities():
    bores = np.array([0.032, 0.036, 0.040])  # a 28 mm bore cannot hold the stance at 0.8 MPa (issue 17)
    r = pneumatics_supply.range_vs_bore(bores)
    assert np.all(np.diff(r) < 0)  # a bigger bore sweeps more gas at the same pressures
    assert r[0] == pytest.approx(pneumatics_supply.cruising_range(), rel=1e-12)
    rb = pneumatics_supply.range_vs_bottle_pressure([10e6, 15e6, 20e6, 30e6])
    assert np.all(np.diff(rb) > 0) and rb[1] == pytest.approx(pneumatics_supply.cruising_range(), rel=1e-12)
    rr = pneumatics_supply.range_vs_regulator([0.6e6, 0.8e6, 1.0e6])
    assert np.all(np.diff(rr) < 0) and rr[2] == pytest.approx(pneumatics_supply.cruising_range(), rel=1e-12)
    with pytest.raises(ParameterError):
        pneumatics_supply.range_vs_regulator([0.4e6])
    # Isothermal range: the usable mass is linear in the fill pressure.
    usable = [pneumatics_supply.bottle_budget(params=replace(P, supply=replace(P.supply, bottle_pressure_Pa=p))).usable_isothermal_kg
              for p in (10e6, 20e6)]
    assert rb[2] / rb[0] == pytest.approx(usable[1] / usable[0], rel=1e-12)


def test_chamber_model_draws_what_stroke_mass_counts_when_isothermal():
    """chamber.ChamberSim (n = 1) against supply.stroke_mass: a cap stroke 0 -> 50 mm at 0.5 m/s with the
    valve open at 0.5 MPa, then held 0.2 s on the stop, draws (p_abs (Vs + Vd) - p_atm Vd) / RT."""
    from phr_sim.pneumatics import chamber as pneumatics_chamber

    params = replace(P, chamber=replace(P.chamber, polytropic_index=1.0))
    sim = pneumatics_chamber.ChamberSim("cap", 0.0, params=params)
    dt = 1e-3
    for k in range(300):
        x = min(0.5 * k * dt, 0.05)
        sim.step(x, 0.5 if x < 0.05 else 0.0, 0.5e6, True, dt)
    # After 0.2 s at the stop the chamber sits at its level to well under 1e-9 (the laminar
    # stretch decays at 1400 1/s): the two counts agree to 1e-9 relative.
    assert sim.m_drawn == pytest.approx(pneumatics_supply.stroke_mass("cap", 0.5e6, params=params), rel=1e-9)


def test_regulator_outlets_are_their_settings_without_error():
    assert pneumatics_supply.regulator_outlets([0.5e6, 0.2e6, 0.5e6]) == {0.2e6: 0.2e6, 0.5e6: 0.5e6}


def test_regulator_outlets_draw_one_error_per_regulator_within_the_inlet():
    """One normal draw per distinct setting, sorted, from the seed; a draw beyond the main regulator
    (1 MPa) or below atmosphere delivers that bound (a 0.5 MPa standard deviation reaches both)."""
    p = replace(P, valve=replace(P.valve, level_error_std_Pa=0.01e6, error_seed=3))
    out = pneumatics_supply.regulator_outlets([0.5e6, 0.2e6], params=p)
    e = np.random.default_rng([3, pneumatics_supply.REGULATOR_STREAM]).normal(0.0, 0.01e6, 2)
    assert out == {0.2e6: 0.2e6 + e[0], 0.5e6: 0.5e6 + e[1]}
    wide = replace(P, valve=replace(P.valve, level_error_std_Pa=0.5e6, error_seed=3))
    outs = [v for s in range(40) for v in pneumatics_supply.regulator_outlets(
        [0.2e6, 0.8e6], params=replace(wide, valve=replace(wide.valve, error_seed=s))).values()]
    assert min(outs) == 0.0 and max(outs) == P.supply.regulator_Pa
