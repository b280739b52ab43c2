"""Valve schedules: a desired pressure trace turned into what a solenoid valve can do (supply
levels, the valve's range, the minimum action time of Sec. 6), with every change reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from phr_sim.errors import ParameterError
from phr_sim.params import DEFAULT, Params

# Desired pressures this little (relative) above p_max count as p_max: the rounding of a solver
# that respects its bound.
_P_TOL = 1e-9


EXHAUST = False  # command_open values: True = to the supply level, False = to atmosphere,


CLOSED = None    # None = port blocked (a closed-centre 5/3 valve; also for tests)


CHANGE_KINDS = ("clipped", "held", "quantised", "exhausted")  # Change.kind values


@dataclass(frozen=True)
class Change:
    """One interval where the applied command differs from the desired pressure.

    ``kind``: ``clipped`` (desired above the highest level, the top level applied), ``quantised``
    (rounded to the level of its own quantisation cell), ``exhausted`` (desired below the level
    set's first cell, so the valve does not act and the chamber vents) or ``held`` (the minimum
    action time kept a level that is not the desired pressure's own). ``desired`` is the mean
    desired gauge pressure over the interval, ``applied`` the commanded one (0 = exhaust), ``iae``
    the integral of ``|p_des - p_cmd|`` over the interval (Pa s).
    """

    t_start: float
    t_end: float
    kind: str
    desired: float
    applied: float
    iae: float


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class Schedule:
    """A piecewise-constant valve command: ``levels[k]`` (gauge Pa, 0 = exhaust) on
    ``[switch_times[k], switch_times[k+1])``.

    ``switch_times`` holds the segment boundaries, first the trace's start, last its end.
    ``iae_Pa_s`` and ``rms_Pa`` compare the command with the desired trace over the whole trace;
    ``changes`` says where and why they differ.
    """

    switch_times: np.ndarray
    levels: np.ndarray
    changes: tuple[Change, ...]
    iae_Pa_s: float
    rms_Pa: float
    supply_levels: tuple[float, ...]
    min_action_time_s: float

    @property
    def durations(self) -> np.ndarray:
        return np.diff(self.switch_times)

    def _index(self, t) -> tuple[np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        k = np.searchsorted(self.switch_times, t, side="right") - 1
        k = np.where(t == self.switch_times[-1], len(self.levels) - 1, k)
        inside = (k >= 0) & (k < len(self.levels))
        return np.clip(k, 0, len(self.levels) - 1), inside

    def command(self, t) -> np.ndarray:
        """The commanded gauge pressure at ``t`` (vectorised); 0 (exhaust) outside the trace."""
        k, inside = self._index(t)
        return np.where(inside, self.levels[k], 0.0)

    def active(self, t) -> np.ndarray:
        """True where the valve connects the chamber to a supply level, False where it exhausts."""
        return self.command(t) > 0.0


#: The random stream of the valves' switch delays (``numpy`` seed ``[valve.error_seed, this]``).
JITTER_STREAM = 1


def switch_delays(count: int, *, params: Params = DEFAULT) -> np.ndarray:
    """How late (s; negative: early) each of ``count`` valve switches happens: normal draws of
    standard deviation ``valve.switch_jitter_std_s`` from ``valve.error_seed``, in the order the
    caller numbers the switches; all zero without jitter."""
    std = params.valve.switch_jitter_std_s
    if std == 0.0:
        return np.zeros(count)
    return np.random.default_rng([params.valve.error_seed, JITTER_STREAM]).normal(0.0, std, count)


def _check_levels(levels, *, params: Params) -> np.ndarray:
    v = params.valve
    try:
        lv = np.array(sorted(float(x) for x in levels), dtype=float)
    except (TypeError, ValueError):
        raise ParameterError("supply levels must be a sequence of numbers", value=levels) from None
    allowed = f"[{v.p_min_Pa:g}, {v.p_max_Pa:g}] Pa gauge"
    if lv.size == 0:
        raise ParameterError("at least one supply level is needed", value=tuple(levels), allowed=allowed)
    if not np.all(np.isfinite(lv)):
        raise ParameterError("supply levels must be finite", value=tuple(levels), allowed=allowed)
    if lv[-1] > v.p_max_Pa:
        raise ParameterError(
            "a supply level is above the valve's maximum pressure",
            value=float(lv[-1]),
            allowed=allowed,
            hint="use a valve with a higher rating: set [valve] p_max_MPa in a parameter file",
        )
    if lv[0] < v.p_min_Pa:
        raise ParameterError(
            "a supply level is below the valve's minimum pressure (the valve would not act)",
            value=float(lv[0]),
            allowed=allowed,
        )
    if np.any(np.diff(lv) <= 0.0):
        raise ParameterError("supply levels must be distinct", value=tuple(levels))
    if lv[-1] > params.supply.regulator_Pa:
        raise ParameterError(
            "a supply level is above the pressure regulator's outlet",
            value=float(lv[-1]),
            allowed=f"<= {params.supply.regulator_Pa:g} Pa gauge",
            hint="raise [supply] regulator_MPa",
        )
    return lv


def _check_trace(t, p, *, params: Params) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, dtype=float)
    p = np.asarray(p, dtype=float)
    if t.ndim != 1 or p.shape != t.shape or t.size < 2:
        raise ParameterError(
            "t and p_desired must be 1-D arrays of the same length >= 2",
            value=(t.shape, p.shape),
        )
    if not np.all(np.isfinite(t)):
        i = int(np.flatnonzero(~np.isfinite(t))[0])
        raise ParameterError(f"time t[{i}] is not finite", value=float(t[i]), allowed="finite seconds")
    if not np.all(np.isfinite(p)):
        i = int(np.flatnonzero(~np.isfinite(p))[0])
        raise ParameterError(
            f"desired pressure p[{i}] (t = {t[i]:g} s) is not finite", value=float(p[i]), allowed="finite Pa"
        )
    if t[0] < 0.0:
        raise ParameterError("times must be non-negative", value=float(t[0]), allowed=">= 0 s")
    dt = np.diff(t)
    if np.any(dt <= 0.0):
        i = int(np.flatnonzero(dt <= 0.0)[0])
        raise ParameterError(
            f"times must be strictly increasing: t[{i + 1}] <= t[{i}]",
            value=(float(t[i]), float(t[i + 1])),
            allowed="t[i+1] > t[i]",
        )
    v = params.valve
    i = int(np.argmax(p))
    if p[i] > v.p_max_Pa * (1.0 + _P_TOL):
        raise ParameterError(
            f"desired pressure at t = {t[i]:g} s is above the valve's maximum",
            value=float(p[i]),
            allowed=f"[{v.p_min_Pa:g}, {v.p_max_Pa:g}] Pa gauge (below p_min the valve does not act)",
            hint="use a valve with a higher rating: set [valve] p_max_MPa in a parameter file",
        )
    return t, p


class _Trace:
    """The desired pressure as the piecewise-linear function through its samples."""

    def __init__(self, t: np.ndarray, p: np.ndarray):
        self.t, self.p = t, p

    def at(self, x):
        return np.interp(x, self.t, self.p)

    def points(self, s: float, e: float) -> tuple[np.ndarray, np.ndarray]:
        """The breakpoints of the trace on ``[s, e]`` and its values there."""
        i0 = np.searchsorted(self.t, s, side="right")
        i1 = np.searchsorted(self.t, e, side="left")
        ts = np.concatenate(([s], self.t[i0:i1], [e]))
        return ts, np.interp(ts, self.t, self.p)

    def integrals(self, s: float, e: float, a: float) -> tuple[float, float, float]:
        """Exact ``int p``, ``int |p - a|`` and ``int (p - a)^2`` over ``[s, e]``."""
        ts, ps = self.points(s, e)
        h = np.diff(ts)
        u0, u1 = ps[:-1] - a, ps[1:] - a
        integral = float(np.sum(h * (ps[:-1] + ps[1:]) / 2.0))
        same = u0 * u1 >= 0.0
        den = np.where(same, 1.0, np.abs(u0 - u1))
        absint = np.where(same, np.abs(u0 + u1) / 2.0, (u0**2 + u1**2) / (2.0 * den)) * h
        sq = h * (u0**2 + u0 * u1 + u1**2) / 3.0
        return integral, float(np.sum(absint)), float(np.sum(sq))


def _crossings(tr: _Trace, values: np.ndarray, *, closed: bool = False) -> np.ndarray:
    """Times where the piecewise-linear trace crosses any of ``values`` (sorted, unique): where
    ``p < v`` (``p <= v`` if ``closed``) changes between neighbouring samples."""
    t, p = tr.t, tr.p
    out = []
    for v in values:
        below = p <= v if closed else p < v
        idx = np.flatnonzero(below[:-1] != below[1:])
        if idx.size:
            frac = (v - p[idx]) / (p[idx + 1] - p[idx])
            out.append(t[idx] + np.clip(frac, 0.0, 1.0) * (t[idx + 1] - t[idx]))
    if not out:
        return np.empty(0)
    return np.unique(np.concatenate(out))


def _next(bounds: np.ndarray, s: float, t_end: float) -> float:
    """The first of ``bounds`` after ``s``, else ``t_end``."""
    j = np.searchsorted(bounds, s, side="right")
    return float(bounds[j]) if j < bounds.size else t_end



def shape(t, p_desired, levels=None, *, params: Params = DEFAULT, rounding: str = "nearest") -> Schedule:
    """The valve command that comes closest to the desired gauge pressure ``p_desired(t)``.

    The desired trace is the piecewise-linear function through the samples. The candidates are
    exhaust (0) and the supply ``levels``; each point of the trace has its own candidate, the
    nearest one (``rounding="nearest"``) or the lowest one not below it (``rounding="up"``, for a
    trace that is a force requirement; above the top level it is the top level). Walking forward
    from the trace's start, each segment runs to the next instant where that pointwise candidate
    changes (a *run*). A run shorter than ``min_action_time_s`` is lengthened to exactly that, and
    on to the end of the run it then ends in if the rest of that run is itself shorter than the
    minimum (so segments are a whole run, or last between one and two minimum action times).
    A segment's command is the candidate of the desired pressure's *mean* over the segment (for
    ``nearest`` the constant among the candidates that minimises ``int (p_des - p_cmd)^2`` over
    it). Neighbouring segments with the same command merge. So every segment lasts at least the
    minimum action time except the last, which the end of the trace may cut short; a run long
    enough to hold keeps the switch instants of the desired trace exactly.

    Raises :class:`ParameterError` for a desired pressure above ``p_max`` (with the hint to pick
    a higher-rated valve), a NaN, negative or non-increasing time, or levels outside
    ``[p_min, p_max]``. Desired pressures at or below zero are exhaust.
    """
    if rounding not in ("nearest", "up"):
        raise ParameterError("unknown rounding", value=rounding, allowed="'nearest' or 'up'")
    t, p = _check_trace(t, p_desired, params=params)
    lv = _check_levels(params.valve.levels_Pa if levels is None else levels, params=params)
    cand = np.concatenate(([0.0], lv))
    t_min = params.valve.min_action_time_s
    tr = _Trace(t, p)

    if rounding == "nearest":
        thresholds = (cand[:-1] + cand[1:]) / 2.0

        def cell(x):
            return np.searchsorted(thresholds, x, side="right")
    else:
        thresholds = cand[:-1]

        def cell(x):
            return np.searchsorted(thresholds, x, side="left")

    t0, t_end = float(t[0]), float(t[-1])
    # "nearest": a value on a threshold belongs to the upper cell; "up": to the lower one.
    bounds = _crossings(tr, thresholds, closed=(rounding == "up"))
    bounds = bounds[(bounds > t0) & (bounds < t_end)]

    # Segments, greedily from the start.
    segs: list[list[float]] = []
    s = t0
    while s < t_end:
        e = _next(bounds, s, t_end)
        if e - s < t_min:
            # A run too short to hold: lengthen it to the minimum action time, and further to the
            # next switch of the desired trace when what would be left of that run could not
            # stand alone either (so a short run does not shift every later switch).
            e = s + t_min
            if e >= t_end:
                e = t_end
            else:
                b = _next(bounds, e, t_end)
                if b - e < t_min:
                    e = b
        mean = tr.integrals(s, e, 0.0)[0] / (e - s)
        # float(cand[...]): exact candidate values, so equal levels merge and compare exactly.
        level = float(cand[cell(mean)])
        if segs and segs[-1][2] == level:
            segs[-1][1] = e
        else:
            segs.append([s, e, level])
        s = e

    # The change record: split each segment where the desired trace crosses a threshold (its own
    # candidate changes) or a candidate value (the sign of p_des - p_cmd changes).
    splits = np.union1d(_crossings(tr, np.concatenate((thresholds, cand))),
                        _crossings(tr, np.concatenate((thresholds, cand)), closed=True))
    top = float(lv[-1])
    changes: list[Change] = []
    iae_total = sq_total = 0.0
    for s, e, a in segs:
        inner = splits[(splits > s) & (splits < e)]
        edges = np.concatenate(([s], inner, [e]))
        for ps, pe in zip(edges[:-1], edges[1:]):
            if pe <= ps:
                continue
            integral, iae, sq = tr.integrals(float(ps), float(pe), a)
            iae_total += iae
            sq_total += sq
            if iae <= 0.0:
                continue
            mid = 0.5 * (ps + pe)
            own = float(cand[cell(tr.at(mid))])
            desired = float(integral / (pe - ps))
            if own != a:
                kind = "held"
            elif a == 0.0:
                kind = "exhausted"
            elif a == top and desired > a:
                kind = "clipped"
            else:
                kind = "quantised"
            last = changes[-1] if changes else None
            if last is not None and last.kind == kind and last.applied == a and last.t_end == ps:
                length = pe - last.t_start
                merged_mean = float((last.desired * (last.t_end - last.t_start) + integral) / length)
                changes[-1] = Change(last.t_start, float(pe), kind, merged_mean, a, last.iae + iae)
            else:
                changes.append(Change(float(ps), float(pe), kind, desired, a, iae))

    switch_times = [sg[0] for sg in segs] + [segs[-1][1]]
    return Schedule(
        switch_times=_frozen(switch_times),
        levels=_frozen([sg[2] for sg in segs]),
        changes=tuple(changes),
        iae_Pa_s=iae_total,
        rms_Pa=math.sqrt(sq_total / (t_end - t0)),
        supply_levels=tuple(float(x) for x in lv),
        min_action_time_s=t_min,
    )
