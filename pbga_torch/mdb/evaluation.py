"""Policies scored on fixed episodes (:func:`evaluate`), the baselines set beside the
MDB's strategy (:func:`baseline_policies`), and the world model's predictions along a
trajectory (:func:`trace`).

An evaluation episode always counts ``max_steps`` interaction periods, so that no policy
gains by ending its episodes early:

- every step scores the satisfaction reached after it;
- a collision (``info["collision"]``) scores 0 (see :meth:`Robot.step`), ends the episode
  as a failure, and its remaining steps score 0;
- a simulator fault or a bad reading ends the episode the same way, and is counted apart;
- reaching the objective (a success event, ``Body.success_share`` None) ends the episode
  as a success, and its remaining steps score the satisfaction at the objective;
- with ``Body.success_share``, success is completing all ``max_steps`` steps without a
  collision and with the success key true on at least that share of them (Pioneer: the
  followed wall in range).

Episode k of every evaluation starts from ``env.reset(seed=seed + k)``, so the MDB at
every iteration and every baseline meet the same start poses and objectives.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch

from pbga_torch.mdb.body import Body, Robot, action_to_unit
from pbga_torch.mdb.brain import MDB

#: ``observation [obs_dim] -> unit action [n_actions]`` in [0, 1].
Policy = Callable[[np.ndarray], np.ndarray]
#: ``episode index -> the policy that plays it`` (a fresh one per episode, so that a
#: policy with state, such as a seeded random one, plays each episode the same way).
PolicyFactory = Callable[[int], Policy]
#: The baselines every evaluation is set beside, in report order.
BASELINES = ("random", "straight", "hand_controller")
#: Two-sided normal quantile of the 95% intervals.
Z95 = 1.959963984540054
#: How an episode ended, first match: success, collision, fault (else "timeout").
OUTCOMES = ("success", "collision", "fault")
#: Resamples of the bootstrap interval of the mean satisfaction (fixed generator).
BOOTSTRAP_RESAMPLES = 2000


@dataclass(frozen=True)
class Episode:
    """One evaluation episode.

    Attributes:
        success: the episode succeeded (see the module docstring).
        satisfaction: mean score over the ``max_steps`` steps.
        collision: it ended in a collision.
        fault: it ended in a simulator fault or a bad reading.
        steps: steps taken before it ended (``max_steps`` if it ran them all).
    """

    success: bool
    satisfaction: float
    collision: bool
    fault: bool
    steps: int


@dataclass(frozen=True)
class Evaluation:
    """A policy on the same fixed episodes, with 95% intervals.

    Attributes:
        iteration: iterations of the MDB done when it was evaluated (None: a baseline).
        episodes: how many episodes.
        success: share of successful episodes (None when the body has no success key).
        satisfaction: mean episode score.
        collisions: episodes that ended in a collision.
        steps: mean steps taken per episode.
        faults: episodes ended by a simulator fault or a bad reading.
        success_interval: Wilson 95% interval of ``success`` (None with it).
        satisfaction_interval: percentile-bootstrap 95% interval of ``satisfaction``.
    """

    iteration: int | None
    episodes: int
    success: float | None
    satisfaction: float
    collisions: int
    steps: float
    faults: int
    success_interval: tuple[float, float] | None
    satisfaction_interval: tuple[float, float]

    @classmethod
    def of(cls, episodes: Sequence[Episode], iteration: int | None, has_success: bool) -> Evaluation:
        scores = np.array([e.satisfaction for e in episodes])
        successes = sum(e.success for e in episodes)
        return cls(
            iteration,
            len(episodes),
            successes / len(episodes) if has_success else None,
            float(scores.mean()),
            sum(e.collision for e in episodes),
            float(np.mean([e.steps for e in episodes])),
            sum(e.fault for e in episodes),
            wilson_interval(successes, len(episodes)) if has_success else None,
            bootstrap_interval(scores),
        )


def wilson_interval(successes: int, trials: int) -> tuple[float, float]:
    """The Wilson score 95% interval of a success share ``successes / trials``."""
    share, z2 = successes / trials, Z95**2
    centre = (share + z2 / (2 * trials)) / (1 + z2 / trials)
    half = Z95 * np.sqrt(share * (1 - share) / trials + z2 / (4 * trials**2)) / (1 + z2 / trials)
    return float(max(0.0, centre - half)), float(min(1.0, centre + half))


def bootstrap_interval(values: np.ndarray) -> tuple[float, float]:
    """The percentile-bootstrap 95% interval of the mean of ``values`` ``[n]``
    (:data:`BOOTSTRAP_RESAMPLES` resamples from a fixed generator, so it is reproducible)."""
    rng = np.random.default_rng(0)
    means = values[rng.integers(0, len(values), (BOOTSTRAP_RESAMPLES, len(values)))].mean(1)
    low, high = np.quantile(means, [0.025, 0.975])
    return float(low), float(high)


@dataclass(frozen=True)
class EpisodePath:
    """Where the robot went in one evaluation episode, seen from above.

    Attributes:
        xy: ``[T + 1, 2]`` its planar position (m) at the start and after each step.
        objective: the objective's position (m), None for a task without one.
        outcome: ``"success"``, ``"collision"``, ``"fault"`` or ``"timeout"``.
    """

    xy: np.ndarray
    objective: tuple[float, float] | None
    outcome: str


def record_paths(
    policy: PolicyFactory, env: gym.Env, body: Body, episodes: int, max_steps: int, seed: int
) -> list[EpisodePath]:
    """The paths of the first ``episodes`` evaluation episodes (as :func:`evaluate` plays
    them) in a :class:`~pbga_torch.envs.mujoco_model.RobotEnv`."""
    paths = []
    for k in range(episodes):
        env.reset(seed=seed + k)  # the objective of the episode, placed by its reset
        objective = getattr(env.unwrapped, "objective", None)
        xy: list[tuple[float, float]] = []
        episode = run_episode(policy(k), env, body, seed + k, max_steps, xy)
        outcome = next(
            (name for name, happened in zip(OUTCOMES, (episode.success, episode.collision, episode.fault)) if happened),
            "timeout",
        )
        paths.append(EpisodePath(np.array(xy), objective, outcome))
    return paths


def run_episode(
    policy: Policy, env: gym.Env, body: Body, seed: int, max_steps: int, path: list | None = None
) -> Episode:
    """Play ``policy`` for one episode from ``env.reset(seed=seed)``, scored as the module
    docstring says; given a list ``path``, the robot's (x, y) is appended to it at the
    start (``env.unwrapped.sim.pose()``) and after every step (``Transition.position``)."""
    robot = Robot(env, body, seed)
    scores = np.zeros(max_steps)
    kept = 0
    if path is not None:
        path.append(env.unwrapped.sim.pose()[:2])
    for step in range(max_steps):
        transition = robot.step(policy(robot.observation))
        if path is not None and transition.position is not None:
            path.append(transition.position)
        if not transition.usable:
            return Episode(False, float(scores.mean()), False, True, step + 1)
        scores[step] = transition.satisfaction
        if transition.collision:
            return Episode(False, float(scores.mean()), True, False, step + 1)
        kept += transition.success
        if transition.success and body.success_share is None:
            scores[step + 1 :] = transition.satisfaction
            return Episode(True, float(scores.mean()), False, False, step + 1)
        if transition.episode_end:  # the environment's own step limit came first
            scores[step + 1 :] = transition.satisfaction
            break
    succeeded = body.success_share is not None and kept >= body.success_share * max_steps
    return Episode(succeeded, float(scores.mean()), False, False, step + 1)


def evaluate(
    policy: PolicyFactory,
    env: gym.Env | Sequence[gym.Env],
    body: Body,
    episodes: int,
    max_steps: int,
    seed: int,
    iteration: int | None = None,
) -> Evaluation:
    """Play ``policy(k)`` on episode k (from ``reset(seed=seed + k)``) for k in
    ``range(episodes)``, each of ``max_steps`` steps; ``iteration`` labels the result.

    Given several environments (built alike), their episodes are played side by side in
    as many threads, each thread on its own environment (MuJoCo releases the GIL while it
    steps); every episode starts from its own seeded reset, so the result is the same
    whatever the number of environments."""
    envs = [env] if isinstance(env, gym.Env) else list(env)

    def play(worker: int) -> list[tuple[int, Episode]]:
        own = range(worker, episodes, len(envs))
        return [(k, run_episode(policy(k), envs[worker], body, seed + k, max_steps)) for k in own]

    if len(envs) == 1:
        played = play(0)
    else:
        with ThreadPoolExecutor(len(envs)) as pool:
            played = [episode for chunk in pool.map(play, range(len(envs))) for episode in chunk]
    return Evaluation.of(
        [episode for _, episode in sorted(played, key=lambda e: e[0])], iteration, body.success is not None
    )


def greedy_policy(brain: MDB) -> PolicyFactory:
    """The brain's current strategy, without exploration, on every episode."""
    perception = list(brain.body.perception)

    def play(observation: np.ndarray) -> np.ndarray:
        return brain.act(observation[perception], explore=False)

    return lambda episode: play


