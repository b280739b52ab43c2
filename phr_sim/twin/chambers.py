"""The chamber bank between the valve and MuJoCo: one chamber model per actuator, stepped with the
twin, whose pressures MuJoCo's cylinder actuators apply.
"""

from __future__ import annotations

import bisect

import numpy as np

from phr_sim.errors import ParameterError
from phr_sim.pneumatics.chamber import CHAMBER_MODELS
from phr_sim.pneumatics.chamber_kernel import chamber_bank
from phr_sim.pneumatics.program import Program
from phr_sim.twin.twin import Twin


class Pneumatics:
    """One chamber per actuator in a bank (:func:`chamber_kernel.chamber_bank`), stepped with the
    twin; it sets MuJoCo's ``ctrl``.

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
        self.bank = chamber_bank(["cap" if c else "rod" for c in cap], travel, params=p, model=model,
                                 p_abs_Pa=np.asarray(twin.data.ctrl, dtype=float) + self.p_atm)
        self.commands = np.zeros(len(self.names))
        self._program, self._revision, self._table = None, -1, None

    def step(self, program: Program, t: float, dt: float) -> None:
        """Advance every chamber over ``dt`` under the program's command at ``t``; set ``ctrl``."""
        d = self.twin.data
        x = self._offset + self._sign * d.qpos[self.stroke_qpos]
        xdot = self._sign * d.qvel[self.stroke_qvel]
        levels = self._levels(program, t)
        p = self.bank.step(x, xdot, levels, levels > 0.0, dt)
        self.commands[:] = levels
        d.ctrl[:] = np.minimum(np.maximum(p - self.p_atm, 0.0), self.p_max)

    def _levels(self, program: Program, t: float) -> np.ndarray:
        """Every actuator's level at ``t``: ``program.level`` for each, from a table of the
        program's switch instants, built again whenever the program has changed."""
        if program is not self._program or program.revision != self._revision:
            times = sorted({s for name in self.names for s in program.times.get(name, ())})
            rows = [[program.level(name, s) for name in self.names] for s in times]
            self._program, self._revision = program, program.revision
            self._table = times, np.array([[0.0] * len(self.names)] + rows)
        times, rows = self._table
        return rows[bisect.bisect_right(times, t)]

    def gauge(self) -> np.ndarray:
        return self.bank.p - self.p_atm

    def drawn_kg(self) -> np.ndarray:
        """Gas each chamber has drawn from the supply so far (kg)."""
        return np.array(self.bank.m_drawn)
