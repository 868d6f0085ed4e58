"""Changes of a robot's body mid-run (pbga_torch/envs/changes.py)."""

from __future__ import annotations

import numpy as np

from pbga_torch.envs.changes import STEERING, MirroredSteering
from pbga_torch.envs.hermes import HermesEnv
from pbga_torch.envs.pioneer import PioneerEnv


def yaw_change(env: MirroredSteering, turn: float, steps: int = 4) -> float:
    env.reset(seed=0, options={"pose": (0.0, 0.0, 0.0), "objective": (1.0, 1.0)})
    start = env.unwrapped.sim.pose()[2]
    for _ in range(steps):
        env.step(np.array([turn]))
    return float(np.angle(np.exp(1j * (env.unwrapped.sim.pose()[2] - start))))


def test_mirrored_steering_turns_the_other_way_only_while_set():
    env = MirroredSteering(HermesEnv(obstacles=False), 0)
    assert yaw_change(env, 1.0) > 0.3  # +1 turns left (counter-clockwise)
    env.mirrored = True
    assert yaw_change(env, 1.0) < -0.3
    assert env.action(np.array([0.25, 0.5]))[0] == -0.25 and env.action(np.array([0.25, 0.5]))[1] == 0.5
    env.mirrored = False
    action = np.array([0.25])
    assert env.action(action) is action


def test_the_steering_is_the_last_action():
    env = MirroredSteering(PioneerEnv(), STEERING)
    env.mirrored = True
    assert env.action(np.array([0.5, 0.25])).tolist() == [0.5, -0.25]  # Pioneer: the angular speed
