"""The replay task: world models learnt online from a real robot's logged run, scored
prequentially against the baselines.

The log is streamed pair by pair through a :class:`~pbga_torch.core.memory.ShortTermMemory`
as the MDB would live it: each new pair is first predicted by every learner's current
model (the prequential score), then stored, then every learner learns from the memory
(PBGA: a few generations). The learners are PBGA, the fixed-topology GA without
promoters, an Adam MLP of the same maximum size and compute, least squares on the same
memory, and persistence (next perception = current one).

The ``task=replay`` task of the ``pbga`` app (:mod:`pbga_torch.tasks.app`): its own
settings are the ``task`` node (``configs/task/replay.yaml``, :class:`ReplayConfig`) and
the ``checkpoint`` node (:class:`~pbga_torch.tasks.checkpoints.CheckpointConfig`, counted in
pairs); the engines read the ``pbga`` group, and ``seed``, ``device``, ``progress`` and
``logger`` are the app's. Like the mdb task it checkpoints itself and resumes
(``pbga resume=<run folder>``), ending as the uninterrupted run.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from matplotlib.figure import Figure
from omegaconf import DictConfig, OmegaConf

from pbga_torch import baselines
from pbga_torch.core.calibration import ChangeCalibration, prequential_prediction
from pbga_torch.core.checks import POSITIVE, WIDTHS, Flag, Integer, Maybe, OneOf, Real, check_settings, setting
from pbga_torch.core.config import PBGAConfig
from pbga_torch.core.engine import PBGA
from pbga_torch.core.genome import Architecture
from pbga_torch.core.memory import MemoryPolicy, ShortTermMemory
from pbga_torch.core.world_model import change_targets
from pbga_torch.data.streams import ActionPerceptionStream, StreamConfig, load_stream
from pbga_torch.tasks.checkpoints import CheckpointConfig, deferred_interruptions, save_checkpoint, settings_record
from pbga_torch.tasks.settings import ConfigError, RunConfig, checked, flush_denormals, run_config
from pbga_torch.tracking import figures
from pbga_torch.tracking.progress import Progress
from pbga_torch.tracking.tensorboard import TensorBoardLogger

#: The groups the replay reads besides the app's own keys.
GROUPS = ("checkpoint", "resume")
#: Keys of the ``task`` node that belong to the app, not to :class:`ReplayConfig`.
TASK_KEYS = ("name", "subject")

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
    """Check the groups the replay reads, and that its log exists; raises
    :class:`ConfigError` naming the key."""
    replay = checked(ReplayConfig, cfg.task, "task", passed_over=TASK_KEYS)
    try:
        replay.stream.resolved_path()
    except FileNotFoundError as error:
        raise ConfigError(f"task.{error}") from None
    return ReplaySettings(
        run_config(cfg),
        checked(PBGAConfig, cfg.pbga, "pbga"),
        replay,
        checked(CheckpointConfig, cfg.checkpoint, "checkpoint"),
        {key: value for key, value in OmegaConf.to_container(cfg, resolve=True).items() if key != "resume"},
    )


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
        the summary: the stream and mapping used, the compute per pair, the errors
        (per output and mean, over the run and its last part), PBGA's modules.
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
        calibrated = tuple(
            name
            for name, learner in learners.items()
            if config.calibrate_change and baselines.predicts_change(learner, config.predict_change)
        )
        state = ReplayState.start(
            tuple(learners), len(inputs), targets.shape[1], device, calibrated, config.calibration_decay
        )
        logger.scalar("reliability/skipped_rows", len(stream.skipped), 0)  # bad rows of the log (bad_rows=skip)
    else:
        for name, learner in learners.items():
            learner.load_state_dict(checkpoint["learners"][name])
        memory.load_state_dict(checkpoint["memory"])
        state = checkpoint["run"]
    logger.layout([], {"replay": {"prequential MSE": [r"^replay/prequential_mse/"], "PBGA size": [r"^replay/pbga_"]}})

    def save() -> None:
        payload = {
            "learners": {name: learner.state_dict() for name, learner in learners.items()},
            "memory": memory.state_dict(),
            "run": state,
        }
        save_checkpoint(
            output_dir, state.pairs - 1, {**settings_record(settings.source), **payload}, settings.checkpoint.keep
        )

    with (
        Progress(len(inputs), "replay", settings.run.progress, settings.run.progress_every) as progress,
        deferred_interruptions() as stop,
    ):
        progress.resume_at(state.pairs)
        while state.pairs < len(inputs):
            prequential_step(learners, memory, inputs, targets, state, logger, config.predict_change)
            if state.pairs % settings.checkpoint.every == 0 or state.pairs == len(inputs) or stop.requested:
                save()
            done = max(state.pairs - 1, 1)
            progress.update(" ".join(f"{name}={state.running[name] / done:.2e}" for name in ("pbga", "persistence")))
            if stop.requested:
                raise KeyboardInterrupt(f"stopped by signal {stop.requested} after pair {state.pairs - 1}")
    scored = targets[1:]
    summary = summarize(stream, settings, learners, state.predictions, scored, state.seconds)
    figure = plot_predictions(stream, state.predictions["pbga"], scored, config.plot_pairs)
    summary["files"] = {
        "figure": figures.save_png(figure, output_dir / "replay_predictions.png").name,
        "table": "replay_table.md",
    }
    logger.figure("replay/predicted_vs_real", figure, len(scored))
    (output_dir / "replay_table.md").write_text(table(summary))
    return summary


@dataclass
class ReplayState:
    """Where the stream stands, saved in every checkpoint with the learners and the memory.

    Attributes:
        pairs: the pairs streamed so far, which is the index of the next one.
        predictions: ``{learner: [N - 1, n_outputs]}``, row t - 1 the prediction of pair t
            (pair 0 has no model before it); NaN where no pair has been predicted yet.
        running: ``{learner: sum of the per-pair MSE so far}`` (the TensorBoard curves).
        seconds: ``{learner: seconds spent learning so far}``.
        calibrations: ``{learner: its ChangeCalibration}`` for the learners whose predicted
            changes are calibrated (:attr:`ReplayConfig.calibrate_change`).
    """

    pairs: int
    predictions: dict[str, torch.Tensor]
    running: dict[str, float]
    seconds: dict[str, float]
    calibrations: dict[str, ChangeCalibration]

    @classmethod
    def start(
        cls,
        names: tuple[str, ...],
        n_pairs: int,
        n_outputs: int,
        device: torch.device,
        calibrated: tuple[str, ...] = (),
        decay: float = 1.0,
    ) -> ReplayState:
        """The state before the first of ``n_pairs`` pairs, with a calibration for each
        learner of ``calibrated``."""
        return cls(
            pairs=0,
            predictions={name: torch.full((n_pairs - 1, n_outputs), float("nan"), device=device) for name in names},
            running=dict.fromkeys(names, 0.0),
            seconds=dict.fromkeys(names, 0.0),
            calibrations={name: ChangeCalibration.start(n_outputs, decay, device) for name in calibrated},
        )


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


def make_learners(settings: ReplaySettings, n_inputs: int, n_outputs: int) -> dict[str, baselines.Learner]:
    """Every learner of :data:`LEARNERS`, built on the same maximum architecture."""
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
        "pbga": baselines.EvolvedLearner(PBGA(arch, pbga, seed=seed, device=device), config.generations_per_pair),
    }


def prequential_step(
    learners: dict[str, baselines.Learner],
    memory: ShortTermMemory,
    inputs: torch.Tensor,
    targets: torch.Tensor,
    state: ReplayState,
    logger: TensorBoardLogger,
    predict_change: bool = False,
) -> None:
    """Stream pair ``t = state.pairs``: predict it with every current model (from pair 1
    on), store it in ``memory``, let every learner learn, and count it in ``state``; logged
    at step t.

    Args:
        inputs: ``[N, n_inputs]``, the sensors first; targets: ``[N, n_outputs]``.
        predict_change: ``memory`` holds change targets, and the learners but persistence
            predict the change (:attr:`ReplayConfig.predict_change`); those with a
            calibration in ``state`` have their change scaled by it (by the pairs before
            this one), which then scores the uncalibrated change against the one that came.
    """
    t = state.pairs
    pair_inputs, pair_targets = inputs[t : t + 1], targets[t : t + 1]
    current = pair_inputs[:, : pair_targets.shape[1]]
    if t > 0:
        for name, learner in learners.items():
            predicted = learner.predict(pair_inputs)
            if baselines.predicts_change(learner, predict_change):
                predicted = prequential_prediction(current, predicted, pair_targets, state.calibrations.get(name))
            state.predictions[name][t - 1] = predicted[0]
            state.running[name] += float((state.predictions[name][t - 1] - pair_targets[0]).square().mean())
            logger.scalar(f"replay/prequential_mse/{name}", state.running[name] / t, t)
    memory.add(pair_inputs, change_targets(current, pair_targets) if predict_change else pair_targets)
    for name, learner in learners.items():
        began = time.perf_counter()
        learner.learn(memory)
        state.seconds[name] += time.perf_counter() - began
    model = learners["pbga"].model
    logger.scalar("replay/pbga_expressed_hidden_units", sum(sum(m.expressed[:-1]) for m in model.networks), t)
    logger.scalar("replay/pbga_modules", len(model.networks), t)
    state.pairs += 1


def summarize(
    stream: ActionPerceptionStream,
    settings: ReplaySettings,
    learners: dict[str, baselines.Learner],
    predictions: dict[str, torch.Tensor],
    targets: torch.Tensor,
    seconds: dict[str, float],
) -> dict[str, Any]:
    """The run's numbers as plain Python values (see :func:`run`).

    Args:
        predictions: ``{name: [N - 1, n_outputs]}``; targets: ``[N - 1, n_outputs]``.
    """
    config = settings.replay
    names = stream.sensor_names
    last = max(1, round(config.last_fraction * len(targets)))
    errors = {}
    for name, predicted in predictions.items():
        squared = (predicted - targets).square()
        whole, final = squared.mean(0), squared[-last:].mean(0)
        errors[name] = {
            "per_output": dict(zip(names, whole.tolist())),
            "mean": float(whole.mean()),
            "last_per_output": dict(zip(names, final.tolist())),
            "last_mean": float(final.mean()),
        }
    pbga, fixed = learners["pbga"], learners["fixed_topology_ga"]
    mlp_steps = learners["adam_mlp"].steps_per_learn
    return {
        "run": {"task": "replay", "seed": settings.run.seed, "threads": settings.run.threads},
        "stream": {
            "path": str(stream.path),
            "rows": len(stream),
            "skipped_rows": len(stream.skipped),
            "sensors": {k: list(v) for k, v in config.stream.sensors.items()},
            "reduce": config.stream.reduce,
            "commands": {k: list(v) for k, v in config.stream.commands.items()},
            "scaling": {
                "sensor_range": list(config.stream.sensor_range),
                "linear_range": list(config.stream.linear_range),
                "angular_range": list(config.stream.angular_range),
            },
            "stride": config.stride,
            "start": config.start,
            "pairs": len(targets) + 1,
            "scored_pairs": len(targets),
            "last_pairs": last,
        },
        "compute": {
            "rule": "forward-pass sample-evaluations per pair: PBGA P*G*|memory|, "
            f"one Adam step {baselines.ADAM_STEP_COST}*|memory|",
            "population": settings.pbga.population,
            "generations_per_pair": config.generations_per_pair,
            "adam_steps_per_pair": mlp_steps,
            "equal_compute": mlp_steps
            == baselines.equal_compute_steps(settings.pbga.population, config.generations_per_pair),
            "memory_capacity": config.memory_capacity,
        },
        "error": errors,
        "error_unit": "mean squared error of readings scaled to [0, 1] by stream.sensor_range",
        "max_architecture": str(Architecture(n_inputs=len(names) + 2, hidden=config.hidden, n_outputs=len(names))),
        "pbga_modules": pbga.model.describe(),
        "pbga_hidden_units": [sum(m.expressed[:-1]) for m in pbga.model.networks],
        "fixed_topology_modules": fixed.model.describe(),
        "max_hidden_units": sum(config.hidden),
        "learning_seconds": seconds,
    }


def plot_predictions(stream: ActionPerceptionStream, predicted: torch.Tensor, real: torch.Tensor, last: int) -> Figure:
    """Predicted vs real readings, one panel per output, over the last ``last`` pairs.

    Args:
        predicted, real: ``[N - 1, n_outputs]`` scaled to [0, 1]; drawn in metres.
    """
    last = min(last, len(real))
    steps = torch.arange(len(real) - last, len(real)) + 1
    return figures.predictions(
        steps.numpy(),
        stream.to_metres(real[-last:].cpu()).numpy(),
        stream.to_metres(predicted[-last:].cpu()).numpy(),
        [f"{name} (m)" for name in stream.sensor_names],
        "Prequential one-step predictions on the replayed log",
        xlabel="pair (MDB time step)",
        labels=("real", "PBGA world model"),
        unit_range=False,
    )


def metrics(summary: dict[str, Any]) -> dict[str, float]:
    """The run's headline numbers for the HParams tab: every learner's mean error."""
    return {
        f"error/{name}/{part}": errors[part]
        for name, errors in summary["error"].items()
        for part in ("mean", "last_mean")
    }


def table(summary: dict[str, Any]) -> str:
    """The errors of every learner as a markdown table (whole run, then its last part)."""
    names = list(summary["error"]["pbga"]["per_output"])
    header = "| learner | " + " | ".join(names) + " | mean | last part: " + " | ".join(names) + " | mean |"
    rule = "|" + " --- |" * (2 * len(names) + 3)
    rows = [header, rule]
    for learner, errors in summary["error"].items():
        cells = [f"{errors['per_output'][n]:.5f}" for n in names] + [f"**{errors['mean']:.5f}**"]
        cells += [f"{errors['last_per_output'][n]:.5f}" for n in names] + [f"**{errors['last_mean']:.5f}**"]
        rows.append(f"| {learner} | " + " | ".join(cells) + " |")
    stream = summary["stream"]
    notes = [
        "",
        f"Prequential one-step MSE (readings scaled to [0, 1]) over {stream['scored_pairs']} pairs "
        f"(stride {stream['stride']} rows) and over the last {stream['last_pairs']}.",
        f"PBGA modules: {', '.join(summary['pbga_modules'])} (maximum {summary['max_architecture']}).",
        f"Fixed-topology GA modules: {', '.join(summary['fixed_topology_modules'])}.",
        f"Adam MLP: {summary['compute']['adam_steps_per_pair']} steps per pair "
        f"({'equal' if summary['compute']['equal_compute'] else 'not equal'} compute; {summary['compute']['rule']}).",
    ]
    return "\n".join(rows + notes) + "\n"
