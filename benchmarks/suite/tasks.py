"""The suite's tasks: fixed memories (a training, a validation and a test set) and streams.

A fixed memory's learners learn from its training pairs only; every choice made by
tuning (an Optuna sweep of a learner's settings, a setting's default) reads the
validation pairs only; the test pairs are what the suite reports.

Each task is one file of ``benchmarks/suite/conf/task/``, whose ``kind`` names the settings
class that reads it (:func:`task_settings`):

- ``synthetic`` (:class:`SyntheticTask`): multi-output functions of uniform inputs in
  [0, 1], drawn from the task's own ``data_seed`` (the learner's seed does not change the
  data; the validation inputs are drawn after the training and test inputs and the
  function's constants, so ``n_valid`` leaves those as they are). Output k depends on
  its own block of inputs (``disjoint``), on a window of inputs that it shares with its
  neighbours (``overlapping``), or, like every other output, on one feature of all the
  inputs (``shared``, where one network that computes the feature once should beat one
  module per output).
- ``recorded`` (:class:`RecordedTask`): the world model of a simulated robot, (perception,
  unit action) -> next perception, encoded as the MDB encodes them
  (:class:`pbga_torch.mdb.Robot`, :meth:`pbga_torch.mdb.Body.continued` across the wrap of
  Hermes's angle), with uniform random actions or the robot's hand controller as the
  policy. The pairs are **recorded into files** shipped in ``benchmarks/suite/data/``
  (``python -m benchmarks.suite.record``), not simulated per run: a task takes seconds of
  MuJoCo to record, which every job of a sweep would pay again, and a file keeps the task
  fixed across MuJoCo releases. The training, validation and test sets are recorded
  from their own seeds. Loading checks that the file holds what the task's settings say.
- ``stream`` (:class:`StreamTask`): the real wall-following log as the replay task reads
  it (:class:`~pbga_torch.tasks.replay.ReplayConfig`,
  :func:`~pbga_torch.tasks.replay.replay_pairs`), scored prequentially; optionally its
  sensors are rewired from one pair on (the same permutation applied to the perception
  inputs and to the targets), so the function to learn changes mid-way.

Every input and target lies in [0, 1], the range of PBGA's sigmoid units.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from pbga_torch.core.checks import POSITIVE, WIDTHS, Each, Integer, Maybe, OneOf, Text, check_settings, setting
from pbga_torch.core.genome import Architecture
from pbga_torch.core.memory import MemoryPolicy
from pbga_torch.data.streams import load_stream
from pbga_torch.tasks.replay import ReplayConfig, replay_pairs
from pbga_torch.tasks.settings import ConfigError, checked

CONF = Path(__file__).resolve().parent / "conf"
DATA = Path(__file__).resolve().parent / "data"
#: An output whose test targets vary less than this cannot be scored as MSE / variance.
MIN_VARIANCE = 1e-4


class Family(enum.StrEnum):
    """Which inputs each output of a synthetic task depends on."""

    disjoint = "disjoint"  #: output k on inputs [k d, (k + 1) d)
    #: output k on inputs [k s, k s + d): windows that overlap for s < d, the same for s = 0
    overlapping = "overlapping"
    shared = "shared"  #: every output a different squashing of one feature of all the inputs


class Policy(enum.StrEnum):
    """What drives a recorded robot."""

    random = "random"  #: uniform unit actions
    hand_controller = "hand_controller"  #: the robot's reactive rule (pbga_torch.envs.*.hand_controller)


@dataclass(frozen=True)
class SyntheticTask:
    """A synthetic multi-output function (``kind: synthetic``).

    Attributes:
        name: the task's name (its file's).
        family: :class:`Family`.
        n_inputs, n_outputs: widths, each in [2, 16].
        hidden: the maximum hidden layers.
        inputs_per_output: d, the inputs each output of ``disjoint`` or ``overlapping``
            reads (>= 2); ``shared`` outputs read all of them.
        stride: s, the first input of output k is k s (``overlapping``; ``disjoint`` uses d);
            with s = 0 every output reads the same d inputs, each through its own function.
        n_train, n_valid, n_test: pairs in the training, the validation and the test set (>= 8).
        data_seed: seed of the inputs and of the function's constants.
    """

    name: str = setting(rule=Text())
    family: Family = setting(rule=OneOf(Family))
    n_inputs: int = setting(rule=Integer(2, 16))
    n_outputs: int = setting(rule=Integer(2, 16))
    hidden: tuple[int, ...] = setting((8, 8), WIDTHS)
    inputs_per_output: int = setting(2, Integer(low=2))
    stride: int = setting(1, Integer(low=0))
    n_train: int = setting(512, Integer(low=8))
    n_valid: int = setting(512, Integer(low=8))
    n_test: int = setting(2048, Integer(low=8))
    data_seed: int = setting(0, Integer(low=0))

    def __post_init__(self) -> None:
        check_settings(self)
        step = self.inputs_per_output if self.family == Family.disjoint else self.stride
        needed = (self.n_outputs - 1) * step + self.inputs_per_output
        if self.family != Family.shared and needed > self.n_inputs:
            raise ValueError(
                f"SyntheticTask.n_inputs is {self.n_inputs}, but {self.n_outputs} {self.family} outputs of "
                f"inputs_per_output={self.inputs_per_output} need {needed}"
            )


@dataclass(frozen=True)
class RecordedTask:
    """A simulated robot's world model, recorded into ``data/<name>.npz`` (``kind: recorded``).

    Attributes:
        name: the task's name (its file's, and its data file's).
        robot: a robot config of the ``pbga`` app (``hermes``, ``hermes_paper``, ``pioneer``).
        policy: :class:`Policy`.
        max_steps: the episode length (the environment's ``max_steps``); shorter episodes
            start from more places.
        train_pairs, valid_pairs, test_pairs: pairs recorded for each set (>= 8).
        train_seed, valid_seed, test_seed: the seed of each set's first reset and random
            actions; they differ, so the validation and test episodes are held out.
        hidden: the maximum hidden layers.
    """

    name: str = setting(rule=Text())
    robot: str = setting(rule=Text())
    policy: Policy = setting(rule=OneOf(Policy))
    max_steps: int = setting(100, Integer(low=1))
    train_pairs: int = setting(1000, Integer(low=8))
    valid_pairs: int = setting(1000, Integer(low=8))
    test_pairs: int = setting(1000, Integer(low=8))
    train_seed: int = setting(1, Integer(low=0))
    valid_seed: int = setting(3, Integer(low=0))
    test_seed: int = setting(2, Integer(low=0))
    hidden: tuple[int, ...] = setting((8, 8), WIDTHS)

    def __post_init__(self) -> None:
        check_settings(self)
        seeds = {"train_seed": self.train_seed, "valid_seed": self.valid_seed, "test_seed": self.test_seed}
        if len(set(seeds.values())) != len(seeds):
            raise ValueError(f"RecordedTask.train_seed, valid_seed and test_seed must differ, got {seeds}")

    @property
    def path(self) -> Path:
        return DATA / f"{self.name}.npz"

    def recording(self) -> dict[str, Any]:
        """The settings a data file must have been recorded with."""
        return {
            key: str(value) if isinstance(value, enum.Enum) else value
            for key, value in dataclasses.asdict(self).items()
            if key not in ("name", "hidden")
        }


#: The fields of :class:`ReplayConfig` that a stream task reads; the others (the MLP's and
#: the figures') belong to the replay task.
STREAM_FIELDS = (
    "stream",
    "stride",
    "start",
    "pairs",
    "memory_capacity",
    "memory_policy",
    "hidden",
    "generations_per_pair",
    "predict_change",
    "calibrate_change",
    "calibration_decay",
)


@dataclass(frozen=True)
class StreamTask:
    """A logged stream, scored prequentially (``kind: stream``).

    Attributes:
        name: the task's name (its file's).
        replay: how the log is read and learnt, as in the replay task: the log, ``stride``,
            ``start``, ``pairs``, the short-term memory and ``hidden``, the budget,
            ``generations_per_pair`` (the other learners get the same compute per pair)
            unless ``seconds_per_pair`` is set, ``predict_change`` and ``calibrate_change``
            with ``calibration_decay`` (as in the replay task, both true by default).
        seconds_per_pair: the budget as learning time per pair (> 0), the same for every
            learner, so that a generation is counted at what it costs (with gradient
            refinement several times a plain one); None: ``replay.generations_per_pair``
            generations a pair, and as many sample-evaluations for Adam.
        switch_at: from this pair on (>= 1) the sensors are rewired; None: never.
        switch_permutation: the rewiring, a permutation of the sensors: after the switch,
            sensor i reads what sensor ``switch_permutation[i]`` read, in the inputs and
            in the targets.
        curve_every: pairs between two points of the recorded curve (>= 1).
    """

    name: str = setting(rule=Text())
    replay: ReplayConfig = setting(rule=None)
    switch_at: int | None = setting(None, Maybe(Integer(low=1)))
    switch_permutation: tuple[int, ...] | None = setting(None, Maybe(Each(Integer(low=0))))
    curve_every: int = setting(10, Integer(low=1))
    seconds_per_pair: float | None = setting(None, Maybe(POSITIVE))

    def __post_init__(self) -> None:
        check_settings(self)
        if (self.switch_at is None) != (self.switch_permutation is None):
            raise ValueError("StreamTask.switch_at and switch_permutation must be given together")


@dataclass(frozen=True)
class Memory:
    """A fixed memory task as tensors.

    Attributes:
        name: the task's name.
        arch: the maximum architecture of every learner.
        train_inputs: ``[N, n_inputs]``; train_targets: ``[N, n_outputs]``: what the
            learners learn from.
        valid_inputs: ``[V, n_inputs]``; valid_targets: ``[V, n_outputs]``, from the same
            distribution, never learnt from: what tuning reads.
        test_inputs: ``[M, n_inputs]``; test_targets: ``[M, n_outputs]``, from the same
            distribution, never learnt from nor tuned on: what the suite reports.
        output_names: one per output.
        persistence: the first ``n_outputs`` inputs are the current values of the outputs
            (a perception), so persistence is a baseline.
    """

    name: str
    arch: Architecture
    train_inputs: torch.Tensor
    train_targets: torch.Tensor
    valid_inputs: torch.Tensor
    valid_targets: torch.Tensor
    test_inputs: torch.Tensor
    test_targets: torch.Tensor
    output_names: tuple[str, ...]
    persistence: bool


@dataclass(frozen=True)
class Stream:
    """A stream task as tensors.

    Attributes:
        name: the task's name.
        arch: the maximum architecture of every learner.
        inputs: ``[N, n_inputs]``; targets: ``[N, n_outputs]``, pair t's, in the order streamed.
        memory_capacity, memory_policy: the short-term memory every learner learns from.
        generations_per_pair: the compute budget per pair, unless ``seconds_per_pair``.
        seconds_per_pair: the learning time per pair of every anytime learner, or None.
        predict_change: the learners but persistence learn the change of the readings and
            predict readings from it (:attr:`~pbga_torch.tasks.replay.ReplayConfig.predict_change`).
        calibration_decay: with ``predict_change``, each learner's changes are calibrated
            by a :class:`~pbga_torch.core.calibration.ChangeCalibration` of this decay
            (:attr:`~pbga_torch.tasks.replay.ReplayConfig.calibrate_change`); None: not.
        switch_at: the first rewired pair, or None.
        output_names: one per output.
        curve_every: pairs between two recorded points of the curve.
        persistence: always True (the targets are the next readings of the first inputs).
    """

    name: str
    arch: Architecture
    inputs: torch.Tensor
    targets: torch.Tensor
    memory_capacity: int
    memory_policy: MemoryPolicy
    generations_per_pair: int
    predict_change: bool
    calibration_decay: float | None
    switch_at: int | None
    output_names: tuple[str, ...]
    curve_every: int
    seconds_per_pair: float | None
    persistence: bool = True


Task = Memory | Stream
TaskSettings = SyntheticTask | RecordedTask | StreamTask
KINDS = {"synthetic": SyntheticTask, "recorded": RecordedTask, "stream": StreamTask}


def task_settings(node: DictConfig | dict[str, Any], key: str = "task") -> TaskSettings:
    """The checked settings of a task node (a file of ``conf/task/``).

    Raises:
        ConfigError: naming the key (``task.kind``, ``task.replay.stride``, ...).
    """
    values = OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig) else dict(node)
    kind = values.get("kind")
    if kind not in KINDS:
        raise ConfigError(f"{key}.kind must be one of {list(KINDS)}, got {kind!r}")
    if kind == "stream":
        unread = sorted(set(values.get("replay") or {}) - set(STREAM_FIELDS))
        if unread:
            raise ConfigError(f"{key}.replay.{unread[0]} is not read by a stream task; it reads {list(STREAM_FIELDS)}")
    return checked(KINDS[kind], values, key, passed_over=("kind",))


def load_task_settings(name: str) -> TaskSettings:
    """The settings of ``conf/task/<name>.yaml``.

    Raises:
        ConfigError: when there is no such file, or naming the bad setting.
    """
    path = CONF / "task" / f"{name}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in (CONF / "task").glob("*.yaml"))
        raise ConfigError(f"tasks: no task {name!r} (conf/task/ has {known})")
    return task_settings(OmegaConf.load(path), f"tasks.{name}")


def build(settings: TaskSettings) -> Task:
    """The task's tensors (float32).

    Raises:
        ValueError: when an output's validation or test targets hardly vary (variance
            below :data:`MIN_VARIANCE`), or a recorded task's file is missing or was recorded
            with other settings.
    """
    if isinstance(settings, SyntheticTask):
        task = synthetic(settings)
    elif isinstance(settings, RecordedTask):
        task = load_recorded(settings)
    else:
        task = stream(settings)
    scored = {"validation": task.valid_targets, "test": task.test_targets} if isinstance(task, Memory) else {}
    for part, targets in (scored or {"stream": task.targets[1:]}).items():
        variance = targets.var(0, unbiased=False)
        flat = (variance < MIN_VARIANCE).nonzero().squeeze(1).tolist()
        if flat:
            raise ValueError(
                f"task {task.name}: outputs {[task.output_names[k] for k in flat]} have {part} target variance "
                f"{variance[flat].tolist()} < {MIN_VARIANCE}, too flat to score"
            )
    return task


# Synthetic functions ------------------------------------------------------------------


def product(u: torch.Tensor) -> torch.Tensor:
    """``u [B, d] -> [B]``: the product of the inputs."""
    return u.prod(1)


def wave(u: torch.Tensor) -> torch.Tensor:
    """``u [B, d] -> [B]``: a sine of the first input, scaled by the mean of the others."""
    return 0.5 + 0.4 * torch.sin(2 * math.pi * u[:, 0]) * u[:, 1:].mean(1)


def bump(u: torch.Tensor) -> torch.Tensor:
    """``u [B, d] -> [B]``: a Gaussian bump at the centre of the cube."""
    return torch.exp(-(u - 0.5).square().mean(1) / (2 * 0.15**2))


def ridge(u: torch.Tensor) -> torch.Tensor:
    """``u [B, d] -> [B]``: a soft step across the plane where the first input equals the
    mean of the others."""
    return torch.sigmoid(10 * (u[:, 0] - u[:, 1:].mean(1)))


#: Output k of a disjoint or overlapping task is ``SHAPES[k % 4]`` of its inputs.
SHAPES = (product, wave, bump, ridge)


def synthetic(settings: SyntheticTask) -> Memory:
    """Draw the inputs (uniform in [0, 1]) and compute the targets of a synthetic task: the
    training and test inputs first, then the function's constants, then the validation
    inputs."""
    generator = torch.Generator().manual_seed(settings.data_seed)
    size = settings.n_train + settings.n_test
    x = torch.rand(size, settings.n_inputs, generator=generator)
    k = settings.n_outputs
    if settings.family == Family.shared:
        # feature h = weighted mean of all the inputs, z = a sine of it; output k squashes z
        # with its own slope and threshold.
        weights = 0.5 + torch.rand(settings.n_inputs, generator=generator)
        slopes = 4 + 6 * torch.rand(k, generator=generator)
        thresholds = 0.3 + 0.4 * torch.rand(k, generator=generator)

        def function(u: torch.Tensor) -> torch.Tensor:
            z = 0.5 + 0.5 * torch.sin(2 * math.pi * (u @ weights) / weights.sum())
            return torch.sigmoid(slopes * (z[:, None] - thresholds))
    else:
        d = settings.inputs_per_output
        step = d if settings.family == Family.disjoint else settings.stride

        def function(u: torch.Tensor) -> torch.Tensor:
            return torch.stack([SHAPES[j % len(SHAPES)](u[:, j * step : j * step + d]) for j in range(k)], 1)

    x_valid = torch.rand(settings.n_valid, settings.n_inputs, generator=generator)
    y, y_valid = function(x), function(x_valid)
    n = settings.n_train
    return Memory(
        name=settings.name,
        arch=Architecture(n_inputs=settings.n_inputs, hidden=settings.hidden, n_outputs=k),
        train_inputs=x[:n],
        train_targets=y[:n],
        valid_inputs=x_valid,
        valid_targets=y_valid,
        test_inputs=x[n:],
        test_targets=y[n:],
        output_names=tuple(f"y{j}" for j in range(k)),
        persistence=False,
    )


# Recorded robots ------------------------------------------------------------------------

#: The arrays of a recorded task's file (float32), beside its ``meta`` (a JSON string).
ARRAYS = ("train_inputs", "train_targets", "valid_inputs", "valid_targets", "test_inputs", "test_targets")


def load_recorded(settings: RecordedTask) -> Memory:
    """A recorded task from its data file.

    Raises:
        ValueError: when the file is missing or was recorded with other settings (naming
            the command that records it again).
    """
    again = f"python -m benchmarks.suite.record {settings.name}"
    if not settings.path.is_file():
        raise ValueError(f"task {settings.name}: no data file {settings.path}; record it with `{again}`")
    with np.load(settings.path, allow_pickle=False) as data:
        meta = json.loads(str(data["meta"]))
        if meta["recording"] != settings.recording():
            raise ValueError(
                f"task {settings.name}: {settings.path} was recorded with {meta['recording']}, the task says "
                f"{settings.recording()}; record it again with `{again}`"
            )
        arrays = {key: torch.from_numpy(data[key]) for key in ARRAYS}
    names = tuple(meta["perception_names"])
    return Memory(
        name=settings.name,
        arch=Architecture(n_inputs=arrays["train_inputs"].shape[1], hidden=settings.hidden, n_outputs=len(names)),
        output_names=names,
        persistence=True,
        **arrays,
    )


# Streams ------------------------------------------------------------------------------------


def stream(settings: StreamTask) -> Stream:
    """The stream's pairs, rewired from ``switch_at`` on.

    Raises:
        ConfigError: when the switch is not a permutation of the sensors or comes after
            the last pair.
    """
    config = settings.replay
    log = load_stream(config.stream)
    inputs, targets = replay_pairs(log, config)
    n_sensors = targets.shape[1]
    if settings.switch_at is not None:
        permutation = list(settings.switch_permutation)
        if sorted(permutation) != list(range(n_sensors)):
            raise ConfigError(
                f"task.switch_permutation must be a permutation of the {n_sensors} sensors, got {permutation}"
            )
        if settings.switch_at >= len(inputs):
            raise ConfigError(f"task.switch_at={settings.switch_at} is past the last of {len(inputs)} pairs")
        after = slice(settings.switch_at, None)
        inputs[after, :n_sensors] = inputs[after][:, permutation]
        targets[after] = targets[after][:, permutation]
    return Stream(
        name=settings.name,
        arch=Architecture(n_inputs=inputs.shape[1], hidden=config.hidden, n_outputs=n_sensors),
        inputs=inputs,
        targets=targets,
        memory_capacity=config.memory_capacity,
        memory_policy=config.memory_policy,
        generations_per_pair=config.generations_per_pair,
        predict_change=config.predict_change,
        calibration_decay=config.calibration_decay if config.calibrate_change else None,
        switch_at=settings.switch_at,
        output_names=log.sensor_names,
        curve_every=settings.curve_every,
        seconds_per_pair=settings.seconds_per_pair,
    )
