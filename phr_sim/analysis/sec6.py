"""The paper's Sec. 6 numbers (Figs. 9-18) beside ours, each with a verdict and its reason.

Verdicts (:mod:`phr_sim.analysis.verdict`): ``match`` (within half a unit of the paper's last printed digit),
``paper rounding`` (within what the paper's rounded parameters or plot reading explain; the
tolerance is in the row), ``paper error`` (the paper's number is wrong, the reason says how),
``not reproduced``.
"""

from __future__ import annotations

import math

import numpy as np

from phr_sim.analysis.verdict import Row, judge
from phr_sim.params import DEFAULT, Params
from phr_sim.robot import kinematics

#: The time at which the paper's Figs. 12-15 appear to end (their end values match ours there).
PAPER_CURVE_END_S = 0.095


def _row(quantity, section, paper: str, ours: float, unit: str, rounding: float = 0.0, reason: str = "", error: str = "") -> Row:
    """Verdict for ``ours`` against the paper's printed ``paper`` (:func:`phr_sim.analysis.verdict.judge`):
    ``match`` within half a printed digit, ``paper rounding`` within ``rounding``. A whole number the
    paper prints for a quantity it elsewhere gives to decimals (the shank's "-60 deg") is a design
    value, not a measurement: it is judged to one decimal."""
    return judge(quantity, section, paper, ours, unit, tol=rounding or None, kind="paper rounding",
                 reason=reason, error=error, matched="match")


def _at(t: np.ndarray, y: np.ndarray, when: float) -> float:
    return float(np.interp(when, t, y))


