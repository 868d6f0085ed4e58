"""What the brain knows of its robot, and the robot acting in its environment.

Every network output is a sigmoid, so actions travel in the unit interval: a unit action
``u`` in [0, 1] is the action ``2 u - 1`` in [-1, 1] (:func:`unit_to_action`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from pbga_torch.core.checks import Real

#: ``satisfaction(observations [..., obs_dim]) -> [...]`` in [0, 1] (numpy or torch in, array-like out).
Satisfaction = Callable[[np.ndarray], np.ndarray]


def action_to_unit(action: np.ndarray) -> np.ndarray:
    """Actions in [-1, 1] to the [0, 1] range of sigmoid networks (clipped), same shape."""
    return np.clip((np.asarray(action, dtype=np.float64) + 1.0) / 2.0, 0.0, 1.0)


def unit_to_action(unit: np.ndarray) -> np.ndarray:
    """Network outputs in [0, 1] to actions in [-1, 1] (clipped), same shape."""
    return np.clip(2.0 * np.asarray(unit, dtype=np.float64) - 1.0, -1.0, 1.0)


@dataclass(frozen=True)
class Body:
    """What the brain knows of its robot's observations.

    Attributes:
        perception: observation indices the world model takes and predicts, ``[n_p]``.
        n_actions: width of the action, each in [-1, 1].
        satisfaction: the robot's satisfaction of an observation.
        action_feedback: observation indices that read the action back (Pioneer's
            measured speeds); a predicted observation holds the unit action there.
        success: the ``info`` key of the task's success (None: the task has none).
        success_share: None: the key is an event, and the task is done when it happens
            (Hermes reaching the objective). A share in (0, 1]: the key is a condition
            that an episode must keep on at least that share of its steps, without a
            collision (Pioneer keeping the followed wall in range).
        circular: perception indices whose values wrap around, 0 meeting 1 (Hermes's
            angle to the objective).
        proximity: perception indices of range readings, low when something is near
            (Hermes's IR entries, Pioneer's virtual sensors): the start perceptions of
            the strategies' rollouts oversample those near something
            (``MDBConfig.near_starts``).
    """

    perception: tuple[int, ...]
    n_actions: int
    satisfaction: Satisfaction
    action_feedback: tuple[int, ...] = ()
    success: str | None = None
    circular: tuple[int, ...] = ()
    success_share: float | None = None
    proximity: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        for name in ("perception", "action_feedback", "circular", "proximity"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        if self.action_feedback and len(self.action_feedback) != self.n_actions:
            raise ValueError(
                f"Body.action_feedback must name one observation index per action "
                f"({self.n_actions}), got {list(self.action_feedback)}"
            )
        if self.success_share is not None:
            Real(0.0, 1.0, low_open=True).check("Body.success_share", self.success_share)
        for name in ("circular", "proximity"):
            if not set(getattr(self, name)) <= set(self.perception):
                raise ValueError(
                    f"Body.{name} must be perception indices {list(self.perception)}, got {list(getattr(self, name))}"
                )

    def continued(self, perception: np.ndarray, next_perception: np.ndarray) -> np.ndarray:
        """``next_perception`` ``[n_p]`` with each circular entry moved on from ``perception``
        by the short way round and clipped to [0, 1]: a turn across the wrap reads as a
        step to the edge, not as a jump to the other end, which no smooth world model fits
        (both edges mean the same direction, so the satisfaction does not change)."""
        columns = [self.perception.index(i) for i in self.circular]
        continued = next_perception.copy()
        step = (next_perception[columns] - perception[columns] + 0.5) % 1.0 - 0.5
        continued[columns] = np.clip(perception[columns] + step, 0.0, 1.0)
        return continued

    @property
    def n_perceptions(self) -> int:
        return len(self.perception)

    @property
    def arrives(self) -> bool:
        """The task's success is an event that ends an episode (reaching the objective)."""
        return self.success is not None and self.success_share is None

    def predicted_satisfaction(self, perception: torch.Tensor, unit_action: torch.Tensor, obs_dim: int) -> torch.Tensor:
        """Satisfaction of the observations that predicted perceptions stand for.

        Args:
            perception: ``[N, n_p]`` predicted perceptions.
            unit_action: ``[N, n_actions]`` the unit actions that led there.
            obs_dim: width of a whole observation.

        Returns:
            ``[N]`` on the perception's device and dtype.
        """
        observation = np.zeros((perception.shape[0], obs_dim), dtype=np.float64)
        observation[:, list(self.perception)] = perception.cpu().numpy()
        if self.action_feedback:
            observation[:, list(self.action_feedback)] = unit_action.cpu().numpy()
        return torch.as_tensor(
            np.asarray(self.satisfaction(observation)), dtype=perception.dtype, device=perception.device
        )


