"""The mdb task: the Multilevel Darwinist Brain on a simulated robot.

Its settings are the ``robot`` group (:class:`~pbga_torch.tasks.robot.RobotConfig`), the
``mdb`` group (:class:`~pbga_torch.mdb.MDBConfig`) and the ``pbga`` group of the three
engines; the app's ``seed``, ``device``, ``progress`` and ``logger`` are shared with every
task. This module is the loop; it gives the app (:mod:`pbga_torch.tasks.app`) the task's
``GROUPS``, ``settings`` (:mod:`~pbga_torch.tasks.mdb_settings`), ``run``, ``metrics``
(:mod:`~pbga_torch.tasks.mdb_summary`) and ``report`` (:mod:`~pbga_torch.tasks.mdb_report`).
"""

from __future__ import annotations

import contextlib
import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from pbga_torch.envs.changes import STEERING, MirroredSteering
from pbga_torch.mdb import MDB, Body, Robot, baseline_policies, greedy_policy, trace
from pbga_torch.mdb.babbling import babble
from pbga_torch.mdb.episode_workers import EpisodeWorkers
from pbga_torch.mdb.episodes import PolicyFactory
from pbga_torch.mdb.policies import MirroredPolicy
from pbga_torch.tasks.checkpoints import Stopped, deferred_interruptions, save_checkpoint, settings_record
from pbga_torch.tasks.mdb_evaluations import Evaluations, evaluation_seed
from pbga_torch.tasks.mdb_files import save_models, write_figures
from pbga_torch.tasks.mdb_history import (
    IterationRecord,
    RunState,
    model_to_plain,
    run_state_from_plain,
    run_state_to_plain,
)
from pbga_torch.tasks.mdb_logging import log_iteration, log_layout
from pbga_torch.tasks.mdb_report import report, status
from pbga_torch.tasks.mdb_settings import MDBSettings, settings
from pbga_torch.tasks.mdb_summary import metrics, summarize
from pbga_torch.tasks.settings import flush_denormals
from pbga_torch.tracking.progress import Progress
from pbga_torch.tracking.tensorboard import TensorBoardLogger

__all__ = ["GROUPS", "metrics", "report", "run", "settings"]

log = logging.getLogger(__name__)

#: Mixed with the run's seed into the seeds of the motor babbling's resets and actions.
BABBLING_SEED = 7

#: The groups the mdb task reads besides the app's own keys.
GROUPS = ("robot", "mdb", "checkpoint", "resume", "overwrite")


