"""The names of the robot and the four actions of its tripod gait: the one table (Sec. 2, Fig. 3; Sec. 7).

One step of the tripod gait: while the stance tripod pushes the body (stage 4, ``thigh_push``), the
swing tripod lifts its shanks (stage 1), swings its thighs forward (stage 2) and lowers its shanks
(stage 3); then the tripods swap. Each action fires one cylinder per leg of its tripod, stop to
stop; the chamber it fills follows from the stroke's direction (extending fills the cap side,
retracting the rod side).
"""

from __future__ import annotations

from dataclasses import dataclass

from phr_sim.errors import ParameterError
from phr_sim.params import DEFAULT, Params

LEGS = ("lf", "lm", "lr", "rf", "rm", "rr")
JOINTS = ("thigh", "shank")
CHAMBERS = ("cap", "rod")
#: The two tripods: tripod A pushes first (step 0), tripod B swings first.
TRIPOD_A = ("lf", "rm", "lr")
TRIPOD_B = ("rf", "lm", "rr")


@dataclass(frozen=True)
class Action:
    """One action of the gait: a cylinder per leg of one tripod, driven from stop to stop."""

    stage: int  # Sec. 7's stage number
    name: str  # e.g. "shank_lift"
    title: str  # Sec. 7's words, e.g. "body moving"
    joint: str  # the joint that moves: "thigh" or "shank"
    drive: str  # the chamber that drives the stroke: "cap" (extends) or "rod" (retracts)
    tripod: str  # "swing" or "stance"
    start: tuple[str, str]  # the thigh and shank cylinders at the start: "retracted" or "extended"

    @property
    def chamber(self) -> str:
        """The driving chamber's kind, e.g. ``shank_rod``."""
        return f"{self.joint}_{self.drive}"

    @property
    def brake(self) -> str:
        """The chamber opposite the driving one."""
        return "cap" if self.drive == "rod" else "rod"

    def start_lengths(self, *, params: Params = DEFAULT) -> tuple[float, float]:
        """The thigh and shank cylinder lengths at the start (m)."""
        cyl = params.cylinder
        pick = {"retracted": cyl.length_min_m, "extended": cyl.length_max_m}
        return pick[self.start[0]], pick[self.start[1]]

    def stroke_lengths(self, *, params: Params = DEFAULT) -> tuple[float, float]:
        """The driven cylinder's length at the start and at the end of the action (m)."""
        lo, hi = params.cylinder.length_min_m, params.cylinder.length_max_m
        return (lo, hi) if self.drive == "cap" else (hi, lo)


ACTIONS: tuple[Action, ...] = (
    Action(1, "shank_lift", "shank lift", "shank", "rod", "swing", ("retracted", "extended")),
    Action(2, "thigh_swing", "thigh swing", "thigh", "cap", "swing", ("retracted", "retracted")),
    Action(3, "shank_lower", "shank lower", "shank", "cap", "swing", ("extended", "retracted")),
    Action(4, "thigh_push", "body moving", "thigh", "rod", "stance", ("extended", "extended")),
)
ACTION_NAMES = tuple(a.name for a in ACTIONS)


def action(key: int | str) -> Action:
    """The action of stage ``key`` (1-4) or of name ``key`` (e.g. ``"thigh_push"``)."""
    for a in ACTIONS:
        if key == a.stage or key == a.name:
            return a
    raise ParameterError("unknown gait action", value=key, allowed="stage 1-4 or " + ", ".join(ACTION_NAMES))


def tripods(step: int) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The stance and the swing tripod of step ``step`` (0-based): A pushes on even steps."""
    return (TRIPOD_A, TRIPOD_B) if step % 2 == 0 else (TRIPOD_B, TRIPOD_A)
