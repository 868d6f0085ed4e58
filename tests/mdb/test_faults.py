"""Simulator faults and bad readings never reach the memory; they are counted."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

import pbga_torch as pb
import pbga_torch.envs
from pbga_torch.envs import hermes
from pbga_torch.mdb import MDB, Body, MDBConfig, Robot
from pbga_torch.mdb.body import bad_reading
from tests.mdb.test_brain import LineRobot, line_satisfaction

SMALL = pb.PBGAConfig(population=30, refinement_steps=0)  # unrefined, like the online set the app runs
TINY = dict(iterations=5, start_perceptions=4, horizon=2, generations_per_iteration=1)


class GlitchyLine(LineRobot):
    """The line robot whose sensor reads NaN at the steps in ``glitches`` (and 1.5 at
    those in ``out_of_range``)."""

    def __init__(self, glitches=(), out_of_range=()):
        self.glitches, self.out_of_range, self.count = set(glitches), set(out_of_range), 0

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        self.count += 1
        if self.count in self.glitches:
            obs = np.array([np.nan], dtype=np.float32)
        if self.count in self.out_of_range:
            obs = np.array([1.5], dtype=np.float32)
        return obs, reward, terminated, truncated, info


LINE_BODY = Body((0,), 1, line_satisfaction, success="reached")


def test_bad_reading_names_what_is_wrong():
    space = gym.spaces.Box(0.0, 1.0, (3,), np.float32)
    assert bad_reading(np.array([0.2, 0.5, 1.0]), space) is None
    assert (
        bad_reading(np.array([0.2, np.inf, np.nan]), space)
        == "sensor: non-finite reading at observation indices [1, 2]"
    )
    assert "outside the observation space at indices [0]" in bad_reading(np.array([-0.3, 0.5, 1.0]), space)


def test_bad_readings_are_refused_counted_and_the_episode_reset(caplog):
    brain = MDB(LINE_BODY, 1, MDBConfig(**TINY), SMALL, seed=0)
    robot = Robot(GlitchyLine(glitches={2}, out_of_range={4}), LINE_BODY, seed=0)
    for _ in range(5):
        brain.iterate(robot)
    assert brain.bad_readings == 2 and brain.faults == 0
    assert len(brain.memory) == 5  # one usable pair per iteration; the two bad steps were retried
    assert torch.isfinite(brain.memory.targets).all() and (brain.memory.targets <= 1).all()
    assert "sensor: non-finite reading" in caplog.text and "sensor: reading outside" in caplog.text


def test_bad_readings_stop_the_run_when_configured():
    brain = MDB(LINE_BODY, 1, MDBConfig(**TINY, bad_readings="error"), SMALL, seed=0)
    robot = Robot(GlitchyLine(glitches={2}), LINE_BODY, seed=0)
    brain.iterate(robot)
    with pytest.raises(ValueError, match=r"iteration 2: sensor: non-finite reading .* \(mdb.bad_readings=error\)"):
        brain.iterate(robot)
    assert len(brain.memory) == 1


def hermes_robot(seed: int = 0) -> tuple[gym.Env, Robot, Body]:
    env = gym.make("pbga_torch/Hermes-v0")
    body = Body((0, 1), 1, hermes.satisfaction, circular=(1,), success="reached")
    return env, Robot(env, body, seed), body


@pytest.mark.parametrize(
    ("corrupt", "reason"),
    [
        # MuJoCo catches these two itself (it resets the data and warns of divergence).
        (lambda data: data.qvel.__setitem__(0, np.nan), "MuJoCo warned of divergence"),
        (lambda data: data.qvel.__setitem__(0, 1e6), "MuJoCo warned of divergence"),
        (lambda data: data.qpos.__setitem__(slice(3, 7), [0.0, 1.0, 0.0, 0.0]), "flipped over"),
    ],
)
def test_an_injected_simulator_fault_is_detected_counted_and_stores_nothing(corrupt, reason, caplog):
    env, robot, body = hermes_robot()
    brain = MDB(body, 8, MDBConfig(**TINY), SMALL, seed=0)
    brain.iterate(robot)
    corrupt(env.unwrapped.sim.data)
    brain.iterate(robot)
    assert brain.faults == 1 and len(brain.memory) == 2
    assert torch.isfinite(brain.memory.inputs).all() and torch.isfinite(brain.memory.targets).all()
    assert reason in caplog.text
    brain.iterate(robot)  # the reset episode goes on normally
    assert brain.faults == 1 and len(brain.memory) == 3


def test_an_environment_that_only_fails_stops_the_iteration_with_a_clear_error():
    brain = MDB(LINE_BODY, 1, MDBConfig(**TINY), SMALL, seed=0)
    robot = Robot(GlitchyLine(glitches=range(1, 100)), LINE_BODY, seed=0)
    with pytest.raises(RuntimeError, match="no usable action-perception pair in 10 steps"):
        brain.iterate(robot)
