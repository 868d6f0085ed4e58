"""Crossover and mutation, with separate rates for promoter genes and the other genes."""

from __future__ import annotations

import math

import torch

from pbga_torch.core.config import PBGAConfig
from pbga_torch.core.genome import Population

#: Self-adaptive mutation scales stay above this: a scale that reached 0 could never grow.
MIN_MUTATION_SCALE = 1e-4


def reproduce(
    population: Population,
    parents: torch.Tensor,
    config: PBGAConfig,
    generator: torch.Generator,
    kept: torch.Tensor | None = None,
) -> Population:
    """One offspring per pair of parents, after copies of the ``kept`` individuals.

    Crossover is uniform over units and keeps each unit whole: with probability
    ``crossover_rate`` an offspring takes each unit (its promoter, inbound weights, bias
    and gain) from either parent with even odds, else every unit from the first parent.
    With probability ``promoter_crossover_rate`` (0 by default) its promoters are then
    crossed again on their own, each from either parent, which can switch on the other
    parent's intron. Then each real gene gets N(0, scale) noise with probability
    ``mutation_rate``, and each promoter flips with probability ``promoter_mutation_rate``.
    The scale is ``mutation_scale``, or with self-adaptive mutation (the population has
    ``mutation_scales``) the offspring's own: its first parent's, or the geometric mean of
    both parents' when it is crossed, times ``exp(mutation_adaptation * N(0, 1))``, and at
    least :data:`MIN_MUTATION_SCALE`.
    Every operator is symmetric between on and off and between parents, so none changes
    the expected size of the networks.

    Args:
        population: the P parents' generation.
        parents: ``[K, 2]`` long indices into ``population``.
        kept: ``[E]`` long indices into ``population`` of individuals copied unchanged
            (the elites), or None for none.

    Returns:
        a population of E + K individuals: the copies of ``kept``, then the K offspring
        (the same offspring as without ``kept``).
    """
    layout = population.arch.layout
    first, second = parents[:, 0], parents[:, 1]
    device = population.device
    # The copies and the offspring's first parents in one tensor each, so that the
    # offspring are made in place in their rows, with no concatenation afterwards.
    n_kept = 0 if kept is None else len(kept)
    rows = first if kept is None else torch.cat([kept, first])
    # index_select rather than indexing: the same rows, several times faster on the CPU
    all_genes, all_promoters = population.genes.index_select(0, rows), population.promoters.index_select(0, rows)
    genes, promoters = all_genes[n_kept:], all_promoters[n_kept:]  # views of the offspring's rows
    all_scales = None if population.mutation_scales is None else population.mutation_scales.index_select(0, rows)
    scales = None if all_scales is None else all_scales[n_kept:]
    crossed, from_second = crossover_mask(len(first), layout.n_units, config.crossover_rate, generator, device)
    if len(crossed):
        donors = second.index_select(0, crossed)
        if scales is not None:
            donor_scales = population.mutation_scales.index_select(0, donors)
            scales.index_copy_(0, crossed, (scales.index_select(0, crossed) * donor_scales).sqrt())
        gene_from_second = from_second.index_select(1, layout.gene_unit.to(device))
        cross_rows(genes, crossed, gene_from_second, population.genes.index_select(0, donors))
        cross_rows(promoters, crossed, from_second, population.promoters.index_select(0, donors))
    crossed, from_second = crossover_mask(len(first), layout.n_units, config.promoter_crossover_rate, generator, device)
    if len(crossed):
        cross_rows(
            promoters, crossed, from_second, population.promoters.index_select(0, second.index_select(0, crossed))
        )
    offspring = mutated(Population(population.arch, promoters, genes, scales), config, generator)
    if offspring.mutation_scales is not None:
        all_scales[n_kept:] = offspring.mutation_scales
    return Population(population.arch, all_promoters, all_genes, all_scales)


