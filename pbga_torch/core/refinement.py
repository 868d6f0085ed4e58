"""Gradient refinement: a few batched Adam steps on the expressed genes of chosen
individuals, over the short-term memory.

The phenotype is differentiable in the genes (weights, biases and gains), and the
masks make the gradient of every gene of an unexpressed unit, or of a connection to
one, exactly zero. So refinement changes only what is expressed: introns, the genes
that PBGA keeps as memory, come out as they went in, and no promoter is touched.

Each individual's loss is the sum, over the outputs it expresses, of its mean squared
error on the memory; individuals share nothing, and Adam is elementwise, so refining a
batch of individuals together gives each the result it would get alone.

Each individual has Adam's state of its own (:class:`AdamState`: moments and step count),
which the engine carries from generation to generation with the individual while it
survives as an elite, with Lamarckian inheritance: an elite's descent then goes on where
it stopped, as one long Adam run would, instead of restarting from a fresh state every
generation (whose first steps, of the full step size, overshoot near a minimum).
Offspring start fresh.

Which individuals are refined (:func:`refined_rows`): the best ``refined_per_output``
expressers of each output, chosen either in every process of an output an individual
expresses (``RefinedDraw.per_output``: m chances for an individual expressing m outputs)
or in one of them, drawn with the selection's participation weight 1/m
(``RefinedDraw.participation``: one chance each, whatever its size). Screening
(:func:`screened_rows`, ``PBGAConfig.screening_steps``) gives every offspring a few steps
of its own before selection, so that a new unit is judged after learning. See
docs/experiments/screening.md.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any

import torch

from pbga_torch.core.express import Phenotype, evaluation_chunk, mask_unexpressed
from pbga_torch.core.genome import Population
from pbga_torch.core.selection import participation_weights


class Refined(enum.StrEnum):
    """Which individuals a generation refines."""

    elites = "elites"  #: the best ``refined_per_output`` expressers of each output (their union)
    population = "population"  #: every individual


class Inheritance(enum.StrEnum):
    """What the refined genes become."""

    lamarckian = "lamarckian"  #: written back into the genes, so offspring inherit them
    baldwinian = "baldwinian"  #: they give the fitness (and the world model) only; the genes stay


class RefinedDraw(enum.StrEnum):
    """How ``Refined.elites`` counts an individual that expresses several outputs."""

    per_output = "per_output"  #: among the best of each output it expresses: m chances for m outputs
    participation = "participation"  #: among the best of one of them, drawn with weight 1/m: one chance


#: Adam's moment decays and denominator floor (``torch.optim.Adam``'s defaults).
BETAS, EPS = (0.9, 0.999), 1e-8


@dataclass(frozen=True)
class AdamState:
    """Adam's state of each of P individuals.

    Attributes:
        first, second: ``[P, n_genes]`` the moment estimates of the gradient and of its square.
        steps: ``[P]`` float, the Adam steps each has taken (0: fresh).
    """

    first: torch.Tensor
    second: torch.Tensor
    steps: torch.Tensor

    @classmethod
    def fresh(cls, genes: torch.Tensor) -> AdamState:
        """A fresh state for individuals with ``genes [P, n_genes]``."""
        return cls(torch.zeros_like(genes), torch.zeros_like(genes), genes.new_zeros(genes.shape[0]))

    def __getitem__(self, rows: torch.Tensor | slice) -> AdamState:
        return AdamState(self.first[rows], self.second[rows], self.steps[rows])

    def carried(self, kept: torch.Tensor, size: int) -> AdamState:
        """The state of a next generation of ``size`` whose first rows are copies of the
        individuals ``kept [E]`` (the elites): theirs, then fresh states."""
        state = AdamState.fresh(self.first.new_empty(size, self.first.shape[1]))
        state.first[: len(kept)], state.second[: len(kept)] = self.first[kept], self.second[kept]
        state.steps[: len(kept)] = self.steps[kept]
        return state

    def with_rows(self, rows: torch.Tensor, other: AdamState) -> AdamState:
        """This state with ``other`` (of ``len(rows)`` individuals) at ``rows``."""
        state = AdamState(self.first.clone(), self.second.clone(), self.steps.clone())
        state.first[rows], state.second[rows], state.steps[rows] = other.first, other.second, other.steps
        return state

    def state_dict(self) -> dict[str, Any]:
        return {"first": self.first.clone(), "second": self.second.clone(), "steps": self.steps.clone()}

    @classmethod
    def from_state_dict(cls, state: dict[str, Any], device: torch.device, dtype: torch.dtype) -> AdamState:
        return cls(*(state[name].to(device, dtype) for name in ("first", "second", "steps")))


def refined_rows(
    errors: torch.Tensor,
    output_patterns: torch.Tensor,
    per_output: int,
    draw: RefinedDraw,
    generator: torch.Generator,
) -> torch.Tensor:
    """The individuals that ``Refined.elites`` refines: the best expressers of each output.

    With ``RefinedDraw.per_output``, the union over outputs of each output's
    ``per_output`` lowest errors (of tied individuals, the lower index): an individual
    expressing m outputs competes in m rankings. With ``RefinedDraw.participation``, every
    individual competes in one ranking only, that of one of its outputs drawn with the
    selection's participation weights (:func:`pbga_torch.core.selection.participation_weights`:
    1/m each; an individual expressing none takes part in none, having nothing to refine),
    and output k refines the best of its ``A_k`` competitors, ``per_output * n * A_k / A``
    of them (``n`` the outputs someone expresses, ``A`` all competitors) rounded by
    systematic sampling: about ``per_output * n`` in all, each competitor with the same
    chance whatever its output pattern when the errors do not depend on it.

    Args:
        errors: ``[P, n_outputs]``, +inf where an output is not expressed.
        output_patterns: ``[P, n_outputs]`` bool.
        per_output: the refined of each output (>= 1), in expectation with ``participation``.
        draw: :class:`RefinedDraw`.
        generator: draws the competitors' outputs and the rounding (``participation`` only).

    Returns:
        ``[R]`` long, distinct individuals, increasing.
    """
    present = torch.isfinite(errors).any(0)
    if draw == RefinedDraw.per_output:
        finite = errors[:, present]  # [P, outputs anyone expresses]
        # a stable sort: of tied individuals (an elite and its unchanged copy) the first
        best = finite.sort(dim=0, stable=True).indices[:per_output]
        return torch.unique(best[torch.isfinite(finite.gather(0, best))])
    expressing = output_patterns.any(1)
    weights = participation_weights(output_patterns).to(errors.device)[expressing]  # [A, n_outputs]
    individuals = expressing.nonzero().squeeze(1)
    if len(individuals) == 0:
        return individuals
    choice = torch.multinomial(weights, 1, generator=generator).squeeze(1)  # [A]
    counts = torch.bincount(choice, minlength=errors.shape[1])  # A_k
    quota = counts.to(torch.float64) * (per_output * int(present.sum()) / len(individuals))
    offset = 1.0 - torch.rand(1, generator=generator, device=errors.device, dtype=torch.float64)
    points = torch.ceil(quota.cumsum(0) - offset).clamp(min=0).long()
    slots = torch.diff(points, prepend=points.new_zeros(1)).minimum(counts)  # [n_outputs]
    # each competitor's error on its output; the others +inf, so that they rank last
    competitors = torch.arange(len(individuals), device=errors.device)
    own = errors.new_full((len(individuals), errors.shape[1]), torch.inf)  # [A, n_outputs]
    own[competitors, choice] = errors[individuals, choice]
    ranks = own.sort(dim=0, stable=True).indices
    taken = competitors[:, None] < slots[None, :]
    return torch.unique(individuals[ranks[taken]])


def screened_rows(population_size: int, kept: torch.Tensor | None, device: torch.device) -> torch.Tensor:
    """The rows that screening gives its steps: every offspring, the rows after the
    ``kept [E]`` elites' copies (every row in the first generation, ``kept`` None)."""
    return torch.arange(0 if kept is None else len(kept), population_size, device=device)


