"""One learner on one task: its error on held-out data against the time it spent learning.

The error of a prediction is normalised per output by the variance of that output's
targets (MSE / variance: 1 is the error of predicting the mean, 0 a perfect model), and
summarised as the mean over outputs and the worst output's.

- A fixed memory (:func:`run_memory`): the training set fills a short-term memory and the
  learner calls ``learn`` on it again and again; at each sample time (a geometric grid
  up to the largest budget, the budgets included) the clock stops and the validation
  and the test sets are predicted. Tuning reads the validation errors, the tables the
  test errors. Only ``learn`` counts as learning time; assembling a world model and
  predicting do not.
- A stream (:func:`run_stream`): pairs arrive one at a time; each is predicted before it
  is stored and learnt (prequential), as in :mod:`pbga_torch.tasks.replay`, and the
  budget is the task's compute per pair: with ``seconds_per_pair``, learning time (so
  that a generation with gradient refinement costs what it takes), else its
  ``generations_per_pair``.

Learning time is counted on one of two clocks (:class:`TimeKind`): wall time, or the CPU
time of the thread that learns, which other work on a loaded machine does not stretch.
"""

from __future__ import annotations

import enum
import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import torch

from benchmarks.suite.peers import Peer
from benchmarks.suite.tasks import Memory, Stream
from pbga_torch.baselines import predicts_change
from pbga_torch.core.calibration import ChangeCalibration, prequential_prediction
from pbga_torch.core.memory import ShortTermMemory
from pbga_torch.core.world_model import change_targets

#: ``sample(curve point) -> None``: called with every point as it is recorded.
Listener = Callable[[dict[str, Any]], None]


def normalized_errors(predicted: torch.Tensor, targets: torch.Tensor, variance: torch.Tensor) -> torch.Tensor:
    """MSE / variance per output ``[n_outputs]`` of ``predicted``, ``targets [B, n_outputs]``
    and ``variance [n_outputs]``."""
    return (predicted - targets).square().mean(0) / variance


def training_memory(task: Memory) -> ShortTermMemory:
    """A short-term memory holding exactly the task's training pairs."""
    memory = ShortTermMemory(len(task.train_inputs), task.arch.n_inputs, task.arch.n_outputs)
    memory.add(task.train_inputs, task.train_targets)
    return memory


def summary(errors: torch.Tensor) -> dict[str, Any]:
    """``errors [n_outputs]`` as the mean, the worst and each output's."""
    return {"mean": float(errors.mean()), "worst": float(errors.max()), "per_output": errors.tolist()}


def sample_times(budgets: Sequence[float], first: float, per_decade: int) -> list[float]:
    """The sample times in seconds: ``per_decade`` points a decade from ``first`` up to the
    largest budget, and every budget, sorted."""
    last = max(budgets)
    count = max(0, math.floor(per_decade * math.log10(last / first) + 1e-9))
    grid = [first * 10 ** (k / per_decade) for k in range(count + 1)]
    return sorted({*(round(t, 6) for t in grid if t < last), *budgets})


class TimeKind(enum.StrEnum):
    """The clock that learning time and budgets are counted on."""

    wall = "wall"  #: elapsed time (``time.perf_counter``), which other work on the machine stretches
    cpu = "cpu"  #: CPU time of the learning thread (``time.thread_time``): work on one torch thread


class Clock:
    """Wall and CPU time spent inside :meth:`time`, nowhere else; :attr:`spent` is the one
    of ``kind`` that budgets are counted on."""

    def __init__(self, kind: TimeKind = TimeKind.wall) -> None:
        self.kind = TimeKind(kind)
        self.seconds = 0.0
        self.cpu_seconds = 0.0

    @property
    def spent(self) -> float:
        """The learning time on the clock of :attr:`kind` (s)."""
        return self.cpu_seconds if self.kind is TimeKind.cpu else self.seconds

    def time(self, work: Callable[[], None]) -> None:
        wall, cpu = time.perf_counter(), time.thread_time()
        work()
        self.seconds += time.perf_counter() - wall
        self.cpu_seconds += time.thread_time() - cpu


