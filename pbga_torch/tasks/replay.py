"""The replay task: world models learnt online from a real robot's logged run, scored
prequentially against the baselines.

The log is streamed pair by pair through a :class:`~pbga_torch.core.memory.ShortTermMemory`
as the MDB would live it: each new pair is first predicted by every learner's current
model (the prequential score), then stored, then every learner learns from the memory.
PBGA is the library's :class:`~pbga_torch.core.online.OnlineWorldModel` (its own memory
of the same pairs, a few generations per pair, its own calibration), built from the
``task`` and ``pbga`` settings. The learners are PBGA, the fixed-topology GA without
promoters, an Adam MLP of the same maximum size and compute, least squares on the same
memory, and persistence (next perception = current one).

The ``task=replay`` task of the ``pbga`` app (:mod:`pbga_torch.tasks.app`): its own
settings are the ``task`` node (``configs/task/replay.yaml``, :class:`ReplayConfig`) and
the ``checkpoint`` node (:class:`~pbga_torch.tasks.checkpoints.CheckpointConfig`, counted in
pairs); the engines read the ``pbga`` group, and ``seed``, ``device``, ``progress`` and
``logger`` are the app's. Like the mdb task it checkpoints itself and resumes
(``pbga resume=<run folder>``), ending as the uninterrupted run.

This module checks the settings and streams the log; the protocol of one pair is
:mod:`~pbga_torch.tasks.replay_prequential`, the summary, table, figure and the lines at
the end are :mod:`~pbga_torch.tasks.replay_results`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf

from pbga_torch import baselines
from pbga_torch.core.atomic_files import write_atomic
from pbga_torch.core.checks import POSITIVE, WIDTHS, Flag, Integer, Maybe, OneOf, Real, check_settings, setting
from pbga_torch.core.config import PBGAConfig
from pbga_torch.core.engine import PBGA
from pbga_torch.core.genome import Architecture
from pbga_torch.core.memory import MemoryPolicy, ShortTermMemory
from pbga_torch.core.online import OnlineWorldModel
from pbga_torch.data.streams import ActionPerceptionStream, StreamConfig, load_stream
from pbga_torch.tasks.capacity import check_fits, replay_parts
from pbga_torch.tasks.checkpoints import (
    CheckpointConfig,
    Stopped,
    deferred_interruptions,
    save_checkpoint,
    settings_record,
)
from pbga_torch.tasks.replay_prequential import (
    Learners,
    ReplayState,
    predicts_raw_change,
    prequential_step,
    replay_state_from_plain,
    replay_state_to_plain,
)
from pbga_torch.tasks.replay_results import metrics, plot_predictions, report, summarize, table
from pbga_torch.tasks.settings import ConfigError, RunConfig, checked, flush_denormals, run_config
from pbga_torch.tracking import figures
from pbga_torch.tracking.progress import Progress
from pbga_torch.tracking.tensorboard import TensorBoardLogger

__all__ = ["GROUPS", "metrics", "report", "run", "settings"]

#: The groups the replay reads besides the app's own keys.
GROUPS = ("checkpoint", "resume", "overwrite")
#: Keys of the ``task`` node that belong to the app, not to :class:`ReplayConfig`.
TASK_KEYS = ("name", "subject")

#: The learners, in the order of the summary and the table.
LEARNERS = ("persistence", "least_squares", "adam_mlp", "fixed_topology_ga", "pbga")


@dataclass(frozen=True)
class ReplayConfig:
    """Settings of the replay task (the ``task`` node); checked when built. The engines
    read the ``pbga`` group (the fixed-topology GA the same, with its promoters all on,
    :func:`~pbga_torch.baselines.fixed_topology_config`), and ``seed`` seeds them and the
    MLP's initial weights.

    Attributes:
        stream: how the log is read (:class:`~pbga_torch.data.streams.StreamConfig`).
        stride: log rows per MDB time step (>= 1): a pair is (sensors and command at
            row t, sensors at row t + stride), and the next pair starts at t + stride.
        start: the first pair used (>= 0).
        pairs: how many pairs are streamed (>= 2), None for all after ``start``.
        memory_capacity: pairs the short-term memory keeps (>= 1).
        memory_policy: its replacement policy (:class:`~pbga_torch.core.memory.MemoryPolicy`).
        hidden: the maximum hidden layers, e.g. ``[8, 8]``.
        generations_per_pair: PBGA generations after each new pair (>= 1).
        predict_change: every learner but persistence learns the change of the sensors,
            ``0.5 + (next - current) / 2`` (:func:`~pbga_torch.core.world_model.change_targets`),
            and its prediction is turned back into sensor values, as the MDB's world
            models do (``mdb.predict_change``); False: they learn the next readings.
        calibrate_change: with ``predict_change``, every such learner's predicted change
            is scaled per sensor by the gain its earlier predictions of new pairs earned
            (:class:`~pbga_torch.core.calibration.ChangeCalibration`: 0 until then, at
            most 1), so a learner whose changes carry nothing predicts as persistence.
        calibration_decay: the weight of a pair one step older in those gains, in (0, 1].
        mlp_learning_rate: Adam's step size (> 0).
        mlp_steps_per_pair: Adam steps per pair (>= 1), None for the steps that cost
            what the PBGA's generations cost (:func:`~pbga_torch.baselines.equal_compute_steps`).
        last_fraction: the final part of the run reported on its own, in (0, 1].
        plot_pairs: the last pairs drawn in the predicted-vs-real figure (>= 1).
    """

    stream: StreamConfig
    stride: int = setting(5, Integer(low=1))
    start: int = setting(0, Integer(low=0))
    pairs: int | None = setting(None, Maybe(Integer(low=2)))
    memory_capacity: int = setting(200, Integer(low=1))
    memory_policy: MemoryPolicy = setting(MemoryPolicy.fifo, OneOf(MemoryPolicy))
    hidden: tuple[int, ...] = setting((8, 8), WIDTHS)
    generations_per_pair: int = setting(3, Integer(low=1))
    predict_change: bool = setting(True, Flag())
    calibrate_change: bool = setting(True, Flag())
    calibration_decay: float = setting(0.99, Real(0.0, 1.0, low_open=True))
    mlp_learning_rate: float = setting(3e-4, POSITIVE)
    mlp_steps_per_pair: int | None = setting(None, Maybe(Integer(low=1)))
    last_fraction: float = setting(0.25, Real(0.0, 1.0, low_open=True))
    plot_pairs: int = setting(150, Integer(low=1))

    def __post_init__(self) -> None:
        check_settings(self)


@dataclass(frozen=True)
class ReplaySettings:
    """The checked settings of a replay run."""

    run: RunConfig
    pbga: PBGAConfig
    replay: ReplayConfig
    #: ``every`` counts pairs.
    checkpoint: CheckpointConfig
    #: the composed config it was checked from (resolved, without ``resume``): what a
    #: checkpoint stores, and a resumed run is rebuilt from.
    source: dict[str, Any]


def settings(cfg: DictConfig) -> ReplaySettings:
    """Check the groups the replay reads, that its log reads into the pairs asked for
    (every row, or the file and line of the first bad one), and that its learners fit in
    the memory of its device (:func:`~pbga_torch.tasks.capacity.check_fits`); raises
    :class:`ConfigError` naming the key."""
    replay = checked(ReplayConfig, cfg.task, "task", passed_over=TASK_KEYS)
    try:
        stream = load_stream(replay.stream)
    except FileNotFoundError as error:
        raise ConfigError(f"task.{error}") from None
    except (OSError, ValueError) as error:
        raise ConfigError(f"task.stream: {error}") from None
    replay_pairs(stream, replay)
    result = ReplaySettings(
        run_config(cfg),
        checked(PBGAConfig, cfg.pbga, "pbga"),
        replay,
        checked(CheckpointConfig, cfg.checkpoint, "checkpoint"),
        {
            key: value
            for key, value in OmegaConf.to_container(cfg, resolve=True, enum_to_str=True).items()
            if key not in ("resume", "overwrite")
        },
    )
    parts = replay_parts(result.pbga, replay.hidden, replay.memory_capacity, len(replay.stream.sensors))
    check_fits(parts, result.run.device)
    return result


def run(
    settings: ReplaySettings, logger: TensorBoardLogger, output_dir: Path, checkpoint: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The replay task: stream the log, score every learner prequentially, write the
    figure and the table (``replay_table.md``) into ``output_dir`` and the curves to
    ``logger``.

    A checkpoint (:mod:`pbga_torch.tasks.checkpoints`) is written every
    ``checkpoint.every`` pairs, after the last pair, and when the run is interrupted
    (Ctrl-C, SIGTERM: after the pair under way); it is named by the index of its last pair,
    the TensorBoard step the curves continue after. Given one (``checkpoint``, from
    :func:`~pbga_torch.tasks.checkpoints.load_latest`), the run continues from it and ends
    as the uninterrupted run would have, apart from the timing (``learning_seconds``).

    Returns:
        the summary (:func:`~pbga_torch.tasks.replay_results.summarize`): the stream and
        mapping used, the compute per pair, the errors (per output and mean, over the run
        and its last part), PBGA's modules.
    """
    flush_denormals()
    config = settings.replay
    stream = load_stream(config.stream)
    inputs, targets = replay_pairs(stream, config)
    device = torch.device(settings.run.device)
    inputs, targets = inputs.to(device), targets.to(device)
    learners = make_learners(settings, inputs.shape[1], targets.shape[1])
    memory = ShortTermMemory(
        config.memory_capacity,
        inputs.shape[1],
        targets.shape[1],
        config.memory_policy,
        device=device,
        dtype=inputs.dtype,
    )
    if checkpoint is None:
        state = _start(settings, learners, len(inputs), targets.shape[1], device)
        logger.scalar("reliability/skipped_rows", len(stream.skipped), 0)  # bad rows of the log (bad_rows=skip)
    else:
        for name, learner in learners.items():
            learner.load_state_dict(checkpoint["learners"][name])
        memory.load_state_dict(checkpoint["memory"])
        state = replay_state_from_plain(checkpoint["run"])
    logger.layout([], {"replay": {"prequential MSE": [r"^replay/prequential_mse/"], "PBGA size": [r"^replay/pbga_"]}})
    _stream(settings, learners, memory, inputs, targets, state, logger, output_dir)
    return _finish(stream, settings, learners, state, targets[1:], logger, output_dir)


