"""The `phr` command end to end: tables, JSON, and one-line errors with exit codes."""

import json
import subprocess
import sys

import pytest

from phr_sim import cli


def run(*args):
    proc = subprocess.run([sys.executable, "-m", "phr_sim.cli", *args], capture_output=True, text=True, timeout=120)
    return proc.returncode, proc.stdout, proc.stderr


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
]


@pytest.mark.parametrize("args, fragment", BAD)
def test_bad_input_is_one_line_exit_2(args, fragment):
    code, out, err = run(*args)
    assert code == 2
    assert fragment in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