def run_memory(
    task: Memory,
    peer: Peer,
    budgets: Sequence[float],
    times: Sequence[float],
    listen: Listener,
    clock: TimeKind = TimeKind.wall,
) -> dict:
    """Learn on the task's training set until the largest budget, sampling the test error.

    Args:
        budgets: the learning times (s) the results report.
        times: every sample time (s), budgets included (:func:`sample_times`).
        listen: called with each curve point.
        clock: the clock that ``budgets`` and ``times`` are counted on.

    Returns:
        ``curve``: a point per sample time (``time``: the scheduled one; ``seconds`` and
        ``cpu_seconds``: the wall and CPU learning time when the sample was taken, the
        first ``learn`` to reach ``time`` on ``clock`` included; ``learns``; ``mean``, ``worst``, ``per_output`` on the
        test pairs; ``validation``: the same on the validation pairs), but
        for a sample time that the same ``learn`` call passed as the one before, unless
        it is a budget;
        ``at_budget``: the point of each budget, keyed by the budget as a string.
        A learner that is not anytime learns once; its one point stands for every budget.
    """
    memory = training_memory(task)
    variance = task.test_targets.var(0, unbiased=False)
    valid_variance = task.valid_targets.var(0, unbiased=False)
    clock, learns, curve = Clock(clock), 0, []
    for scheduled in times if peer.anytime else times[:1]:
        while learns == 0 or (peer.anytime and clock.spent < scheduled):
            clock.time(lambda: peer.learner.learn(memory))
            learns += 1
        if curve and curve[-1]["learns"] == learns and scheduled not in budgets:
            continue  # the last learn passed this sample time too
        errors = normalized_errors(peer.learner.predict(task.test_inputs), task.test_targets, variance)
        valid = normalized_errors(peer.learner.predict(task.valid_inputs), task.valid_targets, valid_variance)
        point = {
            "time": scheduled,
            "seconds": clock.seconds,
            "cpu_seconds": clock.cpu_seconds,
            "learns": learns,
            **summary(errors),
            "validation": summary(valid),
        }
        curve.append(point)
        listen(point)
    at_budget = {str(b): next((p for p in curve if p["time"] == b), curve[-1]) for b in budgets}
    return {"curve": curve, "at_budget": at_budget, "final": at_budget[str(max(budgets))]}


def run_stream(task: Stream, peer: Peer, listen: Listener, clock: TimeKind = TimeKind.wall) -> dict:
    """Stream the task's pairs: predict each (from the second on), store it, learn. With
    ``task.predict_change`` every learner but persistence learns and predicts the change,
    calibrated with ``task.calibration_decay``.

    With ``task.seconds_per_pair``, an anytime learner calls ``learn`` after pair t while
    its learning time on ``clock`` is below (t + 1) ``seconds_per_pair`` (none at all after
    some pairs when one call costs more); the others learn once a pair. The calls are
    counted (``learns``).

    Returns:
        ``curve``: a point every ``task.curve_every`` pairs and at the last (``pairs``
        predicted so far; learning ``seconds``, ``cpu_seconds`` and ``learns`` so far; ``mean``,
        ``worst``, ``per_output`` of the prequential error so far; ``window_mean``: over
        the pairs since the previous point); ``final``: the prequential error over every
        scored pair, and, on a task with a switch, ``before_switch`` and ``after_switch``.
    """
    inputs, targets = task.inputs, task.targets
    memory = ShortTermMemory(task.memory_capacity, task.arch.n_inputs, task.arch.n_outputs, task.memory_policy)
    variance = targets[1:].var(0, unbiased=False)
    squared = torch.zeros(len(inputs) - 1, task.arch.n_outputs)  # row t - 1: pair t's
    clock, curve, last, learns = Clock(clock), [], 0, 0
    timed = task.seconds_per_pair is not None and peer.anytime
    change = predicts_change(peer.learner, task.predict_change)
    calibrated = change and task.calibration_decay is not None
    calibration = ChangeCalibration.start(task.arch.n_outputs, task.calibration_decay) if calibrated else None
    for t in range(len(inputs)):
        current = inputs[t : t + 1, : task.arch.n_outputs]
        if t > 0:
            predicted = peer.learner.predict(inputs[t : t + 1])
            if change:
                predicted = prequential_prediction(current, predicted, targets[t : t + 1], calibration)
            squared[t - 1] = (predicted[0] - targets[t]).square()
        memory.add(inputs[t : t + 1], change_targets(current, targets[t : t + 1]) if change else targets[t : t + 1])
        if not timed:
            clock.time(lambda: peer.learner.learn(memory))
            learns += 1
        while timed and (learns == 0 or clock.spent < (t + 1) * task.seconds_per_pair):
            clock.time(lambda: peer.learner.learn(memory))
            learns += 1
        if t > 0 and (t % task.curve_every == 0 or t == len(inputs) - 1):
            point = {
                "pairs": t,
                "seconds": clock.seconds,
                "cpu_seconds": clock.cpu_seconds,
                "learns": learns,
                **summary(squared[:t].mean(0) / variance),
                "window_mean": float((squared[last:t].mean(0) / variance).mean()),
            }
            last = t
            curve.append(point)
            listen(point)
    result = {"curve": curve, "final": summary(squared.mean(0) / variance)}
    if task.switch_at is not None:
        result["before_switch"] = summary(squared[: task.switch_at - 1].mean(0) / variance)
        result["after_switch"] = summary(squared[task.switch_at - 1 :].mean(0) / variance)
    return result
