"""A valve program: piecewise-constant gauge-pressure commands per actuator, built in time order
or read from a valve controller's CSV log.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

from phr_sim.errors import ParameterError
from phr_sim.params import DEFAULT, LEVEL_TOL_PA, Params
from phr_sim.pneumatics import supply as pneumatics_supply
from phr_sim.pneumatics import valve as pneumatics_valve

#: Instants closer than this are one instant, and a dwell this much short of the minimum action time
#: is the minimum (s): sums of slot times round differently.
TIME_TOL_S = 1e-9


@dataclass
class Program:
    """Piecewise-constant gauge-pressure commands per actuator (0 = exhaust), from ``t = 0``."""

    times: dict[str, list[float]] = field(default_factory=dict)
    levels: dict[str, list[float]] = field(default_factory=dict)
    #: Counts the changes, so a reader that tabulates the program (the twin's chamber bank) knows
    #: when its table is stale: a program may grow while it runs (a controller, the Gymnasium env).
    revision: int = field(default=0, compare=False)

    def hold(self, actuator: str, t: float, level: float) -> None:
        """From ``t`` on, command ``level`` on ``actuator`` (times must be added in order)."""
        self.revision += 1
        times = self.times.setdefault(actuator, [])
        levels = self.levels.setdefault(actuator, [])
        if times and t < times[-1] - TIME_TOL_S:
            raise ParameterError("program segments must be added in time order", value=(actuator, t))
        if times and t <= times[-1] + TIME_TOL_S:
            levels[-1] = level
        else:
            times.append(t)
            levels.append(level)

    def schedule(self, actuator: str, t0: float, sched: pneumatics_valve.Schedule, then: float | None = None) -> None:
        """Append a shaped valve schedule (its own time axis from 0) at ``t0``. Its last level
        stays on (the valve holds the piston on its stop) unless ``then`` gives the level after it.

        A schedule's last segment may be shorter than the minimum action time (cut by the end of
        its trace, :func:`valve.shape`); followed by ``then`` it would be a dwell the valve cannot
        make, so it takes its predecessor's level (the valve does not switch for it)."""
        starts, levels = [float(x) for x in sched.switch_times[:-1]], [float(x) for x in sched.levels]
        end = float(sched.switch_times[-1])
        if then is not None and len(levels) > 1 and end - starts[-1] < sched.min_action_time_s - TIME_TOL_S:
            starts, levels = starts[:-1], levels[:-1]
        for start, level in zip(starts, levels):
            self.hold(actuator, t0 + start, level)
        if then is not None:
            self.hold(actuator, t0 + end, then)

    @staticmethod
    def of_valve_program(program, cylinders: tuple[str, ...]) -> "Program":
        """The valve-true optimiser's program (:class:`phr_sim.optimal.valve_stage.ValveProgram`)
        on ``cylinders`` (e.g. ``("lf_shank",)``): each action ``(start, end, port, level)`` becomes
        the command ``level`` on ``<cylinder>_<port>`` from ``start``, exactly (no shaping, no
        rounding), on the cylinders of the legs it applies to (its ``roles``); each port's last
        action stays on. Refused (:class:`ParameterError`) when an action is shorter than the
        program's minimum action time."""
        short = [a for a in program.actions if a.end_s - a.start_s < program.min_dwell_s - 1e-9]
        if short:
            raise ParameterError("a valve action is shorter than the minimum action time",
                                 value=[(a.port, a.start_s, a.end_s) for a in short], allowed=f">= {program.min_dwell_s:g} s")
        out = Program()
        for cyl in cylinders:
            for a in sorted(program.actions, key=lambda a: a.start_s):
                if a.applies_to(cyl.split("_")[0]):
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
        if not names:
            raise ParameterError("a schedule names no actuator", value=rows[0][0].strip(), allowed="time_s,<actuator>_MPa,...")
        for name in names:
            if not name.endswith("_MPa"):
                raise ParameterError("unknown schedule column", value=name, allowed="<actuator>_MPa, e.g. lf_thigh_cap_MPa")
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ParameterError("a schedule names an actuator in more than one column", value=", ".join(twice))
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
                    above = math.isfinite(p) and p > 0.0
                    raise ParameterError(f"schedule line {number}: {name} out of range", value=p,
                                         allowed=f"[0, {p_max / 1e6:g}] MPa",
                                         hint="use a valve with a higher rating: set [valve] p_max_MPa in a parameter file"
                                         if above else "a gauge pressure in MPa, 0 for exhaust")
                program.hold(name[:-4], t, p * 1e6)
        return program


def regulator_settings(program: Program) -> tuple[float, ...]:
    """The supply levels ``program`` commands (gauge Pa, sorted): a regulator each."""
    return tuple(sorted({lv for levels in program.levels.values() for lv in levels if lv != 0.0}))


