"""A valve program: piecewise-constant gauge-pressure commands per actuator, built in time order
or read from a valve controller's CSV log.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

from phr_sim.errors import ParameterError
from phr_sim.params import DEFAULT, Params
from phr_sim.pneumatics import valve as pneumatics_valve


@dataclass
class Program:
    """Piecewise-constant gauge-pressure commands per actuator (0 = exhaust), from ``t = 0``."""

    times: dict[str, list[float]] = field(default_factory=dict)
    levels: dict[str, list[float]] = field(default_factory=dict)

    def hold(self, actuator: str, t: float, level: float) -> None:
        """From ``t`` on, command ``level`` on ``actuator`` (times must be added in order)."""
        times = self.times.setdefault(actuator, [])
        levels = self.levels.setdefault(actuator, [])
        # instants closer than a nanosecond are one instant (sums of slot times round differently)
        if times and t < times[-1] - 1e-9:
            raise ParameterError("program segments must be added in time order", value=(actuator, t))
        if times and t <= times[-1] + 1e-9:
            levels[-1] = level
        else:
            times.append(t)
            levels.append(level)

    def schedule(self, actuator: str, t0: float, sched: pneumatics_valve.Schedule, then: float | None = None) -> None:
        """Append a shaped valve schedule (its own time axis from 0) at ``t0``. Its last level
        stays on (the valve holds the piston on its stop) unless ``then`` gives the level after it."""
        for start, level in zip(sched.switch_times[:-1], sched.levels):
            self.hold(actuator, t0 + float(start), float(level))
        if then is not None:
            self.hold(actuator, t0 + float(sched.switch_times[-1]), then)

    @staticmethod
    def of_valve_program(program, cylinders: tuple[str, ...]) -> "Program":
        """The valve-true optimiser's program (:class:`phr_sim.optimal.valve_stage.ValveProgram`)
        on ``cylinders`` (e.g. ``("lf_shank",)``): each action ``(start, end, port, level)`` becomes
        the command ``level`` on ``<cylinder>_<port>`` from ``start``, exactly (no shaping, no
        rounding); each port's last action stays on. Refused (:class:`ParameterError`) when an
        action is shorter than the program's minimum action time."""
        short = [a for a in program.actions if a.end_s - a.start_s < program.min_dwell_s - 1e-9]
        if short:
            raise ParameterError("a valve action is shorter than the minimum action time",
                                 value=[(a.port, a.start_s, a.end_s) for a in short], allowed=f">= {program.min_dwell_s:g} s")
        out = Program()
        for cyl in cylinders:
            for a in sorted(program.actions, key=lambda a: a.start_s):
                out.hold(f"{cyl}_{a.port}", a.start_s, a.level_Pa)
        return out

    def level(self, actuator: str, t: float) -> float:
        times = self.times.get(actuator)
        if not times:
            return 0.0
        k = bisect.bisect_right(times, t) - 1
        return self.levels[actuator][k] if k >= 0 else 0.0

    def end(self) -> float:
        return max((times[-1] for times in self.times.values() if times), default=0.0)

    @staticmethod
    def from_csv(text: str, *, params: Params = DEFAULT) -> "Program":
        """A program from a CSV table (a valve controller's log): a header ``time_s,<actuator>_MPa,...``,
        then one row per switching instant, times increasing, gauge pressures in MPa, 0 = exhaust.

        Each row's pressures hold until the next row. Pressures above the valve's rating, negative
        or non-finite values, columns without the _MPa suffix and non-increasing times are refused (actuators
        the rig does not have, when the program is replayed).
        """
        rows = [line.split(",") for line in text.strip().splitlines() if line.strip() and not line.startswith("#")]
        if len(rows) < 2 or rows[0][0].strip() != "time_s":
            raise ParameterError("a schedule needs a header 'time_s,<actuator>_MPa,...' and at least one row")
        names = [h.strip() for h in rows[0][1:]]
        for name in names:
            if not name.endswith("_MPa"):
                raise ParameterError("unknown schedule column", value=name, allowed="<actuator>_MPa, e.g. lf_thigh_cap_MPa")
        program, last = Program(), -math.inf
        p_max = params.valve.p_max_Pa
        for number, row in enumerate(rows[1:], start=2):
            if len(row) != len(names) + 1:
                raise ParameterError(f"schedule line {number} has {len(row)} fields", allowed=f"{len(names) + 1}")
            try:
                values = [float(x) for x in row]
            except ValueError:
                raise ParameterError(f"schedule line {number} holds a value that is not a number", value=",".join(row)) from None
            t, pressures = values[0], values[1:]
            if not math.isfinite(t) or t <= last or t < 0.0:
                raise ParameterError(f"schedule line {number}: times must start at >= 0 and increase", value=t)
            last = t
            for name, p in zip(names, pressures):
                if not (math.isfinite(p) and 0.0 <= p * 1e6 <= p_max * (1 + 1e-12)):
                    raise ParameterError(f"schedule line {number}: {name} out of range", value=p,
                                         allowed=f"[0, {p_max / 1e6:g}] MPa",
                                         hint="use a valve with a higher rating: set [valve] p_max_MPa in a parameter file")
                program.hold(name[:-4], t, p * 1e6)
        return program
