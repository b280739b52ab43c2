"""The `phr` command in process (``phr_sim.cli.main(argv)`` returns the exit code): tables, JSON,
and one-line errors with exit codes. tests/cli/test_entry_point.py runs a few of these through the
real entry points (``python -m phr_sim.cli``, the ``phr`` script) in a subprocess."""

import json

import pytest

from phr_sim import cli
from phr_sim.params import DEFAULT
from phr_sim.records.mcap import read_mcap


@pytest.fixture
def run(capsys, in_tmp):
    """``run(*args) -> (exit code, stdout, stderr)`` of ``phr *args``, in process, in a fresh folder."""

    def run(*args):
        capsys.readouterr()  # drop what came before
        code = cli.main(list(args))
        out, err = capsys.readouterr()
        return code, out, err

    return run


def test_kinematics_table_json(capsys):
    assert cli.main(["kinematics", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    by_name = {r["quantity"]: r for r in rows}
    assert by_name["thigh angle, start of swing"]["verdict"] == "match"
    assert by_name["vertical displacement of one push"]["verdict"] == "paper error"
    assert {r["verdict"] for r in rows} <= {"match", "paper rounding", "paper error", "not reproduced"}
    for r in rows:  # a verdict of match or rounding is never outside its stated tolerance
        if r["verdict"] in ("match", "paper rounding"):
            assert abs(r["difference"]) <= r["tolerance"] + 1e-12, r


def test_kinematics_one_state(capsys):
    assert cli.main(["kinematics", "--joint", "thigh", "--length-mm", "198", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["theta1_deg"] == pytest.approx(-62.2, abs=0.005)


def test_kinematics_table_is_readable(capsys):
    assert cli.main(["kinematics"]) == 0
    out = capsys.readouterr().out
    assert "verdict" in out.splitlines()[0] and "paper error" in out


def test_params_file_changes_the_result(tmp_path, capsys):
    f = tmp_path / "p.toml"
    f.write_text("[thigh_pendulum]\nr2_mm = [270.0, 31.75]\n")
    assert cli.main(["kinematics", "--joint", "thigh", "--length-mm", "198", "--json", "--params", str(f)]) == 0
    assert json.loads(capsys.readouterr().out)["theta1_deg"] != pytest.approx(-62.2, abs=0.05)


BAD = [
    (["kinematics", "--joint", "thigh", "--length-mm", "300"], "outside its stroke"),
    (["kinematics", "--joint", "thigh", "--length-mm", "nan"], "out of range"),
    (["kinematics", "--joint", "thigh", "--length-mm", "abc"], "must be a number"),
    (["kinematics", "--joint", "knee", "--length-mm", "200"], "invalid choice"),
    (["kinematics", "--length-mm", "200"], "go together"),
    (["kinematics", "--params", "/nonexistent.toml"], "cannot read parameter file"),
    (["kinematics", "--bogus"], "unrecognized arguments"),
    (["nosuch"], "invalid choice"),
    (["optimise", "--stage", "5"], "invalid choice"),
    (["optimise", "--nodes", "1"], "allowed 3 to 200"),
    (["optimise", "--nodes", "x"], "whole number"),
    (["optimise", "--tf", "inf"], "out of range"),
    (["optimise", "--p-max", "0.9"], "use a valve with a higher rating"),
    (["optimise", "--formulation", "fastest"], "invalid choice"),
    (["optimise", "--stage", "1", "--p-min", "0.5", "--p-max", "0.4"], "p_min < p_max"),
    (["optimise", "--tf", "0"], "out of range"),
    (["optimise", "--omega-limit", "-1"], "out of range"),
    (["optimise", "--stage", "1", "--tf", "0.08"], ""),  # infeasible: exit 3, handled below
    (["kinematics", "--joint", "thigh", "--length-mm", "200", "--rate-mm-s", "inf"], "out of range"),
    (["run", "--steps", "0"], "allowed 1 to 1000"),
    (["run", "--steps", "2.5"], "whole number"),
    (["run", "--formulation", "best"], "invalid choice"),
    (["run", "--chamber", "ideal"], "invalid choice"),
    (["run", "--nodes", "500"], "allowed 3 to 200"),
    (["replay"], "choose one of --stage N and --gait"),
    (["replay", "--stage", "5"], "allowed 1 to 4"),
    (["replay", "--stage", "1", "--schedule", "/nonexistent.csv"], "cannot read schedule"),
    (["replay", "--stage", "1", "--mcap", "/proc/nope/x.mcap"], "cannot"),
    (["view", "--rig", "rocket"], "invalid choice"),
    (["walk", "--steps", "0"], "allowed 1 to 1000"),
    (["walk", "--chamber", "x"], "invalid choice"),
    (["walk", "--steps", "1", "--mcap", "/proc/nope/w.mcap"], "cannot"),
    (["cruise", "--steps", "nan"], "whole number"),
    (["paper", "--out", "/proc/nope/paper"], "cannot"),
    (["sweep"], "needs a spec file"),
    (["sweep", "/nonexistent.toml"], "cannot read sweep spec"),
    (["sweep", "s.toml", "--workers", "0"], "allowed 1 to 256"),
]


@pytest.mark.parametrize("args, fragment", BAD)
def test_bad_input_is_one_line_exit_2(run, args, fragment):
    code, out, err = run(*args)
    if args == ["optimise", "--stage", "1", "--tf", "0.08"]:
        assert code == 3 and json.loads(run(*args, "--json")[1])["stages"][0]["reason"]
        return
    assert code == 2
    assert fragment in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_optimise_json_and_exit_codes(run, tmp_path):
    code, out, err = run("optimise", "--stage", "4", "--json", "--plot", str(tmp_path))
    assert code == 0, err
    stage = json.loads(out)["stages"][0]
    keys = {"stage", "joint", "formulation", "actuation", "feasible", "reason", "tf_s", "p_min_MPa", "p_max_MPa",
            "p_mean_MPa", "objective", "theta_end_deg", "omega_end_rad_s", "arrival_speed_m_s", "iterations", "solve_time_s"}
    assert keys <= set(stage)
    assert (tmp_path / "stage4_paper_single.png").stat().st_size > 10_000
    code, out, err = run("optimise", "--stage", "2", "--formulation", "rest-to-rest", "--json")
    assert code == 3 and json.loads(out)["stages"][0]["feasible"] is False


def test_optimise_all_prints_the_papers_claims(run):
    code, out, err = run("optimise")
    assert code == 0, err
    assert "the paper's stage claims" in out and "0.6 MPa in 0.1 s" in out


def test_unwritable_plot_dir(run, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    code, out, err = run("optimise", "--stage", "1", "--plot", str(blocker / "sub"))
    assert code == 2 and "cannot write to output folder" in err


@pytest.mark.parametrize("text, fragment", [
    ("[trunk\nmass_kg = 1\n", "line 1"),
    ("[trunk]\nmass_kgg = 1\n", "did you mean 'mass_kg'"),
    ("[valve]\np_max_MPa = -1\n", "not physical"),
    ("[cylinder]\nbore_mm = 'big'\n", "must be a number"),
])
def test_bad_parameter_files_at_the_cli(run, tmp_path, text, fragment):
    f = tmp_path / "p.toml"
    f.write_text(text)
    code, out, err = run("kinematics", "--params", str(f))
    assert code == 2 and fragment in err and len(err.strip().splitlines()) == 1


def test_sweep_example_is_a_valid_spec(capsys):
    import tomllib

    from phr_sim.analysis import sweep

    assert cli.main(["sweep", "--example"]) == 0
    s = sweep.parse_spec(tomllib.loads(capsys.readouterr().out))
    assert len(sweep.cases(s)) == 8 and s.steps == 2


def test_json_is_strict_and_says_null_for_what_is_not_a_number(capsys):
    """Every --json goes through one printer: numpy types made plain, NaN and infinities written null
    (strict JSON parsers refuse NaN)."""
    import numpy as np

    from phr_sim.cli.common import print_json

    print_json({"t_stop_s": float("nan"), "range_m": np.float64(np.inf), "steps": np.int64(3), "x": np.array([1.5])})
    out = json.loads(capsys.readouterr().out, parse_constant=lambda c: pytest.fail(f"{c} printed"))
    assert out == {"t_stop_s": None, "range_m": None, "steps": 3, "x": [1.5]}


@pytest.mark.xdist_group("valve_cli")
def test_optimise_valve_prints_the_program_and_replay_judges_it_over_the_stroke(run, tmp_path):
    """``--formulation valve``: the answer is the program (actions, regulators, minimum dwell,
    valves) in JSON and as a table; ``phr replay --formulation valve`` replays it and passes by the
    largest difference over the stroke; the replay's JSON and its MCAP (``phr.valve_program``) hold
    the program optimised."""
    code, out, err = run("optimise", "--stage", "2", "--formulation", "valve", "--json")
    assert code == 0, err
    stage = json.loads(out)["stages"][0]
    prog = stage["program"]
    assert {"actions", "regulators_MPa", "min_dwell_s", "valves"} <= set(prog)
    assert all(a["end_s"] - a["start_s"] >= prog["min_dwell_s"] - 1e-9 for a in prog["actions"])
    assert 0.15 <= prog["regulators_MPa"][0] <= 0.8 and stage["gas_kg"] > 0.0
    code, out, err = run("optimise", "--stage", "2", "--formulation", "valve")
    assert code == 0 and "the valve programs" in out and "regulator 0 at" in out
    mcap = tmp_path / "valve.mcap"
    code, out, err = run("replay", "--stage", "2", "--formulation", "valve", "--json", "--mcap", str(mcap))
    assert code == 0, err
    replayed = json.loads(out)
    rep = replayed["replay"]
    assert rep["formulation"] == "valve" and rep["passes"]
    assert rep["max_error_deg"] <= 0.005 * rep["range_deg"]
    assert replayed["program"] == prog  # the program optimised is the program replayed
    assert read_mcap(mcap)["metadata"]["phr.valve_program"] == prog  # and the one the MCAP holds


@pytest.mark.xdist_group("valve_cli")
def test_the_gaits_valve_program_is_printed_and_walks(run):
    """``phr optimise --formulation valve --gait``: the searched settings, the chosen ones, one
    step's actions (each at least the minimum action time), the holds and the valves; ``phr walk
    --formulation valve`` walks that program on the same regulators and says so."""
    code, out, err = run("optimise", "--formulation", "valve", "--gait", "--json")
    assert code == 0, err
    d = json.loads(out)
    prog, gait = d["program"], d["gait"]
    assert {"actions", "regulators_MPa", "min_dwell_s", "valves", "holds_MPa", "step_s"} <= set(prog)
    assert gait["feasible"] and len(prog["regulators_MPa"]) <= DEFAULT.valve.regulators and gait["candidates"]
    assert all(a["end_s"] - a["start_s"] >= prog["min_dwell_s"] - 1e-9 for a in prog["actions"])
    code, out, err = run("optimise", "--formulation", "valve", "--gait")
    assert code == 0 and "chosen:" in out and "valves:" in out and "regulator 0 at" in out
    assert "middle, rear" in out and "front" in out  # the push without its front leg
    code, out, err = run("walk", "--steps", "1", "--formulation", "valve", "--json", "--quiet")
    assert code == 0, err
    walked = json.loads(out)
    assert walked["formulation"] == "valve" and walked["regulators_MPa"] == prog["regulators_MPa"]
    code, out, err = run("replay", "--gait", "--steps", "1", "--formulation", "valve", "--json")
    assert code == 0, err
    assert json.loads(out)["program"] == prog  # the program optimised is the program replayed


@pytest.mark.parametrize("args, fragment", [
    (("optimise", "--gait"), "--gait, --regulators and --levels-MPa apply to --formulation valve only"),
    (("optimise", "--levels-MPa", "0.15,0.55"), "--gait, --regulators and --levels-MPa apply to --formulation valve only"),
    (("optimise", "--formulation", "valve", "--levels-MPa", "0.15,0.55"), "--levels-MPa applies to --gait only"),
    (("walk", "--formulation", "paper", "--levels-MPa", "0.15,0.55"), "--levels-MPa applies to --formulation valve only"),
    (("run", "--formulation", "paper", "--levels-MPa", "0.15,0.55"), "--levels-MPa applies to --formulation valve only"),
    (("run", "--formulation", "paper", "--regulators", "3"), "--regulators applies to --formulation valve only"),
    (("optimise", "--formulation", "valve", "--regulators", "3"), "--regulators applies to --gait only"),
    (("optimise", "--formulation", "valve", "--gait", "--stage", "2"), "--gait optimises all four stages"),
    (("walk", "--formulation", "paper", "--regulators", "3"), "--regulators applies to --formulation valve only"),
    (("optimise", "--stage", "2", "--formulation", "valve", "--tf", "0.1"), "option not taken by --formulation valve"),
    (("optimise", "--stage", "2", "--objective", "pressure"), "--objective applies to --formulation valve only"),
    (("replay", "--stage", "2", "--formulation", "valve", "--schedule", "x.csv"), "--formulation valve replays the optimiser's own program"),
    (("replay", "--stage", "2", "--video-in-rrd"), "--video-in-rrd puts the video's frames into the Rerun recording"),
])
def test_valve_formulation_refuses_what_it_does_not_take(run, args, fragment):
    code, out, err = run(*args)
    assert code == 2 and fragment in err and "Traceback" not in err


NINE = ",".join(f"{0.2 + 0.05 * i:.2f}" for i in range(9))  # nine distinct settings, in range


@pytest.mark.parametrize("command", [("optimise", "--formulation", "valve", "--gait"), ("walk",), ("run",)])
@pytest.mark.parametrize("levels, fragment", [
    ("0.15,abc", "must be numbers in MPa separated by commas"),
    ("", "must be numbers in MPa separated by commas"),
    ("0.15,0.9", "regulator setting outside the valve's range (got '0.9 MPa', allowed [0.15, 0.8] MPa"),
    ("0.1,0.55", "regulator setting outside the valve's range (got '0.1 MPa'"),
    ("0.15,nan", "regulator setting outside the valve's range (got 'nan MPa'"),
    (NINE, "wrong number of regulator settings (got 9, allowed 1 to 8)"),
])
def test_fixed_regulator_settings_are_checked_before_any_work(run, in_tmp, command, levels, fragment):
    """``--levels-MPa``: numbers, within the valve's [p_min, p_max] (0.15-0.8 MPa), at most eight
    (``valve_gait.check_levels``, which the search itself applies): one line, exit 2, before any
    solve and before any file is written."""
    code, out, err = run(*command, f"--levels-MPa={levels}")
    assert code == 2 and fragment in err and len(err.strip().splitlines()) == 1, err
    assert not any(in_tmp.iterdir())


@pytest.mark.parametrize("command", [("optimise", "--formulation", "valve", "--gait"), ("walk",), ("run",)])
def test_the_regulators_are_searched_or_fixed_not_both(run, command):
    code, out, err = run(*command, "--regulators", "2", "--levels-MPa", "0.15,0.55")
    assert code == 2 and "not allowed with argument" in err


@pytest.mark.parametrize("command", [("walk", "--steps", "1"), ("run", "--steps", "1")])
def test_walk_and_run_hand_the_fixed_settings_to_the_search(run, monkeypatch, command):
    """``phr walk`` and ``phr run`` pass ``--levels-MPa`` in Pa to ``optimise_valve_gait`` (here a
    stand-in that records its arguments and raises Infeasible: exit 3)."""
    from phr_sim.errors import Infeasible
    from phr_sim.gait import layout

    seen = {}

    def search(**kw):
        seen.update(kw)
        raise Infeasible("stand-in")

    monkeypatch.setattr(layout, "optimise_valve_gait", search)
    code, out, err = run(*command, "--levels-MPa", "0.55,0.15", "--quiet")
    assert code == 3 and "stand-in" in out + err
    assert seen["levels_Pa"] == pytest.approx((0.55e6, 0.15e6)) and seen["regulators"] is None


@pytest.mark.xdist_group("valve_cli")
def test_fixed_settings_are_the_set_searched(run):
    """``phr optimise --formulation valve --gait --levels-MPa 0.15,0.5`` on the paper's robot: the
    search tries that set alone, and it serves no knee's 0.56 MPa hold: infeasible (exit 3), and
    the reason says what is missing (the stages' own solves as in the test above). ``phr run``
    on it replays nothing and exits 3 too."""
    code, out, err = run("optimise", "--formulation", "valve", "--gait", "--levels-MPa", "0.15,0.5", "--json")
    gait = json.loads(out)["gait"]
    assert code == 3 and not gait["feasible"] and "program" not in json.loads(out)
    assert [c["regulators_MPa"] for c in gait["candidates"]] == [pytest.approx([0.15, 0.5])]
    assert "hold" in gait["reason"] and "0.560 MPa" in gait["reason"]
    code, out, err = run("run", "--levels-MPa", "0.15,0.5", "--quiet")
    assert code == 3 and "the gait has no valve program (nothing replayed): no set of settings serves the gait" in out
