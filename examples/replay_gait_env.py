"""Replay the optimised tripod gait's valve program through :class:`phr_sim.env.PhrEnv`.

    MUJOCO_GL=egl python examples/replay_gait_env.py [--steps 4]

At every control step each chamber is given the command :func:`phr_sim.gait.layout.gait_program`
holds at that instant (the env's supply levels are the program's own: the valve levels and the
stance knees' holding pressures). Prints the distance walked beside the one of
:func:`phr_sim.twin.walk.gait_replay`, which applies the same program between frames.
"""

from __future__ import annotations

import argparse

import numpy as np

from phr_sim.env import PhrEnv
from phr_sim.gait.layout import gait_layout, gait_program
from phr_sim.optimal.stages import optimise_gait
from phr_sim.params import DEFAULT
from phr_sim.pneumatics.program import Program
from phr_sim.twin import walk


def program_levels(program: Program) -> tuple[float, ...]:
    """Every supply level (gauge Pa) the program commands, exhaust left out."""
    return tuple(sorted({float(x) for levels in program.levels.values() for x in levels if x > 0.0}))


def replay(steps: int = 4, *, seed: int = 0) -> tuple[float, int]:
    """Walk ``steps`` steps of the gait in the env (friction and mass drawn from ``seed``):
    the trunk's forward travel (m) and how many valve requests the env held back."""
    results = optimise_gait(DEFAULT)
    layout = gait_layout(results, params=DEFAULT)
    program = gait_program(layout, steps, params=DEFAULT)
    levels = program_levels(program)
    env = PhrEnv(levels_Pa=levels, max_time_s=steps * layout.step_s, friction_range=(DEFAULT.foot.friction,) * 2,
                 mass_scale_range=(1.0, 1.0))
    env.reset(seed=seed)
    distance, held, done = 0.0, 0, False
    while not done:
        want = [program.level(name, env.t) for name in env.action_names]
        action = np.array([0 if p == 0.0 else 1 + levels.index(float(p)) for p in want])
        _, reward, terminated, truncated, info = env.step(action)
        distance += reward
        held += int(np.sum(info["held"]))
        done = terminated or truncated
    env.close()
    return distance, held


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4)
    args = parser.parse_args()
    distance, held = replay(args.steps)
    g = walk.gait_replay(optimise_gait(DEFAULT), args.steps, params=DEFAULT)
    print(f"env: {distance:.3f} m in {args.steps} steps ({held} valve requests held back); "
          f"gait_replay: {g.distance_m:.3f} m")


if __name__ == "__main__":
    main()
