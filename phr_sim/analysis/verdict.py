"""A number the paper prints beside ours, and the verdict on the two.

Verdicts: ``reproduced`` (``match`` in ``phr kinematics``): within half a unit of the paper's last
printed digit, or within a tolerance the row states; ``paper rounding``: within what the paper's
rounded parameters or plot reading explain; ``paper error``: the paper's number is wrong, the
reason says how; ``not reproduced``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Row:
    """One number of the paper beside ours, in the unit the paper prints, and the verdict.

    ``bound``: ``""`` for a value (reproduced when ``|ours - paper| <= tolerance``), ``"upper"`` or
    ``"lower"`` for a bound the paper sets (reproduced when ours lies on its side, ``tolerance``
    beyond it at most).
    """

    quantity: str
    section: str
    paper: float
    ours: float
    unit: str
    tolerance: float
    verdict: str
    reason: str
    bound: str = ""

    @property
    def difference(self) -> float:
        return self.ours - self.paper

    def within(self) -> bool:
        """Whether ours lies inside the row's tolerance (what ``reproduced`` requires)."""
        if not math.isfinite(self.ours):
            return False
        d = self.difference
        if self.bound == "upper":
            return d <= self.tolerance + 1e-12
        if self.bound == "lower":
            return d >= -self.tolerance - 1e-12
        return abs(d) <= self.tolerance + 1e-12

    def as_dict(self) -> dict:
        num = lambda x: x if math.isfinite(x) else None  # noqa: E731 - JSON has no NaN
        return {"quantity": self.quantity, "section": self.section, "paper": self.paper, "ours": num(self.ours),
                "difference": num(self.difference), "unit": self.unit, "tolerance": self.tolerance,
                "bound": self.bound or None, "verdict": self.verdict, "reason": self.reason}


def half_digit(printed: str) -> float:
    mantissa = printed.lower().split("e")[0]
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    exponent = int(printed.lower().split("e")[1]) if "e" in printed.lower() else 0
    if "e" not in printed.lower():
        decimals = max(decimals, 1)  # sec6's rule: a whole number is judged to one decimal
    return 0.5 * 10.0 ** (exponent - decimals)


def judge(quantity, section, printed: str, ours, unit, *, tol: float | None = None, within: str = "",
          kind: str = "reproduced", reason: str = "", error: str = "", bound: str = "",
          matched: str = "reproduced") -> Row:
    """The verdict of ``ours`` against the printed value.

    In order: within half a unit of the last printed digit (or on the right side of a bound) ->
    ``matched``; ``error`` given -> ``paper error``; within ``tol`` -> ``kind`` (``reproduced``
    when ``tol`` is a stated model tolerance, ``paper rounding`` when it is the paper's rounding),
    with ``within`` as the reason; else ``not reproduced`` with ``reason``.
    """
    paper = float(printed)
    ours = float("nan") if ours is None else float(ours)
    half = half_digit(printed)
    # Half a printed digit is the tolerance unless the row states a tighter one (a "0.1 s" would
    # otherwise admit 0.05-0.15 s).
    use_half = tol is None or half <= tol
    base = half if use_half else tol
    if not math.isfinite(ours):
        return Row(quantity, section, paper, ours, unit, base, "not reproduced", reason, bound)
    if bound:
        r = Row(quantity, section, paper, ours, unit, tol or 0.0, matched, within or reason, bound)
        return r if r.within() else Row(quantity, section, paper, ours, unit, tol or 0.0, "paper error" if error else "not reproduced", error or reason, bound)
    diff = abs(ours - paper)
    if use_half and diff <= half + 1e-12:
        return Row(quantity, section, paper, ours, unit, half, matched, within or f"within half a unit of the last printed digit ({half:g} {unit})")
    if error:
        return Row(quantity, section, paper, ours, unit, base, "paper error", error)
    if tol is not None and diff <= tol + 1e-12:
        return Row(quantity, section, paper, ours, unit, tol, kind, within or reason)
    return Row(quantity, section, paper, ours, unit, tol if tol is not None else half, "not reproduced", reason)
