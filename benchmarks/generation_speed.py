"""Time per PBGA generation, per stage, and peak memory, against a naive per-individual
loop and a plain batched forward pass of the same shapes, measured in the same run.

    python -m benchmarks.generation_speed                  # P = 100 .. 100 000 -> benchmarks/results/generation_speed/
    python -m benchmarks.generation_speed --sizes 100 1000 --repeats 20
    python -m benchmarks.generation_speed --sizes 1000 --repeats 200 --clock thread

Architecture 6-8-8-4, a short-term memory of 200 pairs. Each population size runs in a
fresh subprocess so that its peak resident memory (ru_maxrss above the interpreter with
torch loaded, taken after three engine steps and before the baselines run) is its own.
The generation is evolution alone (``refinement_steps=0``), which the loop and the forward
pass match; the default generation, with ``PBGAConfig``'s 30 refinement steps on the
elites, is timed beside it. Ratios: generation / plain forward (the aim is <= 1.5 at
P = 1 000) and naive loop / generation (the aim is >= 30). ``--clock wall`` (the default)
times with ``time.perf_counter``; ``--clock thread`` with ``time.thread_time``, the CPU
time of the timing thread, so that waiting for a core on a loaded machine does not count
(the naive loop is timed on the same clock). Prints the table row by row,
and writes it (``generation_speed.md``) and the rows (``generation_speed.json``) into
``--out``, each with its provenance (:mod:`benchmarks.report`).
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import torch
import torch.nn.functional as F

import pbga_torch as pb
from benchmarks.report import parse_args, processor, results_parser, write_results
from pbga_torch.core import selection
from pbga_torch.core.express import memory_errors
from pbga_torch.core.genome import Population
from pbga_torch.core.variation import reproduce

ARCH = pb.Architecture(n_inputs=6, hidden=(8, 8), n_outputs=4)
MEMORY = 200
NAIVE_BUDGET_S = 60.0  # the naive loop runs only where one generation is estimated below this
#: ``--clock``: what the times are measured on
CLOCKS: dict[str, Callable[[], float]] = {"wall": time.perf_counter, "thread": time.thread_time}


def median_times(
    functions: dict[str, Callable[[], object]], repeats: int, clock: Callable[[], float] = time.perf_counter
) -> dict[str, float]:
    """Median time in ms on ``clock`` (seconds) of each function over ``repeats`` rounds,
    after a warm-up.

    The functions run interleaved, one call each per round, so that a slow spell of the
    machine hits all of them alike and their ratios stay meaningful.
    """
    times: dict[str, list[float]] = {name: [] for name in functions}
    for fn in functions.values():
        fn()
    for _ in range(repeats):
        for name, fn in functions.items():
            start = clock()
            fn()
            times[name].append(1e3 * (clock() - start))
    return {name: sorted(t)[len(t) // 2] for name, t in times.items()}


def plain_forward(weights: list[torch.Tensor], biases: list[torch.Tensor], x: torch.Tensor) -> torch.Tensor:
    """Dense batched forward of P unmasked networks with biases, ``[P, n_outputs, B]``:
    the fastest plain formulation found (matmuls writing ``[P, units, B]``, in-place bias
    and sigmoid), so the ratio to it is the price of masks, gains and the GA around them."""
    p, width, fan_in = weights[0].shape
    h = (weights[0].reshape(p * width, fan_in) @ x.T).view(p, width, -1).add_(biases[0]).sigmoid_()
    for w, b in zip(weights[1:], biases[1:]):
        h = torch.bmm(w, h).add_(b).sigmoid_()
    return h


def naive_generation(
    population: Population, x: torch.Tensor, y: torch.Tensor, config: pb.PBGAConfig, generator: torch.Generator
) -> None:
    """The same generation written the obvious way: a Python loop over individuals."""
    layout = ARCH.layout
    size = len(population)
    errors = torch.full((size, ARCH.n_outputs), float("inf"))
    for i in range(size):
        h, kept = x, torch.arange(ARCH.n_inputs)
        for layer in range(ARCH.n_layers):
            unit = layout.layer_genes(population.genes, layer)[i]
            on = layout.layer_promoters(population.promoters, layer)[i].nonzero().squeeze(1)
            h = torch.sigmoid(unit[on, -1] * F.linear(h, unit[on][:, kept], unit[on, -2]))
            kept = on
        errors[i, kept] = (h - y[:, kept]).square().mean(0)
    patterns = population.output_patterns()
    members = [patterns[:, k].nonzero().squeeze(1).tolist() for k in range(ARCH.n_outputs)]
    children = []
    for _ in range(size):
        parents = []
        for _ in range(2):
            k = int(torch.randint(ARCH.n_outputs, (1,), generator=generator))
            a, b = (members[k][int(torch.randint(len(members[k]), (1,), generator=generator))] for _ in range(2))
            parents.append(a if errors[a, k] <= errors[b, k] else b)
        genes = population.genes[parents[0]].clone()
        for u in range(layout.n_units):
            if float(torch.rand(1, generator=generator)) < 0.5:
                genes[layout.gene_unit == u] = population.genes[parents[1], layout.gene_unit == u]
        mutate = torch.rand(layout.n_genes, generator=generator) < config.mutation_rate
        genes += mutate * torch.randn(layout.n_genes, generator=generator) * config.mutation_scale
        children.append(genes)
    torch.stack(children)


def measure(size: int, repeats: int, clock: str = "wall") -> dict:
    base_rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    generator = torch.Generator().manual_seed(0)
    x = torch.rand(MEMORY, ARCH.n_inputs, generator=generator)
    y = torch.rand(MEMORY, ARCH.n_outputs, generator=generator)
    memory = pb.ShortTermMemory(MEMORY, ARCH.n_inputs, ARCH.n_outputs)
    memory.add(x, y)
    config = pb.PBGAConfig(population=size, refinement_steps=0)
    engine = pb.PBGA(ARCH, config, seed=0)
    for _ in range(3):
        engine.step(memory)
    # The engine's own peak, before the baselines allocate their (unchunked) activations.
    engine_peak_mib = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - base_rss) / 1024
    refined = pb.PBGA(ARCH, pb.PBGAConfig(population=size), seed=0)
    for _ in range(3):
        refined.step(memory)
    patterns = engine.population.output_patterns()
    weights = selection.participation_weights(patterns)
    ranked = selection.ranking_errors(engine.errors, patterns)

    @torch.inference_mode()  # as the engine selects
    def select() -> torch.Tensor:
        elites = selection.select_elites(engine.errors, patterns, weights, engine.generator)
        candidates, draws = selection.charged_draws(weights, patterns, elites.charge)
        n_offspring = size - len(elites.indices)
        return selection.select_parents(
            ranked, candidates, draws, n_offspring, config.tournament_size, engine.generator
        )

    parents = select()
    dense_w = [torch.randn(size, w, f, generator=generator) for f, w in zip(ARCH.widths[:-1], ARCH.widths[1:])]
    dense_b = [torch.randn(size, w, 1, generator=generator) for w in ARCH.widths[1:]]
    row = {"P": size}
    row |= median_times(
        {
            "generation_ms": lambda: engine.step(memory),
            "default_generation_ms": lambda: refined.step(memory),
            "evaluation_ms": lambda: memory_errors(engine.population, x, y, config.eval_budget_bytes),
            "selection_ms": select,
            "variation_ms": lambda: reproduce(engine.population, parents, config, engine.generator),
            "plain_forward_ms": lambda: plain_forward(dense_w, dense_b, x),
        },
        repeats,
        CLOCKS[clock],
    )
    # Estimate the naive loop from 20 individuals before running it whole.
    small = engine.population[:20]
    naive = {"naive": lambda: naive_generation(small, x, y, config, generator)}
    estimate_ms = median_times(naive, 1, CLOCKS[clock])["naive"]
    naive = {"naive": lambda: naive_generation(engine.population, x, y, config, generator)}
    row["naive_ms"] = (
        median_times(naive, 1, CLOCKS[clock])["naive"] if estimate_ms * size / 20 < 1e3 * NAIVE_BUDGET_S else None
    )
    row["peak_rss_mib"] = engine_peak_mib
    return row


HEADER = (
    "| P | generation ms | evaluation ms | selection ms | variation ms | plain forward ms "
    "| generation / forward | naive loop ms | naive / generation | engine peak MiB "
    "| default generation ms (refined) |\n|" + " --- |" * 11
)


def table_row(r: dict) -> str:
    """A row of the table from :func:`measure`'s measurements."""
    naive = "not run" if r["naive_ms"] is None else f"{r['naive_ms']:.0f}"
    speedup = "" if r["naive_ms"] is None else f"{r['naive_ms'] / r['generation_ms']:.0f}x"
    return (
        f"| {r['P']:,} | {r['generation_ms']:.2f} | {r['evaluation_ms']:.2f} | {r['selection_ms']:.2f} "
        f"| {r['variation_ms']:.2f} | {r['plain_forward_ms']:.2f} "
        f"| {r['generation_ms'] / r['plain_forward_ms']:.2f} "
        f"| {naive} | {speedup} | {r['peak_rss_mib']:.0f} | {r['default_generation_ms']:.2f} |"
    )


