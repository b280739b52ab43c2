"""Fit the thigh's unknown mass distribution to the paper's lumped bodies (Sec. 7): issue #20.

The paper gives the shank (m_s, J_s about the knee, r_ms), the cylinder's tube and rod (m, J,
l_m) and the leg's total mass (m_ts = m_l = 1.576 kg: thigh, shank and the shank's cylinder), but
not the thigh alone. Its mass is therefore the remainder, 1.576 - 0.8154 - 0.300 = 0.4606 kg, and
what is free is how that mass is distributed: the thigh's centre of mass (x, y in the thigh frame)
and its planar inertia about that centre. Those three are fitted, by least squares on the relative
errors, so that the links lumped as the paper's bodies (``robot.mass.leg_body``) reproduce

    J_ts  = 0.1276 kg m^2  thigh + shank about the hip, knee lifted (stage 2),
    J1    = 0.1247 kg m^2  the leg unit about the foot tip, knee on its stance stop (stage 4),
    r_m1  = [0.227; 0.059] m  the leg unit's centre in the leg-unit frame (eq. 25),

with the bounds of a physical thigh: the centre between the hip and the knee (0 <= x <= L) and no
further off the axis than the cylinder's pin bracket (|y| <= 58.25 mm, Sec. 6's r1), and a planar
inertia between 1.01 m r^2 / 4 and m L^2 / 4 (the whole mass at the two joints). m r^2 / 4 is the
least for which the twin's link body, [m r^2 / 2, J, J] with the axial m r^2 / 2 of a 15 mm tube,
satisfies the triangle inequality A <= B + C at all; on it (where the fit goes) the diagonal is a
degenerate, flat body, and 0.1 % below it MuJoCo refuses the model ("inertia must satisfy A + B >=
C"; the twin does not ask it to rebalance), so a rounding could break the build: the bound keeps
1 % inside, A <= 0.99 (B + C), which the model's 6-digit XML keeps too.

    PYTHONPATH=. python scripts/fit_links.py          # the fit, its parameters and residuals
    PYTHONPATH=. python scripts/fit_links.py --json

The numbers it prints (rounded) are the ones in ``phr_sim/params.py`` (THIGH); docs/twin.md
quotes the table. The thigh+shank centre [0.2; -0.133] m (stage 2) is shown as a check, not fitted.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace

import numpy as np
from scipy.optimize import least_squares

from phr_sim.params import DEFAULT, Params
from phr_sim.robot import kinematics
from phr_sim.robot.mass import leg_body

#: (name, the paper's value, unit): the fitted targets, then the checks.
TARGETS = (("J_ts", 0.1276, "kg m^2"), ("J1", 0.1247, "kg m^2"), ("r_m1 x", 0.227, "m"), ("r_m1 y", 0.059, "m"))
CHECKS = (("r_mts x", 0.2, "m"), ("r_mts y", -0.133, "m"))
#: The least planar inertia, as a multiple of m r^2 / 4 (the triangle inequality's edge): 1 % inside.
TRIANGLE_MARGIN = 1.01
#: The rounding the fitted numbers get in params.py.
DIGITS = {"com_x_m": 4, "com_y_m": 4, "inertia_kg_m2": 7}


def lumped(params: Params) -> np.ndarray:
    """The links lumped as the paper's bodies: J_ts, J1, r_m1 x, r_m1 y, r_mts x, r_mts y."""
    lifted, stance = kinematics.angle_range("shank", params=params)
    _, j_hip, com, _, _ = leg_body(lifted, params=params)
    _, _, _, j_foot, com_unit = leg_body(stance, params=params)
    return np.array([j_hip, j_foot, com_unit[0], com_unit[1], com[0], com[1]])


def with_thigh(x, params: Params = DEFAULT) -> Params:
    """``params`` with the thigh's centre ``(x[0], x[1])`` and planar inertia ``x[2]``."""
    return replace(params, thigh=replace(params.thigh, com_m=(float(x[0]), float(x[1])), inertia_kg_m2=float(x[2])))


def bounds(params: Params = DEFAULT) -> tuple[list[float], list[float]]:
    th = params.thigh
    y = abs(params.thigh_pendulum.r1_m[1])
    return [0.0, -y, TRIANGLE_MARGIN * th.mass_kg * th.radius_m**2 / 4.0], [th.length_m, y, th.mass_kg * th.length_m**2 / 4.0]


