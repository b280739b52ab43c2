"""Tests of phr_sim.pneumatics.flow: the ISO 6358 mass flow, by hand and on the chamber's fast path."""

from __future__ import annotations

import numpy as np
import pytest

from phr_sim.params import Params
from phr_sim.pneumatics import chamber as pneumatics_chamber
from phr_sim.pneumatics import flow

P = Params()
T_S = P.supply.temperature_K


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