def baseline_policies(
    n_actions: int, straight: Sequence[float], hand_controller: Callable[[np.ndarray], np.ndarray], seed: int
) -> dict[str, PolicyFactory]:
    """The :data:`BASELINES`, each a policy factory:

    - ``random``: uniform unit actions, episode k from ``np.random.default_rng((seed, k))``;
    - ``straight``: always the action ``straight`` ``[n_actions]`` in [-1, 1];
    - ``hand_controller``: ``hand_controller(observation) -> action [n_actions]`` in [-1, 1].
    """
    fixed = action_to_unit(np.asarray(straight, dtype=np.float64))
    if fixed.shape != (n_actions,):
        raise ValueError(f"the straight action must have {n_actions} entries, got {list(straight)}")

    def random(episode: int) -> Policy:
        rng = np.random.default_rng((seed, episode))
        return lambda observation: rng.uniform(0.0, 1.0, n_actions)

    return {
        "random": random,
        "straight": lambda episode: lambda observation: fixed,
        "hand_controller": lambda episode: lambda observation: action_to_unit(hand_controller(observation)),
    }


@dataclass(frozen=True)
class Trace:
    """A trajectory of the current strategy with the world model's one-step predictions.

    Attributes:
        times: ``[T]`` simulated seconds.
        actions: ``[T, n_actions]`` the unit actions taken.
        perceptions: ``[T, n_p]`` the simulated next perceptions.
        predictions: ``[T, n_p]`` what the world model predicted for them, one step ahead.
        horizon: the steps of the multi-step predictions (the strategies' rollout horizon).
        horizon_predictions: ``[T - horizon + 1, n_p]``: row t is the perception of row
            ``t + horizon - 1`` predicted ``horizon`` steps ahead, from the perception before
            row t through the actions taken, each step fed the previous prediction; NaN
            where those steps cross the end of an episode.
    """

    times: np.ndarray
    actions: np.ndarray
    perceptions: np.ndarray
    predictions: np.ndarray
    horizon: int
    horizon_predictions: np.ndarray

    @property
    def errors(self) -> np.ndarray:
        """``[n_p]`` mean squared error of the one-step predictions per output."""
        return ((self.predictions - self.perceptions) ** 2).mean(0)

    @property
    def horizon_errors(self) -> np.ndarray:
        """``[n_p]`` mean squared error of the ``horizon``-step predictions per output, over
        the windows within one episode (NaN when there is none)."""
        squared = (self.horizon_predictions - self.perceptions[self.horizon - 1 :]) ** 2
        within = ~np.isnan(squared).any(1)
        return squared[within].mean(0) if within.any() else np.full(self.perceptions.shape[1], np.nan)


