"""The compiled chamber bank (numba) against the Python chambers, its reference."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from phr_sim.errors import ParameterError
from phr_sim.params import Params
from phr_sim.pneumatics import chamber as pneumatics_chamber
from phr_sim.pneumatics import chamber_kernel

P = Params()
P_ATM = P.supply.atmosphere_Pa


def with_n(n: float) -> Params:
    return replace(P, chamber=replace(P.chamber, polytropic_index=n))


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
