"""Gradient refinement: a few batched Adam steps on the expressed genes of chosen
individuals, over the short-term memory.

The phenotype is differentiable in the genes (weights, biases and gains), and the
masks make the gradient of every gene of an unexpressed unit, or of a connection to
one, exactly zero. So refinement changes only what is expressed: introns, the genes
that PBGA keeps as memory, come out as they went in, and no promoter is touched.

Each individual's loss is the sum, over the outputs it expresses, of its mean squared
error on the memory; individuals share nothing, and Adam is elementwise, so refining a
batch of individuals together gives each the result it would get alone.
"""

from __future__ import annotations

import enum

import torch

from pbga_torch.core.express import Phenotype, evaluation_chunk, mask_unexpressed
from pbga_torch.core.genome import Population


class Refined(enum.StrEnum):
    """Which individuals a generation refines."""

    elites = "elites"  #: the best expresser of each output (at most n_outputs individuals)
    population = "population"  #: every individual


class Inheritance(enum.StrEnum):
    """What the refined genes become."""

    lamarckian = "lamarckian"  #: written back into the genes, so offspring inherit them
    baldwinian = "baldwinian"  #: they give the fitness (and the world model) only; the genes stay


def refine(
    population: Population,
    inputs: torch.Tensor,
    targets: torch.Tensor,
    steps: int,
    rate: float,
    budget_bytes: int,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Adam steps on every individual of ``population`` over a memory.

    Each individual comes out with the genes where its descent ends, even where they
    score worse than its start: the engine's selection decides what stays. Keeping the
    best point of each descent instead stalls the elites, whose short descents from a
    fresh Adam state overshoot once they are near a minimum (measured in docs/studies.md).

    Args:
        population: K individuals.
        inputs: ``[B, n_inputs]``.
        targets: ``[B, n_outputs]``.
        steps: Adam steps (>= 1), each on the whole memory.
        rate: Adam's step size.
        budget_bytes: activations of one chunk of individuals stay under this.

    Returns:
        genes ``[K, n_genes]`` after refinement and their errors ``[K, n_outputs]``
        (+inf where an output is not expressed).
    """
    genes = torch.empty_like(population.genes)
    errors = genes.new_empty(len(population), population.arch.n_outputs)
    # Autograd keeps about three activations per layer, as the evaluation's estimate does.
    chunk = evaluation_chunk(population, inputs.shape[0], budget_bytes // 2)
    for start in range(0, len(population), chunk):
        rows = slice(start, start + chunk)
        genes[rows], errors[rows] = _refine_chunk(population[rows], inputs, targets, steps, rate)
    return genes, mask_unexpressed(errors, population.output_patterns())


def _refine_chunk(
    population: Population, inputs: torch.Tensor, targets: torch.Tensor, steps: int, rate: float
) -> tuple[torch.Tensor, torch.Tensor]:
    expressed = population.output_patterns().to(population.genes.dtype)
    genes = population.genes.detach().clone().requires_grad_(True)
    optimizer = torch.optim.Adam([genes], lr=rate)
    with torch.enable_grad():
        for _ in range(steps):
            optimizer.zero_grad(set_to_none=True)
            errors = _errors(population.with_genes(genes), inputs, targets)
            (errors * expressed).sum().backward()
            optimizer.step()
    genes = genes.detach()
    return genes, _errors(population.with_genes(genes), inputs, targets)


def _errors(population: Population, inputs: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """``[K, n_outputs]`` mean squared errors (unexpressed outputs included)."""
    return (Phenotype(population).units_by_samples(inputs) - targets.T).square().mean(2)
