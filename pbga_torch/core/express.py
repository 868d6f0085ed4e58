"""Expression: promoters -> masks, and the batched forward pass of a whole population.

A unit is expressed iff its promoter is on; a connection counts iff both its ends are
expressed (inputs always are). Each unit computes ``sigmoid(gain * (w . x + bias))``.
The phenotype of the whole population is a few masked batched matmuls: there is no loop
over individuals or samples.
"""

from __future__ import annotations

import copy

import torch

from pbga_torch.core.genome import Population


class Phenotype:
    """The expressed networks of a population, callable on a batch of inputs.

    When the phenotype is built, gains are folded into the weights and biases, and the
    masks into the inbound weights, so the forward pass is, per layer, one batched matmul,
    an in-place bias add and an in-place sigmoid.

    Attributes:
        output_patterns: ``[P, n_outputs]`` bool, the outputs each individual models.
        weights: per layer, ``[P, width, fan_in]``: masked, gain-scaled inbound weights.
        biases: per layer, ``[P, width, 1]``: gain-scaled biases.
    """

    def __init__(self, population: Population) -> None:
        layout = population.arch.layout
        self.output_patterns = population.output_patterns()
        self.weights: list[torch.Tensor] = []
        self.biases: list[torch.Tensor] = []
        for layer in range(population.arch.n_layers):
            unit = layout.layer_genes(population.genes, layer)
            gain = unit[..., -1:]
            weight = unit[..., :-2] * gain
            if layer > 0:  # weights from the previous layer's unexpressed units count for nothing
                upstream = layout.layer_promoters(population.promoters, layer - 1)  # [P, fan_in] bool, as 0 and 1
                weight.mul_(upstream[:, None, :])
            self.weights.append(weight)
            self.biases.append(unit[..., -2:-1] * gain)

    def __len__(self) -> int:
        return self.output_patterns.shape[0]

    def to(self, device: torch.device | str) -> Phenotype:
        """The same phenotype on ``device`` (itself if it is there already)."""
        moved = copy.copy(self)
        moved.output_patterns = self.output_patterns.to(device)
        moved.weights = [w.to(device) for w in self.weights]
        moved.biases = [b.to(device) for b in self.biases]
        return moved

    def __call__(self, inputs: torch.Tensor) -> torch.Tensor:
        """Predict with every individual.

        Args:
            inputs: ``[B, n_inputs]`` (the same batch for everyone) or
                ``[P, B, n_inputs]`` (a batch per individual).

        Returns:
            ``[P, B, n_outputs]`` (a transposed view); columns of outputs an individual
            does not express hold the unexpressed unit's value and must be ignored (see
            ``output_patterns``).
        """
        return self.units_by_samples(inputs).transpose(1, 2)

    def units_by_samples(self, inputs: torch.Tensor) -> torch.Tensor:
        """The forward pass in its native layout: ``[P, n_outputs, B]``, contiguous.

        Activations are ``[P, units, B]``, so every matmul writes contiguous memory and
        the bias add and sigmoid run in place on it.
        """
        first = self.weights[0]
        population, width, fan_in = first.shape
        # One name for the activations, so that each layer's are freed as soon as the next
        # layer's exist and the allocator reuses their memory: keeping the first layer's
        # alive under a second name would cost a fresh allocation (page faults) per call.
        if inputs.dim() == 2:
            # One [P * width, n_inputs] x [n_inputs, B] matmul for the whole population.
            hidden = (first.reshape(population * width, fan_in) @ inputs.T).view(population, width, -1)
        elif inputs.dim() == 3:
            hidden = torch.bmm(first, inputs.transpose(1, 2))
        else:
            raise ValueError(f"inputs must be [B, n_inputs] or [P, B, n_inputs], got {list(inputs.shape)}")
        hidden = hidden.add_(self.biases[0]).sigmoid_()
        for weight, bias in zip(self.weights[1:], self.biases[1:]):
            hidden = torch.bmm(weight, hidden).add_(bias).sigmoid_()
        return hidden


def mask_unexpressed(errors: torch.Tensor, output_patterns: torch.Tensor) -> torch.Tensor:
    """Errors with +inf where the output is not expressed: ``[P, n_outputs]``."""
    return errors.masked_fill(~output_patterns, float("inf"))


def memory_errors(
    population: Population,
    inputs: torch.Tensor,
    targets: torch.Tensor,
    budget_bytes: int,
) -> torch.Tensor:
    """Mean squared error of every individual on every output over a memory.

    The population is evaluated in chunks so that no activation tensor exceeds
    ``budget_bytes``; the result does not depend on the chunking.

    Args:
        population: P individuals.
        inputs: ``[B, n_inputs]``.
        targets: ``[B, n_outputs]``.
        budget_bytes: memory budget for the activations of one chunk.

    Returns:
        errors ``[P, n_outputs]``, +inf for outputs an individual does not express.
    """
    chunk = evaluation_chunk(population, inputs.shape[0], budget_bytes)
    errors = torch.empty(len(population), population.arch.n_outputs, dtype=inputs.dtype, device=inputs.device)
    by_samples = targets.T.contiguous()  # [n_outputs, B], as the predictions are laid out: a faster subtraction
    for start in range(0, len(population), chunk):
        part = population if chunk == len(population) else population[start : start + chunk]
        predictions = Phenotype(part).units_by_samples(inputs)  # [chunk, n_outputs, B]
        torch.mean(predictions.sub_(by_samples).square_(), 2, out=errors[start : start + chunk])
    return errors.masked_fill_(~population.output_patterns(), float("inf"))


def evaluation_chunk(population: Population, n_samples: int, budget_bytes: int) -> int:
    """How many individuals fit one chunk: activations ``[chunk, B, width]`` times a
    small constant (pre-activation, activation, difference) within ``budget_bytes``."""
    widest = max(population.arch.widths[1:])
    per_individual = 3 * n_samples * widest * population.genes.element_size()
    return max(1, min(len(population), budget_bytes // max(per_individual, 1)))
