"""The mdb task: the Multilevel Darwinist Brain on a simulated robot.

Its settings are the ``robot`` group (:class:`RobotConfig`), the ``mdb`` group
(:class:`~pbga_torch.mdb.MDBConfig`) and the ``pbga`` group of the three engines; the
app's ``seed``, ``device``, ``progress`` and ``logger`` are shared with every task.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from hydra.utils import get_object, instantiate
from omegaconf import DictConfig

import pbga_torch.envs  # noqa: F401  (registers the robots' gymnasium ids)
from pbga_torch.core.checks import Each, Text, check_settings, setting
from pbga_torch.core.config import PBGAConfig
from pbga_torch.core.memory import ShortTermMemory
from pbga_torch.core.world_model import WorldModel
from pbga_torch.mdb import MDB, Body, Evaluation, Iteration, MDBConfig, Robot, Trace, evaluate, trace
from pbga_torch.tasks.settings import ConfigError, RunConfig, checked, run_config
from pbga_torch.tasks.summary import numbers
from pbga_torch.tracking import figures
from pbga_torch.tracking.progress import Progress
from pbga_torch.tracking.tensorboard import TensorBoardLogger

#: The groups the mdb task reads besides the app's own keys.
GROUPS = ("robot", "mdb")
#: The brain's three engines, as they are named in TensorBoard.
ENGINES = ("world_model", "internal_model", "strategy")


@dataclass(frozen=True)
class MDBTask:
    """The ``task`` node of the mdb task: its name, and what names the run folder."""

    name: str = "mdb"
    subject: str = setting("", Text())

    def __post_init__(self) -> None:
        check_settings(self)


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
        success: the ``info`` key of the task's success event, or None.
        circular: dotted path of the perception indices that wrap around, or None.
    """

    name: str = setting(rule=Text())
    env: str = setting(rule=Text())
    perception: str = setting(rule=Text())
    perception_names: list[str] = setting(rule=Each(Text()))
    env_kwargs: dict[str, Any] = setting(factory=dict)
    satisfaction: Any = None
    action_feedback: str | None = None
    success: str | None = None
    circular: str | None = None

    def __post_init__(self) -> None:
        check_settings(self)
        if isinstance(self.satisfaction, Mapping):
            try:
                object.__setattr__(self, "satisfaction", instantiate(self.satisfaction))
            except Exception as error:  # Hydra wraps every failure to import or call the target.
                raise ValueError(f"RobotConfig.satisfaction: {error}") from None
        if self.env not in gym.registry:
            raise ValueError(f"RobotConfig.env must be a registered gymnasium id, got {self.env!r}")
        if len(self.perception_names) != len(self.perception_indices):
            raise ValueError(
                f"RobotConfig.perception_names must name the {len(self.perception_indices)} perception "
                f"entries, got {list(self.perception_names)}"
            )
        if not callable(self.satisfaction):
            raise ValueError(f"RobotConfig.satisfaction must be a callable, got {self.satisfaction!r}")
        for name in ("action_feedback", "circular"):
            if getattr(self, name) is not None:
                _indices(name, getattr(self, name))

    @property
    def perception_indices(self) -> tuple[int, ...]:
        return _indices("perception", self.perception)

    def make_env(self) -> gym.Env:
        """The environment; a constructor argument it refuses raises :class:`ConfigError`."""
        try:
            return gym.make(self.env, **self.env_kwargs)
        except (ValueError, TypeError) as error:
            raise ConfigError(f"robot.env_kwargs: {error}") from None

    def body(self, env: gym.Env) -> Body:
        feedback = () if self.action_feedback is None else _indices("action_feedback", self.action_feedback)
        circular = () if self.circular is None else _indices("circular", self.circular)
        return Body(
            self.perception_indices,
            int(np.prod(env.action_space.shape)),
            self.satisfaction,
            feedback,
            self.success,
            circular,
        )


@dataclass(frozen=True)
class MDBSettings:
    """The checked groups of the mdb task."""

    run: RunConfig
    robot: RobotConfig
    mdb: MDBConfig
    pbga: PBGAConfig


def settings(cfg: DictConfig) -> MDBSettings:
    """Check the groups of the mdb task, and that the robot's environment accepts its
    arguments; raises :class:`ConfigError` naming the key."""
    checked(MDBTask, cfg.task, "task")
    robot = checked(RobotConfig, cfg.robot, "robot")
    robot.make_env().close()
    return MDBSettings(
        run_config(cfg), robot, checked(MDBConfig, cfg.mdb, "mdb"), checked(PBGAConfig, cfg.pbga, "pbga")
    )


