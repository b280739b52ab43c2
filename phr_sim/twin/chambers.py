"""The chamber bank between the valve and MuJoCo: one chamber model per actuator, stepped with the
twin, whose pressures MuJoCo's cylinder actuators apply as they are (gauge pressure times piston
area: below atmosphere a chamber pulls, above the valve's rating it still pushes). A chamber above
the valve's rating or above the regulator level it is connected to is recorded as an
:class:`Excursion`, not clipped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from phr_sim.errors import ParameterError
from phr_sim.pneumatics.chamber import CHAMBER_MODELS
from phr_sim.pneumatics.chamber_kernel import CompiledBank, chamber_bank
from phr_sim.pneumatics.program import Program
from phr_sim.twin import native
from phr_sim.twin.twin import Twin

#: What :class:`Pneumatics` records as an excursion: which limit a chamber went above.
LIMITS = ("valve_rating", "regulator")


#: A chamber counts as above a limit when it exceeds it by more than this (Pa): the chamber model
#: agrees with an adaptive reference to 62 Pa, so less than this is not a finding.
EXCURSION_MARGIN_PA = 1e3


@dataclass(frozen=True)
class Excursion:
    """A chamber above a limit over a run: ``limit`` is ``"valve_rating"`` (``valve.p_max_Pa``, the
    valve can be damaged) or ``"regulator"`` (the supply level its valve connects it to, which a
    relieving regulator takes back); pressures gauge, Pa; times of the run, s."""

    chamber: str
    limit: str
    limit_Pa: float  # at the peak
    peak_Pa: float
    t_peak_s: float
    t_first_s: float
    time_above_s: float

    def as_dict(self) -> dict:
        return {"chamber": self.chamber, "limit": self.limit, "limit_MPa": self.limit_Pa / 1e6, "peak_MPa": self.peak_Pa / 1e6,
                "t_peak_s": self.t_peak_s, "t_first_s": self.t_first_s, "time_above_s": self.time_above_s}


class Pneumatics:
    """One chamber per actuator in a bank (:func:`chamber_kernel.chamber_bank`), stepped with the
    twin; it sets MuJoCo's ``ctrl``.

    The twin must be built with ``lag=False``: its actuators then apply the chamber pressure this
    class computes. The cap chamber's piston travel is the cylinder's extension, the rod chamber's
    the stroke minus it. :meth:`step` advances the chambers over one physics step (the caller steps
    MuJoCo); :meth:`advance` advances chambers and MuJoCo together over many, in compiled code
    (:mod:`phr_sim.twin.native`), where :attr:`native` says it can.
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
        self._m0 = np.array(self.bank.m, dtype=float)
        self.commands = np.zeros(len(self.names))
        self._program, self._revision, self._table = None, -1, None
        self._args = None  # (the program's table, native._steps's arguments for it)
        self._can_skip = native.AVAILABLE and native.can_skip(twin.model)
        n = len(self.names)
        # per limit (rows: LIMITS) and chamber: the largest excess, its pressure, limit and time,
        # the first time above, the time spent above
        self._excess = np.full((2, n), -np.inf)
        self._peak = np.zeros((2, n))
        self._limit = np.zeros((2, n))
        self._t_peak = np.zeros((2, n))
        self._t_first = np.full((2, n), np.nan)
        self._above_s = np.zeros((2, n))
        self._reached = np.zeros(n, dtype=bool)
        self._last_levels = np.zeros(n)

    @property
    def native(self) -> bool:
        """Can :meth:`advance` step this bank natively (the compiled bank, and :data:`native.AVAILABLE`)?"""
        return native.AVAILABLE and isinstance(self.bank, CompiledBank)

    def step(self, program: Program, t: float, dt: float) -> None:
        """Advance every chamber over ``dt`` under the program's command at ``t``; set ``ctrl``."""
        d = self.twin.data
        x = self._offset + self._sign * d.qpos[self.stroke_qpos]
        xdot = self._sign * d.qvel[self.stroke_qvel]
        levels = self._levels(program, t)
        p = self.bank.step(x, xdot, levels, levels > 0.0, dt)
        self.commands[:] = levels
        gauge = p - self.p_atm
        d.ctrl[:] = gauge
        self._watch(gauge, t + dt, dt, levels)

    def advance(self, program: Program, k0: int, count: int, dt: float) -> None:
        """Physics steps ``k0 .. k0 + count - 1`` of a run (step ``k`` at ``t = k dt``): per step
        what :meth:`step` does, then ``mj_step``, all in one compiled call (:func:`native._steps`);
        the twin is then checked as :meth:`Twin.step` checks it. Needs :attr:`native`. A first step
        from a state ``mj_forward`` has seen (:attr:`Twin.forwarded`, e.g. a recorder's frame) keeps
        that forward's positions and velocities (:func:`native.can_skip`)."""
        twin = self.twin
        t0 = twin.data.time
        before, after = self._native_args(program)
        bad = native._steps(*before, k0, count, dt, self._can_skip and twin.forwarded, *after)
        if bad >= 0:
            self.bank.refuse(float(self._levels(program, twin.data.time)[bad]))
        twin.stepped(t0, count)

    def _native_args(self, program: Program) -> tuple[tuple, tuple]:
        """:func:`native._steps`'s arguments before ``k0, count, dt`` and after them, made again
        when the program's table is (they name arrays that are then updated in place)."""
        table = self._table_of(program)
        if self._args is None or self._args[0] is not table:
            twin, d = self.twin, self.twin.data
            before = (twin.model._address, d._address, d.qpos, d.qvel, d.ctrl, self.stroke_qpos, self.stroke_qvel,
                      self._sign, self._offset, self.p_atm, *table)
            self._args = table, (before, (self.commands, *self.bank.arrays(), *self._watched()))
        return self._args[1]

    def _table_of(self, program: Program) -> tuple[np.ndarray, np.ndarray]:
        """The program's switch instants and, per interval, every actuator's level (``program.level``;
        the first row before the first instant), built again whenever the program has changed."""
        if program is not self._program or program.revision != self._revision:
            times = sorted({s for name in self.names for s in program.times.get(name, ())})
            rows = [[program.level(name, s) for name in self.names] for s in times]
            self._program, self._revision = program, program.revision
            self._table = np.array(times, dtype=float), np.array([[0.0] * len(self.names)] + rows)
        return self._table

    def _levels(self, program: Program, t: float) -> np.ndarray:
        """Every actuator's level at ``t``."""
        times, rows = self._table_of(program)
        return rows[np.searchsorted(times, t, side="right")]

    def _watched(self) -> tuple:
        """The excursion watch's limits and state, in :func:`native.watch`'s order."""
        return (self.p_max, EXCURSION_MARGIN_PA, self._reached, self._last_levels, self._excess, self._peak, self._limit,
                self._t_peak, self._t_first, self._above_s)

    def _watch(self, gauge: np.ndarray, t: float, dt: float, levels: np.ndarray) -> None:
        native.watch(gauge, t, dt, levels, *self._watched())

    def excursions(self) -> tuple[Excursion, ...]:
        """Every chamber that went above the valve's rating or its regulator's level so far, by
        limit, then by chamber."""
        return tuple(
            Excursion(name, kind, float(self._limit[k, i]), float(self._peak[k, i]), float(self._t_peak[k, i]),
                      float(self._t_first[k, i]), float(self._above_s[k, i]))
            for k, kind in enumerate(LIMITS) for i, name in enumerate(self.names) if np.isfinite(self._excess[k, i])
        )

    def gauge(self) -> np.ndarray:
        return self.bank.p - self.p_atm

    def drawn_kg(self) -> np.ndarray:
        """Gas each chamber has drawn from the supply so far (kg)."""
        return np.array(self.bank.m_drawn)

    def accounts(self) -> dict[str, np.ndarray]:
        """Each chamber's gas accounts so far (kg), each from its own accumulator of the chamber
        model (:class:`~phr_sim.pneumatics.chamber.ChamberState`): ``drawn`` from the supply,
        ``air`` drawn in from atmosphere, ``vented`` to atmosphere, ``pushed`` back to the
        relieving regulator, and ``stored``, the stored mass less its start."""
        b = self.bank
        return {"drawn": np.array(b.m_drawn), "air": np.array(b.m_air), "vented": np.array(b.m_vented),
                "pushed": np.array(b.m_pushed), "stored": np.array(b.m) - self._m0}
