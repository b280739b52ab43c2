"""Tests of phr_sim.pneumatics.valve: shaping a desired pressure into a command the valve can make."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from phr_sim.errors import ParameterError
from phr_sim.params import Params
from phr_sim.pneumatics import valve as pneumatics_valve

P = Params()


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
