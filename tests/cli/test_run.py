"""The main job end to end: `phr run` writes a log that reads back, obeys the valve, survives
Ctrl-C, and repeats exactly."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from phr_sim import cli
from phr_sim.params import Params
from phr_sim.records import read_mcap

# every test here runs `phr run` end to end (tests share the module's run: one xdist worker)
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("phr_run")]

P = Params()
FRAME_S = 0.01
#: The module's run, and the determinism test's second run of the same command (only --out differs).
RUN = ("run", "--steps", "2", "--json")


def phr(*args, **kw):
    return subprocess.run([sys.executable, "-m", "phr_sim.cli", *args], capture_output=True, text=True, timeout=300, **kw)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    proc = phr(*RUN, "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    # strict JSON: a value that is not a number is written null, never NaN
    return out, json.loads(proc.stdout, parse_constant=lambda c: pytest.fail(f"{c} in phr run --json"))


def test_json_and_files(run_dir):
    out, data = run_dir
    assert len(data["stages"]) == 4 and all(s["feasible"] for s in data["stages"])
    for s in data["stages"]:
        assert {"theta_end_error_deg", "range_deg", "rms_error_deg", "t_stop_s", "impact_speed_m_s"} <= set(s["replay"])
    assert {"steps", "distance_m", "step_length_m", "heading_drift_deg", "lateral_drift_m", "trunk_drop_mm",
            "touchdown_speed_m_s"} <= set(data["gait"])
    g = data["gait"]  # the optimiser's model's gas for the same steps, against the twin's
    assert g["gas_predicted_kg"] > 0.0 and g["gas_predicted_rel_error"] == pytest.approx(g["gas_predicted_kg"] / g["gas_kg"] - 1.0)
    for key in ("mcap", "rrd", "report"):
        assert os.path.getsize(data["files"][key]) > 1000
    report = (out / "report.md").read_text()
    assert "| stage |" in report and "## Gait" in report and "| gas predicted by the optimiser's model" in report
    for name in ("replay_stage1.png", "replay_stage4.png", "gait.png"):
        assert (out / name).stat().st_size > 10_000


def test_the_run_prints_and_logs_the_valve_program_it_walked(run_dir):
    """``phr run`` (the valve-true gait by default): its JSON holds the program, every action at
    least the valve's minimum action time on one of at most [valve] regulators settings, and the
    MCAP's ``phr.valve_program`` record holds the same actions and settings."""
    out, data = run_dir
    prog = data["program"]
    assert data["formulation"] == "valve" and prog["feasible"]
    assert 1 <= len(prog["regulators_MPa"]) <= P.valve.regulators
    assert all(a["end_s"] - a["start_s"] >= prog["min_dwell_s"] - 1e-9 for a in prog["actions"])
    assert {a["level_MPa"] for a in prog["actions"] if a["regulator"] is not None} <= set(prog["regulators_MPa"])
    record = read_mcap(out / "run.mcap")["metadata"]["phr.valve_program"]
    assert record["actions"] == prog["actions"] and record["regulators_MPa"] == prog["regulators_MPa"]


def test_log_holds_12_joints_in_time_order(run_dir):
    out, _ = run_dir
    log = read_mcap(out / "run.mcap")
    assert log["status"]["complete"]
    joints = log["/phr/joints"]
    assert len(joints["name"]) == 12 and joints["position"].shape[1] == 12
    for topic in ("/phr/joints", "/phr/cylinders", "/phr/trunk", "/phr/prediction"):
        assert np.all(np.diff(log[topic]["t"]) > 0), topic
    assert log["metadata"]


def test_the_log_records_the_chambers_above_a_limit(run_dir):
    """The MCAP's phr.over_pressure record lists the same excursions as the run's JSON: one entry
    per chamber and limit, with its peak (the issue: reported in the JSON, the report and the MCAP)."""
    out, data = run_dir
    record = read_mcap(out / "run.mcap")["metadata"]["phr.over_pressure"]
    listed = {f"{e['chamber']}/{e['limit']}": e for e in data["gait"]["over_pressure"]}
    assert record.pop("count") == len(listed)
    assert set(record) == set(listed) and listed  # the paper's robot has chambers above a regulator
    for key, e in listed.items():
        assert record[key]["peak_MPa"] == pytest.approx(e["peak_MPa"], rel=1e-12)


def test_every_valve_command_is_one_the_valve_can_make(run_dir):
    """Active commands lie in 0.15-0.8 MPa and each level is held >= 0.1 s (to one 10 ms frame;
    a level still running when the log ends is not judged)."""
    out, _ = run_dir
    cyl = read_mcap(out / "run.mcap")["/phr/cylinders"]
    t, cmd = cyl["t"], cyl["command_Pa"]
    active = cmd[cmd > 0]
    assert active.size and np.all((active >= P.valve.p_min_Pa) & (active <= P.valve.p_max_Pa))
    for j in range(cmd.shape[1]):
        change = np.nonzero(np.diff(cmd[:, j]) != 0)[0] + 1
        edges = np.concatenate(([0], change, [len(t)]))
        for a, b in zip(edges[:-1], edges[1:]):
            if cmd[a, j] > 0 and b < len(t):
                assert t[b] - t[a] >= P.valve.min_action_time_s - FRAME_S - 1e-9, (cyl["name"][j], t[a], t[b])