def refine(
    population: Population,
    inputs: torch.Tensor,
    targets: torch.Tensor,
    steps: int,
    rate: float,
    budget_bytes: int,
    state: AdamState | None = None,
) -> tuple[torch.Tensor, torch.Tensor, AdamState]:
    """Adam steps on every individual of ``population`` over a memory.

    Each individual comes out with the genes where its descent ends, even where they
    score worse than its start: the engine's selection decides what stays. Keeping the
    best point of each descent instead stalls the elites, whose short descents from a
    fresh Adam state overshoot once they are near a minimum (see docs/experiments/task_suite.md).

    Args:
        population: K individuals.
        inputs: ``[B, n_inputs]``.
        targets: ``[B, n_outputs]``.
        steps: Adam steps (>= 1), each on the whole memory.
        rate: Adam's step size.
        budget_bytes: activations of one chunk of individuals stay under this.
        state: Adam's state of each individual to start from (None: fresh).

    Returns:
        genes ``[K, n_genes]`` after refinement, their errors ``[K, n_outputs]`` (+inf
        where an output is not expressed) and Adam's state where each descent ended.
    """
    genes = torch.empty_like(population.genes)
    errors = genes.new_empty(len(population), population.arch.n_outputs)
    # Each chunk's descent updates its rows of this copy in place (slices are views).
    ended = (
        AdamState.fresh(genes)
        if state is None
        else AdamState(state.first.clone(), state.second.clone(), state.steps.clone())
    )
    # Autograd keeps about three activations per layer, as the evaluation's estimate does.
    chunk = evaluation_chunk(population, inputs.shape[0], budget_bytes // 2)
    for start in range(0, len(population), chunk):
        rows = slice(start, start + chunk)
        genes[rows], errors[rows] = _refine_chunk(population[rows], inputs, targets, steps, rate, ended[rows])
    return genes, mask_unexpressed(errors, population.output_patterns()), ended


def _refine_chunk(
    population: Population, inputs: torch.Tensor, targets: torch.Tensor, steps: int, rate: float, state: AdamState
) -> tuple[torch.Tensor, torch.Tensor]:
    """Adam on ``population``'s genes from ``state`` (updated in place), each individual
    with its own step count in the bias corrections."""
    expressed = population.output_patterns().to(population.genes.dtype)
    genes = population.genes.detach().clone().requires_grad_(True)
    (beta1, beta2), first, second, count = BETAS, state.first, state.second, state.steps
    for _ in range(steps):
        genes.grad = None
        with torch.enable_grad():
            errors = _errors(population.with_genes(genes), inputs, targets)
            (errors * expressed).sum().backward()
        gradient = genes.grad
        with torch.no_grad():
            count += 1
            first.lerp_(gradient, 1 - beta1)
            second.mul_(beta2).addcmul_(gradient, gradient, value=1 - beta2)
            correction1 = 1 - beta1 ** count[:, None]
            correction2 = (1 - beta2 ** count[:, None]).sqrt_()
            denominator = (second.sqrt() / correction2).add_(EPS)
            genes.sub_(rate * first / (correction1 * denominator))
    genes = genes.detach()
    return genes, _errors(population.with_genes(genes), inputs, targets)


def _errors(population: Population, inputs: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """``[K, n_outputs]`` mean squared errors (unexpressed outputs included)."""
    return (Phenotype(population).units_by_samples(inputs) - targets.T).square().mean(2)
