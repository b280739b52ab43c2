"""Valve programs (phr_sim.pneumatics.program) read from a schedule CSV."""


import pytest

from phr_sim.errors import ParameterError
from phr_sim.pneumatics import program as pneumatics_program


def test_schedule_csv():
    prog = pneumatics_program.Program.from_csv("time_s,lf_shank_rod_MPa\n0,0.3\n0.1,0\n")
    assert prog.level("lf_shank_rod", 0.05) == pytest.approx(0.3e6) and prog.level("lf_shank_rod", 0.2) == 0.0
    for bad, fragment in [("t,lf_MPa\n0,1\n", "header"), ("time_s,lf_shank_rod_MPa\n0,0.9\n", "out of range"),
                          ("time_s,lf_shank_rod_MPa\n0.1,0.3\n0.1,0.3\n", "increase"), ("time_s,lf_shank_rod\n0,0.3\n", "unknown"),
                          ("time_s,lf_shank_rod_MPa\n0,x\n", "not a number"), ("time_s,lf_shank_rod_MPa\n0,nan\n", "out of range")]:
        with pytest.raises(ParameterError, match=fragment):
            pneumatics_program.Program.from_csv(bad)
