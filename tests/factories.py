"""Factories for the robots, stage results, replays and valve programs the tests need.

Plain functions with keyword arguments (rockit-style): each builds one thing from its defaults
plus what the caller names, e.g. ``robot(design="closed_gait", bottle_volume_m3=0.5e-3)``. The
expensive ones (the designs' optimised stages and replays) are cached per process, so a test
session (each pytest-xdist worker) computes them once; ``tests/conftest.py`` hands them out as
session fixtures. Results are frozen dataclasses: tests read them and must not change them.
"""

from __future__ import annotations

import dataclasses
from functools import cache
from pathlib import Path

from phr_sim import params as params_mod
from phr_sim.params import Params

ROOT = Path(__file__).resolve().parents[1]
#: The designs a test may ask for by name: the paper's robot and the design files that come with the package.
#: ``trunk_30kg`` is the paper's robot read with the 30 kg as the trunk alone (the default before issue 20).
DESIGNS = {"paper": None, "closed_gait": params_mod.design_path("closed_gait"),
           "trunk_30kg": params_mod.design_path("trunk_30kg")}


@cache
def _design(design: str) -> Params:
    if design not in DESIGNS:
        raise KeyError(f"unknown design {design!r}; known: {', '.join(DESIGNS)}")
    path = DESIGNS[design]
    return Params() if path is None else params_mod.load(path)


def robot(*, design: str = "paper", **changes) -> Params:
    """The ``design``'s parameters with ``changes`` applied, each a field of one section named by
    its own (unique) name, e.g. ``robot(bottle_volume_m3=0.5e-3)`` or ``robot(mass_kg=40.0)``
    (the trunk's), or a whole section: ``robot(supply=Supply(...))``."""
    p = _design(design)
    sections = {f.name: getattr(p, f.name) for f in dataclasses.fields(p)}
    by_section: dict[str, dict] = {}
    top: dict = {}
    for key, value in changes.items():
        if key in sections:
            top[key] = value
            continue
        owners = [name for name, sec in sections.items() if dataclasses.is_dataclass(sec)
                  and key in {f.name for f in dataclasses.fields(sec)}]
        if len(owners) != 1:
            raise KeyError(f"{key!r} names a field of {owners or 'no section'}; pass the section instead")
        by_section.setdefault(owners[0], {})[key] = value
    for name, fields in by_section.items():
        top[name] = dataclasses.replace(top.get(name, sections[name]), **fields)
    return dataclasses.replace(p, **top) if top else p


@cache
def optimised(*, design: str = "paper", formulation: str = "paper", actuation: str = "single", nodes: int = 20) -> dict:
    """The four stages of ``design``, each ``stages.optimise(n, formulation, actuation, params=...)``
    (stages 1-4 by number); cached per process."""
    from phr_sim.optimal import stages

    p = robot(design=design)
    return {n: stages.optimise(n, formulation, actuation, nodes=nodes, params=p) for n in (1, 2, 3, 4)}


@cache
def replayed(number: int, *, design: str = "paper", chamber: str = "iso6358") -> object:
    """Stage ``number`` of ``optimised(design=design)`` replayed open loop in MuJoCo
    (``twin.stage.stage_replay``) through the ``chamber`` model; cached per process."""
    from phr_sim.twin import stage as twin_stage

    return twin_stage.stage_replay(optimised(design=design)[number], params=robot(design=design), chamber=chamber)


def layout(*, design: str = "paper", results: dict | None = None):
    """The step's layout (``gait.layout.gait_layout``) of ``results`` (default: the design's optimised stages)."""
    from phr_sim.gait import layout as gait_layout

    return gait_layout.gait_layout(optimised(design=design) if results is None else results, params=robot(design=design))


def gait_program(*, steps: int = 1, design: str = "paper", results: dict | None = None):
    """``(layout, program)``: the valve program of ``steps`` tripod steps of the design's gait."""
    from phr_sim.gait import layout as gait_layout

    lay = layout(design=design, results=results)
    return lay, gait_layout.gait_program(lay, steps, params=robot(design=design))


def program(*, holds=(), csv: str | None = None):
    """A valve program: ``csv`` text (``Program.from_csv``) or ``holds``, each ``(actuator, t_s, pressure_Pa)``."""
    from phr_sim.pneumatics.program import Program

    prog = Program.from_csv(csv) if csv is not None else Program()
    for actuator, t_s, p_Pa in holds:
        prog.hold(actuator, t_s, p_Pa)
    return prog