def run(settings: MDBSettings, logger: TensorBoardLogger, output_dir: Path) -> dict[str, Any]:
    """The mdb task: run the Darwinist loop on the robot, log it to ``logger`` and write
    its models and figures into ``output_dir``; returns the summary."""
    robot_config, config, seed = settings.robot, settings.mdb, settings.run.seed
    env, evaluation_env = robot_config.make_env(), robot_config.make_env()
    body = robot_config.body(env)
    brain = MDB(body, int(np.prod(env.observation_space.shape)), config, settings.pbga, seed, settings.run.device)
    robot = Robot(env, body, seed)
    logger.layout(
        ENGINES,
        {
            "task": {
                "satisfaction": [r"^mdb/satisfaction", r"^mdb/predicted_satisfaction", r"^task/satisfaction"],
                "success": [r"^task/success"],
                "real-time factor": [r"^time/real_time_factor"],
            }
        },
    )
    history: list[Iteration] = []
    evaluations: list[Evaluation] = []
    modules = first_model = None
    with Progress(
        config.iterations, f"MDB {robot_config.name}", settings.run.progress, settings.run.progress_every
    ) as progress:
        for _ in range(config.iterations):
            iteration = brain.iterate(robot)
            history.append(iteration)
            step = iteration.index
            _log_iteration(logger, brain, iteration)
            if first_model is None:
                first_model = iteration.evolution.model
            described = iteration.evolution.model.describe()
            if described != modules:
                modules = described
                logger.text("world_model/modules", "\n\n".join(described), step)
            if step == 1 or step % config.evaluation_every == 0 or step == config.iterations:
                evaluation = evaluate(
                    brain, evaluation_env, config.evaluation_episodes, config.evaluation_steps, _evaluation_seed(seed)
                )
                evaluations.append(evaluation)
                logger.log_scalars({"task/satisfaction": evaluation.satisfaction, "task/steps": evaluation.steps}, step)
                if evaluation.success is not None:
                    logger.scalar("task/success", evaluation.success, step)
            progress.update(_status(iteration, evaluations[-1] if evaluations else None))
    final = trace(
        brain, Robot(evaluation_env, body, _evaluation_seed(seed) + config.evaluation_episodes), config.trace_steps
    )
    model = brain.world_models.world_model()
    files = _write_results(output_dir, brain, model, robot_config, history, final, logger)
    return _summary(settings, brain, model, history, evaluations, final, first_model, files)


def metrics(summary: dict[str, Any]) -> dict[str, float]:
    """The run's headline numbers for the HParams tab: task scores, errors, timing."""
    return numbers({key: summary[key] for key in ("task", "world_model", "internal_model", "strategy", "timing")})


def _log_iteration(logger: TensorBoardLogger, brain: MDB, iteration: Iteration) -> None:
    step = iteration.index
    evolution = iteration.evolution
    logger.log_engine("world_model", brain.world_models, evolution.world_model, step)
    logger.log_engine("internal_model", brain.internal_models, evolution.internal_model, step)
    logger.log_engine("strategy", brain.strategies, evolution.strategy, step)
    logger.log_scalars(
        {
            "mdb/satisfaction": iteration.satisfaction,
            "mdb/predicted_satisfaction": evolution.predicted_satisfaction,
            "mdb/exploration": iteration.exploration,
            "mdb/memory_size": len(brain.memory),
            "mdb/successes": sum(t.success for t in iteration.transitions),
            "time/iteration_wall_s": iteration.wall_time,
            "time/evolution_wall_s": iteration.evolution_time,
            "time/real_time_factor": iteration.simulated_time / iteration.wall_time,
        },
        step,
    )


def _status(iteration: Iteration, evaluation: Evaluation | None) -> str:
    """World-model errors, satisfaction, wall time and real-time factor of an iteration."""
    errors = ",".join(f"{e:.1e}" for e in iteration.evolution.world_model.best_error.tolist())
    text = (
        f"wm={errors} sat={iteration.satisfaction:.2f} {iteration.wall_time * 1e3:.0f}ms "
        f"rtf={iteration.simulated_time / iteration.wall_time:.1f}x"
    )
    if evaluation is not None and evaluation.success is not None:
        text += f" success={evaluation.success:.2f}"
    return text


