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

:class:`EpisodeWorkers` plays the episodes of an evaluation side by side in worker
processes, with the same result as one environment in the calling process. Threads do
not pay here: a MuJoCo call is a few microseconds between Python steps that hold the GIL,
and two threads played the episodes of an MDB evaluation in 0.95-1.0x the time of one.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import pickle
import signal
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch

from pbga_torch.mdb.body import Body, Robot, action_to_unit
from pbga_torch.mdb.brain import MDB, Strategy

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


class EpisodeWorkers:
    """Worker processes that play evaluation episodes side by side, each on its own
    environment; pass them to :func:`evaluate` in place of an environment.

    The policy factories and the body cross to the workers by pickling: module-level
    functions, ``functools.partial`` of them, and this module's policies
    (:func:`greedy_policy`, :func:`baseline_policies`) do; lambdas do not. The workers start
    fresh interpreters (the ``spawn`` method, safe beside torch's and the logger's threads),
    run torch with one thread, ignore SIGINT and SIGTERM (the calling process handles them
    and shuts the workers down) and exit on their own when it dies. As with any spawned
    process, a script that starts them must guard its entry point with
    ``if __name__ == "__main__":`` (the workers import it again).

    Args:
        make_env: builds a worker's environment; picklable, such as a
            ``functools.partial(gymnasium.make, id, **kwargs)``.
        processes: how many workers (>= 1).
        flush_denormal: run the workers with ``torch.set_flush_denormal(True)``, as the
            calling process should then be, so that a policy computes the same there.
    """

    def __init__(self, make_env: Callable[[], gym.Env], processes: int, flush_denormal: bool = False) -> None:
        if processes < 1:
            raise ValueError(f"EpisodeWorkers needs at least 1 process, got {processes}")
        self.processes = processes
        self._pool = ProcessPoolExecutor(
            processes,
            multiprocessing.get_context("spawn"),
            initializer=_start_worker,
            initargs=(make_env, flush_denormal, os.getpid()),
        )
        # Started now, so that their imports overlap the caller's work.
        self._started = [self._pool.submit(_worker_ready) for _ in range(processes)]

    @staticmethod
    def can_start() -> str | None:
        """Why this process cannot start workers, or None if it can: a daemonic process
        may not have children, and a process whose multiprocessing start method is not
        the standard library's (a worker of joblib's loky, which Hydra's joblib launcher
        runs jobs in) passes it to its children, which cannot find it."""
        if multiprocessing.current_process().daemon:
            return "this is a daemonic process"
        method = multiprocessing.get_start_method(allow_none=True)
        if method not in (None, *multiprocessing.get_all_start_methods()):
            return f"this process's multiprocessing start method is {method!r}"
        return None

    def evaluate(
        self,
        policy: PolicyFactory,
        body: Body,
        episodes: int,
        max_steps: int,
        seed: int,
        iteration: int | None = None,
    ) -> PendingEvaluation:
        """Start :func:`evaluate` on the workers and return at once: chunks of the
        episodes go to whichever worker is free, and the caller goes on with its own work
        (pickling the policy and the body when this is called, so that later changes to
        them do not count)."""
        try:  # once for all the chunks; the workers unpickle it
            payload = pickle.dumps((policy, body))
        except (pickle.PicklingError, AttributeError, TypeError) as error:
            raise TypeError(
                "the policy and the body cross to the worker processes by pickling: use module-level "
                f"functions, functools.partial of them, or this module's policies ({error})"
            ) from None
        size = max(1, math.ceil(episodes / (4 * self.processes)))
        chunks = [range(start, min(start + size, episodes)) for start in range(0, episodes, size)]
        try:
            futures = [self._pool.submit(_play, payload, chunk, max_steps, seed) for chunk in chunks]
        except BrokenProcessPool as error:
            raise RuntimeError(f"an evaluation worker process died ({error})") from None
        return PendingEvaluation(futures, iteration, body.success is not None)

    def close(self) -> None:
        """Stop the workers (the episodes under way are dropped)."""
        self._pool.shutdown(wait=True, cancel_futures=True)

    def __enter__(self) -> EpisodeWorkers:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class PendingEvaluation:
    """An evaluation under way in :class:`EpisodeWorkers`."""

    def __init__(self, futures: list[Future[list[Episode]]], iteration: int | None, has_success: bool) -> None:
        self._futures, self.iteration, self._has_success = futures, iteration, has_success

    def done(self) -> bool:
        """Whether :meth:`result` would return without waiting."""
        return all(future.done() for future in self._futures)

    def result(self) -> Evaluation:
        """The evaluation, once its episodes are played (waits for them)."""
        try:
            played = [episode for future in self._futures for episode in future.result()]
        except BrokenProcessPool as error:
            raise RuntimeError(f"an evaluation worker process died ({error})") from None
        return Evaluation.of(played, self.iteration, self._has_success)


#: A worker process's environment (set by :func:`_start_worker`).
_worker_env: gym.Env | None = None


def _start_worker(make_env: Callable[[], gym.Env], flush_denormal: bool, parent: int) -> None:
    global _worker_env
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    threading.Thread(target=_exit_without, args=(parent,), daemon=True).start()
    torch.set_num_threads(1)
    torch.set_flush_denormal(flush_denormal)
    _worker_env = make_env()


