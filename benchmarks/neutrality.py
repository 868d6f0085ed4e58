"""Neutrality: does anything but fitness move network sizes?

    python -m benchmarks.neutrality                    # 24 seeds -> benchmarks/results/neutrality/
    python -m benchmarks.neutrality --seeds 8 --generations 300 --out benchmarks/results/neutrality_short
    python -m benchmarks.neutrality --fitness learning --refined-draw participation --screening-steps 5 \\
        --populations 100 --seeds 16 --generations 200 --burn-in 50

Under the flat fitness (``--fitness flat``, the default) every individual is equally good
(the fitness returns zeros), so a neutral PBGA keeps each promoter on with probability 0.5
and each of the 2**n output patterns at 1 / 2**n, in expectation, forever. Setting:
architecture 4-(6,6)-3, the engine's default settings (elitism on and off) at P = 100 and
P = 400; per seed, the time average over generations ``--burn-in`` .. ``--generations`` of
the fraction of hidden and of output promoters on, of each output pattern's share and of
the outputs that an expresser expresses; then the mean and its standard error over seeds.
``--variant previous_elitism`` runs the elitism this engine had before (elites copied on
top of the neutral draws, ties broken among expressers only), which is biased.

Under the learning fitness (``--fitness learning``) the engine steps on a short-term memory
with refinement (and, with ``--screening-steps``, screening) on, but the evaluation and the
Adam steps are replaced (:func:`learning_fitness`): every output an individual expresses
has error 1 before learning and 1 / (1 + s) after s Adam steps, whatever its genes. Only
being refined or screened helps, so which individuals the engine chooses to refine is all
that selection sees. Individuals that express no output have nothing to learn and rank
last, so the output promoters rise whatever the choice; the hidden fraction and the outputs
of an expresser stay neutral when every expresser has the same chance to be refined.
``--variant largest_refined_first`` refines the individuals with the most expressed units
(the same number as the engine would), which is biased. Writes ``neutrality.{md,json}``
into ``--out`` (:mod:`benchmarks.report`).
"""

from __future__ import annotations

import math
import multiprocessing
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from matplotlib.figure import Figure

import pbga_torch as pb
from benchmarks.report import markdown_table, parse_args, publish, results_parser
from pbga_torch.core import engine as engine_module
from pbga_torch.core import selection
from pbga_torch.core.express import Phenotype, mask_unexpressed
from pbga_torch.core.genome import Population, pattern_name
from pbga_torch.core.refinement import AdamState, RefinedDraw

ARCH = pb.Architecture(n_inputs=4, hidden=(6, 6), n_outputs=3)
#: (population, elitism) settings of the table.
SETTINGS = ((100, True), (100, False), (400, True), (400, False))
VARIANTS = ("current", "previous_elitism", "largest_refined_first", "uniform_refined")
FITNESSES = ("flat", "learning")
#: Outputs expressed by an individual that expresses any, when each promoter is on with
#: probability 0.5: E[m | m >= 1] for m ~ Binomial(n, 0.5).
NEUTRAL_EXPRESSED_OUTPUTS = ARCH.n_outputs * 0.5 / (1 - 0.5**ARCH.n_outputs)


@dataclass(frozen=True)
class Drift:
    """Time averages of one run (or their mean over seeds, with standard errors).

    Attributes:
        hidden: fraction of hidden promoters on.
        output: fraction of output promoters on.
        shares: ``[2**n_outputs]`` share of each output pattern, pattern code order.
        expressed_outputs: outputs expressed by an individual that expresses any.
    """

    hidden: float
    output: float
    shares: list[float]
    expressed_outputs: float


def flat_fitness(phenotype: Phenotype, patterns: torch.Tensor) -> torch.Tensor:
    """Every individual equally good on every output."""
    return torch.zeros(len(phenotype), patterns.shape[1])


def drift(
    population: int,
    elitism: bool,
    seed: int,
    generations: int,
    burn_in: int,
    fitness: str = "flat",
    changes: dict[str, Any] | None = None,
) -> Drift:
    """One run under ``fitness`` (``"flat"``: :func:`flat_fitness`; ``"learning"``: a
    one-pair memory under :func:`learning_fitness`) at the default settings with
    ``changes`` (PBGAConfig fields)."""
    config = pb.PBGAConfig(population=population, elitism=elitism, **(changes or {}))
    engine = pb.PBGA(ARCH, config, seed=seed)
    memory = pb.ShortTermMemory(1, ARCH.n_inputs, ARCH.n_outputs)
    memory.add(torch.zeros(1, ARCH.n_inputs), torch.full((1, ARCH.n_outputs), 0.5))
    n_hidden = ARCH.layout.n_hidden_units
    hidden = output = expressed = 0.0
    shares = torch.zeros(2**ARCH.n_outputs)
    with learning_fitness() if fitness == "learning" else nullcontext():
        for generation in range(generations):
            engine.step(flat_fitness if fitness == "flat" else memory)
            if generation >= burn_in:
                promoters = engine.population.promoters
                hidden += float(promoters[:, :n_hidden].float().mean())
                output += float(promoters[:, n_hidden:].float().mean())
                shares += torch.bincount(engine.population.pattern_codes(), minlength=len(shares)) / population
                outputs = engine.population.output_patterns().sum(1)
                expressed += float(outputs[outputs > 0].float().mean()) if bool((outputs > 0).any()) else 0.0
    count = generations - burn_in
    return Drift(hidden / count, output / count, (shares / count).tolist(), expressed / count)