def mutated(offspring: Population, config: PBGAConfig, generator: torch.Generator) -> Population:
    """``offspring`` mutated as :func:`reproduce` describes: their self-adaptive mutation
    scales first (when they have them), then their real genes and their promoters, which
    are changed in place."""
    genes, promoters, scales = offspring.genes, offspring.promoters, offspring.mutation_scales
    device = genes.device
    if scales is not None:
        noise = torch.randn(len(scales), generator=generator, device=device, dtype=scales.dtype)
        scales = (scales * (config.mutation_adaptation * noise).exp()).clamp_(min=MIN_MUTATION_SCALE)
    positions = bernoulli_positions(genes.numel(), config.mutation_rate, generator, device)
    noise = torch.randn(len(positions), generator=generator, device=device, dtype=genes.dtype)
    if scales is None:
        noise *= config.mutation_scale
    else:
        # the row of each flat position, in float64 (exact here, and faster than integer division)
        rows = positions.to(torch.float64).div_(genes.shape[1]).floor_().long()
        noise *= scales.index_select(0, rows)
    genes.view(-1).index_add_(0, positions, noise)  # the positions are distinct: one addition each
    flipped = bernoulli_positions(promoters.numel(), config.promoter_mutation_rate, generator, device)
    flat = promoters.view(-1)
    flat[flipped] = ~flat[flipped]
    return Population(offspring.arch, promoters, genes, scales)


def cross_rows(offspring: torch.Tensor, crossed: torch.Tensor, from_donor: torch.Tensor, donor: torch.Tensor) -> None:
    """In place, rows ``crossed`` ``[C]`` of ``offspring`` take the ``donor`` rows' values
    ``[C, ...]`` where ``from_donor`` ``[C, ...]`` is True."""
    offspring.index_copy_(0, crossed, torch.where(from_donor, donor, offspring.index_select(0, crossed)))


def crossover_mask(
    n_offspring: int, n_units: int, rate: float, generator: torch.Generator, device: torch.device
) -> tuple[torch.Tensor, torch.Tensor]:
    """Which offspring are crossed (each with probability ``rate``), and for those which
    units come from the second parent (each with even odds).

    Returns:
        crossed ``[C]`` long offspring indices and from_second ``[C, n_units]`` bool.
    """
    if rate == 0.0:
        return torch.empty(0, dtype=torch.long, device=device), torch.empty(0, n_units, dtype=torch.bool, device=device)
    crossed = (torch.rand(n_offspring, generator=generator, device=device) < rate).nonzero().squeeze(1)
    return crossed, torch.rand(len(crossed), n_units, generator=generator, device=device) < 0.5


def bernoulli_positions(n: int, p: float, generator: torch.Generator, device: torch.device) -> torch.Tensor:
    """The positions in ``range(n)`` where independent Bernoulli(p) trials succeed.

    Draws the gaps between successes (geometric with parameter p) instead of n uniforms,
    so the cost is proportional to the n p successes, not to n.

    Returns:
        ``[S]`` long, increasing.
    """
    if p == 0.0 or n == 0:
        return torch.empty(0, dtype=torch.long, device=device)
    if p == 1.0:
        return torch.arange(n, device=device)
    expected = n * p
    draws = int(expected + 6 * math.sqrt(expected) + 16)
    ends = geometric_gaps(draws, p, generator, device).cumsum(0)
    while ends[-1] < n:
        ends = torch.cat([ends, ends[-1] + geometric_gaps(draws, p, generator, device).cumsum(0)])
    # the ends increase, so those within range are a prefix
    return (ends[: int(torch.searchsorted(ends, float(n), right=True))] - 1).long()


def geometric_gaps(count: int, p: float, generator: torch.Generator, device: torch.device) -> torch.Tensor:
    """``count`` draws of the number of Bernoulli(p) trials up to a success, ``[count]``
    float64 (so that sums of them stay exact for populations of many genes).

    The inverse transform ``ceil(log(u) / log(1 - p))`` of float64 uniforms: on the CPU the
    same draws as ``Tensor.geometric_`` from the same generator state, in half its time.
    """
    uniform = torch.rand(count, generator=generator, device=device, dtype=torch.float64)
    return uniform.log_().div_(math.log1p(-p)).ceil_()
