"""The house rules: layers import one way, the public API is lazy and works as the README shows,
the CLI starts without the heavy libraries, and design files load by name."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

import phr_sim
from phr_sim import params
from phr_sim.errors import ParameterError

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "phr_sim"
#: The layers, lowest first (docs: README "Layout").
ORDER = ("errors", "inputs", "outputs", "params", "robot", "optimal", "pneumatics", "gait", "twin", "analysis", "report", "records",
         "pipeline", "cli")
#: report and records are one level: neither imports the other.
SAME_LEVEL = {("report", "records"), ("records", "report")}


def _layer(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in ORDER else None


def _imports(path: Path) -> list[tuple[int, str]]:
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("phr_sim"):
            out += [(node.lineno, f"{node.module}.{a.name}" if node.module == "phr_sim" else node.module) for a in node.names]
        elif isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.startswith("phr_sim")]
    return out


def test_a_lower_layer_never_imports_a_higher_one():
    """Every import inside the package goes down the stack (or within a layer); one upward import fails."""
    upward = []
    for path in sorted(PKG.rglob("*.py")):
        me = _layer(".".join(path.relative_to(ROOT).with_suffix("").parts))
        if me is None:
            continue
        for line, target in _imports(path):
            them = _layer(target)
            if them is None or them == me:
                continue
            if ORDER.index(them) > ORDER.index(me) or (me, them) in SAME_LEVEL:
                upward.append(f"{path.relative_to(ROOT)}:{line} ({me}) imports {target} ({them})")
    assert upward == []


def test_every_layer_of_the_stack_is_a_module_or_package():
    assert all((PKG / name).is_dir() or (PKG / f"{name}.py").is_file() for name in ORDER)


def test_every_exception_lives_in_errors():
    """No module but errors.py defines an exception class."""
    found = []
    for path in sorted(PKG.rglob("*.py")):
        if path.name == "errors.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ClassDef) and any(
                    re.search(r"(Error|Exception|Interrupt|PhrError)$", ast.unparse(b)) for b in node.bases):
                found.append(f"{path.relative_to(ROOT)}: {node.name}")
    assert found == []


def test_params_is_keyword_only_in_every_function():
    """``params`` is never a positional parameter (the package's subject functions in params.py and
    the public convenience ``optimise_gait(params)`` aside)."""
    positional = []
    for path in sorted(PKG.rglob("*.py")):
        if path.name == "params.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.name != "optimise_gait":
                if "params" in [a.arg for a in node.args.posonlyargs + node.args.args]:
                    positional.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name}")
    assert positional == []


def test_public_api_is_lazy_and_complete():
    code = ("import sys, phr_sim; heavy = [m for m in ('casadi', 'mujoco', 'scipy', 'matplotlib') if m in sys.modules];"
            "print(heavy); print(sorted(phr_sim.__all__))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.splitlines()
    assert out[0] == "[]"
    for name in ("Params", "optimise_gait", "walk", "Twin", "replay_stage", "run", "PhrError", "optimise"):
        assert name in out[1]
    assert phr_sim.PhrError is __import__("phr_sim.errors").errors.PhrError
    with pytest.raises(AttributeError):
        phr_sim.no_such_name  # noqa: B018


def test_fast_start_imports_no_heavy_library():
    """``phr --help`` and a bad-input exit import neither CasADi, MuJoCo, SciPy nor matplotlib."""
    code = ("import sys; from phr_sim.cli import main; codes = [main(['--help']), main(['walk', '--steps', '0'])];"
            "print(codes, [m for m in ('casadi', 'mujoco', 'scipy', 'matplotlib') if m in sys.modules])")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert proc.stdout.strip().splitlines()[-1] == "[0, 2] []"


def test_readme_example_runs():
    """The README's "From Python" block, run as written (two steps of the closed-gait design)."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = text.split("## From Python", 1)[1].split("```python", 1)[1].split("```", 1)[0]
    proc = subprocess.run([sys.executable, "-c", block], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    distance = float(proc.stdout.split(" m,")[0])
    assert 0.2 < distance < 0.6  # two steps of about 0.2 m each (docs/closed-gait.md)


def test_designs_load_by_name_and_by_path():
    by_name = params.Params.load("closed_gait")
    by_path = params.load(params.DESIGNS_DIR / "closed_gait.toml")
    assert by_name == by_path and by_name != params.Params()
    assert "closed_gait" in params.designs()
    with pytest.raises(ParameterError, match="closed_gait"):
        params.load("no_such_design")


def test_package_data_ships_the_designs_and_py_typed():
    text = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    assert '"designs/*.toml"' in text and '"py.typed"' in text
    assert (PKG / "py.typed").is_file() and list((PKG / "designs").glob("*.toml"))
    assert (ROOT / "LICENSE").read_text(encoding="utf-8").startswith("MIT License") and 'license = "MIT"' in text
