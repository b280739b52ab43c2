"""The design check (``phr check``): does the robot's geometry hold together over its gait?

Three findings, all read from the twin's own model (``twin.model``'s collision geoms, class
``part``) so they check what the twin simulates:

* **pivots**: every pivot the trunk carries (the hips, the thigh cylinders' pivots O2) inside the
  trunk's outline seen from the side (its box's length and height: a leg beside the trunk hangs on
  a bracket of it, one ahead of, behind, above or below the box hangs on nothing);
* **penetration**: the deepest overlap of two parts (links, tubes, rods, the trunk) that are not
  meant to overlap (``model.hinged_pairs``' hinges and pins are; the thigh tube's contact with
  the trunk at its pivot is excluded from the physics but measured here), at ``home`` and over a
  short walk, from ``mj_geomDistance``;
* **clearance between legs**: the smallest distance between two parts of different legs over the
  same walk.

Pure: it runs the twin and returns a :class:`DesignCheck`.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import mujoco
import numpy as np

from phr_sim.analysis.acceptance import (
    LEG_CLEARANCE_MIN_M,
    PENETRATION_MAX_M,
    PIVOT_MARGIN_M,
)
from phr_sim.errors import UnstableSimulation
from phr_sim.optimal import stages as optimal_stages
from phr_sim.params import DEFAULT, Params
from phr_sim.robot.actions import LEGS
from phr_sim.twin import model as twin_model
from phr_sim.twin import walk as twin_walk
from phr_sim.twin.twin import Twin

_GEOM = mujoco.mjtObj.mjOBJ_GEOM

#: How far apart two parts are still measured exactly (m); beyond it mj_geomDistance stops at it.
DISTMAX_M = 1.0


@dataclass(frozen=True)
class Pivot:
    """A pivot on the trunk, in the trunk's frame (MuJoCo axes, m), and how far it stands outside
    the trunk's side outline: ``beyond_m`` > 0 is outside (the larger of the excesses along the
    length, x, and the height, z)."""

    name: str
    pos_m: tuple[float, float, float]
    beyond_x_m: float
    beyond_z_m: float

    @property
    def beyond_m(self) -> float:
        return max(self.beyond_x_m, self.beyond_z_m)

    def as_dict(self) -> dict:
        return {"pivot": self.name, "pos_m": list(self.pos_m), "beyond_length_mm": 1e3 * self.beyond_x_m,
                "beyond_height_mm": 1e3 * self.beyond_z_m, "inside": self.beyond_m <= PIVOT_MARGIN_M}


@dataclass(frozen=True)
class PairDistance:
    """The smallest signed distance (m; < 0 overlapping) of two parts over the check, and when."""

    part1: str
    part2: str
    distance_m: float
    t_s: float

    def as_dict(self) -> dict:
        return {"parts": [self.part1, self.part2], "distance_mm": 1e3 * self.distance_m, "t_s": self.t_s}


@dataclass(frozen=True)
class DesignCheck:
    """The check's findings: pivots, the overlapping pairs (deepest first), the closest pair of
    parts of different legs; ``steps`` walked (``walk_error`` when the walk did not finish)."""

    pivots: tuple[Pivot, ...]
    penetrations: tuple[PairDistance, ...]  # every pair overlapping by more than PENETRATION_MAX_M
    deepest: PairDistance  # the deepest pair of parts not meant to overlap
    leg_clearance: PairDistance
    steps: int
    walk_error: str = ""

    @property
    def pivots_outside(self) -> tuple[Pivot, ...]:
        return tuple(p for p in self.pivots if p.beyond_m > PIVOT_MARGIN_M)

    @property
    def passed(self) -> bool:
        return (not self.pivots_outside and not self.penetrations and self.leg_clearance.distance_m >= LEG_CLEARANCE_MIN_M
                and not self.walk_error)

    def failures(self) -> list[str]:
        """One line per failed finding, with the parts and the numbers."""
        out = [f"pivot {p.name} outside the trunk: {1e3 * max(p.beyond_x_m, 0.0):.1f} mm beyond its length, "
               f"{1e3 * max(p.beyond_z_m, 0.0):.1f} mm beyond its height" for p in self.pivots_outside]
        out += [f"{q.part1} and {q.part2} overlap {-1e3 * q.distance_m:.1f} mm (t = {q.t_s:.2f} s)" for q in self.penetrations]
        c = self.leg_clearance
        if c.distance_m < LEG_CLEARANCE_MIN_M:
            out.append(f"legs too close: {c.part1} and {c.part2} {1e3 * c.distance_m:.1f} mm apart (t = {c.t_s:.2f} s), "
                       f"limit {1e3 * LEG_CLEARANCE_MIN_M:g} mm")
        if self.walk_error:
            out.append(f"the walk did not finish: {self.walk_error}")
        return out

    def as_dict(self) -> dict:
        return {
            "passed": self.passed,
            "failures": self.failures(),
            "steps": self.steps,
            "limits": {"pivot_margin_mm": 1e3 * PIVOT_MARGIN_M, "penetration_max_mm": 1e3 * PENETRATION_MAX_M,
                       "leg_clearance_min_mm": 1e3 * LEG_CLEARANCE_MIN_M},
            "pivots": [p.as_dict() for p in self.pivots],
            "deepest_overlap": self.deepest.as_dict(),
            "penetrations": [q.as_dict() for q in self.penetrations],
            "leg_clearance": self.leg_clearance.as_dict(),
            "walk_error": self.walk_error,
        }


def _leg_of(name: str) -> str | None:
    head = name.split("_", 1)[0]
    return head if head in LEGS else None


def pivots(twin: Twin) -> tuple[Pivot, ...]:
    """The hips and the thigh cylinders' pivots of ``twin`` against its trunk's box."""
    m = twin.model
    half = m.geom_size[mujoco.mj_name2id(m, _GEOM, "trunk_part")]
    out = []
    for leg in twin.legs:
        for site in (f"{leg}_hip", f"{leg}_thigh_cyl_base"):
            pos = m.site_pos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, site)]
            out.append(Pivot(site, tuple(float(x) for x in pos), float(abs(pos[0]) - half[0]), float(abs(pos[2]) - half[2])))
    return tuple(out)


class _Clearances:
    """Recorder of the walk: every frame, the signed distance of each measured pair of parts."""

    def __init__(self, twin: Twin):
        m = twin.model
        parts = [i for i in range(m.ngeom) if m.geom_contype[i] & twin_model.PART_BIT]
        body = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[i])): i for i in parts}
        touching = {frozenset((body[a], body[b])) for leg in twin.legs for a, b in twin_model.hinged_pairs(leg)}
        self.names = {i: mujoco.mj_id2name(m, _GEOM, i) for i in parts}
        self.pairs = [(a, b) for a, b in itertools.combinations(parts, 2)
                      if m.geom_bodyid[a] != m.geom_bodyid[b] and frozenset((a, b)) not in touching]
        self.between_legs = np.array([_leg_of(self.names[a]) not in (None, _leg_of(self.names[b]))
                                      and _leg_of(self.names[b]) is not None for a, b in self.pairs])
        self.min_d = np.full(len(self.pairs), np.inf)
        self.t_min = np.zeros(len(self.pairs))

    def measure(self, t: float, twin: Twin) -> None:
        m, d = twin.model, twin.data
        mujoco.mj_kinematics(m, d)
        dist = np.array([mujoco.mj_geomDistance(m, d, a, b, DISTMAX_M, None) for a, b in self.pairs])
        closer = dist < self.min_d
        self.min_d[closer] = dist[closer]
        self.t_min[closer] = t

    def frame(self, t, twin, pneumatics, prediction) -> None:
        self.measure(t, twin)

    def pair(self, k: int) -> PairDistance:
        a, b = self.pairs[k]
        return PairDistance(self.names[a], self.names[b], float(self.min_d[k]), float(self.t_min[k]))


def check(*, params: Params = DEFAULT, steps: int = 2,
          stages: dict[int, optimal_stages.StageResult] | None = None) -> DesignCheck:
    """Check the design ``params`` at ``home`` and over ``steps`` steps of its tripod gait
    (``stages`` optimised here when not given). A walk the twin cannot finish (its parts jammed
    into each other) is a finding, not an error: what was measured until then is kept."""
    home = Twin(params=params, rig="free", lag=False)
    rec = _Clearances(home)
    rec.measure(0.0, home)
    results = optimal_stages.optimise_gait(params) if stages is None else stages
    error, done = "", steps
    try:
        twin_walk.gait_replay(results, steps, params=params, recorder=rec)
    except UnstableSimulation as exc:
        error, done = str(exc), 0
    order = np.argsort(rec.min_d)
    pens = tuple(rec.pair(int(k)) for k in order if -rec.min_d[k] > PENETRATION_MAX_M)
    legs = np.flatnonzero(rec.between_legs)
    closest = int(legs[np.argmin(rec.min_d[legs])])
    return DesignCheck(pivots(home), pens, rec.pair(int(order[0])), rec.pair(closest), done, error)