@contextmanager
def learning_fitness() -> Iterator[None]:
    """Within the block, an engine's evaluation on a memory gives every expressed output
    the error 1, and its Adam steps (refinement and screening) leave the genes as they are
    and give the error ``1 / (1 + steps)``: learning helps, and equally whatever the genes."""
    original_errors, original_refine = engine_module.memory_errors, engine_module.refine

    def errors(population: Population, inputs: torch.Tensor, targets: torch.Tensor, budget_bytes: int):
        flat = population.genes.new_ones(len(population), ARCH.n_outputs)
        return mask_unexpressed(flat, population.output_patterns())

    def refine(population: Population, inputs, targets, steps: int, rate, budget_bytes, state=None):
        learnt = population.genes.new_full((len(population), ARCH.n_outputs), 1.0 / (1 + steps))
        ended = AdamState.fresh(population.genes) if state is None else state
        return population.genes.clone(), mask_unexpressed(learnt, population.output_patterns()), ended

    engine_module.memory_errors, engine_module.refine = errors, refine
    try:
        yield
    finally:
        engine_module.memory_errors, engine_module.refine = original_errors, original_refine


@contextmanager
def largest_refined_first() -> Iterator[None]:
    """Within the block, the engine refines as many individuals as it would, but those with
    the most expressed units (a biased variant)."""
    original_rows, original_refine = engine_module.refined_rows, pb.PBGA.refine
    units: dict[str, torch.Tensor] = {}

    def rows(errors: torch.Tensor, output_patterns: torch.Tensor, *args: Any) -> torch.Tensor:
        count = len(original_rows(errors, output_patterns, *args))
        return units["of"].argsort(descending=True, stable=True)[:count].sort().values

    def refine(self: pb.PBGA, memory: pb.ShortTermMemory, population: Population, *args: Any) -> Any:
        units["of"] = population.expressed_units().sum(1)
        return original_refine(self, memory, population, *args)

    engine_module.refined_rows, pb.PBGA.refine = rows, refine
    try:
        yield
    finally:
        engine_module.refined_rows, pb.PBGA.refine = original_rows, original_refine


@contextmanager
def uniform_refined() -> Iterator[None]:
    """Within the block, the engine refines as many individuals as it would, drawn
    uniformly among those that express an output: a reference that is neutral among
    expressers by construction."""
    original = engine_module.refined_rows

    def rows(errors: torch.Tensor, output_patterns: torch.Tensor, *args: Any) -> torch.Tensor:
        count, generator = len(original(errors, output_patterns, *args)), args[-1]
        expressers = output_patterns.any(1).nonzero().squeeze(1)
        order = torch.randperm(len(expressers), generator=generator, device=expressers.device)
        return expressers[order[:count]].sort().values

    engine_module.refined_rows = rows
    try:
        yield
    finally:
        engine_module.refined_rows = original


def _one_run(task: tuple[int, bool, int, int, int, str, str, dict[str, Any]]) -> Drift:
    population, elitism, seed, generations, burn_in, variant, fitness, changes = task
    torch.set_num_threads(1)
    contexts = {
        "previous_elitism": previous_elitism,
        "largest_refined_first": largest_refined_first,
        "uniform_refined": uniform_refined,
    }
    with contexts.get(variant, nullcontext)():
        return drift(population, elitism, seed, generations, burn_in, fitness, changes)


def drift_runs(
    population: int,
    elitism: bool,
    seeds: int,
    generations: int,
    burn_in: int,
    variant: str = "current",
    jobs: int = 1,
    fitness: str = "flat",
    changes: dict[str, Any] | None = None,
) -> list[Drift]:
    """:func:`drift` for seeds 0 .. seeds - 1, in ``jobs`` processes."""
    tasks = [(population, elitism, seed, generations, burn_in, variant, fitness, changes) for seed in range(seeds)]
    if jobs == 1:
        return [_one_run(task) for task in tasks]
    with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("fork")) as pool:
        return list(pool.map(_one_run, tasks))


def mean_and_error(runs: list[Drift]) -> tuple[Drift, Drift]:
    """Mean over seeds and its standard error (sample sd / sqrt(seeds))."""

    def stats(values: list[float]) -> tuple[float, float]:
        mean = sum(values) / len(values)
        variance = sum((v - mean) ** 2 for v in values) / max(len(values) - 1, 1)
        return mean, math.sqrt(variance / len(values))

    hidden, output = stats([r.hidden for r in runs]), stats([r.output for r in runs])
    shares = [stats([r.shares[k] for r in runs]) for k in range(len(runs[0].shares))]
    expressed = stats([r.expressed_outputs for r in runs])
    return (
        Drift(hidden[0], output[0], [s[0] for s in shares], expressed[0]),
        Drift(hidden[1], output[1], [s[1] for s in shares], expressed[1]),
    )


