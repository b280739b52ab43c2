"""What ``phr run`` found: the stage results, their replays, the gait and the files, with verdicts."""

from __future__ import annotations

import math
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
    #: the gas the optimiser's model predicts for the gait's replay: the same program and steps,
    #: from the home keyframe's chamber pressures (:func:`phr_sim.gait.gas.predicted_gas_kg`)
    gas_predicted_kg: float = math.nan

    @property
    def gas_predicted_rel_error(self) -> float:
        """The prediction against the gas the twin's gait drew, relative (NaN before the gait)."""
        return self.gas_predicted_kg / self.gait.gas_kg - 1.0 if self.gait is not None else math.nan

    def as_dict(self) -> dict:
        stages = []
        for r in self.stages:
            d = r.as_dict()
            rep = self.replays.get(r.stage.number)
            d["replay"] = acceptance.stage_metrics(rep) if rep is not None else None
            stages.append(d)
        g = self.gait.metrics() if self.gait is not None else None
        if g is not None:
            g.update(gas_predicted_kg=self.gas_predicted_kg, gas_predicted_rel_error=self.gas_predicted_rel_error,
                     gas_predicted_within_tolerance=acceptance.gas_predicted_agrees(self.gas_predicted_rel_error))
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
