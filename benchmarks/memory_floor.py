"""How low can the held-out error of a suite task go? Adam stopped by an oracle.

    python -m benchmarks.memory_floor                                   # the four robot memories
    python -m benchmarks.memory_floor --tasks hermes_hand --hidden 64 64 --seconds 60
    python -m benchmarks.memory_floor --tasks hermes_hand --hidden 64 64 --history 2

Full-batch Adam (the suite's ``adam`` learner, learning rate 0.01) trains an MLP of
``--hidden`` units on each task's memory for ``--seconds``, and the held-out error / variance
(mean over the outputs, as the suite reports it) is measured every 100 steps. The lowest
of these is an optimistic bound for this network: it is chosen on the held-out pairs
themselves, which no learner may do. When it is close to what every learner reaches, the
error left is the recorded pairs' noise (what the perception does not tell about the next
one), not a failure of the search.

``--history K`` asks whether the perception is too little to predict from (a state it
does not show, as where the robot stands among the obstacles): each pair's inputs get
the perceptions and actions of the K pairs before it in the recording, where the pair
continues them (at an episode's start, its own perception and action stand in). Robot
memories only (their inputs begin with the perception).

Prints one line per task and network, with each output's error at the lowest check.
"""

from __future__ import annotations

import argparse
import dataclasses

import torch

from benchmarks.refinement_capacity import adam_descent
from benchmarks.suite.measure import held_out_errors
from benchmarks.suite.tasks import Memory, build, load_task_settings
from pbga_torch import Architecture

ROBOT_MEMORIES = ("hermes_random", "hermes_hand", "pioneer_random", "pioneer_hand")


def with_history(task: Memory, k: int) -> Memory:
    """``task`` with the inputs ``[perception, action]`` of the ``k`` pairs before each
    pair appended to its inputs, newest first: ``[N, n_inputs (k + 1)]``."""
    if not task.persistence:
        raise ValueError(f"--history needs a robot memory, whose inputs begin with the perception; {task.name} is not")
    return dataclasses.replace(
        task,
        arch=Architecture(task.arch.n_inputs * (k + 1), task.arch.hidden, task.arch.n_outputs),
        train_inputs=history_inputs(task.train_inputs, task.train_targets, k),
        test_inputs=history_inputs(task.test_inputs, task.test_targets, k),
    )


def history_inputs(inputs: torch.Tensor, targets: torch.Tensor, k: int) -> torch.Tensor:
    """``inputs [N, n_inputs]`` of recorded pairs in order, with the ``k`` previous pairs'
    inputs appended where pair t continues pair t - 1: its perception is where t - 1 led
    (the target, up to a wrap of a circular entry by 1)."""
    n_p = targets.shape[1]
    gap = (targets[:-1] - inputs[1:, :n_p]).abs()
    continues = torch.cat([torch.zeros(1, dtype=torch.bool), torch.minimum(gap, (gap - 1).abs()).amax(1) < 1e-5])
    columns, previous = [inputs], inputs
    for _ in range(k):
        shifted = torch.cat([previous[:1], previous[:-1]])
        previous = torch.where(continues[:, None], shifted, previous)
        columns.append(previous)
    return torch.cat(columns, 1)


def oracle_stopped(task: Memory, hidden: tuple[int, ...], seconds: float, seed: int) -> dict[str, float]:
    """Adam on ``task`` for ``seconds``: the final held-out error, the lowest one of the
    checks, each output's error at that check and the step at which it was measured."""
    lowest, at, per_output = float("inf"), 0, []
    for steps, adam in adam_descent(task, hidden, seed, seconds):
        errors = held_out_errors(task, adam.predict)
        error = sum(errors) / task.arch.n_outputs
        if error < lowest:
            lowest, at, per_output = error, steps, errors
    return {"final": error, "lowest": lowest, "lowest_at": at, "steps": steps, "per_output": per_output}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tasks", nargs="+", default=list(ROBOT_MEMORIES), help="fixed-memory tasks of the suite")
    parser.add_argument(
        "--hidden", type=int, nargs="+", action="append", help="hidden units (repeatable; default 8 8 and 64 64)"
    )
    parser.add_argument("--seconds", type=float, default=60.0, help="training time of each network (> 0)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--history", type=int, default=0, help="previous pairs' inputs added to each pair's (>= 0)")
    args = parser.parse_args(argv)
    if args.seconds <= 0:
        parser.error("--seconds must be > 0")
    if args.history < 0:
        parser.error("--history must be >= 0")
    torch.set_num_threads(1)
    for name in args.tasks:
        task = build(load_task_settings(name))
        if not isinstance(task, Memory):
            parser.error(f"--tasks must be fixed-memory tasks of the suite; {name} is a stream")
        if args.history:
            try:
                task = with_history(task, args.history)
            except ValueError as error:
                parser.error(str(error))
        for hidden in args.hidden or [[8, 8], [64, 64]]:
            result = oracle_stopped(task, tuple(hidden), args.seconds, args.seed)
            print(
                f"{name} hidden {tuple(hidden)} history {args.history}: lowest held-out error "
                f"{result['lowest']:.4g} at step {result['lowest_at']} of {result['steps']} (per output "
                f"{', '.join(f'{e:.3g}' for e in result['per_output'])}), final {result['final']:.4g}",
                flush=True,
            )


if __name__ == "__main__":
    main()
