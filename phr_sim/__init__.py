"""phr-sim: a digital twin of a pneumatic hexapod robot (analytic model, optimiser, MuJoCo twin).

The public API, imported on first use (``import phr_sim`` itself loads nothing heavy)::

    import phr_sim as phr

    p = phr.Params.load("robot.toml")            # or Params() for the paper's robot, or "closed_gait"
    st = phr.optimise_gait(p)                     # the four gait stages, optimised (Sec. 7)
    w = phr.walk(st, steps=10, params=p)          # the tripod gait in MuJoCo, one bottle debited
    print(w.distance_m, w.range_m)

``phr.optimise`` (one stage), ``phr.replay_stage`` (a stage on its MuJoCo rig), ``phr.Twin`` (the
MuJoCo model), ``phr.run`` (the main job, ``phr run``) and ``phr.PhrError`` (the base of every
error the package raises) complete it.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

#: Public name -> (module, attribute).
_API = {
    "Params": ("phr_sim.params", "Params"),
    "PhrError": ("phr_sim.errors", "PhrError"),
    "optimise": ("phr_sim.optimal.stages", "optimise"),
    "optimise_gait": ("phr_sim.optimal.stages", "optimise_gait"),
    "Twin": ("phr_sim.twin.twin", "Twin"),
    "replay_stage": ("phr_sim.twin.stage", "stage_replay"),
    "walk": ("phr_sim.analysis.cruise", "walk"),
    "run": ("phr_sim.pipeline", "run"),
}
__all__ = [*_API, "__version__"]


def __getattr__(name: str) -> Any:
    try:
        module, attr = _API[name]
    except KeyError:
        raise AttributeError(f"module 'phr_sim' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
