"""The chamber bank between the valve and MuJoCo: one chamber model per actuator, stepped with the
twin, whose pressures MuJoCo's cylinder actuators apply.
"""

from __future__ import annotations

import numpy as np

from phr_sim.errors import ParameterError
from phr_sim.pneumatics import chamber as pneumatics_chamber
from phr_sim.pneumatics.chamber import CHAMBER_MODELS
from phr_sim.pneumatics.program import Program
from phr_sim.twin.twin import Twin


class Pneumatics:
    """One :class:`chamber.ChamberSim` per actuator, stepped with the twin; it sets MuJoCo's ``ctrl``.

    The twin must be built with ``lag=False``: its actuators then apply the chamber pressure this
    class computes. The cap chamber's piston travel is the cylinder's extension, the rod chamber's
    the stroke minus it.
    """

    def __init__(self, twin: Twin, model: str = "iso6358"):
        if model not in CHAMBER_MODELS:
            raise ParameterError("unknown chamber model", value=model, allowed=", ".join(CHAMBER_MODELS))
        if twin.lag:
            raise ParameterError("the chamber model needs a twin built with lag=False", value="lag=True")
        self.twin, self.model = twin, model
        p = twin.params
        self.p_atm = p.supply.atmosphere_Pa
        self.stroke = p.cylinder.stroke_m
        self.names = twin.actuators
        self.p_max = p.valve.p_max_Pa
        cylinders = [name.rsplit("_", 1)[0] for name in self.names]
        cap = np.array([name.endswith("_cap") for name in self.names])
        # piston travel of each chamber from the cylinder's extension e: e (cap), stroke - e (rod)
        self._sign = np.where(cap, 1.0, -1.0)
        self._offset = np.where(cap, 0.0, self.stroke)
        index = [twin.joints.index(c) for c in cylinders]
        self.stroke_qpos, self.stroke_qvel = twin.stroke_qpos[index], twin.stroke_qvel[index]
        travel = self._offset + self._sign * twin.data.qpos[self.stroke_qpos]
        ctrl = twin.data.ctrl
        self.sims = [
            pneumatics_chamber.ChamberSim("cap" if c else "rod", float(x), params=p, model=model, p_abs_Pa=float(ctrl[i]) + self.p_atm)
            for i, (c, x) in enumerate(zip(cap, travel))
        ]
        self.commands = np.zeros(len(self.names))

    def step(self, program: Program, t: float, dt: float) -> None:
        """Advance every chamber over ``dt`` under the program's command at ``t``; set ``ctrl``."""
        d = self.twin.data
        x = (self._offset + self._sign * d.qpos[self.stroke_qpos]).tolist()
        xdot = (self._sign * d.qvel[self.stroke_qvel]).tolist()
        levels = [program.level(name, t) for name in self.names]
        p = [sim.step(xi, vi, lv, lv > 0.0, dt) for sim, xi, vi, lv in zip(self.sims, x, xdot, levels)]
        self.commands[:] = levels
        d.ctrl[:] = np.minimum(np.maximum(np.array(p) - self.p_atm, 0.0), self.p_max)

    def gauge(self) -> np.ndarray:
        return np.array([s.p - self.p_atm for s in self.sims])

    def drawn_kg(self) -> np.ndarray:
        """Gas each chamber has drawn from the supply so far (kg)."""
        return np.array([s.m_drawn for s in self.sims])