def run(
    settings: MDBSettings, logger: TensorBoardLogger, output_dir: Path, checkpoint: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The mdb task: run the Darwinist loop on the robot, log it to ``logger`` and write
    its models and figures into ``output_dir``; returns the summary.

    A checkpoint (:mod:`pbga_torch.tasks.checkpoints`) is written every
    ``checkpoint.every`` iterations, at the end, and when the run is interrupted. Given
    one (``checkpoint``, from :func:`~pbga_torch.tasks.checkpoints.load_latest`), the run
    continues from it and ends as the uninterrupted run would have.
    """
    started = time.perf_counter()
    flush_denormals()
    workers = settings.mdb.evaluation_workers
    refused = EpisodeWorkers.can_start() if workers else None
    if refused is not None:
        log.info("evaluation episodes played in this process (%s): mdb.evaluation_workers=%d unused", refused, workers)
    with contextlib.ExitStack() as stack:
        # Started first, so that the workers' imports overlap the brain's construction.
        evaluator = (
            stack.enter_context(EpisodeWorkers(settings.robot.env_factory(), workers, flush_denormal=True))
            if workers and refused is None
            else None
        )
        parts = _build(settings, logger, checkpoint, evaluator)
        resumed_at = len(parts.state.records)
        _loop(parts, settings, logger, output_dir)
        return _finish(parts, settings, logger, output_dir, started, resumed_at)


@dataclass
class _Parts:
    """What a run is made of."""

    #: the training world, mirrored as ``robot.mirrored_steering`` says
    env: MirroredSteering
    #: the world of the evaluation episodes' paths and of the final trace
    local_env: gym.Env
    body: Body
    brain: MDB
    robot: Robot
    state: RunState
    evaluations: Evaluations


def _build(
    settings: MDBSettings, logger: TensorBoardLogger, checkpoint: dict[str, Any] | None, workers: EpisodeWorkers | None
) -> _Parts:
    """The run's worlds, brain, robot and history, from ``checkpoint`` when given, with
    its evaluations played by ``workers`` (None: in this process) and the baselines started."""
    robot_config, seed = settings.robot, settings.run.seed
    env = MirroredSteering(robot_config.make_env(), STEERING)
    local_env = robot_config.make_env()
    body = robot_config.body(env)
    brain = MDB(body, int(np.prod(env.observation_space.shape)), settings.mdb, settings.pbga, seed, settings.run.device)
    if checkpoint is None and settings.mdb.babbling_steps:
        _babble(brain, env, body, settings)
    robot = Robot(env, body, seed, settings.mdb.training_episode_steps)
    policies = baseline_policies(body.n_actions, robot_config.straight, robot_config.hand_controller, seed)
    if robot_config.mirrored_steering:
        policies |= {f"{name}_mirrored": MirroredPolicy(p, STEERING) for name, p in policies.items()}
    state = RunState()
    if checkpoint is not None:
        brain.load_state_dict(checkpoint["brain"])
        robot.load_state_dict(checkpoint["robot"])
        state = run_state_from_plain(checkpoint["run"], brain.world_models.arch, brain.strategies.arch, policies)
    log_layout(logger)
    evaluations = Evaluations(workers, local_env, body, settings.mdb, seed, state, logger)
    evaluations.restart(state.unfinished)
    if checkpoint is None:
        evaluations.baselines(policies)
        evaluations.record_paths("hand_controller", policies["hand_controller"])
    return _Parts(env, local_env, body, brain, robot, state, evaluations)


def _babble(brain: MDB, env: gym.Env, body: Body, settings: MDBSettings) -> None:
    """Motor babbling in the training world before the loop (:mod:`~pbga_torch.mdb.babbling`),
    its resets and actions drawn from seeds of their own; the loop's robot then starts as
    it would without it (its ``Robot`` resets the world with the run's seed)."""
    world_seed, action_seed = np.random.SeedSequence([settings.run.seed, BABBLING_SEED]).generate_state(2).tolist()
    robot = Robot(env, body, world_seed, settings.mdb.babbling_episode_steps)
    generator = torch.Generator().manual_seed(action_seed)
    steps = settings.mdb.babbling_steps
    # about ten log lines when no terminal shows a bar
    with Progress(steps, f"babbling {settings.robot.name}", settings.run.progress, max(1, steps // 10)) as progress:
        lived = babble(brain, robot, generator, progress)
    log.info(
        "motor babbling: %d random steps in %d episodes, %d contacts, %d arrivals",
        lived.steps,
        lived.episodes,
        lived.contacts,
        lived.arrivals,
    )


def _loop(parts: _Parts, settings: MDBSettings, logger: TensorBoardLogger, output_dir: Path) -> None:
    """Iterate until ``mdb.iterations`` are done, checkpointing when due and when a stop
    signal asks (then raising :class:`~pbga_torch.tasks.checkpoints.Stopped`)."""
    brain, state, config = parts.brain, parts.state, settings.mdb
    with (
        Progress(
            config.iterations, f"MDB {settings.robot.name}", settings.run.progress, settings.run.progress_every
        ) as progress,
        deferred_interruptions() as stop,
    ):
        progress.resume_at(brain.iterations)
        while brain.iterations < config.iterations:
            parts.env.mirrored = settings.robot.steering_mirrored(brain.iterations)
            _iterate(parts, logger, settings)
            parts.evaluations.collect(wait=False)
            due = brain.iterations % settings.checkpoint.every == 0 or brain.iterations == config.iterations
            requested = stop.requested  # a signal after this stops the run after the next iteration
            if due or requested:
                path = _save(parts, settings, output_dir)
            progress.update(status(state.records[-1], state.evaluations[-1] if state.evaluations else None))
            if requested:
                raise Stopped(requested, f"iteration {brain.iterations}", path)


def _iterate(parts: _Parts, logger: TensorBoardLogger, settings: MDBSettings) -> None:
    """One iteration of the loop, logged and recorded in the history, evaluated when due."""
    brain, state, config = parts.brain, parts.state, settings.mdb
    iteration = brain.iterate(parts.robot)
    step = iteration.index
    log_iteration(logger, brain, iteration)
    state.records.append(IterationRecord.of(iteration))
    if state.first_model is None:
        state.first_model = iteration.evolution.model
        state.first_genes = model_to_plain(state.first_model, brain.world_models.best)
    described = iteration.evolution.model.describe()
    if described != state.modules:
        state.modules = described
        logger.text("world_model/modules", "\n\n".join(described), step)
    if step == 1 or step % config.evaluation_every == 0 or step == config.iterations:
        policy: PolicyFactory = greedy_policy(brain)
        if settings.robot.steering_mirrored(step - 1):  # the world of its iteration
            policy = MirroredPolicy(policy, STEERING)
        parts.evaluations.evaluate(policy, step, iteration.evolution.predicted_satisfaction)
        if step == 1 or step == config.iterations:
            parts.evaluations.record_paths(f"MDB after iteration {step}", policy)


def _save(parts: _Parts, settings: MDBSettings, output_dir: Path) -> Path:
    """The checkpoint of the iterations done: the brain, the robot and the history; returns its path."""
    parts.state.unfinished = parts.evaluations.unfinished()
    payload = {
        "brain": parts.brain.state_dict(),
        "robot": parts.robot.state_dict(),
        "run": run_state_to_plain(parts.state),
    }
    return save_checkpoint(
        output_dir, parts.brain.iterations, {**settings_record(settings.source), **payload}, settings.checkpoint.keep
    )


def _finish(
    parts: _Parts,
    settings: MDBSettings,
    logger: TensorBoardLogger,
    output_dir: Path,
    started: float,
    resumed_at: int,
) -> dict[str, Any]:
    """Trace the final brain, save its models, wait for the last evaluations, draw the
    figures; returns the summary, timed from ``time.perf_counter()`` ``started`` over the
    iterations from ``resumed_at`` on (everything this process did)."""
    brain, state, config = parts.brain, parts.state, settings.mdb
    traced = MirroredSteering(parts.local_env, STEERING)  # the world of the last iteration
    traced.mirrored = settings.robot.steering_mirrored(config.iterations - 1)
    final_episode = evaluation_seed(settings.run.seed) + config.evaluation_episodes
    final = trace(brain, Robot(traced, parts.body, final_episode), config.trace_steps)
    model = brain.world_model()
    files = save_models(output_dir, brain, model)  # while the last evaluation is played
    parts.evaluations.collect(wait=True)
    files |= write_figures(output_dir, brain, model, settings.robot, state, final, logger, parts.local_env)
    wall = time.perf_counter() - started
    simulated = sum(r.simulated_time for r in state.records[resumed_at:])
    summary = summarize(settings, brain, model, state, final, files)
    summary["timing"] |= {"task_wall_s": wall, "task_real_time_factor": simulated / wall}
    return summary
