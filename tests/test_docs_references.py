"""Every ``module.name`` the README and docs quote in backticks names something that exists.

A quoted ``supply.corrected_range`` must be an attribute of a module of that name in the package
(``phr_sim/pneumatics/supply.py``), a quoted ``valve.p_max_Pa`` a field of that parameter section
(``[valve] p_max_Pa``), a quoted ``params.chamber`` a section; the names of modules the package no longer has fail. Names outside the
package (numpy, foxglove, file names, and an installed package whose name one of ours shares:
``rerun.chunk`` is rerun-sdk's) are left alone.
"""

from __future__ import annotations

import dataclasses
import importlib
import pkgutil
import re
from pathlib import Path

import phr_sim
from phr_sim.params import Params

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
#: Modules the package had and no longer has (where their concepts live now: docs/design notes in git).
RETIRED = {"gas", "replay", "mjcf", "reproduction", "gpm_stages"}
FILE_SUFFIXES = {"py", "md", "xml", "toml", "json", "png", "mp4", "mcap", "rrd", "parquet", "csv", "txt"}
REF = re.compile(r"`([a-z_][a-z0-9_]*)\.([A-Za-z_][A-Za-z0-9_]*)")


def _modules() -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for m in pkgutil.walk_packages(phr_sim.__path__, "phr_sim."):
        out.setdefault(m.name.rsplit(".", 1)[1], []).append(m.name)
    return out


def _sections() -> dict[str, set[str]]:
    """Each parameter section's fields, and ``params``'s sections (``params.chamber``)."""
    p = Params()
    out = {f.name: {g.name for g in dataclasses.fields(getattr(p, f.name))}
           for f in dataclasses.fields(p) if dataclasses.is_dataclass(getattr(p, f.name))}
    out["params"] = set(out)
    return out


#: The unit suffixes a parameter file's key may carry at the edge, and the SI field each stands for.
EDGE_UNITS = {"_MPa": "_Pa", "_kPa": "_Pa", "_mm": "_m", "_ms": "_s"}


def _si(key: str) -> str:
    """A parameter key with its edge unit (``level_error_std_MPa``) as the SI field (``level_error_std_Pa``)."""
    for edge, si in EDGE_UNITS.items():
        if key.endswith(edge):
            return key[: -len(edge)] + si
    return key


def _exists(names: list[str], attr: str) -> bool:
    for name in names:
        mod = importlib.import_module(name)
        if hasattr(mod, attr) or (hasattr(mod, "__path__") and importlib.util.find_spec(f"{name}.{attr}") is not None):
            return True
    return False


def unknown_references(text: str) -> list[str]:
    """The backticked ``module.name`` references of ``text`` that name nothing in the package."""
    modules, sections = _modules(), _sections()
    bad = []
    for mod, attr in REF.findall(text):
        if attr in FILE_SUFFIXES:
            continue
        if mod in RETIRED:
            bad.append(f"{mod}.{attr} (module {mod} no longer exists)")
        elif _si(attr) in sections.get(mod, ()):
            continue
        elif mod in modules and importlib.util.find_spec(mod) is None and not _exists(modules[mod], attr):
            bad.append(f"{mod}.{attr}")
    return bad


def test_docs_name_what_exists():
    bad = {p.relative_to(ROOT).as_posix(): sorted(set(unknown_references(p.read_text(encoding="utf-8")))) for p in PAGES}
    assert not {k: v for k, v in bad.items() if v}


def test_a_stale_name_is_noticed():
    assert unknown_references("`supply.corrected_range` and `valve.p_max_Pa` and `valve.p_max_MPa`") == []
    assert unknown_references("`gas.corrected_range`") == ["gas.corrected_range (module gas no longer exists)"]
    assert unknown_references("`supply.no_such_function`") == ["supply.no_such_function"]


#: A path of the repository quoted in backticks: a test, the package, a script, a page or a model.
PATH = re.compile(r"`((?:tests|phr_sim|scripts|docs|models|examples)/[A-Za-z0-9_./-]+)`")


def missing_paths(text: str) -> list[str]:
    """The repository paths ``text`` quotes that do not exist."""
    return sorted({m.group(1) for m in PATH.finditer(text) if not (ROOT / m.group(1)).exists()})


def test_docs_quote_paths_that_exist():
    bad = {p.relative_to(ROOT).as_posix(): missing_paths(p.read_text(encoding="utf-8")) for p in PAGES}
    assert not {k: v for k, v in bad.items() if v}


def test_a_moved_path_is_noticed():
    assert missing_paths("`tests/robot/test_chamber_law.py` and `docs/gpm.md`") == []
    assert missing_paths("`tests/test_chamber_law.py`") == ["tests/test_chamber_law.py"]

