"""`phr walk` and `phr cruise` at the parser and the command."""

from __future__ import annotations

import json

import pytest

from phr_sim import cli
from phr_sim.errors import ParameterError, RecordError
from phr_sim.params import Params

P = Params()
WALK_KEYS = {"steps", "distance_m", "step_length_m", "heading_drift_deg", "gas_kg", "gas_per_m_kg", "range_m"}


# ----- the CLI -----


def _parser():
    return cli.build_parser()


def test_cli_walk_json(capsys):
    args = _parser().parse_args(["walk", "--steps", "1", "--json"])
    assert args.run(args, params=P) == 0
    d = json.loads(capsys.readouterr().out)
    assert WALK_KEYS <= set(d) and d["steps"] == 1
    assert d["bottle_empty"] == {"isothermal": None, "adiabatic": None}  # one step leaves the bottle nearly full
    args = _parser().parse_args(["walk", "--until-empty"])
    assert args.steps is None and args.until_empty  # the walk then may take up to 1000 steps


@pytest.mark.parametrize("argv", [["walk", "--steps", "0"], ["walk", "--steps", "1001"], ["walk", "--chamber", "x"],
                                  ["cruise", "--steps", "-1"]])
def test_cli_refuses_bad_options(argv):
    with pytest.raises(ParameterError):
        _parser().parse_args(argv)


def test_cli_mcap_checked_before_work(tmp_path):
    args = _parser().parse_args(["walk", "--steps", "1", "--mcap", str(tmp_path / "missing" / "w.mcap")])
    with pytest.raises(RecordError):
        args.run(args, params=P)


def test_replay_log_carries_the_runs_metadata(tmp_path, capsys):
    """``phr replay --mcap`` writes the run's metadata record (parameters, command line), as
    ``phr run`` and ``phr walk`` do (all three open their log through records.run_log)."""
    from phr_sim.cli import main
    from phr_sim.records import read_mcap

    path = tmp_path / "stage1.mcap"
    assert main(["replay", "--stage", "1", "--mcap", str(path), "--json"]) == 0
    meta = read_mcap(path)["metadata"]
    assert meta["phr"]["params"]["trunk"]["mass_kg"] == pytest.approx(18.744) and "phr.over_pressure" in meta


def test_cruise_compare_walks_the_two_ways_to_close_the_gait(capsys):
    """``phr cruise --compare``: the robot with each push and the closed-gait design, each judged
    against its own kinematic step, with the regulators its program needs."""
    args = _parser().parse_args(["cruise", "--compare", "--steps", "2", "--json"])
    assert args.run(args, params=P) == 0
    walks = json.loads(capsys.readouterr().out)["walks"]
    assert list(walks) == ["thigh push", "coordinated push", "closed-gait design"]
    assert [w["push"] for w in walks.values()] == ["thigh", "thigh+knee", "thigh"]
    assert walks["coordinated push"]["kinematic_step_m"] < walks["thigh push"]["kinematic_step_m"]
    for w in walks.values():
        assert w["steps"] == 2 and w["regulators_MPa"] == sorted(w["regulators_MPa"]) and len(w["regulators_MPa"]) >= 2
    args = _parser().parse_args(["cruise", "--compare", "--sensitivity"])
    with pytest.raises(ParameterError, match="--compare walks three robots"):
        args.run(args, params=P)
