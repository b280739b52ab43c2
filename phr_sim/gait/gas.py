"""The gas a gait's valve program draws by the optimiser's model, for the twin's count to be
checked against (issue 15: ``gas_predicted``).

Every chamber of the robot (six legs, thigh and knee cylinders, cap and rod) under the program's
commands (:func:`phr_sim.gait.layout.gait_program`), its piston where the optimiser's prediction
puts its joint (:func:`phr_sim.gait.layout.gait_prediction`: each stage's trajectory in its window,
at rest on its stop after it), evolved by the chamber law the twin and the optimiser share
(:mod:`phr_sim.robot.chamber_law`, numpy). The stages' own gas is in it, and so is what the
stages' programs leave out: the holds (a landing knee charged to its holding pressure) and the
fills that go on after an action's end. A command of 0 vents the chamber; it draws nothing.

:func:`predicted_gas_by_step` counts each step of a walk from a start: ``"atmosphere"`` (every
chamber vented) or ``"home"``, the chamber pressures of the twin's home keyframe
(:func:`phr_sim.robot.statics.holding_pressures`, at the supply temperature), as ``phr run``'s
gait replay starts. The prediction's pose at ``t = 0`` is the optimiser's: the first step's
swinging tripod stands at home with its thighs extended, where the prediction puts them retracted,
ready for their swing. So a chamber starts with the gas the twin's holds at home (the home
pressure in the home pose's volume, :func:`phr_sim.robot.kinematics.home_lengths`), in the
prediction's volume: the gas is what the two share, not the pressure (a thigh rod the prediction
opens wider starts below atmosphere and draws air, not supply gas; on the closed-gait design the
first step's count came 4.4 % short of the twin's this way, 8.7 % short at the home pressure).
:func:`predicted_gas_per_step` is a steady step's count: the program from ``warmup`` steps on,
per step, from atmosphere.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from phr_sim.errors import ParameterError
from phr_sim.gait.layout import GaitLayout, gait_prediction, gait_program
from phr_sim.params import DEFAULT, Params
from phr_sim.robot import chamber_law as law
from phr_sim.robot import kinematics
from phr_sim.robot.actions import CHAMBERS, JOINTS, LEGS, TRIPOD_A
from phr_sim.robot.statics import holding_pressures

#: The prediction's joint states are read on this grid (s) and interpolated linearly between.
GRID_S = 5e-4

#: Where a count's chambers start (module docstring).
STARTS = ("atmosphere", "home")


def predicted_gas_per_step(results, layout: GaitLayout, *, params: Params = DEFAULT, warmup: int = 2,
                           steps: int = 2, group: bool = True) -> float:
    """Gas (kg) the program of ``layout`` draws per step by the optimiser's model (module
    docstring): ``warmup + steps`` steps simulated from atmosphere, the last ``steps`` counted."""
    by_step = predicted_gas_by_step(results, layout, params=params, steps=warmup + steps, group=group)
    return float(np.sum(by_step[warmup:])) / steps


#: How many steps :func:`predicted_gas_kg` simulates (``phr run``'s four, exactly): the program
#: repeats step by step, and from the second step on each draws what the others do to within
#: 0.3 % (the paper's robot 1e-6, the closed-gait design 0.3 %: its chambers settle slowly;
#: ``tests/gait/test_gas.py``), so a later step is counted as the last simulated one, where
#: simulating it would cost some 0.36 s a step.
SIMULATED_STEPS = 4


def predicted_gas_kg(results, layout: GaitLayout, *, params: Params = DEFAULT, steps: int,
                     start: str = "atmosphere", group: bool = True) -> float:
    """Gas (kg) the program of ``layout`` draws over ``steps`` steps by the optimiser's model from
    ``start`` (:func:`predicted_gas_by_step`): the first :data:`SIMULATED_STEPS` simulated, each
    step after them counted as the last simulated one."""
    by_step = predicted_gas_by_step(results, layout, params=params, steps=min(steps, SIMULATED_STEPS), start=start,
                                    group=group)
    return float(np.sum(by_step) + (steps - len(by_step)) * by_step[-1])


def predicted_gas_by_step(results, layout: GaitLayout, *, params: Params = DEFAULT, steps: int,
                          start: str = "atmosphere", group: bool = True) -> np.ndarray:
    """Gas (kg) the program of ``layout`` draws in each of the first ``steps`` steps by the
    optimiser's model (module docstring), its chambers starting from ``start`` (:data:`STARTS`).
    ``group``: chambers under the same commands whose joints move alike are simulated once
    (``False``: each of the 24 on its own, three times slower, the same count)."""
    if start not in STARTS:
        raise ParameterError("unknown start of the gas count", value=start, allowed=", ".join(STARTS))
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
        raise ParameterError("steps out of range", value=steps, allowed="a whole number >= 1")
    program = gait_program(layout, steps, params=params)
    predict = gait_prediction(results, layout, params=params)
    p_start = holding_pressures(params=params) if start == "home" else {}
    # chambers under the same commands whose joints the prediction moves alike (a tripod's legs)
    # are one chamber counted as often
    groups: dict[tuple, list[str]] = {}
    for leg in LEGS:
        for joint in JOINTS:
            for side in CHAMBERS:
                name = f"{leg}_{joint}_{side}"
                key = (leg in TRIPOD_A if group else leg, joint, side, p_start.get(name, 0.0),
                       tuple(program.times.get(name, ())), tuple(program.levels.get(name, ())))
                groups.setdefault(key, []).append(name)
    names = [members[0] for members in groups.values()]
    counts = np.array([len(members) for members in groups.values()], dtype=float)
    joints = [n.rsplit("_", 1)[0] for n in names]
    cap = np.array([n.endswith("_cap") for n in names])
    cyl, sup, ch, v = params.cylinder, params.supply, params.chamber, params.valve
    area = np.where(cap, cyl.area_m2("cap"), cyl.area_m2("rod"))
    p_atm, R, T_s, n = sup.atmosphere_Pa, sup.gas_constant_J_kg_K, sup.temperature_K, ch.polytropic_index

    t_end = steps * layout.step_s
    grid = np.linspace(0.0, t_end, int(np.ceil(t_end / GRID_S)) + 1)
    states = predict.many(grid)
    l, dl = np.empty((len(names), grid.size)), np.empty((len(names), grid.size))
    for i, j in enumerate(joints):
        kind = j.split("_")[1]
        # an interpolated trajectory may pass its stop by round-off: the piston stands on it
        theta, omega = np.clip(states[j][:, 0], *sorted(kinematics.angle_range(kind, params=params))), states[j][:, 1]
        l[i] = kinematics.cylinder_length(kind, theta, params=params)
        dl[i] = kinematics.length_gradient(kind, theta, params=params) * omega
    def volumes(lengths: np.ndarray) -> np.ndarray:
        """Each chamber's volume at its cylinder's ``lengths`` (chambers x times)."""
        travel = law.piston_travel(lengths, cyl.length_min_m, cyl.length_max_m, cap[:, None])
        return law.chamber_volume(area[:, None], travel, ch.dead_volume_m3)

    volume = volumes(l)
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
    # every step's end is a switch instant: the count is read there
    ends = {k * layout.step_s for k in range(1, steps)}
    switches = sorted({t for times in program.times.values() for t in times if 0.0 < t < t_end} | ends | {0.0, t_end})
    V0, _ = geometry(0.0)
    p0 = p_atm + np.array([p_start.get(name, 0.0) for name in names])
    V_home = V0
    if start == "home":  # the twin's gas at home, in the prediction's volume
        l_thigh, l_shank = kinematics.home_lengths(params=params)
        V_home = volumes(np.array([[l_thigh if j.endswith("thigh") else l_shank] for j in joints]))[:, 0]
    m0 = p0 * V_home / (R * T_s)
    y = np.concatenate([m0 * R * T_s / V0, m0, np.zeros(len(names))])
    drawn = [0.0]  # the gas drawn by the end of each step
    for a, b in zip(switches[:-1], switches[1:]):
        if b - a >= 1e-12:
            levels = np.array([program.level(name, a) for name in names])
            port, draws = np.where(levels > 0.0, levels + p_atm, p_atm), levels > 0.0
            y = solve_ivp(rhs, (a, b), y, args=(port, draws), method="LSODA", rtol=1e-8, atol=atol).y[:, -1]
        if len(drawn) <= steps and b >= len(drawn) * layout.step_s - 1e-9:
            drawn.append(float(counts @ y[2 * len(names):]))
    return np.diff(drawn)
