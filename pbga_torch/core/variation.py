"""Crossover and mutation, with separate rates for promoter genes and the other genes."""

from __future__ import annotations

import math

import torch

from pbga_torch.core.config import PBGAConfig
from pbga_torch.core.genome import Population


def reproduce(
    population: Population,
    parents: torch.Tensor,
    config: PBGAConfig,
    generator: torch.Generator,
) -> Population:
    """One offspring per pair of parents.

    Crossover is uniform over units: with probability ``crossover_rate`` an offspring
    takes each unit's weights, bias and gain from either parent with even odds (else all
    from the first parent); its promoters are crossed the same way, independently, with
    ``promoter_crossover_rate``. Then each real gene gets N(0, mutation_scale) noise with
    probability ``mutation_rate``, and each promoter flips with probability
    ``promoter_mutation_rate``. Every operator is symmetric between on and off and between
    parents, so none changes the expected size of the networks.

    Args:
        population: the P parents' generation.
        parents: ``[K, 2]`` long indices into ``population``.

    Returns:
        a population of K offspring.
    """
    layout = population.arch.layout
    first, second = parents[:, 0], parents[:, 1]
    genes = crossover(
        population.genes, first, second, config.crossover_rate, layout.gene_unit.to(population.device), generator
    )
    promoters = crossover(population.promoters, first, second, config.promoter_crossover_rate, None, generator)
    mutated = bernoulli_positions(genes.numel(), config.mutation_rate, generator, genes.device)
    flat = genes.view(-1)
    noise = torch.randn(len(mutated), generator=generator, device=genes.device, dtype=genes.dtype)
    flat[mutated] += noise * config.mutation_scale
    flipped = bernoulli_positions(promoters.numel(), config.promoter_mutation_rate, generator, genes.device)
    flat = promoters.view(-1)
    flat[flipped] = ~flat[flipped]
    return Population(population.arch, promoters, genes)


def crossover(
    genes: torch.Tensor,
    first: torch.Tensor,
    second: torch.Tensor,
    rate: float,
    gene_unit: torch.Tensor | None,
    generator: torch.Generator,
) -> torch.Tensor:
    """Copies of ``genes[first]`` in which, for a share ``rate`` of the offspring, each
    unit comes from ``genes[second]`` with even odds.

    Args:
        genes: ``[P, G]``, one column per gene (promoters: one per unit).
        first, second: ``[K]`` parent indices.
        gene_unit: ``[G]`` the unit of each gene, or None when each gene is a unit.

    Returns:
        ``[K, G]``.
    """
    child = genes[first]
    n_units = genes.shape[1] if gene_unit is None else int(gene_unit[-1]) + 1
    crossed = (torch.rand(len(first), generator=generator, device=genes.device) < rate).nonzero().squeeze(1)
    if len(crossed):
        from_second = torch.rand(len(crossed), n_units, generator=generator, device=genes.device) < 0.5
        if gene_unit is not None:
            from_second = from_second[:, gene_unit]
        child[crossed] = torch.where(from_second, genes[second[crossed]], child[crossed])
    return child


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
    # float64 so that positions stay exact for populations of many genes.
    ends = torch.empty(draws, dtype=torch.float64, device=device).geometric_(p, generator=generator).cumsum(0)
    while ends[-1] < n:
        more = torch.empty(draws, dtype=torch.float64, device=device).geometric_(p, generator=generator)
        ends = torch.cat([ends, ends[-1] + more.cumsum(0)])
    return (ends[ends <= n] - 1).long()
