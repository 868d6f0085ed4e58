"""Is PBGA's gap to Adam one of capacity or of search? The hidden units that each output's
best network expresses, and Adam on MLPs of those sizes, at equal learning time.

    python -m benchmarks.refinement_capacity                                  # same_inputs_2x2, seed 0
    python -m benchmarks.refinement_capacity --task shared_4x4 --seeds 0 1 --per-output 1 8

For each seed and each ``--per-output`` k, PBGA at the library defaults (P = 200, one
thread) with ``refined_per_output=k`` learns the suite task's memory for ``--seconds``
(``benchmarks/suite``, the same data, held-out error per output over its variance). Its
world model takes each output from its best network; the table gives that network's
hidden units. Then full-batch Adam (the suite's ``adam`` learner) trains an MLP of each
of those sizes, and one of the maximum size, for the same time. When PBGA's error is that
of Adam at PBGA's sizes, the networks' weights are as good as gradient descent makes them,
and what separates PBGA from Adam at the maximum size is the size the search settled on.

Prints a table and writes ``benchmarks/results/refinement_capacity/<task>.json``.
"""

from __future__ import annotations

import argparse
import collections
import json
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import torch

from benchmarks.suite.measure import held_out_errors, training_memory
from benchmarks.suite.tasks import Memory, build, load_task_settings
from pbga_torch import PBGA, Architecture, PBGAConfig
from pbga_torch.baselines import AdamMLP

RESULTS = Path(__file__).parent / "results" / "refinement_capacity"
#: the suite's population and Adam's step size (benchmarks/suite/conf)
POPULATION, ADAM_RATE = 200, 0.01
#: Adam steps per ``learn`` call of :func:`adam_descent`
STEPS_PER_LEARN = 100


def evolve(task: Memory, per_output: int, seed: int, seconds: float) -> dict[str, Any]:
    """PBGA with ``refined_per_output=per_output`` for ``seconds``: its generations, held-out
    error per output and the hidden units per layer of each output's best network."""
    engine = PBGA(task.arch, PBGAConfig(population=POPULATION, refined_per_output=per_output), seed=seed)
    memory, start = training_memory(task), time.perf_counter()
    while time.perf_counter() - start < seconds:
        engine.step(memory)
    best = engine.errors.argmin(0)  # [n_outputs] the world model's module of each output
    hidden = engine.population.expressed_units()[best, :-1]  # [n_outputs, n_hidden_layers]
    return {
        "generations": engine.generation,
        "errors": held_out_errors(task, engine.world_model()),
        "hidden": [tuple(h) for h in hidden.tolist()],
    }


def adam_descent(task: Memory, hidden: tuple[int, ...], seed: int, seconds: float) -> Iterator[tuple[int, AdamMLP]]:
    """Full-batch Adam on the task's memory, a sigmoid MLP with ``hidden`` units, for
    ``seconds``: after every :data:`STEPS_PER_LEARN` steps, the steps so far and the
    learner (the time the caller takes between them counts)."""
    arch = Architecture(task.arch.n_inputs, hidden, task.arch.n_outputs)
    adam = AdamMLP(arch, STEPS_PER_LEARN, ADAM_RATE, torch.Generator().manual_seed(seed))
    memory, start, steps = training_memory(task), time.perf_counter(), 0
    while time.perf_counter() - start < seconds:
        adam.learn(memory)
        steps += STEPS_PER_LEARN
        yield steps, adam


def descend(task: Memory, hidden: tuple[int, ...], seed: int, seconds: float) -> dict[str, Any]:
    """Full-batch Adam on a sigmoid MLP with ``hidden`` units (at least 1 a layer) for
    ``seconds``: its steps and final held-out errors."""
    hidden = tuple(max(1, h) for h in hidden)
    ((steps, adam),) = collections.deque(adam_descent(task, hidden, seed, seconds), maxlen=1)  # the last
    return {"hidden": hidden, "steps": steps, "errors": held_out_errors(task, adam.predict)}


def measure(task_name: str, seeds: list[int], per_output: list[int], seconds: float) -> dict[str, Any]:
    torch.set_num_threads(1)
    task = build(load_task_settings(task_name))
    if not isinstance(task, Memory):
        raise SystemExit(f"--task must be a fixed-memory task of the suite; {task_name} is a stream")
    runs = []
    for seed in seeds:
        for k in per_output:
            pbga = evolve(task, k, seed, seconds)
            sizes = sorted(set(pbga["hidden"]))
            adam = [descend(task, size, seed, seconds) for size in sizes]
            runs.append({"seed": seed, "refined_per_output": k, "pbga": pbga, "adam_at_pbga_sizes": adam})
        runs.append({"seed": seed, "adam_at_maximum": descend(task, task.arch.hidden, seed, seconds)})
    return {"task": task_name, "arch": str(task.arch), "seconds": seconds, "runs": runs}


def rounded(errors: list[float]) -> str:
    return ", ".join(f"{e:.2g}" for e in errors)


def row(seed: int, learner: str, adam: dict[str, Any]) -> str:
    return f"| {seed} | {learner} | {tuple(adam['hidden'])} | {adam['steps']} | {rounded(adam['errors'])} |"


def table(result: dict[str, Any]) -> str:
    lines = [
        f"{result['task']} ({result['arch']}), {result['seconds']:g} s each; held-out error / variance per output",
        "",
        "| seed | learner | hidden units | generations / steps | error per output |",
        "| --- | --- | --- | --- | --- |",
    ]
    for run in result["runs"]:
        if "adam_at_maximum" in run:
            lines.append(row(run["seed"], "Adam, maximum size", run["adam_at_maximum"]))
            continue
        pbga = run["pbga"]
        hidden = "; ".join(f"{tuple(h)}" for h in pbga["hidden"])
        lines.append(
            f"| {run['seed']} | PBGA, refined_per_output={run['refined_per_output']} | {hidden} (per output) "
            f"| {pbga['generations']} | {rounded(pbga['errors'])} |"
        )
        lines += [row(run["seed"], "Adam at that size", adam) for adam in run["adam_at_pbga_sizes"]]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", default="same_inputs_2x2", help="a fixed-memory task of benchmarks/suite/conf/task")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--per-output", type=int, nargs="+", default=[1, 8], help="refined_per_output values")
    parser.add_argument("--seconds", type=float, default=20.0, help="learning time of every learner (> 0)")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    if args.seconds <= 0 or min(args.per_output) < 1:
        parser.error("--seconds must be > 0 and every --per-output >= 1")
    result = measure(args.task, args.seeds, args.per_output, args.seconds)
    print(table(result))
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"{args.task}.json"
    path.write_text(json.dumps(result, indent=1))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