def main(argv: list[str] | None = None) -> list[Path]:
    parser = results_parser(__doc__, "generation_speed", threads=None)
    parser.add_argument("--sizes", type=int, nargs="+", default=[100, 1_000, 10_000, 100_000])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--clock", choices=tuple(CLOCKS), default="wall", help="wall time or the thread's CPU time")
    parser.add_argument("--single", type=int, help=argparse.SUPPRESS)
    args = parse_args(parser, argv, {"repeats": 1})
    if args.single is not None:
        print(json.dumps(measure(args.single, args.repeats, args.clock)))
        return []
    title = (
        f"# {processor()}, {torch.get_num_threads()} torch threads, torch {torch.__version__}, "
        f"architecture {ARCH}, memory {MEMORY} pairs, median of {args.repeats} interleaved rounds "
        f"on the {args.clock} clock"
    )
    print(title + "\n\n" + HEADER, flush=True)
    rows = []
    root = Path(__file__).resolve().parents[1]
    for size in args.sizes:
        command = [sys.executable, "-m", "benchmarks.generation_speed", "--single", str(size)]
        out = subprocess.run(
            [*command, "--repeats", str(args.repeats), "--clock", args.clock],
            check=True,
            capture_output=True,
            text=True,
            cwd=root,
        ).stdout
        rows.append(json.loads(out))
        print(table_row(rows[-1]), flush=True)
    text = "\n".join([title, "", HEADER, *map(table_row, rows)]) + "\n"
    data = {"architecture": str(ARCH), "memory": MEMORY, "repeats": args.repeats, "clock": args.clock, "rows": rows}
    return write_results(args.out, "generation_speed", text, data, {})


if __name__ == "__main__":
    main()
