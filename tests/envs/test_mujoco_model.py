"""What every MuJoCo robot shares: its state saved and restored exactly, and its faults."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import pbga_torch.envs  # noqa: F401  (registers the environments)

ROBOTS = ["pbga_torch/Hermes-v0", "pbga_torch/Pioneer-v0"]


@pytest.mark.parametrize("env_id", ROBOTS)
def test_a_restored_state_continues_bit_for_bit(env_id):
    first = gym.make(env_id)
    first.reset(seed=3)
    actions = np.random.default_rng(0).uniform(-1, 1, (12, *first.action_space.shape)).astype(np.float32)
    for action in actions[:4]:
        first.step(action)
    state = first.unwrapped.get_state()
    second = gym.make(env_id)
    second.reset(seed=99)  # another episode: the state must win
    second.unwrapped.set_state(state)
    for action in actions[4:]:
        a, b = first.step(action), second.step(action)
        assert np.array_equal(a[0], b[0]) and a[1:4] == b[1:4]
    assert np.array_equal(first.reset()[0], second.reset()[0])  # the generator was restored too


@pytest.mark.parametrize("env_id", ROBOTS)
def test_holding_a_control_steps_bit_for_bit_as_the_loop_does(env_id):
    env = gym.make(env_id).unwrapped
    env.reset(seed=5)
    env.step(np.full(env.action_space.shape, 0.5, np.float32))
    sim, state = env.sim, env.get_state()
    low, high = sim.model.actuator_ctrlrange.T
    control = np.random.default_rng(1).uniform(low, high)
    sim.simulate(np.broadcast_to(control, (37, sim.model.nu)))
    looped, looped_sensors = env.get_state()["physics"], sim.data.sensordata.copy()
    env.set_state(state)
    sim.hold(control, 37)
    assert np.array_equal(env.get_state()["physics"], looped)
    assert np.array_equal(sim.data.sensordata, looped_sensors)


@pytest.mark.parametrize("env_id", ROBOTS)
def test_a_healthy_step_reports_no_fault_and_a_corrupted_one_ends_the_episode(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(env.action_space.shape, np.float32))
    assert info["fault"] is None
    env.unwrapped.sim.data.qvel[:] = np.nan
    _, _, terminated, _, info = env.step(np.zeros(env.action_space.shape, np.float32))
    # MuJoCo resets a diverging simulation itself, and says so in its warnings.
    assert terminated and info["fault"] == "simulator: MuJoCo warned of divergence (bad qacc, qpos or qvel)"


@pytest.mark.parametrize(
    ("value", "reason"), [(np.nan, "simulator: NaN or infinite state"), (1e6, "simulator: exploding state")]
)
def test_a_state_mujoco_has_not_caught_yet_is_a_fault(value, reason):
    env = gym.make("pbga_torch/Hermes-v0")
    env.reset(seed=0)
    env.unwrapped.sim.data.qvel[0] = value
    assert env.unwrapped.physics_fault().startswith(reason)
