"""The gas a gait's valve program draws by the optimiser's model, for the twin's count to be
checked against (issue 15: ``gas_predicted``).

Every chamber of the robot (six legs, thigh and knee cylinders, cap and rod) under the program's
commands (:func:`phr_sim.gait.layout.gait_program`), its piston where the optimiser's prediction
puts its joint (:func:`phr_sim.gait.layout.gait_prediction`: each stage's trajectory in its window,
at rest on its stop after it), evolved by the chamber law the twin and the optimiser share
(:mod:`phr_sim.robot.chamber_law`, numpy). The stages' own gas is in it, and so is what the
stages' programs leave out: the holds (a landing knee charged to its holding pressure) and the
fills that go on after an action's end. A command of 0 vents the chamber; it draws nothing.

The walk starts from the home pose, which the prediction does not describe for the first step,
so the count is a steady step's: the program from ``warmup`` steps on, per step.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from phr_sim.gait.layout import GaitLayout, gait_prediction, gait_program
from phr_sim.params import DEFAULT, Params
from phr_sim.robot import chamber_law as law
from phr_sim.robot import kinematics
from phr_sim.robot.actions import CHAMBERS, JOINTS, LEGS, TRIPOD_A

#: The prediction's joint states are read on this grid (s) and interpolated linearly between.
GRID_S = 5e-4


def predicted_gas_per_step(results, layout: GaitLayout, *, params: Params = DEFAULT, warmup: int = 2,
                           steps: int = 2, group: bool = True) -> float:
    """Gas (kg) the program of ``layout`` draws per step by the optimiser's model (module
    docstring): ``warmup + steps`` steps simulated from atmosphere, the last ``steps`` counted.
    ``group``: chambers under the same commands whose joints move alike are simulated once
    (``False``: each of the 24 on its own, three times slower, the same count)."""
    total = warmup + steps
    program = gait_program(layout, total, params=params)
    predict = gait_prediction(results, layout, params=params)
    # chambers under the same commands whose joints the prediction moves alike (a tripod's legs)
    # are one chamber counted as often
    groups: dict[tuple, list[str]] = {}
    for leg in LEGS:
        for joint in JOINTS:
            for side in CHAMBERS:
                name = f"{leg}_{joint}_{side}"
                key = (leg in TRIPOD_A if group else leg, joint, side, tuple(program.times.get(name, ())),
                       tuple(program.levels.get(name, ())))
                groups.setdefault(key, []).append(name)
    names = [members[0] for members in groups.values()]
    counts = np.array([len(members) for members in groups.values()], dtype=float)
    joints = [n.rsplit("_", 1)[0] for n in names]
    cap = np.array([n.endswith("_cap") for n in names])
    cyl, sup, ch, v = params.cylinder, params.supply, params.chamber, params.valve
    area = np.where(cap, cyl.area_m2("cap"), cyl.area_m2("rod"))
    p_atm, R, T_s, n = sup.atmosphere_Pa, sup.gas_constant_J_kg_K, sup.temperature_K, ch.polytropic_index

    t_end = total * layout.step_s
    grid = np.linspace(0.0, t_end, int(np.ceil(t_end / GRID_S)) + 1)
    states = predict.many(grid)
    l, dl = np.empty((len(names), grid.size)), np.empty((len(names), grid.size))
    for i, j in enumerate(joints):
        kind = j.split("_")[1]
        # an interpolated trajectory may pass its stop by round-off: the piston stands on it
        theta, omega = np.clip(states[j][:, 0], *sorted(kinematics.angle_range(kind, params=params))), states[j][:, 1]
        l[i] = kinematics.cylinder_length(kind, theta, params=params)
        dl[i] = kinematics.length_gradient(kind, theta, params=params) * omega
    travel = np.where(cap[:, None], l - cyl.length_min_m, cyl.length_min_m + cyl.stroke_m - l)
    volume = area[:, None] * travel + ch.dead_volume_m3
    rate = np.where(cap[:, None], 1.0, -1.0) * area[:, None] * dl

    def geometry(t: float) -> tuple[np.ndarray, np.ndarray]:
        """Each chamber's volume and its rate at ``t``: the prediction on the grid, linearly."""
        k = min(int(t / GRID_S), grid.size - 2)
        w = (t - grid[k]) / (grid[k + 1] - grid[k])
        return (1.0 - w) * volume[:, k] + w * volume[:, k + 1], (1.0 - w) * rate[:, k] + w * rate[:, k + 1]

    def rhs(t, y, port, draws):
        p, m = y[:len(names)], y[len(names):2 * len(names)]
        V, dV = geometry(t)
        T_ch = p * V / (m * R)
        q_in, q_out = law.port_flows(law.NUMPY, port, p, T_s, T_ch, v.sonic_conductance_m3_s_Pa, v.critical_ratio)
        dp, dm = law.chamber_rates(p, m, V, dV, q_in, q_out, n=n, R=R, T_supply=T_s)
        return np.concatenate([dp, dm, np.where(draws, q_in, 0.0)])

    atol = np.concatenate([np.full(len(names), 1.0), np.full(2 * len(names), 1e-12)])
    switches = sorted({t for times in program.times.values() for t in times if 0.0 < t < t_end} | {0.0, t_end})
    V0, _ = geometry(0.0)
    y = np.concatenate([np.full(len(names), p_atm), p_atm * V0 / (R * T_s), np.zeros(len(names))])
    t_count, drawn_at_count = warmup * layout.step_s, None
    for a, b in zip(switches[:-1], switches[1:]):
        if b - a < 1e-12:
            continue
        levels = np.array([program.level(name, a) for name in names])
        port, draws = np.where(levels > 0.0, levels + p_atm, p_atm), levels > 0.0
        if drawn_at_count is None and a >= t_count - 1e-12:
            drawn_at_count = float(counts @ y[2 * len(names):])
        y = solve_ivp(rhs, (a, b), y, args=(port, draws), method="LSODA", rtol=1e-8, atol=atol).y[:, -1]
    return (float(counts @ y[2 * len(names):]) - drawn_at_count) / steps
