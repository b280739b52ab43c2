"""Bad input of every kind a user can give (files, numbers, sweep specs, schedules) is one line on
stderr and exit 2, never a traceback: the cases a review of the command line found."""

import pytest

from phr_sim import cli
from phr_sim.analysis import sweep
from phr_sim.errors import ParameterError, RecordError
from phr_sim.params import Params


@pytest.fixture
def phr(capsys, in_tmp):
    """``phr(*args) -> (exit code, stderr)``, in process, in a fresh folder."""

    def run(*args):
        capsys.readouterr()
        code = cli.main([str(a) for a in args])
        return code, capsys.readouterr().err

    return run


def _one_line(err: str) -> bool:
    return len(err.strip().splitlines()) == 1 and "Traceback" not in err


@pytest.mark.parametrize("content, message", [
    (b"\xff\xfe\x00bin\n", "is not UTF-8 text"),
    (b"[trunk]\nmass_kg = " + b"9" * 400 + b"\n", "[trunk] mass_kg is too large to be a number"),
    (b"[valve]\np_min_MPa = 0\n", "[valve] p_min_MPa is not physical (got 0.0, allowed (0, 10])"),  # 0 is the program's exhaust command
    (b"gravity_m_s2 = 0\n", "gravity_m_s2 is not physical"),
    (b"[chamber]\ndead_volume_cm3 = 0\n", "[chamber] dead_volume_cm3 is not physical"),
    (b"[supply]\ntemperature_K = 1e-6\n", "[supply] temperature_K is not physical"),
    (b"[valve]\np_max_Pa = 800000\np_max_MPa = 0.7\n", "[valve] sets p_max_Pa twice"),
    (b"[valve]\nerror_seed = 4294967296\n", "[valve] error_seed is not physical (got 4294967296, allowed [0, 4294967295])"),
])
def test_a_bad_parameter_file_is_one_line(phr, content, message):
    open("p.toml", "wb").write(content)
    code, err = phr("kinematics", "--params", "p.toml")
    assert code == 2 and _one_line(err) and message in err, err


def test_a_byte_order_mark_is_read_past(in_tmp):
    open("p.toml", "wb").write(b"\xef\xbb\xbf[trunk]\nmass_kg = 30\n")
    assert Params.load("p.toml").trunk.mass_kg == 30.0


@pytest.mark.parametrize("body, message", [
    ('"trunk.mass_kg" = [' + "9" * 400 + "]", "sweep key 'trunk.mass_kg' is too large to be a number"),
    ('seed = -1\n"trunk.mass_kg" = [25]', "sweep seed must be >= 0"),
    ('steps = 100000000\n"trunk.mass_kg" = [25]', "sweep steps out of range"),
    ('"valve.error_seed" = { dist = "integers", low = 0, high = 1e300 }', "bad bounds"),
    ('"trunk.mass_kg" = { dist = "uniform", low = -1e308, high = 1e308 }', "bad bounds"),
    ('samples = 1000000\n"trunk.mass_kg" = [25, 30]\n"foot.friction" = { dist = "uniform", low = 0.6, high = 1.2 }',
     "sweep too large"),
])
def test_a_bad_sweep_spec_is_refused(body, message):
    import tomllib

    with pytest.raises(ParameterError, match=message):
        sweep.parse_spec(tomllib.loads("[sweep]\n" + body))


def test_a_sweep_folder_that_cannot_be_made_is_refused(in_tmp):
    open("f", "w").write("a file")
    spec = sweep.parse_spec({"sweep": {"trunk.mass_kg": [25.0]}})
    with pytest.raises(RecordError, match="cannot write the sweep's folder"):
        sweep.run(spec, "f", client=None)


def test_a_damaged_case_file_runs_again(tmp_path):
    """A resumed sweep counts a case as done only where its file holds that case's row."""
    (tmp_path / "a.json").write_text('{"case": "a", "distance_m": 1.0}')
    (tmp_path / "b.json").write_text("")
    (tmp_path / "c.json").write_text("[1, 2]")
    (tmp_path / "d.json").write_text('{"case": "x"}')
    assert sweep._finished(tmp_path, "a") == {"case": "a", "distance_m": 1.0}
    assert [sweep._finished(tmp_path, k) for k in "bcde"] == [None] * 4


def test_a_schedule_that_runs_for_ever_is_refused(phr):
    open("s.csv", "w").write("time_s,lf_thigh_cap_MPa\n0,0.5\n1e300,0\n")
    code, err = phr("replay", "--stage", 2, "--schedule", "s.csv")
    assert code == 2 and _one_line(err) and "too long for a stage replay" in err, err


def test_a_cylinder_rate_beyond_reason_is_refused(phr):
    code, err = phr("kinematics", "--joint", "thigh", "--length-mm", 223, "--rate-mm-s", "1e200")
    assert code == 2 and _one_line(err) and "--rate-mm-s: out of range" in err, err


@pytest.mark.parametrize("args, message", [
    (("cruise", "--steps", 1, "--plot", "r.png"), "--plot draws the range against body mass of --sensitivity"),
    (("replay", "--stage", 2, "--steps", 7), "--steps counts the steps of --gait"),
])
def test_an_option_that_would_be_ignored_is_refused(phr, args, message):
    code, err = phr(*args)
    assert code == 2 and _one_line(err) and message in err, err


def test_a_regulator_setting_given_twice_is_refused(phr):
    code, err = phr("optimise", "--formulation", "valve", "--gait", "--levels-MPa", "0.15,0.15,0.56")
    assert code == 2 and _one_line(err) and "names a setting more than once" in err, err


def test_an_empty_parameter_file_name_is_refused(phr):
    code, err = phr("kinematics", "--params", "")
    assert code == 2 and _one_line(err) and "the parameter file's name is empty" in err, err


@pytest.mark.parametrize("csv, message", [
    ("time_s,lf_thigh_cap_MPa,lf_thigh_cap_MPa\n0,0.3,0.5\n", "names an actuator in more than one column"),
    ("time_s\n0\n", "a schedule names no actuator"),
    ("time_s,lf_thigh_cap_MPa\n0,nan\n", "a gauge pressure in MPa, 0 for exhaust"),
])
def test_a_bad_schedule_is_refused(csv, message):
    from phr_sim.pneumatics.program import Program

    with pytest.raises(ParameterError, match=message):
        Program.from_csv(csv)


def test_an_unknown_option_points_at_its_commands_help(phr):
    code, err = phr("paper", "--bogus")
    assert code == 2 and _one_line(err) and "paper: unrecognized arguments: --bogus; see 'phr paper --help'" in err, err


def test_a_non_number_given_to_a_parameter_is_its_error():
    """From Python too: a value that is not a number is the parameter's error, not a TypeError."""
    from phr_sim.params import Trunk, Valve

    for make in (lambda: Trunk(mass_kg=None), lambda: Trunk(mass_kg="30"), lambda: Valve(levels_Pa=[0.2e6])):
        with pytest.raises(ParameterError, match="must be a finite number"):
            make()


def test_an_unknown_option_before_the_command_is_phrs(phr):
    code, err = phr("--bogus", "kinematics")
    assert code == 2 and _one_line(err) and "unrecognized arguments: --bogus; see 'phr --help'" in err, err