def valves_needed(program: Program) -> tuple[str, ...]:
    """The valves a program needs, by chamber kind (``thigh_cap``, ...; the actuator names end in
    it): each chamber a 3/2 valve (to its supply line or to exhaust), and where it uses more than
    one supply level a selector between those regulators' lines, e.g. ``"shank_cap: 3/2 valve +
    selector 0.15 / 0.55 MPa"``."""
    kinds: dict[str, set[float]] = {}
    for actuator, levels in program.levels.items():
        kind = "_".join(actuator.split("_")[-2:])
        kinds.setdefault(kind, set()).update(round(lv / LEVEL_TOL_PA) * LEVEL_TOL_PA for lv in levels if lv > 0.0)
    out = []
    for kind in sorted(kinds):
        used = sorted(kinds[kind])
        if not used:
            out.append(f"{kind}: 3/2 valve to exhaust only")
        elif len(used) == 1:
            out.append(f"{kind}: 3/2 valve on {used[0] / 1e6:g} MPa")
        else:
            out.append(f"{kind}: 3/2 valve + selector " + " / ".join(f"{lv / 1e6:g}" for lv in used) + " MPa")
    return tuple(out)


def delivered(program: Program, *, params: Params = DEFAULT) -> Program:
    """``program`` as the hardware of ``params`` carries it out: every supply level replaced by what
    its regulator delivers (:func:`supply.regulator_outlets`, a regulator per distinct level in the
    program) and every switch (an instant where an actuator's command changes; the command before
    the program is exhaust) moved by its delay (:func:`valve.switch_delays`, numbered by actuator in
    sorted order, then in time), never before ``t = 0`` nor before the actuator's switch before it
    (a switch delayed onto the next one is overtaken by it). Without errors (``valve.level_error_std_Pa``
    and ``valve.switch_jitter_std_s`` zero) it is ``program`` itself, so a nominal run is unchanged."""
    v = params.valve
    if v.level_error_std_Pa == 0.0 and v.switch_jitter_std_s == 0.0:
        return program
    outlet = pneumatics_supply.regulator_outlets(regulator_settings(program), params=params)
    outlet[0.0] = 0.0
    switches = []  # (actuator, t, level) of every switch
    for name in sorted(program.times):
        previous = 0.0
        for t, level in zip(program.times[name], program.levels[name]):
            if level != previous:
                switches.append((name, t, level))
            previous = level
    out = Program()
    for (name, t, level), delay in zip(switches, pneumatics_valve.switch_delays(len(switches), params=params)):
        times = out.times.get(name)
        out.hold(name, max(t + float(delay), 0.0, times[-1] if times else 0.0), outlet[level])
    return out


def check_program(program: Program, levels, *, params: Params = DEFAULT, end: float | None = None) -> None:
    """Refuse a program the valve cannot run: :class:`ParameterError` naming the chamber, the instant
    and the dwell (or the level) of the first violation.

    Rules, per actuator, on its *switches* (instants where the command changes; a repeated level
    is no switch):

    - every command is 0 (exhaust) or one of ``levels`` (the supply levels in use: the regulators'
      settings, within :data:`LEVEL_TOL_PA`), and lies within ``[valve.p_min_Pa, valve.p_max_Pa]``;
    - every segment between two switches lasts at least ``valve.min_action_time_s``. Exempt: the
      segment before the first switch (the valve was there before the run) and the one after the
      last switch (it runs until the end of the run, ``end``, which may cut it; without ``end`` it
      is held for ever).
    """
    v = params.valve
    supply = sorted(float(x) for x in levels)
    t_min = v.min_action_time_s
    for name in sorted(program.times):
        previous, since = 0.0, None  # the command before the program's first instant is exhaust
        for t, level in zip(program.times[name], program.levels[name]):
            if level != 0.0:
                if not (math.isfinite(level) and v.p_min_Pa - LEVEL_TOL_PA <= level <= v.p_max_Pa + LEVEL_TOL_PA):
                    raise ParameterError(f"{name} at t = {t:.4f} s: command outside the valve's range", value=f"{level / 1e6:g} MPa",
                                         allowed=f"0 (exhaust) or [{v.p_min_Pa / 1e6:g}, {v.p_max_Pa / 1e6:g}] MPa")
                if not any(abs(level - s) <= LEVEL_TOL_PA for s in supply):
                    raise ParameterError(f"{name} at t = {t:.4f} s: {level / 1e6:g} MPa is no supply level in use", value=f"{level / 1e6:g} MPa",
                                         allowed="0 or " + ", ".join(f"{s / 1e6:g}" for s in supply) + " MPa",
                                         hint="a regulator per level: add it to [valve] levels_MPa")
            if abs(level - previous) <= LEVEL_TOL_PA:
                continue
            if end is not None and t >= end - TIME_TOL_S:
                break
            if since is not None and t - since < t_min - TIME_TOL_S:
                raise ParameterError(f"{name}: a dwell of {1e3 * (t - since):.1f} ms at {previous / 1e6:g} MPa, "
                                     f"from t = {since:.4f} s to {t:.4f} s", value=f"{1e3 * (t - since):.1f} ms",
                                     allowed=f">= {1e3 * t_min:g} ms (valve.min_action_time_s)")
            previous, since = level, t