def _write_results(
    output_dir: Path,
    brain: MDB,
    model: WorldModel,
    robot: RobotConfig,
    history: list[Iteration],
    final: Trace,
    logger: TensorBoardLogger,
) -> dict[str, str]:
    step = history[-1].index
    files = {
        "world_model_state_dict": output_dir / "world_model.pt",
        "world_model_onnx": output_dir / "world_model.onnx",
        "engines": output_dir / "mdb.pt",
    }
    torch.save(model.state_dict(), files["world_model_state_dict"])
    model.save_onnx(files["world_model_onnx"])
    torch.save(
        {
            "world_models": brain.world_models.state_dict(),
            "internal_models": brain.internal_models.state_dict(),
            "strategies": brain.strategies.state_dict(),
            "strategy": brain.strategy.individual,
        },
        files["engines"],
    )
    iterations = [it.index for it in history]
    drawn = {
        "predictions": figures.predictions(
            final.times,
            final.perceptions,
            final.predictions,
            robot.perception_names,
            f"{robot.name}: world model ({'; '.join(model.describe())})",
        ),
        "world_model_errors": figures.curves(
            iterations,
            {
                name: [float(it.evolution.world_model.best_error[k]) for it in history]
                for k, name in enumerate(robot.perception_names)
            },
            "best MSE",
            f"{robot.name}: world model errors",
            log_scale=True,
        ),
    }
    for name in ("world_model", "internal_model", "strategy"):
        drawn[f"species_{name}"] = figures.species_area(
            iterations, [getattr(it.evolution, name).species for it in history], f"{robot.name}: {name} species"
        )
    for name, figure in drawn.items():
        files[name] = figures.save_png(figure, output_dir / f"{name}.png")
        logger.figure(f"figures/{name}", figure, step)
    return {name: path.name for name, path in files.items()}


def _summary(
    settings: MDBSettings,
    brain: MDB,
    model: WorldModel,
    history: list[Iteration],
    evaluations: list[Evaluation],
    final: Trace,
    first_model: WorldModel,
    files: dict[str, str],
) -> dict[str, Any]:
    """The numbers of a run; ``memory_mse_*`` compare the world model of the first iteration
    with the final one on the final memory."""
    walls = np.array([it.wall_time for it in history])
    simulated = np.array([it.simulated_time for it in history])
    last = history[-1].evolution
    names = settings.robot.perception_names
    return {
        "run": {
            "task": "mdb",
            "robot": settings.robot.name,
            "seed": settings.run.seed,
            "iterations": brain.iterations,
            "memory_size": len(brain.memory),
            "threads": settings.run.threads,
        },
        "timing": {
            "iteration_wall_s_mean": float(walls.mean()),
            "iteration_wall_s_median": float(np.median(walls)),
            "evolution_wall_s_mean": float(np.mean([it.evolution_time for it in history])),
            "iteration_simulated_s": float(simulated.mean()),
            "real_time_factor": float(simulated.sum() / walls.sum()),
        },
        "task": {
            "success_first": evaluations[0].success,
            "success_last": evaluations[-1].success,
            "satisfaction_first": evaluations[0].satisfaction,
            "satisfaction_last": evaluations[-1].satisfaction,
        },
        "evaluations": [dataclasses.asdict(e) for e in evaluations],
        "world_model": {
            "modules": model.describe(),
            "best_error": dict(zip(names, last.world_model.best_error.tolist())),
            "memory_mse_first_model": dict(zip(names, _memory_mse(first_model, brain.memory))),
            "memory_mse_final_model": dict(zip(names, _memory_mse(model, brain.memory))),
            "trace_mse": dict(zip(names, final.errors.tolist())),
        },
        "internal_model": {
            "modules": brain.internal_models.world_model().describe(),
            "best_error": float(last.internal_model.best_error[0]),
        },
        "strategy": {
            "predicted_satisfaction": last.predicted_satisfaction,
            "expressed_units": brain.strategies.population.expressed_units()[brain.strategy.individual].tolist(),
        },
        "files": files,
    }


def _memory_mse(model: WorldModel, memory: ShortTermMemory) -> list[float]:
    """``[n_outputs]`` mean squared error of ``model`` over ``memory``."""
    with torch.no_grad():
        return (model(memory.inputs) - memory.targets).square().mean(0).tolist()


def _evaluation_seed(seed: int) -> int:
    """Evaluation episodes draw their own start poses, apart from the training episodes'."""
    return 1_000_000 + 1000 * seed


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
