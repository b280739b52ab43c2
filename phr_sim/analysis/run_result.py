"""What ``phr run`` found: the stage results, their replays, the gait and the files, with verdicts."""

from __future__ import annotations

from dataclasses import dataclass, field

from phr_sim.analysis import acceptance
from phr_sim.twin.walk import GaitReplay


@dataclass
class RunResult:
    """What ``phr run`` found; :meth:`as_dict` is its ``--json``."""

    stages: list = field(default_factory=list)
    replays: dict = field(default_factory=dict)
    gait: GaitReplay | None = None
    files: dict = field(default_factory=dict)
    levels_Pa: tuple = ()
    interrupted: bool = False
    formulation: str = "paper"
    #: the valve-true gait's search (``formulation == "valve"``): settings, holds, candidates
    valve_gait: object = None
    #: and its program, one step as the walk runs it (:func:`phr_sim.gait.layout.step_program`)
    program: dict | None = None

    def as_dict(self) -> dict:
        stages = []
        for r in self.stages:
            d = r.as_dict()
            rep = self.replays.get(r.stage.number)
            d["replay"] = acceptance.stage_metrics(rep) if rep is not None else None
            stages.append(d)
        g = self.gait.metrics() if self.gait is not None else None
        out = {"formulation": self.formulation, "stages": stages, "levels_MPa": [lv / 1e6 for lv in self.levels_Pa],
               "gait": g, "files": self.files, "interrupted": self.interrupted}
        if self.valve_gait is not None:
            v = self.valve_gait.as_dict()
            out["program"] = {**(self.program or {}),
                              **{k: v[k] for k in ("regulators_MPa", "stage_regulator", "holds_MPa", "gas_per_step_g",
                                                   "candidates", "solve_time_s", "feasible", "reason")}}
        return out


    def stage_passes(self, number: int) -> bool:
        """Did stage ``number``'s replay pass (:func:`phr_sim.analysis.acceptance.replay_passes`)?"""
        rep = self.replays.get(number)
        return rep is not None and acceptance.replay_passes(rep)

    def gait_passes(self) -> bool:
        """Did the gait pass (:func:`phr_sim.analysis.acceptance.gait_passes`)?"""
        return acceptance.gait_passes(self.gait)
