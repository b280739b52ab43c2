"""The real entry points in a subprocess: ``python -m phr_sim.cli`` and the ``phr`` console script
exit with the codes the in-process tests (tests/cli/test_cli.py) see from ``main``: 2 for bad
input (one line on stderr, no traceback), 3 for an infeasible problem, 0 otherwise. The signal
exits (130, 143) are in tests/cli/test_run.py."""

import json
import shutil
import subprocess
import sys

import pytest


def module(*args, exe=(sys.executable, "-m", "phr_sim.cli")):
    proc = subprocess.run([*exe, *args], capture_output=True, text=True, timeout=120)
    return proc.returncode, proc.stdout, proc.stderr


def test_module_entry_point_bad_input_exit_2():
    code, out, err = module("nosuch")
    assert code == 2
    assert "invalid choice" in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_bad_parameter_file_exit_2(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("[trunk]\nmass_kgg = 1\n")
    code, out, err = module("kinematics", "--params", str(f))
    assert code == 2 and "did you mean 'mass_kg'" in err and len(err.strip().splitlines()) == 1


def test_infeasible_exit_3():
    code, out, err = module("optimise", "--stage", "1", "--tf", "0.08", "--json")
    assert code == 3 and json.loads(out)["stages"][0]["reason"]


@pytest.mark.skipif(shutil.which("phr") is None, reason="the phr console script is not on PATH (pip install -e .)")
def test_console_script_exit_code():
    code, out, err = module("kinematics", "--bogus", exe=(shutil.which("phr"),))
    assert code == 2 and "unrecognized arguments" in err and len(err.strip().splitlines()) == 1


def test_an_unknown_opengl_backend_is_one_line_exit_2():
    """MuJoCo's import refuses an unknown ``MUJOCO_GL``: a command that imports it says so in one
    line and what to set, not a traceback."""
    import os

    proc = subprocess.run([sys.executable, "-m", "phr_sim.cli", "check", "--steps", "1"], capture_output=True, text=True,
                          timeout=120, env={**os.environ, "MUJOCO_GL": "bogus"})
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "MuJoCo cannot load the OpenGL backend" in proc.stderr and "MUJOCO_GL=egl" in proc.stderr
