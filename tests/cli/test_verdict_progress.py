"""The verdict line of ``phr run`` and ``phr walk`` (from the acceptance rules) and the progress
bar that stays off the terminal output."""

import json
from types import SimpleNamespace

from phr_sim import cli
from phr_sim.analysis import acceptance
from phr_sim.cli.common import ProgressBar
from phr_sim.params import DEFAULT


def _stage(error_deg, range_deg=20.0):
    return SimpleNamespace(theta_end_error_deg=error_deg, range_deg=range_deg, over_valve_rating=(), formulation="paper")


def test_verdict_names_the_failing_stage_and_the_gait_reason():
    """A stage off 5 % of its range and a short gait both FAIL, each saying why; in bounds PASSes."""
    gait = SimpleNamespace(steps=4, distance_m=0.3, heading_drift_deg=1.0, kinematic_step_m=0.1956, over_valve_rating=())
    v = acceptance.verdict({1: _stage(0.1), 2: _stage(0.1), 3: _stage(1.0), 4: _stage(0.1)}, gait)
    assert not v.stages and "5.0 % (stage 3)" in v.stages_why
    assert not v.gait and "0.075 m per step outside" in v.gait_why
    assert v.line.startswith("verdict: stages FAIL (") and ", gait FAIL (" in v.line
    good = acceptance.verdict({n: _stage(0.1) for n in (1, 2, 3, 4)}, SimpleNamespace(steps=4, distance_m=0.8, heading_drift_deg=1.0, kinematic_step_m=0.1956, over_valve_rating=()))
    assert good.stages and good.gait and good.line.startswith("verdict: stages PASS (4/4") and "gait PASS (" in good.line


def test_the_gait_is_judged_against_its_own_kinematic_step():
    """0.1 m a step passes a push whose kinematic step is 110.2 mm (the coordinated push) and fails
    the thigh push's 195.6 mm; 0.2 m a step the other way round (too long for 110.2 mm)."""
    def gait(step, kin):
        return SimpleNamespace(steps=4, distance_m=4 * step, heading_drift_deg=0.0, kinematic_step_m=kin, over_valve_rating=())
    assert acceptance.gait_passes(gait(0.1, 0.1102)) and not acceptance.gait_passes(gait(0.1, 0.1956))
    assert acceptance.gait_passes(gait(0.2, 0.1956)) and not acceptance.gait_passes(gait(0.2, 0.1102))
    assert "0.9-1.25 x the kinematic 0.1956 m" in acceptance.gait_faults(gait(0.1, 0.1956))[0]


def test_verdict_without_a_solution_or_a_walk():
    v = acceptance.verdict({1: _stage(0.0)}, None)
    assert not v.stages and "no solution for stage 2, 3, 4" in v.stages_why and v.gait_why == "not walked"


def test_walk_ends_with_the_verdict(capsys):
    """``phr walk``'s table ends with the verdict line; ``--json`` carries the same verdict."""
    args = cli.build_parser().parse_args(["walk", "--steps", "1"])
    assert args.run(args, params=DEFAULT) == 0
    out = capsys.readouterr()
    assert out.out.rstrip().splitlines()[-1].startswith("verdict: stages ")
    assert out.err == ""  # no progress bar when stderr is not a terminal
    args = cli.build_parser().parse_args(["walk", "--steps", "1", "--json"])
    assert args.run(args, params=DEFAULT) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["verdict"]["line"].startswith("verdict: stages ") and isinstance(d["verdict"]["gait"], bool)


def test_progress_bar_is_off_when_quiet_or_not_a_terminal(capsys):
    for bar in (ProgressBar("x", quiet=True), ProgressBar("x")):  # pytest's stderr is not a terminal
        bar(0.5, 1.0)
        bar.close()
        assert not bar.enabled
    assert capsys.readouterr().err == ""


def test_verdict_fails_a_chamber_above_the_valve_rating():
    """A walk or a stage that put a chamber above the valve's rating fails, and says why."""
    over = ("rf_shank_cap",)
    v = acceptance.verdict({n: _stage(0.1) for n in (1, 2, 3, 4)},
                           SimpleNamespace(steps=4, distance_m=0.8, heading_drift_deg=1.0, kinematic_step_m=0.1956, over_valve_rating=over))
    assert v.stages and not v.gait and "1 chambers above the valve's rating" in v.gait_why
    stage = SimpleNamespace(theta_end_error_deg=0.1, range_deg=20.0, over_valve_rating=over, formulation="paper")
    v = acceptance.verdict({1: stage, 2: _stage(0.1), 3: _stage(0.1), 4: _stage(0.1)}, None)
    assert not v.stages and "valve's rating in stage 1" in v.stages_why


def test_a_walk_judges_its_gait_and_says_it_replayed_no_stage():
    """``phr walk`` replays no stage on its rig: its verdict says so instead of passing or failing them."""
    v = acceptance.verdict(None, SimpleNamespace(steps=4, distance_m=0.8, heading_drift_deg=1.0, kinematic_step_m=0.1956, over_valve_rating=()))
    assert v.stages is None and v.gait and v.line.startswith("verdict: stages not replayed (")
    assert v.as_dict()["stages"] is None
