"""Memory estimates of a task's run, checked before anything is allocated.

A run's tensors live on one device: the PBGA engines' populations and what a generation
allocates beside them, the evaluation chunks, the strategies' rollouts through the world
model, the short-term memories. :func:`mdb_parts` and :func:`replay_parts` estimate each
of these shares (a :class:`Part`) from the settings alone, building nothing, and
:func:`check_fits` refuses a run whose shares add up to more than the device has available
(:func:`available_bytes`) with a :class:`~pbga_torch.tasks.settings.ConfigError` that
gives the estimate, its largest share and the settings that size it. The tasks' settings
call it once they are checked, so that a run too large for the machine stops with one
line instead of an allocation failure, or minutes of swapping, later.

Each share is the peak of the tensors that are alive together, counted from what the
code allocates (:class:`~pbga_torch.core.engine.PBGA`'s step, the rollouts of
:func:`~pbga_torch.mdb.fitness.strategy_fitness`): an estimate within a small factor of
the peak, not an exact count, and a few MiB for the shipped configs.
"""

from __future__ import annotations

import dataclasses
import itertools
import os
from collections.abc import Sequence
from dataclasses import dataclass

import torch

from pbga_torch.core.config import PBGAConfig, Selection
from pbga_torch.core.refinement import Inheritance, Refined
from pbga_torch.mdb.config import MDBConfig
from pbga_torch.tasks.settings import ConfigError

#: Bytes of a long (int64) or float64 element, which the mutation's position draws use.
WIDE = 8


@dataclass(frozen=True)
class Part:
    """One share of a run's memory.

    Attributes:
        what: what it holds, e.g. ``"world-model population (400 x 194 genes, float32)"``.
        held: the bytes it keeps for the whole run.
        working: the bytes it adds while its step runs; the steps run one after another,
            so only the largest part's count at once.
        settings: the settings that size it, as written on the command line.
    """

    what: str
    held: int
    working: int
    settings: tuple[str, ...]


def run_bytes(parts: Sequence[Part]) -> int:
    """The peak of a run of ``parts``: what they all hold, and the largest working bytes."""
    return sum(part.held for part in parts) + max((part.working for part in parts), default=0)


def gene_count(widths: Sequence[int]) -> int:
    """Genes of one individual of the maximum architecture ``widths`` (inputs first): each
    unit's inbound weights, bias and gain (the ``n_genes`` of
    :class:`~pbga_torch.core.genome.GeneLayout`, counted without building it)."""
    return sum(width * (fan_in + 2) for fan_in, width in itertools.pairwise(widths))


