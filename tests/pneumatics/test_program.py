"""Valve programs (phr_sim.pneumatics.program) read from a schedule CSV, and as the hardware delivers them."""

from dataclasses import replace

import numpy as np
import pytest

from phr_sim.errors import ParameterError
from phr_sim.params import Params
from phr_sim.pneumatics import program as pneumatics_program
from phr_sim.pneumatics import supply as pneumatics_supply
from phr_sim.pneumatics import valve as pneumatics_valve


def test_schedule_csv():
    prog = pneumatics_program.Program.from_csv("time_s,lf_shank_rod_MPa\n0,0.3\n0.1,0\n")
    assert prog.level("lf_shank_rod", 0.05) == pytest.approx(0.3e6) and prog.level("lf_shank_rod", 0.2) == 0.0
    for bad, fragment in [("t,lf_MPa\n0,1\n", "header"), ("time_s,lf_shank_rod_MPa\n0,0.9\n", "out of range"),
                          ("time_s,lf_shank_rod_MPa\n0.1,0.3\n0.1,0.3\n", "increase"), ("time_s,lf_shank_rod\n0,0.3\n", "unknown"),
                          ("time_s,lf_shank_rod_MPa\n0,x\n", "not a number"), ("time_s,lf_shank_rod_MPa\n0,nan\n", "out of range")]:
        with pytest.raises(ParameterError, match=fragment):
            pneumatics_program.Program.from_csv(bad)


def _errors(**valve):
    p = Params()
    return replace(p, valve=replace(p.valve, **valve))


def _program():
    prog = pneumatics_program.Program()
    for t, level in ((0.0, 0.0), (0.1, 0.2e6), (0.3, 0.5e6), (0.5, 0.5e6), (0.6, 0.0)):
        prog.hold("lf_thigh_cap", t, level)
    prog.hold("rf_thigh_cap", 0.0, 0.5e6)
    prog.hold("rf_thigh_cap", 0.2, 0.0)
    return prog


def test_delivered_without_errors_is_the_program_itself():
    """Zero errors (the defaults, whatever the seed): the very program, so a nominal run is unchanged bit for bit."""
    prog = _program()
    assert pneumatics_program.delivered(prog) is prog
    assert pneumatics_program.delivered(prog, params=_errors(error_seed=12)) is prog


def test_delivered_moves_each_switch_by_its_draw_and_each_level_to_its_regulator():
    """Switches (changes of command: lf at 0.1, 0.3, 0.6 s; rf at 0 and 0.2 s; the repeated 0.5 MPa
    is none) are numbered by actuator, then time, and moved by the seeded draws exactly (clipped at
    t = 0); a level shared by two actuators is one regulator with one outlet."""
    p = _errors(level_error_std_Pa=0.02e6, switch_jitter_std_s=0.004, error_seed=5)
    d = pneumatics_program.delivered(_program(), params=p)
    delay = np.random.default_rng([5, pneumatics_valve.JITTER_STREAM]).normal(0.0, 0.004, 5)
    assert d.times["lf_thigh_cap"] == [0.1 + delay[0], 0.3 + delay[1], 0.6 + delay[2]]
    assert d.times["rf_thigh_cap"] == [max(0.0, delay[3]), 0.2 + delay[4]]
    outlet = pneumatics_supply.regulator_outlets([0.2e6, 0.5e6], params=p)
    assert d.levels["lf_thigh_cap"] == [outlet[0.2e6], outlet[0.5e6], 0.0] and d.levels["rf_thigh_cap"] == [outlet[0.5e6], 0.0]
    assert all(outlet[lv] != lv for lv in outlet)
    assert pneumatics_program.delivered(_program(), params=p).times == d.times  # seeded


def test_a_switch_delayed_onto_the_next_is_overtaken():
    """Two switches 1 us apart with a 10 ms jitter: the later never comes before the earlier, and
    where the first is delayed past the second the second's command is what stays."""
    prog = pneumatics_program.Program()
    prog.hold("lf_thigh_cap", 0.1, 0.2e6)
    prog.hold("lf_thigh_cap", 0.1 + 1e-6, 0.5e6)
    for seed in range(20):
        d = pneumatics_program.delivered(prog, params=_errors(switch_jitter_std_s=0.01, error_seed=seed))
        times = d.times["lf_thigh_cap"]
        assert times == sorted(times) and d.levels["lf_thigh_cap"][-1] == 0.5e6