@dataclass(frozen=True)
class Transition:
    """One interaction period as the brain sees it.

    Attributes:
        perception: ``[n_p]`` before the action.
        unit_action: ``[n_actions]`` the action taken, in [0, 1].
        next_perception: ``[n_p]`` after it.
        satisfaction: of the observation after it.
        episode_end: the episode terminated or was truncated after this step.
        success: the body's success key was true at this step.
        collision: the robot touched a wall or an obstacle (``info["collision"]``); its
            satisfaction is then 0, whatever the observation says, so that a crash is an
            experience the brain learns to avoid.
        position: where the robot was after the step, (x, y) m (``info["position"]``;
            None when the environment does not say), for path figures.
        fault: why the simulation failed at this step (``info["fault"]``), or None.
        bad_reading: what was wrong with the observation (NaN, inf, or outside the
            observation space), or None. A transition with either is not a pair to learn
            from, and the episode was reset.
    """

    perception: np.ndarray
    unit_action: np.ndarray
    next_perception: np.ndarray
    satisfaction: float
    episode_end: bool
    success: bool
    collision: bool = False
    position: tuple[float, float] | None = None
    fault: str | None = None
    bad_reading: str | None = None

    @property
    def usable(self) -> bool:
        """Neither a simulator fault nor a bad reading."""
        return self.fault is None and self.bad_reading is None


def bad_reading(observation: np.ndarray, space: gym.spaces.Box) -> str | None:
    """What is wrong with an observation, or None: entries that are not finite, or lie
    outside ``space`` (beyond a float32 rounding of its bounds)."""
    observation = np.asarray(observation, dtype=np.float64)
    where = np.flatnonzero(~np.isfinite(observation))
    if len(where):
        return f"sensor: non-finite reading at observation indices {where.tolist()[:8]}"
    tolerance = 1e-6
    outside = np.flatnonzero((observation < space.low - tolerance) | (observation > space.high + tolerance))
    if len(outside):
        return f"sensor: reading outside the observation space at indices {outside.tolist()[:8]}"
    return None


class Robot:
    """A body in its environment: keeps the current observation, resets ended episodes.

    Args:
        env: a gymnasium environment with actions in [-1, 1] and observations in [0, 1].
        body: what the brain knows of it.
        seed: seed of the first reset; later resets continue the environment's generator.
        episode_steps: reset the environment after this many steps of one episode, the
            last one's transition marked as an episode end (None: only when the
            environment ends it).
    """

    def __init__(self, env: gym.Env, body: Body, seed: int, episode_steps: int | None = None) -> None:
        self.env = env
        self.body = body
        self.episode_steps = episode_steps
        #: steps of the current episode
        self.steps = 0
        self.observation, _ = env.reset(seed=seed)
        #: simulated seconds per interaction period
        self.period = float(env.unwrapped.period)

    def state_dict(self) -> dict[str, Any]:
        """The current observation and the environment's state (its ``get_state()``,
        as :class:`~pbga_torch.envs.mujoco_model.RobotEnv` has), to resume exactly; as
        plain data: numpy arrays as tensors of the same dtype, numpy scalars as numbers."""
        return arrays_to_tensors(
            {"observation": self.observation.copy(), "env": self.env.unwrapped.get_state(), "steps": self.steps}
        )

    def load_state_dict(self, state: dict[str, Any]) -> None:
        state = tensors_to_arrays(state)
        self.env.unwrapped.set_state(state["env"])
        self.observation = np.array(state["observation"])
        self.steps = int(state["steps"])

    @property
    def perception(self) -> np.ndarray:
        """``[n_p]`` the current perception."""
        return self.observation[list(self.body.perception)]

    def step(self, unit_action: np.ndarray) -> Transition:
        """Act for one interaction period with ``unit_action`` ``[n_actions]`` in [0, 1].

        A collision (``info["collision"]``) scores satisfaction 0. A simulator fault
        (``info["fault"]``) or a bad reading (:func:`bad_reading`) ends
        the episode: the environment is reset and the transition says why, with a NaN
        satisfaction, so that nothing broken is learnt from it."""
        perception = self.perception
        observation, _, terminated, truncated, info = self.env.step(unit_to_action(unit_action).astype(np.float32))
        fault = info.get("fault")
        reading = None if fault is not None else bad_reading(observation, self.env.observation_space)
        if fault is not None or reading is not None:
            self.observation, _ = self.env.reset()
            self.steps = 0
            return Transition(
                perception,
                unit_action,
                perception,
                float("nan"),
                episode_end=True,
                success=False,
                position=info.get("position"),
                fault=fault,
                bad_reading=reading,
            )
        collision = bool(info.get("collision", False))
        satisfaction = 0.0 if collision else float(np.asarray(self.body.satisfaction(observation)))
        success = bool(info.get(self.body.success, False)) if self.body.success else False
        self.observation = observation
        self.steps += 1
        ended = terminated or truncated or self.steps == self.episode_steps
        if ended:
            self.observation, _ = self.env.reset()
            self.steps = 0
        return Transition(
            perception,
            unit_action,
            observation[list(self.body.perception)],
            satisfaction,
            ended,
            success,
            collision=collision,
            position=info.get("position"),
        )


def arrays_to_tensors(value: Any) -> Any:
    """``value`` with every numpy array (in dicts, lists and tuples) a tensor of the same
    dtype and values, and every numpy scalar a Python number: plain data for a checkpoint."""
    if isinstance(value, np.ndarray):
        return torch.from_numpy(value.copy())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {key: arrays_to_tensors(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(arrays_to_tensors(item) for item in value)
    return value


def tensors_to_arrays(value: Any) -> Any:
    """The inverse of :func:`arrays_to_tensors`: every tensor a numpy array."""
    if isinstance(value, torch.Tensor):
        return value.numpy()
    if isinstance(value, dict):
        return {key: tensors_to_arrays(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(tensors_to_arrays(item) for item in value)
    return value