def engine_bytes(widths: Sequence[int], config: PBGAConfig, samples: int | None) -> tuple[int, int]:
    """The bytes one PBGA engine of the maximum architecture ``widths`` (inputs first)
    holds, and those a generation adds at its peak.

    The engine holds its population (genes ``[P, n_genes]``, promoters ``[P, n_units]``,
    errors ``[P, n_outputs]``) and what the selection's sorts leave to the allocator;
    breeding makes the offspring, with the mutation's draws beside them, and the next
    generation from both; the next generation is then evaluated while the current one is
    still held, in chunks of activations bounded by ``eval_budget_bytes`` (a single
    individual's may exceed it), and refined by gradient when the config asks, with Adam's
    moments (two ``[P, n_genes]``, held with Lamarckian inheritance, and carried and
    updated during the step), the refined rows' copies and what autograd keeps.

    Args:
        samples: the pairs of the memory it is evaluated on (its capacity), or None for a
            fitness function (which gets no refinement), whose phenotype of the whole
            population is counted here and whose own tensors are a part of their own.

    Returns:
        held and working bytes (:class:`Part`).
    """
    size, item = config.population, config.torch_dtype.itemsize
    n_genes, n_units, n_outputs = gene_count(widths), sum(widths[1:]), widths[-1]
    genes = size * n_genes * item
    scales = size * item if config.mutation_adaptation else 0
    population = genes + size * n_units + size * n_outputs * item + scales
    held = population + (genes if config.refinement_steps and config.inheritance == Inheritance.baldwinian else 0)
    # The selection's sorted errors, weights and levels per output, and two draws per
    # offspring: on the CPU the allocator keeps much of what they took.
    outputs = 1 if config.selection == Selection.single_objective else n_outputs
    held += size * (8 * outputs + 20) * WIDE
    # the mutated positions and their noise; below a rate of 1 the float64 gaps and sums they are drawn from
    drawn = WIDE + item if config.mutation_rate == 1.0 else 4 * WIDE + item
    mutation = int(size * n_genes * config.mutation_rate * drawn)
    breeding = population + max(population, mutation)  # the offspring, then the next generation
    if samples is None:
        return held, max(breeding, population + genes)
    per_individual = 3 * samples * max(widths[1:]) * item  # as express.evaluation_chunk counts it
    chunk = max(1, min(size, config.eval_budget_bytes // per_individual))
    working = max(breeding, population + chunk * (per_individual + n_genes * item))
    if config.refinement_steps:
        refined = size if config.refined == Refined.population else min(size, config.refined_per_output * n_outputs)
        lamarckian = config.inheritance == Inheritance.lamarckian
        held += 2 * genes + size * item if lamarckian else 0  # Adam's moments and steps, kept from step to step
        moments = 4 * genes if lamarckian else 0  # the carried and the updated ones
        chunk = max(1, min(refined, config.eval_budget_bytes // 2 // per_individual))
        descent = 4 * refined * n_genes * item + chunk * (5 * per_individual + 2 * n_genes * item)
        working = max(working, population + genes + moments + descent)
    return held, working


def mdb_parts(mdb: MDBConfig, pbga: PBGAConfig, n_perceptions: int, n_actions: int, obs_dim: int) -> list[Part]:
    """The parts of an MDB run's memory: its three engines (and with ``events`` its two
    event-model engines, at most), the strategies' rollouts,
    the world models' fitness over several steps (with ``world_model_steps`` > 1) and the
    two short-term memories.

    Args:
        n_perceptions, n_actions: the body's perception and action widths.
        obs_dim: the width of the robot's observation, which the rollouts' satisfaction
            fills for every predicted step.
    """
    n_p, n_a, hidden, capacity = n_perceptions, n_actions, tuple(mdb.hidden), mdb.memory_capacity
    item, dtype, widest = pbga.torch_dtype.itemsize, str(pbga.dtype), max(mdb.hidden)
    world, internal, strategy = (n_p + n_a, *hidden, n_p), (n_p + n_a, *hidden, 1), (n_p, *hidden, n_a)
    strategies = dataclasses.replace(pbga, population=mdb.strategy_population, selection=Selection.single_objective)
    sizes = ("pbga.population", "mdb.hidden")
    parts = [
        _population("world-model", world, pbga, capacity, sizes),
        _population("internal-model", internal, pbga, capacity, sizes),
        _population("strategy", strategy, strategies, None, ("mdb.strategy_population", "mdb.hidden")),
    ]
    if mdb.events:
        events = (2 * mdb.event_memory, ("pbga.population", "mdb.hidden", "mdb.event_memory"))
        parts += [_population(f"{event} event-model", internal, pbga, *events) for event in ("contact", "arrival")]
    # Per candidate and start perception: the strategy's activations, the world model's
    # (one module per perception at most), the perception, action and prediction, and the
    # float64 observation that the satisfaction is computed on; beside the next strategy
    # generation and its phenotype.
    rollout = item * (2 * (1 + n_p) * widest + 4 * (n_p + n_a)) + 2 * WIDE * obs_dim
    next_generation = mdb.strategy_population * (2 * gene_count(strategy) * item + sum(strategy[1:]))
    parts.append(
        Part(
            f"strategies' rollouts ({_count(mdb.strategy_population)} candidates x "
            f"{_count(mdb.start_perceptions)} start perceptions, {dtype})",
            0,
            mdb.strategy_population * mdb.start_perceptions * rollout + next_generation,
            ("mdb.strategy_population", "mdb.start_perceptions"),
        )
    )
    if mdb.predict_change and mdb.world_model_steps > 1:
        # Every run of consecutive pairs (at most one per pair) through every world model at
        # once, beside the next generation and its phenotype.
        per_run = item * (n_p + n_a + 2 * widest + 3 * n_p)
        parts.append(
            Part(
                f"world models' {mdb.world_model_steps}-step fitness ({_count(pbga.population)} models x "
                f"{_count(capacity)} runs, {dtype})",
                0,
                pbga.population * (capacity * per_run + 2 * gene_count(world) * item + sum(world[1:])),
                ("pbga.population", "mdb.memory_capacity"),
            )
        )
    parts.append(
        Part(
            f"short-term memories (2 x {_count(capacity)} pairs)",
            capacity * (2 * (n_p + n_a) + n_p + 1) * item + 2 * capacity * WIDE,
            0,
            ("mdb.memory_capacity",),
        )
    )
    return parts


def replay_parts(pbga: PBGAConfig, hidden: Sequence[int], memory_capacity: int, n_sensors: int) -> list[Part]:
    """The parts of a replay's memory: PBGA and the fixed-topology GA (two engines of the
    same size), the Adam MLP of the same maximum network, and the short-term memory of
    ``memory_capacity`` pairs ``(n_sensors + 2) -> n_sensors``."""
    widths = (n_sensors + 2, *hidden, n_sensors)
    sizes, weights = ("pbga.population", "task.hidden"), gene_count(widths)
    return [
        _population("PBGA", widths, pbga, memory_capacity, sizes),
        _population("fixed-topology GA", widths, pbga, memory_capacity, sizes),
        Part(
            f"Adam MLP ({_count(weights)} weights)",
            4 * weights * 4,  # float32 parameters, gradients and Adam's two moments
            3 * memory_capacity * sum(hidden) * 4,
            ("task.hidden",),
        ),
        Part(
            f"short-term memory ({_count(memory_capacity)} pairs)",
            memory_capacity * (2 * n_sensors + 2) * 4 + memory_capacity * WIDE,
            0,
            ("task.memory_capacity",),
        ),
    ]


def available_bytes(device: torch.device) -> int | None:
    """The bytes a run may still allocate on ``device``: a CUDA device's free memory; on
    the CPU the memory the system has available (``MemAvailable`` of ``/proc/meminfo`` on
    Linux, else the free pages); None where that is not known."""
    if device.type == "cuda":
        return torch.cuda.mem_get_info(device)[0]
    if device.type != "cpu":
        return None
    try:
        with open("/proc/meminfo") as info:
            for line in info:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024  # in kB
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # a name this system does not know
        return None


def check_fits(parts: Sequence[Part], device: str) -> None:
    """Refuse a run whose ``parts`` need more than ``device`` has available; nothing is
    checked where that is not known (:func:`available_bytes`).

    Raises:
        ConfigError: giving the estimate, its largest part, what is available and the
            settings to lower, e.g. "the run needs about 3.4 TiB of memory, the largest
            part for the world-model population (1 000 000 000 x 194 genes, float32);
            23 GiB are available on cpu; lower pbga.population or mdb.hidden".
    """
    needed = run_bytes(parts)
    available = available_bytes(torch.device(device))
    if available is None or needed <= available:
        return
    largest = max(parts, key=lambda part: part.held + part.working)
    raise ConfigError(
        f"the run needs about {size_text(needed)} of memory, the largest part for the {largest.what}; "
        f"{size_text(available)} are available on {device}; lower {' or '.join(largest.settings)}"
    )


def size_text(n_bytes: float) -> str:
    """``n_bytes`` in binary units, e.g. ``"412 GiB"``, ``"4.6 TiB"``."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n_bytes < 1024 or unit == "PiB":
            break
        n_bytes /= 1024
    return f"{n_bytes:.0f} {unit}" if n_bytes >= 10 else f"{n_bytes:.1f} {unit}"


def _population(
    name: str, widths: Sequence[int], config: PBGAConfig, samples: int | None, settings: tuple[str, ...]
) -> Part:
    """The :class:`Part` of one engine (:func:`engine_bytes`)."""
    what = f"{name} population ({_count(config.population)} x {_count(gene_count(widths))} genes, {config.dtype})"
    return Part(what, *engine_bytes(widths, config, samples), settings)


def _count(n: int) -> str:
    """``n`` with its thousands apart, e.g. ``"1 000 000"``."""
    return f"{n:,}".replace(",", " ")