def _start(
    settings: ReplaySettings, learners: Learners, n_pairs: int, n_outputs: int, device: torch.device
) -> ReplayState:
    """The state before the first pair, with a calibration for every learner whose
    predicted change is calibrated (:attr:`ReplayConfig.calibrate_change`)."""
    config = settings.replay
    calibrated = tuple(
        name
        for name, learner in learners.items()
        if config.calibrate_change and predicts_raw_change(learner, config.predict_change)
    )
    return ReplayState.start(tuple(learners), n_pairs, n_outputs, device, calibrated, config.calibration_decay)


def _stream(
    settings: ReplaySettings,
    learners: Learners,
    memory: ShortTermMemory,
    inputs: torch.Tensor,
    targets: torch.Tensor,
    state: ReplayState,
    logger: TensorBoardLogger,
    output_dir: Path,
) -> None:
    """Stream the pairs from ``state.pairs`` on, checkpointing when due and when a stop
    signal asks (then raising :class:`~pbga_torch.tasks.checkpoints.Stopped`)."""

    def save() -> Path:
        payload = {
            "learners": {name: learner.state_dict() for name, learner in learners.items()},
            "memory": memory.state_dict(),
            "run": replay_state_to_plain(state),
        }
        return save_checkpoint(
            output_dir, state.pairs - 1, {**settings_record(settings.source), **payload}, settings.checkpoint.keep
        )

    with (
        Progress(len(inputs), "replay", settings.run.progress, settings.run.progress_every) as progress,
        deferred_interruptions() as stop,
    ):
        progress.resume_at(state.pairs)
        while state.pairs < len(inputs):
            prequential_step(learners, memory, inputs, targets, state, logger, settings.replay.predict_change)
            requested = stop.requested  # a signal after this stops the run after the next pair
            if state.pairs % settings.checkpoint.every == 0 or state.pairs == len(inputs) or requested:
                path = save()
            done = max(state.pairs - 1, 1)
            progress.update(" ".join(f"{name}={state.running[name] / done:.2e}" for name in ("pbga", "persistence")))
            if requested:
                raise Stopped(requested, f"pair {state.pairs - 1}", path)