def test_the_log_has_an_event_for_every_stage_edge_and_valve_change(run_dir):
    """/phr/events (foxglove.Log) holds the start and end of every action of both steps at its
    own time, and a valve event for every change of a chamber's command on /phr/cylinders, at the
    frame that first shows it, with the new level exactly."""
    from phr_sim.gait import layout
    from phr_sim.optimal.valve_gait import optimise_valve_gait

    out, _ = run_dir
    log = read_mcap(out / "run.mcap")
    ev = log["/phr/events"]
    assert (np.diff(ev["t_ns"]) >= 0).all()
    windows = layout.action_windows(layout.valve_gait_layout(optimise_valve_gait()), 2)  # phr run's default
    assert len(windows) == 2 * 4
    stage_events = [(t, m) for t, n, m in zip(ev["t"], ev["name"], ev["message"]) if n == "stage"]
    end = log["/phr/joints"]["t"][-1]
    want = [(a, f"{label} start") for label, a, _ in windows] + [(b, f"{label} end") for label, _, b in windows if b <= end + 1e-9]

    def key(event):  # edges at one instant come in either order
        return round(event[0], 9), event[1]

    got, expected = sorted(stage_events, key=key), sorted(want, key=key)
    assert [m for _, m in got] == [m for _, m in expected]
    np.testing.assert_allclose([t for t, _ in got], [t for t, _ in expected], atol=1e-9)

    cyl = log["/phr/cylinders"]
    cmd = np.vstack([np.zeros(cmd_width := cyl["command_Pa"].shape[1]), cyl["command_Pa"]])
    changes = [(cyl["t"][k], cyl["name"][j], cmd[k + 1, j]) for k in range(len(cyl["t"])) for j in range(cmd_width)
               if cmd[k + 1, j] != cmd[k, j]]
    valve_events = [(t, m) for t, n, m in zip(ev["t"], ev["name"], ev["message"]) if n == "valve"]
    assert len(changes) > 24 and len(valve_events) == len(changes)
    for (t, name, level), (te, message) in zip(changes, valve_events):
        assert te == pytest.approx(t, abs=1e-12) and message == f"{name} {float(level)!r} Pa"


def test_rrd_verifies(run_dir):
    """`rerun rrd verify` accepts the recording (the rerun CLI ships with rerun-sdk, a dependency)."""
    out, _ = run_dir
    exe = os.path.join(os.path.dirname(sys.executable), "rerun")
    exe = exe if os.path.exists(exe) else shutil.which("rerun")
    assert exe, "the rerun CLI of rerun-sdk is missing"
    proc = subprocess.run([exe, "rrd", "verify", str(out / "run.rrd")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_leaves_a_readable_log(tmp_path, sig, code):
    proc = subprocess.Popen([sys.executable, "-m", "phr_sim.cli", "run", "--out", str(tmp_path), "--steps", "200", "--no-rrd"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    mcap = tmp_path / "run.mcap"
    deadline = time.time() + 120
    while time.time() < deadline and (not mcap.exists() or mcap.stat().st_size < 200_000):
        time.sleep(0.2)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    log = read_mcap(mcap)
    assert log["status"]["complete"] and log["/phr/joints"]["position"].shape[0] > 10
    assert "interrupted" in (tmp_path / "report.md").read_text()
    assert "Traceback" not in err


def test_same_command_same_data(run_dir, tmp_path):
    """Determinism: joint and cylinder data repeat bit for bit (sim time only, no wall clock): the
    module's run and the same command run again in a fresh process."""
    out, _ = run_dir
    proc = phr(*RUN, "--out", str(tmp_path / "b"))
    assert proc.returncode == 0, proc.stderr
    logs = [read_mcap(out / "run.mcap"), read_mcap(tmp_path / "b" / "run.mcap")]
    assert logs[0]["/phr/joints"]["position"].shape[0] > 10
    for topic in ("/phr/joints", "/phr/cylinders"):
        for key, value in logs[0][topic].items():
            if isinstance(value, np.ndarray):
                assert np.array_equal(value, logs[1][topic][key]), (topic, key)


def test_unwritable_output_is_refused_before_work(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    start = time.time()
    code = cli.main(["run", "--out", str(blocker / "out")])  # in process: main returns the exit code
    assert code == 2 and "cannot write" in capsys.readouterr().err and time.time() - start < 30
