"""The current strategy on fresh episodes (:func:`evaluate`) and the world model's
predictions along a trajectory (:func:`trace`)."""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch

from pbga_torch.mdb.body import Robot
from pbga_torch.mdb.brain import MDB


@dataclass(frozen=True)
class Evaluation:
    """The current strategy on fresh episodes, without exploration.

    Attributes:
        iteration: iterations done when it was evaluated.
        success: share of episodes whose success event happened within the step budget
            (None when the body has no success event).
        satisfaction: mean satisfaction over all steps of all episodes.
        steps: mean steps per episode.
    """

    iteration: int
    success: float | None
    satisfaction: float
    steps: float


def evaluate(brain: MDB, env: gym.Env, episodes: int, max_steps: int, seed: int) -> Evaluation:
    """Run the current strategy greedily for ``episodes`` episodes of at most ``max_steps``
    steps; episode k starts from ``env.reset(seed=seed + k)``, so every evaluation with the
    same seed meets the same start poses and objectives."""
    successes, satisfactions, lengths = [], [], []
    for episode in range(episodes):
        robot = Robot(env, brain.body, seed + episode)
        succeeded = False
        for steps in range(1, max_steps + 1):  # noqa: B007  (after the loop: the episode length)
            transition = robot.step(brain.act(robot.perception, explore=False))
            if transition.usable:  # a simulator fault or a bad reading ends the episode unscored
                satisfactions.append(transition.satisfaction)
            succeeded = succeeded or transition.success
            if transition.episode_end:
                break
        successes.append(succeeded)
        lengths.append(steps)
    return Evaluation(
        brain.iterations,
        float(np.mean(successes)) if brain.body.success else None,
        float(np.mean(satisfactions)),
        float(np.mean(lengths)),
    )


@dataclass(frozen=True)
class Trace:
    """A trajectory of the current strategy with the world model's one-step predictions.

    Attributes:
        times: ``[T]`` simulated seconds.
        perceptions: ``[T, n_p]`` the simulated next perceptions.
        predictions: ``[T, n_p]`` what the world model predicted for them.
    """

    times: np.ndarray
    perceptions: np.ndarray
    predictions: np.ndarray

    @property
    def errors(self) -> np.ndarray:
        """``[n_p]`` mean squared error of the predictions per output."""
        return ((self.predictions - self.perceptions) ** 2).mean(0)


def trace(brain: MDB, robot: Robot, steps: int) -> Trace:
    """Drive ``robot`` ``steps`` periods with the current strategy (exploring as the brain
    does now, so the trajectory is not only the greedy one) and predict every next
    perception with the current world model; nothing is remembered. A step that ends in a
    simulator fault or a bad reading has nothing to compare and is left out."""
    model = brain.world_models.world_model()
    inputs, perceptions = [], []
    for _ in range(steps):
        transition = robot.step(brain.act(robot.perception))
        if transition.usable:
            inputs.append(np.concatenate([transition.perception, transition.unit_action]))
            perceptions.append(transition.next_perception)
    with torch.no_grad():
        x = torch.as_tensor(np.array(inputs), dtype=brain.memory.inputs.dtype, device=brain.device)
        predictions = model(x).cpu().numpy()
    return Trace(
        robot.period * np.arange(1, len(inputs) + 1),
        np.array(perceptions, dtype=np.float64),
        predictions.astype(np.float64),
    )
