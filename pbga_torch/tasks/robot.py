"""The ``robot`` group of the mdb task: a robot's environment and what the brain knows of
it (:class:`RobotConfig`), which makes the environment and the brain's
:class:`~pbga_torch.mdb.Body`."""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from hydra.utils import get_object, instantiate

from pbga_torch.core.checks import Each, Integer, Maybe, Real, Text, check_settings, setting
from pbga_torch.envs.changes import mirrored_after
from pbga_torch.mdb import Body
from pbga_torch.tasks.settings import ConfigError


@dataclass(frozen=True)
class RobotConfig:
    """A robot: its environment and what the brain knows of it (the ``robot`` group).

    Attributes:
        name: a short name for folders and logs.
        env: the registered gymnasium id.
        perception: dotted path of the observation indices of the world model's
            perception (a slice or a sequence), e.g. ``pbga_torch.envs.hermes.WORLD_MODEL_PERCEPTION``.
        perception_names: a name per perception entry, for figures.
        env_kwargs: the environment's constructor arguments.
        satisfaction: the satisfaction of an observation: a callable, or a Hydra node
            (``_target_``, ``_partial_``) that instantiates to one.
        action_feedback: dotted path of the observation indices that read the action
            back, or None.
        success: the ``info`` key of the task's success, or None.
        success_share: None when ``success`` is an event (reaching the objective), else
            the share of an episode's steps on which it must hold (see
            :class:`~pbga_torch.mdb.Body`).
        circular: dotted path of the perception indices that wrap around, or None.
        proximity: dotted path of the perception indices of range readings, low when
            something is near (see :class:`~pbga_torch.mdb.Body`), or None.
        straight: the ``straight`` baseline's action, in [-1, 1] (full speed ahead, no
            turning).
        hand_controller: the ``hand_controller`` baseline, ``observation -> action`` in
            [-1, 1]: a callable, or a Hydra node that instantiates to one.
        mirrored_steering: iterations after which the robot's steering switches between
            intact and mirrored (:class:`~pbga_torch.envs.changes.MirroredSteering`: it
            turns right when it means left), increasing: ``[200, 400]`` mirrors it for
            iterations 201-400. The brain is told nothing; each evaluation plays the world
            of its iteration, and the baselines play both. Empty: never.
    """

    name: str = setting(rule=Text())
    env: str = setting(rule=Text())
    perception: str = setting(rule=Text())
    perception_names: list[str] = setting(rule=Each(Text()))
    straight: list[float] = setting(rule=Each(Real(-1.0, 1.0)))
    env_kwargs: dict[str, Any] = setting(factory=dict)
    satisfaction: Any = None
    action_feedback: str | None = None
    success: str | None = None
    success_share: float | None = setting(None, Maybe(Real(0.0, 1.0, low_open=True)))
    circular: str | None = None
    proximity: str | None = None
    hand_controller: Any = None
    mirrored_steering: list[int] = setting(factory=list, rule=Each(Integer(low=1), min_length=0, increasing=True))

    def __post_init__(self) -> None:
        check_settings(self)
        for name in ("satisfaction", "hand_controller"):
            if isinstance(getattr(self, name), Mapping):
                try:
                    made = instantiate(getattr(self, name))
                except Exception as error:  # Hydra wraps every failure to import or call the target.
                    raise ValueError(f"RobotConfig.{name}: {error}") from None
                if isinstance(made, functools.partial):
                    # Hydra's partial checks its target policy again on every call, and
                    # these are called on every step and every rollout step; the target
                    # was checked when it was instantiated.
                    made = functools.partial(made.func, *made.args, **made.keywords)
                object.__setattr__(self, name, made)
        if self.env not in gym.registry:
            raise ValueError(f"RobotConfig.env must be a registered gymnasium id, got {self.env!r}")
        if len(self.perception_names) != len(self.perception_indices):
            raise ValueError(
                f"RobotConfig.perception_names must name the {len(self.perception_indices)} perception "
                f"entries, got {list(self.perception_names)}"
            )
        for name in ("satisfaction", "hand_controller"):
            if not callable(getattr(self, name)):
                raise ValueError(f"RobotConfig.{name} must be a callable, got {getattr(self, name)!r}")
        for name in ("action_feedback", "circular", "proximity"):
            if getattr(self, name) is not None:
                _indices(name, getattr(self, name))

    @property
    def perception_indices(self) -> tuple[int, ...]:
        return _indices("perception", self.perception)

    def steering_mirrored(self, done: int) -> bool:
        """The steering is mirrored in the iteration after ``done`` iterations."""
        return mirrored_after(self.mirrored_steering, done)

    def mirrored_spans(self, iterations: int) -> list[tuple[int, int]]:
        """The (after iteration, until iteration) spans of a run of ``iterations`` in which
        the steering is mirrored, e.g. ``[(200, 400)]`` for ``[200, 400]``."""
        switches = [s for s in self.mirrored_steering if s < iterations] + [iterations]
        return list(zip(switches[0:-1:2], switches[1::2]))

    def env_factory(self) -> functools.partial[gym.Env]:
        """A picklable ``() -> environment`` for worker processes (without
        :meth:`make_env`'s checks: call that first)."""
        return functools.partial(_make_registered_env, self.env, dict(self.env_kwargs))

    def make_env(self) -> gym.Env:
        """The environment; a constructor argument it refuses, or a model file it cannot
        find, raises :class:`ConfigError`."""
        try:
            return gym.make(self.env, **self.env_kwargs)
        except (ValueError, TypeError) as error:
            raise ConfigError(f"robot.env_kwargs: {error}") from None
        except FileNotFoundError as error:
            raise ConfigError(f"robot.env: {self.env} cannot load its model file: {error}") from None

    def body(self, env: gym.Env) -> Body:
        feedback = () if self.action_feedback is None else _indices("action_feedback", self.action_feedback)
        circular = () if self.circular is None else _indices("circular", self.circular)
        proximity = () if self.proximity is None else _indices("proximity", self.proximity)
        return Body(
            self.perception_indices,
            int(np.prod(env.action_space.shape)),
            self.satisfaction,
            feedback,
            self.success,
            circular,
            self.success_share,
            proximity,
        )


def _make_registered_env(env_id: str, kwargs: dict[str, Any]) -> gym.Env:
    """``gymnasium.make(env_id, **kwargs)`` with the package's robots registered (in a
    worker process, nothing has imported them yet)."""
    import pbga_torch.envs  # noqa: F401  (registers the robots)

    return gym.make(env_id, **kwargs)


def _indices(name: str, path: str) -> tuple[int, ...]:
    try:
        value = get_object(path)
    except Exception as error:  # Hydra wraps every import failure in its own exception types.
        raise ValueError(f"RobotConfig.{name} must be a dotted path to observation indices, got {path!r}") from error
    if isinstance(value, slice):
        return tuple(range(value.start or 0, value.stop, value.step or 1))
    if isinstance(value, int):
        return (value,)
    return tuple(int(i) for i in value)