def _finish(
    stream: ActionPerceptionStream,
    settings: ReplaySettings,
    learners: Learners,
    state: ReplayState,
    scored: torch.Tensor,
    logger: TensorBoardLogger,
    output_dir: Path,
) -> dict[str, Any]:
    """The summary of the ``scored`` targets ``[N - 1, n_outputs]``; the figure and the
    table written into ``output_dir``, the figure also to ``logger``."""
    summary = summarize(stream, settings, learners, state.predictions, scored, state.seconds)
    figure = plot_predictions(stream, state.predictions["pbga"], scored, settings.replay.plot_pairs)
    summary["files"] = {
        "figure": figures.save_png(figure, output_dir / "replay_predictions.png").name,
        "table": "replay_table.md",
    }
    logger.figure("replay/predicted_vs_real", figure, len(scored))
    write_atomic(output_dir / "replay_table.md", table(summary))
    return summary


def replay_pairs(stream: ActionPerceptionStream, config: ReplayConfig) -> tuple[torch.Tensor, torch.Tensor]:
    """The pairs of the run, one per MDB time step of ``stride`` rows.

    Returns:
        inputs ``[N, n_sensors + 2]`` and targets ``[N, n_sensors]``, N >= 2.

    Raises:
        ConfigError: when the log has fewer than ``start + 2`` pairs.
    """
    inputs, targets = stream.pairs(config.stride)
    end = len(inputs) if config.pairs is None else config.start + config.pairs
    if end > len(inputs) or len(inputs) - config.start < 2:
        raise ConfigError(
            f"task.start={config.start}, task.pairs={config.pairs}: the log {stream.path} has only "
            f"{len(inputs)} pairs at task.stride={config.stride}"
        )
    return inputs[config.start : end], targets[config.start : end]


