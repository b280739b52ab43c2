"""The chambers' gas accounts against an independent re-integration of a logged walk.

One step of the paper's tripod gait in the twin, the piston travel, speed and valve level of every
chamber logged at every physics step; then the chamber ODE written out here (ISO 6358 flow from
``flow.mass_flow``, polytropic chamber, inflow at the supply temperature, outflow at the chamber's)
integrated with SciPy's LSODA along the logged piston (linear between physics steps) and the
logged levels. The model's own integrator (RK4 sub-steps, the piston's jump between MuJoCo's
positions and its own prediction) is not used, so the agreement checks its accounts, not their
bookkeeping.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from phr_sim.params import Params
from phr_sim.pneumatics.flow import mass_flow
from phr_sim.twin import chambers, loop
from phr_sim.twin.twin import Twin
from tests import factories

P = Params()

#: The re-integration and the model agree on the gas drawn by all chambers within this (relative):
#: the audit of #17 found 0.05-0.06 % on whole walks, this step 0.05 %.
DRAWN_RTOL = 2e-3
#: ... chamber by chamber (of those that drew more than 1 % of the step's gas; this step: 0.43 % at most)
CHAMBER_RTOL = 1e-2
#: ... and on the gas pushed back to the regulators within this (relative; a smaller flow, made
#: where a piston compresses a chamber against its level, more sensitive to the piston's path;
#: this step 0.53 %).
PUSHED_RTOL = 2e-2


@pytest.fixture(scope="module")
def logged(paper_stages):
    """One step of the paper's gait: times (s), travel (m), speed (m/s), level (Pa gauge) per physics
    step and chamber, the chambers' areas and start pressures, and the model's accounts at the end."""
    twin = Twin(rig="free", lag=False)
    pn = chambers.Pneumatics(twin)
    layout, program = factories.gait_program(steps=1)
    d = twin.data
    p0 = pn.bank.p.copy()
    t, x, levels = [0.0], [pn._offset + pn._sign * d.qpos[pn.stroke_qpos]], []

    def on_step(time):
        t.append(time)
        x.append(pn._offset + pn._sign * d.qpos[pn.stroke_qpos])
        levels.append(pn.commands.copy())

    loop.run(twin, pn, program, layout.step_s, on_step, None, None)
    return np.array(t), np.array(x), np.array(levels), np.array(pn.bank.A), p0, pn.accounts()


def _reintegrate(t, x, levels, A, p0):
    """(drawn, pushed) of every chamber (kg) over the log, from the chamber ODE and LSODA."""
    sup, n = P.supply, P.chamber.polytropic_index
    R, T_s, p_atm, Vd = sup.gas_constant_J_kg_K, sup.temperature_K, sup.atmosphere_Pa, P.chamber.dead_volume_m3
    k = len(A)
    speed = np.diff(x, axis=0) / np.diff(t)[:, None]

    def rhs(tau, y):
        p, m = y[:k], y[k:2 * k]
        j = min(max(int(np.searchsorted(t, tau, side="right")) - 1, 0), len(speed) - 1)
        xx = x[j] + speed[j] * (tau - t[j])
        V = A * np.maximum(xx, 0.0) + Vd
        dV = np.where(xx > 0.0, A * speed[j], 0.0)
        lv = levels[j]
        supply = lv >= P.valve.p_min_Pa
        p_port = np.where(supply, lv + p_atm, p_atm)
        T_ch = p * V / (m * R)
        q_in = mass_flow(p_port, p, T_s)
        q_out = mass_flow(p, p_port, T_ch)
        dp = n * (R * (T_s * q_in - T_ch * q_out) - p * dV) / V
        return np.concatenate([dp, q_in - q_out, np.where(supply, q_in, 0.0), np.where(supply, q_out, 0.0)])

    V0 = A * np.maximum(x[0], 0.0) + Vd
    y = np.concatenate([p0, p0 * V0 / (R * T_s), np.zeros(2 * k)])
    # piecewise between the instants the levels change: the flow law's right-hand side jumps there
    change = [0] + [i for i in range(1, len(levels)) if np.any(levels[i] != levels[i - 1])] + [len(levels)]
    atol = np.concatenate([np.full(k, 1.0), np.full(3 * k, 1e-12)])
    for a, b in zip(change, change[1:]):
        sol = solve_ivp(rhs, (t[a], t[b]), y, method="LSODA", rtol=1e-6, atol=atol)
        assert sol.success, sol.message
        y = sol.y[:, -1]
    return y[2 * k:3 * k], y[3 * k:]


@pytest.mark.slow  # ~17 s: LSODA on 96 stiff states (rtol 1e-6, far below the 0.2 % compared)
def test_reintegrated_walk_draws_what_the_model_drew(logged):
    t, x, levels, A, p0, acc = logged
    drawn, pushed = _reintegrate(t, x, levels, A, p0)
    assert np.sum(drawn) == pytest.approx(np.sum(acc["drawn"]), rel=DRAWN_RTOL)
    assert np.sum(pushed) == pytest.approx(np.sum(acc["pushed"]), rel=PUSHED_RTOL)
    assert np.sum(acc["pushed"]) > 0.05 * np.sum(acc["drawn"])  # the paper's robot pushes a real share back
    # chamber by chamber, where a chamber drew more than 1 % of the step's gas
    big = acc["drawn"] > 0.01 * np.sum(acc["drawn"])
    assert big.sum() >= 6
    np.testing.assert_allclose(drawn[big], acc["drawn"][big], rtol=CHAMBER_RTOL)