def trace(brain: MDB, robot: Robot, steps: int) -> Trace:
    """Drive ``robot`` ``steps`` periods with the current strategy (exploring as the brain
    does now, so the trajectory is not only the greedy one) and predict every next
    perception with the current world model, one step and ``mdb.horizon`` steps ahead
    (the multi-step predictions do not cross the end of an episode); nothing is
    remembered. A step that ends in a simulator fault or a bad reading has nothing to
    compare and is left out."""
    model = brain.world_model()
    horizon = brain.config.horizon
    inputs, perceptions, ends = [], [], []
    for _ in range(steps):
        transition = robot.step(brain.act(robot.perception))
        if transition.usable:
            inputs.append(np.concatenate([transition.perception, transition.unit_action]))
            perceptions.append(transition.next_perception)
            ends.append(transition.episode_end)
    n_p = brain.body.n_perceptions
    with torch.no_grad():
        x = torch.as_tensor(np.array(inputs), dtype=brain.memory.inputs.dtype, device=brain.device)
        predictions = model(x).cpu().numpy()
        ahead = x[: max(0, len(x) - horizon + 1), :n_p]  # [T - H + 1, n_p] the starts
        for k in range(horizon):
            ahead = model(torch.cat([ahead, x[k : k + len(ahead), n_p:]], 1))
    # a window of rows t .. t + H - 1 with an episode end (a reset) in rows t .. t + H - 2
    # predicts across it: left out
    ends_before = np.concatenate([[0], np.cumsum(ends)])  # [T + 1] ends in rows < index
    starts = np.arange(len(ahead))
    spans = ends_before[starts + horizon - 1] > ends_before[starts]
    horizon_predictions = ahead.cpu().numpy().astype(np.float64)
    horizon_predictions[spans] = np.nan
    return Trace(
        robot.period * np.arange(1, len(inputs) + 1),
        x[:, n_p:].cpu().numpy().astype(np.float64),
        np.array(perceptions, dtype=np.float64),
        predictions.astype(np.float64),
        horizon,
        horizon_predictions,
    )
