from importlib.resources import files

import gymnasium as gym
import pytest
from gymnasium.utils.env_checker import check_env

import pbga_torch.envs  # noqa: F401  (registers the environments)
from pbga_torch.envs.hermes import HermesEnv
from pbga_torch.envs.pioneer import PioneerEnv

ROBOTS = [
    ("hermes.xml", HermesEnv, "pbga_torch/Hermes-v0", (11,), (1,)),
    ("pioneer.xml", PioneerEnv, "pbga_torch/Pioneer-v0", (22,), (2,)),
]


@pytest.mark.parametrize("model_file, env_class, env_id, observation, action", ROBOTS)
def test_robots_ship_as_package_data_and_pass_the_env_checker(model_file, env_class, env_id, observation, action):
    assert files("pbga_torch.robots").joinpath(model_file).is_file()
    check_env(env_class(max_steps=50), skip_render_check=True)
    env = gym.make(env_id)
    check_env(env.unwrapped)
    assert env.observation_space.shape == observation and env.action_space.shape == action