def rows(*, params: Params = DEFAULT) -> list[Row]:
    """Every number of Sec. 6 (and the Sec. 7 boundary magnitudes) against our kinematics."""
    deg = math.degrees
    motions = kinematics.sec6_motions(2001, params=params)
    lift, swing, lower, push = (motions[k] for k in ("shank_lift", "thigh_swing", "shank_lower", "thigh_push"))
    knee = kinematics.stance_knee_angle(params=params)
    incl = kinematics.cylinder_inclination
    end = PAPER_CURVE_END_S
    late = f"the paper's curve ends early: at t = {end} s ours is {{:.4g}}; full-stroke value shown"

    def pend_end(m, attr):
        return float(getattr(m.pendulum, attr)[-1])

    def pend_late(m, attr):
        return _at(m.stroke.t, getattr(m.pendulum, attr), end)

    out: list[Row] = []
    th = swing.pendulum
    out += [
        _row("thigh angle, start of swing", "Fig. 10", "-62.2", deg(th.theta1[0]), "deg"),
        _row("thigh angle, end of swing", "Fig. 10", "-85.56", deg(th.theta1[-1]), "deg"),
        _row("thigh angle range", "Fig. 10", "23.36", deg(th.theta1[0] - th.theta1[-1]), "deg"),
    ]
    sh = lift.pendulum
    rounded = "the paper prints the design value; its rounded pivot vectors give ours"
    out += [
        _row("shank angle, stance", "Fig. 10", "-60", deg(sh.theta1[0]), "deg", 0.2, rounded),
        _row("shank angle, lifted", "Fig. 10", "-79.64", deg(sh.theta1[-1]), "deg", 0.2, rounded),
        _row("shank angle range", "Fig. 10", "19.64", deg(sh.theta1[0] - sh.theta1[-1]), "deg", 0.05, rounded),
        _row("thigh cylinder angle, start", "Fig. 11", "31.42", deg(incl(th.theta2[0])), "deg"),
        _row("thigh cylinder angle, end", "Fig. 11", "33.92", deg(incl(th.theta2[-1])), "deg"),
        _row("thigh cylinder angle range", "Fig. 11", "2.5", deg(incl(th.theta2[-1]) - incl(th.theta2[0])), "deg"),
        _row("shank cylinder angle, stance", "Fig. 11", "-25.15", deg(incl(sh.theta2[0])), "deg", 0.1, rounded),
        _row("shank cylinder angle, lifted", "Fig. 11", "-32.03", deg(incl(sh.theta2[-1])), "deg", 0.1, rounded),
        _row("shank cylinder angle range", "Fig. 11", "6.87", deg(incl(sh.theta2[0]) - incl(sh.theta2[-1])), "deg", 0.05, rounded),
    ]
    for name, m, paper, rate in (
        ("thigh angular velocity, end of swing", swing, "7.552", "omega1"),
        ("shank angular velocity, end of lift", lift, "6.192", "omega1"),
        ("shank angular velocity, end of lowering", lower, "6.898", "omega1"),
        ("thigh cylinder angular velocity, max", swing, "0.6729", "omega2"),
        ("shank cylinder angular velocity, end of lift", lift, "1.958", "omega2"),
        ("shank cylinder angular velocity, end of lowering", lower, "2.063", "omega2"),
    ):
        values = getattr(m.pendulum, rate)
        ours = float(np.max(np.abs(values)))
        late_value = float(np.max(np.abs(values[m.stroke.t <= end])))
        fig = "Fig. 12" if rate == "omega1" else "Fig. 13"
        reason = late.format(late_value)
        if late_value == ours:
            reason = "the maximum lies inside the stroke, so the curve's early end does not explain it"
        out.append(_row(name, fig, paper, ours, "rad/s", 0.0, reason))
    for name, m, paper, attr, at_end in (
        ("thigh angular acceleration, start", swing, "-86.99", "alpha1", False),
        ("thigh angular acceleration, end", swing, "-80.26", "alpha1", True),
        ("shank angular acceleration, start of lift", lift, "-73.17", "alpha1", False),
        ("shank angular acceleration, end of lift", lift, "-54.33", "alpha1", True),
        ("shank angular acceleration, start of lowering", lower, "64.88", "alpha1", False),
        ("shank angular acceleration, end of lowering", lower, "92.57", "alpha1", True),
        ("thigh cylinder angular acceleration, start", swing, "22.45", "alpha2", False),
        ("thigh cylinder angular acceleration, end", swing, "-29.38", "alpha2", True),
        ("shank cylinder angular acceleration, start of lift", lift, "-27.79", "alpha2", False),
        ("shank cylinder angular acceleration, end of lift", lift, "0", "alpha2", True),
        ("shank cylinder angular acceleration, start of lowering", lower, "20.22", "alpha2", False),
        ("shank cylinder angular acceleration, end of lowering", lower, "41.47", "alpha2", True),
    ):
        fig = "Fig. 14" if attr == "alpha1" else "Fig. 15"
        if at_end:
            out.append(_row(name, fig, paper, pend_end(m, attr), "rad/s^2", 0.0, late.format(pend_late(m, attr))))
        else:
            out.append(_row(name, fig, paper, float(getattr(m.pendulum, attr)[0]), "rad/s^2", 0.1, "the shank's pivots are rounded (its angles are off by 0.13 deg)"))
    foot = kinematics.foot_position(th.theta1, knee, params=params) * 1e3
    y_sign = "the paper prints this y as positive; the foot is below the hip (its own end point has y < 0)"
    plot = "read off a plot; the paper's own angles (-62.2, -60 deg) give ours within 1 mm"
    off = "inconsistent with the paper's own joint angles, which give ours"
    out += [
        _row("foot x, start of swing", "Fig. 9", "-65", foot[0, 0], "mm", 1.5, plot),
        _row("foot y, start of swing", "Fig. 9", "506", foot[1, 0], "mm", error=y_sign),
        _row("foot x, end of swing", "Fig. 9", "-255.8", foot[0, -1], "mm", 1.0, off),
        _row("foot y, end of swing", "Fig. 9", "-445.5", foot[1, -1], "mm", 1.0, off),
        _row("step forward, foot", "Sec. 6", "190", foot[0, 0] - foot[0, -1], "mm", 1.0, off),
        _row("foot height change", "Sec. 6", "60", foot[1, -1] - foot[1, 0], "mm", 1.0, off),
    ]
    ps = push.pendulum
    body = kinematics.body_state(ps.theta1, ps.omega1, ps.alpha1, knee, params=params)
    hip = body.p * 1e3
    out += [
        _row("hip over foot x, start of push", "Fig. 16", "258.5", hip[0, 0], "mm", 2.0, plot),
        _row("hip over foot y, start of push", "Fig. 16", "440.9", hip[1, 0], "mm", 2.0, plot),
        _row("hip over foot x, end of push", "Fig. 16", "52.4", hip[0, -1], "mm", 1.0, "the paper's end point lies 1.3 deg further round the same 511 mm circle than its own -62.2 deg"),
        _row("hip over foot y, end of push", "Fig. 16", "508.4", hip[1, -1], "mm", 2.0, plot),
        _row("forward displacement of one push", "Sec. 6", "206.1", hip[0, 0] - hip[0, -1], "mm", 1.0, "follows from the end point above"),
        _row("vertical displacement of one push", "Sec. 6", "675", hip[1, -1] - hip[1, 0], "mm", error="675 mm is 67.5 mm (508.4 - 440.9): a misplaced decimal point"),
        _row("body velocity x, max", "Fig. 17", "4.48", float(np.max(np.abs(body.v[0]))), "m/s", 0.0, "the end-of-stroke speed of the Sec. 6 profile"),
        _row("body velocity y, extreme", "Fig. 17", "-0.461", float(body.v[1][np.argmax(np.abs(body.v[1]))]), "m/s", 0.0, "the hip rises during the push (Fig. 16), so y velocity is positive in the paper's own frame"),
        _row("body acceleration x, max", "Fig. 18", "72.98", float(np.max(np.abs(body.a[0]))), "m/s^2", 0.0, "end-of-stroke value"),
        _row("body acceleration y, max", "Fig. 18", "32.37", float(np.max(np.abs(body.a[1]))), "m/s^2", 0.0, "end-of-stroke value"),
    ]
    stroke_time = float(lift.stroke.t[-1])
    out.append(_row("stroke time at 10 m/s^2", "Sec. 6", "0.1", stroke_time, "s"))
    sec7 = "Sec. 7 rounds the joint angle to a multiple of pi/1000"
    mags = {
        "stage 1/3 shank, stance (pi/3)": ("60", -deg(sh.theta1[0]), 0.2, rounded),
        "stage 1/3 shank, lifted (0.44 pi)": ("79.2", -deg(sh.theta1[-1]), 0.6, sec7),
        "stage 2/4 thigh, retracted (0.346 pi)": ("62.28", -deg(th.theta1[0]), 0.1, sec7),
        "stage 2/4 thigh, extended (0.475 pi)": ("85.5", -deg(th.theta1[-1]), 0.1, sec7),
    }
    for name, (paper, ours, tol, why) in mags.items():
        out.append(_row(f"boundary magnitude, {name}", "Sec. 7", paper, ours, "deg", tol, why))
    return out