def residuals(x, params: Params = DEFAULT) -> np.ndarray:
    """Relative errors of the fitted targets."""
    paper = np.array([t[1] for t in TARGETS])
    return (lumped(with_thigh(x, params))[: len(paper)] - paper) / paper


def fit(params: Params = DEFAULT):
    """The least-squares thigh: (rounded parameters, the solver's result)."""
    th = params.thigh
    x0 = [th.length_m / 2.0, 0.0, th.mass_kg * th.length_m**2 / 12.0]  # a uniform rod, the start
    lo, hi = bounds(params)
    res = least_squares(residuals, x0, bounds=(lo, hi), args=(params,), xtol=1e-12, ftol=1e-12, gtol=1e-12)
    x = [round(float(v), d) for v, d in zip(res.x, DIGITS.values())]
    x[2] = max(x[2], round(lo[2] + 0.5 * 10 ** -DIGITS["inertia_kg_m2"], DIGITS["inertia_kg_m2"]))  # stay in bounds
    return dict(zip(DIGITS, x)), res


def table(params: Params) -> list[dict]:
    values = lumped(params)
    rows = []
    for i, (name, paper, unit) in enumerate(TARGETS + CHECKS):
        rows.append({"quantity": name, "paper": paper, "links": float(values[i]), "unit": unit,
                     "error": float((values[i] - paper) / abs(paper)), "fitted": i < len(TARGETS)})
    return rows


def why(params: Params = DEFAULT) -> dict:
    """Why J_ts cannot come within 3 %: the known parts alone nearly fill it.

    The shank and the shank's cylinder (all given by the paper) have ``known`` about the hip with
    the knee lifted; the rest of J_ts leaves the 0.4606 kg thigh ``reach`` m from the hip at most
    (a point mass, for J_ts 3 % high). The stage-4 J1 and r_m1 want its centre near 0.14 m; with
    the centre at ``reach`` J1 is ``j1_error`` off."""
    lo, _ = bounds(params)
    known = float(lumped(with_thigh([0.0, 0.0, 1e-12], params))[0])
    m = params.thigh.mass_kg
    reach = float(np.sqrt(max(1.03 * TARGETS[0][1] - known - lo[2], 0.0) / m))
    j1 = float(lumped(with_thigh([reach, 0.0, lo[2]], params))[1])
    return {"known_J_ts": known, "known_share": known / TARGETS[0][1], "reach_m": reach,
            "j1_error_at_reach": (j1 - TARGETS[1][1]) / TARGETS[1][1]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    chosen, res = fit(DEFAULT)
    fitted = with_thigh(list(chosen.values()), DEFAULT)
    lo, hi = bounds(DEFAULT)
    at_bound = [k for k, v, a, b in zip(chosen, res.x, lo, hi) if min(v - a, b - v) <= 1e-9 * max(1.0, abs(b - a))]
    out = {"thigh_mass_kg": DEFAULT.thigh.mass_kg, "chosen": chosen, "at_bound": at_bound,
           "bounds": {k: [a, b] for k, a, b in zip(chosen, lo, hi)},
           "cost": float(np.sum(residuals(list(chosen.values())) ** 2) / 2.0),
           "rows": table(fitted), "why": why(DEFAULT)}
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"thigh mass {DEFAULT.thigh.mass_kg:g} kg (1.576 - 0.8154 - 0.300, fixed by the paper's masses)")
    for k, v in chosen.items():
        a, b = out["bounds"][k]
        print(f"  {k:14s} {v:<12g} bounds [{a:.4g}, {b:.4g}]{'  (at its bound)' if k in at_bound else ''}")
    print(f"{'quantity':8s} {'paper':>9s} {'links':>9s} {'error':>8s}")
    for r in out["rows"]:
        print(f"{r['quantity']:8s} {r['paper']:9.4f} {r['links']:9.4f} {r['error']:+8.2%}{'' if r['fitted'] else '  (check, not fitted)'}")
    w = out["why"]
    print(f"J_ts floor: the shank and its cylinder alone give {w['known_J_ts']:.4f} kg m^2 about the hip "
          f"({w['known_share']:.1%} of 0.1276); J_ts within 3 % puts the thigh's centre within {w['reach_m'] * 1e3:.0f} mm "
          f"of the hip, where J1 is {w['j1_error_at_reach']:+.1%} off")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
