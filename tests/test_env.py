"""The Gymnasium environment: it passes Gymnasium's checker, holds every valve for its minimum
action time, and draws friction and trunk mass from its seed."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from phr_sim.env import PhrEnv
from phr_sim.errors import ParameterError
from phr_sim.params import DEFAULT


@pytest.fixture(scope="module")
def env():
    e = PhrEnv(max_time_s=0.5)
    yield e
    e.close()


def test_passes_gymnasium_checker(env):
    check_env(env, skip_render_check=True)


def test_valve_holds_its_minimum_action_time(env):
    """A chamber switched to a supply level refuses to exhaust until min_action_time_s has passed."""
    env.reset(seed=1)
    action = np.zeros(len(env.action_names), dtype=np.int64)
    action[0] = 1
    env.step(action)
    assert env.commands[0] == 1
    back = np.zeros_like(action)
    steps = round(DEFAULT.valve.min_action_time_s / env.control_s)
    for _ in range(steps - 1):
        _, _, _, _, info = env.step(back)
        assert info["held"][0] and env.commands[0] == 1
    _, _, _, _, info = env.step(back)
    assert not info["held"][0] and env.commands[0] == 0


def test_reset_draws_from_the_seed(env):
    """The same seed gives the same friction and mass (and observation); another seed another draw."""
    obs1, info1 = env.reset(seed=7)
    obs2, info2 = env.reset(seed=7)
    _, info3 = env.reset(seed=8)
    assert info1 == info2 and np.array_equal(obs1, obs2)
    assert info3 != info1
    lo, hi = env.friction_range
    assert lo <= info3["friction"] <= hi
    assert env.twin.model.body_mass[env._trunk] == pytest.approx(info3["trunk_mass_kg"])


def test_bad_action_is_refused(env):
    env.reset(seed=0)
    with pytest.raises(ParameterError, match="action out of the action space"):
        env.step(np.full(len(env.action_names), len(env.levels_Pa) + 1))


def test_gait_replays_through_the_env():
    """The example walks the gait forward through the env without a held-back valve request."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("replay_gait_env", Path(__file__).parents[1] / "examples" / "replay_gait_env.py")
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    distance, held = example.replay(1)
    assert held == 0 and distance > 0.1