@contextmanager
def previous_elitism() -> Iterator[None]:
    """Within the block, the elitism of the engine before this study: elite copies on top
    of the neutral draws, nothing charged to their processes (a biased variant)."""
    original = selection.charged_draws

    def uncharged(weights: torch.Tensor, output_patterns: torch.Tensor, charge: torch.Tensor):
        return original(weights, output_patterns, torch.zeros_like(charge))

    selection.charged_draws = uncharged
    try:
        yield
    finally:
        selection.charged_draws = original


def study(
    seeds: int,
    generations: int,
    burn_in: int,
    variant: str,
    jobs: int,
    fitness: str,
    changes: dict[str, Any],
    populations: list[int],
) -> dict[str, Any]:
    rows = []
    for population, elitism in (setting for setting in SETTINGS if setting[0] in populations):
        runs = drift_runs(population, elitism, seeds, generations, burn_in, variant, jobs, fitness, changes)
        mean, error = mean_and_error(runs)
        rows.append({"population": population, "elitism": elitism, "mean": mean.__dict__, "error": error.__dict__})
        print(
            f"P={population} elitism={elitism}: hidden {mean.hidden:.4f} ± {error.hidden:.4f}, "
            f"output {mean.output:.4f} ± {error.output:.4f}, pattern 000 {mean.shares[0]:.4f} ± {error.shares[0]:.4f}, "
            f"outputs of an expresser {mean.expressed_outputs:.4f} ± {error.expressed_outputs:.4f}",
            flush=True,
        )
    return {
        "variant": variant,
        "fitness": fitness,
        "changes": changes,
        "seeds": seeds,
        "generations": generations,
        "burn_in": burn_in,
        "architecture": str(ARCH),
        "rows": rows,
    }


def report(results: dict[str, Any]) -> tuple[str, dict[str, Figure]]:
    names = [pattern_name(code, ARCH.n_outputs) for code in range(2**ARCH.n_outputs)]
    table = []
    for row in results["rows"]:
        mean, error = row["mean"], row["error"]
        worst = max(range(len(names)), key=lambda k: abs(mean["shares"][k] - 1 / len(names)))
        table.append(
            [
                str(row["population"]),
                "on" if row["elitism"] else "off",
                f"{mean['hidden']:.4f} ± {error['hidden']:.4f}",
                f"{mean['output']:.4f} ± {error['output']:.4f}",
                f"{mean['shares'][0]:.4f} ± {error['shares'][0]:.4f}",
                f"{names[worst]} {mean['shares'][worst]:.4f} ± {error['shares'][worst]:.4f}",
                f"{mean['expressed_outputs']:.4f} ± {error['expressed_outputs']:.4f}",
            ]
        )
    text = (
        f"{results['fitness'].capitalize()} fitness, architecture {results['architecture']}, default settings "
        f"with {results['changes'] or 'no changes'}, variant `{results['variant']}`: time averages over "
        f"generations {results['burn_in']}-{results['generations']}, mean ± standard error over "
        f"{results['seeds']} seeds. Neutral: 0.5 for the promoter fractions, {1 / len(names):.3f} for every "
        f"pattern, {NEUTRAL_EXPRESSED_OUTPUTS:.4f} outputs of an expresser.\n\n"
        + markdown_table(
            ["P", "elitism", "hidden on", "output on", "pattern 000", "farthest pattern", "outputs of an expresser"],
            table,
        )
    )
    return text, {}


def main(argv: list[str] | None = None) -> list[Path]:
    parser = results_parser(__doc__, "neutrality")
    parser.add_argument("--seeds", type=int, default=24)
    parser.add_argument("--generations", type=int, default=600)
    parser.add_argument("--burn-in", type=int, default=100)
    parser.add_argument("--variant", choices=VARIANTS, default="current")
    parser.add_argument("--jobs", type=int, default=2, help="processes (default 2)")
    parser.add_argument("--fitness", choices=FITNESSES, default="flat")
    parser.add_argument("--refined-draw", choices=[str(d) for d in RefinedDraw], default=None)
    parser.add_argument("--screening-steps", type=int, default=None)
    parser.add_argument("--populations", type=int, nargs="+", choices=[100, 400], default=[100, 400])
    args = parse_args(parser, argv, {"seeds": 2, "generations": 2, "jobs": 1})
    if not 0 <= args.burn_in < args.generations:
        parser.error(f"--burn-in must be in [0, --generations), got {args.burn_in}")
    changes = {
        name: value
        for name, value in (("refined_draw", args.refined_draw), ("screening_steps", args.screening_steps))
        if value is not None
    }
    results = study(
        args.seeds, args.generations, args.burn_in, args.variant, args.jobs, args.fitness, changes, args.populations
    )
    return publish(args.out, "neutrality", results, report)


if __name__ == "__main__":
    main()
