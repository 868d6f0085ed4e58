"""How low can the held-out error of a suite task go? Adam stopped by an oracle.

    python -m benchmarks.memory_floor                                   # the four robot memories
    python -m benchmarks.memory_floor --tasks hermes_hand --hidden 64 64 --seconds 60

Full-batch Adam (the suite's ``adam`` learner, learning rate 0.01) trains an MLP of
``--hidden`` units on each task's memory for ``--seconds``, and the held-out error / variance
(mean over the outputs, as the suite reports it) is measured every 100 steps. The lowest
of these is an optimistic bound for this network: it is chosen on the held-out pairs
themselves, which no learner may do. When it is close to what every learner reaches, the
error left is the recorded pairs' noise (what the perception does not tell about the next
one), not a failure of the search.

Prints one line per task and network.
"""

from __future__ import annotations

import argparse
import time

import torch

from benchmarks.refinement_capacity import ADAM_RATE
from benchmarks.suite.measure import held_out_errors, training_memory
from benchmarks.suite.tasks import Memory, build, load_task_settings
from pbga_torch import Architecture
from pbga_torch.baselines import AdamMLP

ROBOT_MEMORIES = ("hermes_random", "hermes_hand", "pioneer_random", "pioneer_hand")
STEPS_PER_CHECK = 100


def oracle_stopped(task: Memory, hidden: tuple[int, ...], seconds: float, seed: int) -> dict[str, float]:
    """Adam on ``task`` for ``seconds``: the final held-out error, the lowest one of the
    checks and the step at which it was measured."""
    arch = Architecture(task.arch.n_inputs, hidden, task.arch.n_outputs)
    adam = AdamMLP(arch, STEPS_PER_CHECK, ADAM_RATE, torch.Generator().manual_seed(seed))
    memory, start, steps = training_memory(task), time.perf_counter(), 0
    lowest, at = float("inf"), 0
    while time.perf_counter() - start < seconds:
        adam.learn(memory)
        steps += STEPS_PER_CHECK
        error = sum(held_out_errors(task, adam.predict)) / task.arch.n_outputs
        if error < lowest:
            lowest, at = error, steps
    return {"final": error, "lowest": lowest, "lowest_at": at, "steps": steps}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tasks", nargs="+", default=list(ROBOT_MEMORIES), help="fixed-memory tasks of the suite")
    parser.add_argument(
        "--hidden", type=int, nargs="+", action="append", help="hidden units (repeatable; default 8 8 and 64 64)"
    )
    parser.add_argument("--seconds", type=float, default=60.0, help="training time of each network (> 0)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.seconds <= 0:
        parser.error("--seconds must be > 0")
    torch.set_num_threads(1)
    for name in args.tasks:
        task = build(load_task_settings(name))
        if not isinstance(task, Memory):
            parser.error(f"--tasks must be fixed-memory tasks of the suite; {name} is a stream")
        for hidden in args.hidden or [[8, 8], [64, 64]]:
            result = oracle_stopped(task, tuple(hidden), args.seconds, args.seed)
            print(
                f"{name} hidden {tuple(hidden)}: lowest held-out error {result['lowest']:.4f} at step "
                f"{result['lowest_at']} of {result['steps']}, final {result['final']:.4f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