def make_learners(settings: ReplaySettings, n_inputs: int, n_outputs: int) -> Learners:
    """Every learner of :data:`LEARNERS`, built on the same maximum architecture; PBGA as
    an :class:`~pbga_torch.core.online.OnlineWorldModel` of the ``task`` settings."""
    config, pbga, seed, device = settings.replay, settings.pbga, settings.run.seed, settings.run.device
    arch = Architecture(n_inputs=n_inputs, hidden=config.hidden, n_outputs=n_outputs)
    generator = torch.Generator(device).manual_seed(seed)
    steps = config.mlp_steps_per_pair or baselines.equal_compute_steps(pbga.population, config.generations_per_pair)
    fixed = baselines.fixed_topology_config(pbga)
    return {
        "persistence": baselines.Persistence(n_outputs),
        "least_squares": baselines.LeastSquares(n_outputs),
        "adam_mlp": baselines.AdamMLP(arch, steps, config.mlp_learning_rate, generator),
        "fixed_topology_ga": baselines.EvolvedLearner(
            PBGA(arch, fixed, seed=seed, device=device), config.generations_per_pair
        ),
        "pbga": OnlineWorldModel(
            n_outputs,
            n_inputs - n_outputs,
            hidden=config.hidden,
            config=pbga,
            generations_per_pair=config.generations_per_pair,
            memory_capacity=config.memory_capacity,
            memory_policy=config.memory_policy,
            predict_change=config.predict_change,
            calibrate=config.calibrate_change,
            calibration_decay=config.calibration_decay,
            seed=seed,
            device=device,
        ),
    }