def _exit_without(parent: int) -> None:
    """End this worker once its parent is gone (killed, so that it never shut it down)."""
    while os.getppid() == parent:
        time.sleep(0.5)
    os._exit(0)


def _worker_ready() -> None:
    """Nothing: a task that makes a worker start."""


def _play(payload: bytes, chunk: range, max_steps: int, seed: int) -> list[Episode]:
    """The episodes of ``chunk`` in this worker's environment; ``payload`` is the pickled
    (policy factory, body)."""
    assert _worker_env is not None, "_play runs in a worker process started by _start_worker"
    policy, body = pickle.loads(payload)
    return play_episodes(policy, _worker_env, body, chunk, max_steps, seed)


def play_episodes(
    policy: PolicyFactory, env: gym.Env, body: Body, episodes: range, max_steps: int, seed: int
) -> list[Episode]:
    """Episodes k of ``episodes``, as :func:`run_episode` plays ``policy(k)`` from
    ``reset(seed=seed + k)``."""
    return [run_episode(policy(k), env, body, seed + k, max_steps) for k in episodes]


def evaluate(
    policy: PolicyFactory,
    env: gym.Env | EpisodeWorkers,
    body: Body,
    episodes: int,
    max_steps: int,
    seed: int,
    iteration: int | None = None,
) -> Evaluation:
    """Play ``policy(k)`` on episode k (from ``reset(seed=seed + k)``) for k in
    ``range(episodes)``, each of ``max_steps`` steps; ``iteration`` labels the result.

    ``env`` is an environment, or :class:`EpisodeWorkers` that play the episodes side by
    side on theirs (built alike): every episode starts from its own seeded reset, so the
    result is the same either way."""
    if isinstance(env, EpisodeWorkers):
        return env.evaluate(policy, body, episodes, max_steps, seed, iteration).result()
    played = play_episodes(policy, env, body, range(episodes), max_steps, seed)
    return Evaluation.of(played, iteration, body.success is not None)


@dataclass(frozen=True)
class GreedyPolicy:
    """A copy of a strategy, played without exploration on every episode (a policy
    factory: ``policy(episode)`` is the policy, ``observation [obs_dim] -> unit action``).

    Attributes:
        strategy: the strategy, on the CPU: one observation at a time is faster there.
        perception: the observation indices the strategy perceives.
        dtype: the dtype of its inputs.
    """

    strategy: Strategy
    perception: tuple[int, ...]
    dtype: torch.dtype

    def __call__(self, episode: int) -> Policy:
        return self.act

    def act(self, observation: np.ndarray) -> np.ndarray:
        return self.strategy.act(observation[list(self.perception)], self.dtype)


def greedy_policy(brain: MDB) -> GreedyPolicy:
    """The brain's current strategy, without exploration, on every episode (it plays as
    ``brain.act(perception, explore=False)``; later evolution does not change it)."""
    if brain.strategy is None:
        raise ValueError("the brain has no strategy yet: evolve it first (MDB.iterate)")
    return GreedyPolicy(brain.strategy.to("cpu"), tuple(brain.body.perception), brain.memory.inputs.dtype)


@dataclass(frozen=True)
class RandomActions:
    """Uniform unit actions ``[n_actions]``, episode k from ``np.random.default_rng((seed, k))``."""

    n_actions: int
    seed: int

    def __call__(self, episode: int) -> Policy:
        rng = np.random.default_rng((self.seed, episode))
        return lambda observation: rng.uniform(0.0, 1.0, self.n_actions)


@dataclass(frozen=True)
class FixedAction:
    """Always the unit action ``unit`` ``[n_actions]``."""

    unit: np.ndarray

    def __call__(self, episode: int) -> Policy:
        return self.act

    def act(self, observation: np.ndarray) -> np.ndarray:
        return self.unit


@dataclass(frozen=True)
class Controller:
    """A hand-written ``controller(observation) -> action [n_actions]`` in [-1, 1]."""

    controller: Callable[[np.ndarray], np.ndarray]

    def __call__(self, episode: int) -> Policy:
        return self.act

    def act(self, observation: np.ndarray) -> np.ndarray:
        return action_to_unit(self.controller(observation))


@dataclass(frozen=True)
class MirroredPolicy:
    """``policy`` played on a robot whose steering is mirrored: its unit action ``u`` on
    entry ``index`` reaches the motors as ``1 - u`` (the action negated), as through
    :class:`~pbga_torch.envs.changes.MirroredSteering`, so an evaluation of it on the
    intact environment is the evaluation of ``policy`` on the mirrored one."""

    policy: PolicyFactory
    index: int

    def __call__(self, episode: int) -> Policy:
        act = self.policy(episode)

        def mirrored(observation: np.ndarray) -> np.ndarray:
            unit = np.array(act(observation), dtype=np.float64)
            unit[self.index] = 1.0 - unit[self.index]
            return unit

        return mirrored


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
    return {
        "random": RandomActions(n_actions, seed),
        "straight": FixedAction(fixed),
        "hand_controller": Controller(hand_controller),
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
