"""GenerationStats: what one generation step measured, summarized from the population and
its errors when a summary is first read."""

from __future__ import annotations

from functools import cached_property

import torch

from pbga_torch.core.genome import Architecture, Population, pattern_codes, pattern_name

#: the summaries of :class:`GenerationStats`, in the order its ``repr`` shows them
SUMMARIES = (
    "best_error",
    "mean_error",
    "species",
    "hidden_expressed",
    "output_expressed",
    "mean_expressed_units",
    "mutation_scale",
)


class GenerationStats:
    """What one step measured.

    Args:
        population: the population after the step, and ``errors`` ``[P, n_outputs]`` its
            errors (+inf where an output is not expressed).
        generation: steps taken so far, this one included.
        mutation_scale: what :attr:`mutation_scale` says when the individuals have no
            mutation scales of their own.

    Each summary is computed when it is first read (a generation whose statistics nobody
    reads does not pay for them), from the population's promoters and mutation scales and
    the errors, which it holds until :meth:`settle` computes every summary and lets them
    go. The engine never changes a population or errors in place, and settles the
    statistics it handed out before its next step or load, so a summary read late is the
    one of its step.

    Attributes:
        generation: steps taken so far, this one included.
        best_error: ``[n_outputs]`` lowest error per output (+inf if nobody expresses it).
        mean_error: ``[n_outputs]`` mean finite error per output over its expressers (NaN if none).
        species: individuals per output pattern (e.g. ``{"1010": 37, ...}``), nonzero only.
        hidden_expressed: fraction of hidden promoters that are on.
        output_expressed: fraction of output promoters that are on.
        mean_expressed_units: ``[n_layers]`` mean expressed units per layer (hidden, outputs).
        mutation_scale: the median of the individuals' mutation scales (the config's
            ``mutation_scale`` when they are not self-adaptive).
    """

    def __init__(self, population: Population, errors: torch.Tensor, generation: int, mutation_scale: float) -> None:
        self.generation = generation
        self._arch: Architecture = population.arch
        self._promoters: torch.Tensor | None = population.promoters
        self._scales: torch.Tensor | None = population.mutation_scales
        self._errors: torch.Tensor | None = errors
        self._mutation_scale = mutation_scale

    def settle(self) -> None:
        """Compute every summary now, and let go of the population's and the errors'
        tensors."""
        for name in SUMMARIES:
            getattr(self, name)
        self._promoters = self._scales = self._errors = None

    @cached_property
    def best_error(self) -> torch.Tensor:
        return self._errors.min(0).values

    @cached_property
    def mean_error(self) -> torch.Tensor:
        finite = torch.isfinite(self._errors)
        return torch.where(finite, self._errors, 0.0).sum(0) / finite.sum(0)

    @cached_property
    def species(self) -> dict[str, int]:
        n_outputs = self._arch.n_outputs
        patterns = self._arch.layout.layer_promoters(self._promoters, -1)
        codes, sizes = torch.unique(pattern_codes(patterns), return_counts=True)
        return {pattern_name(c, n_outputs): n for c, n in zip(codes.tolist(), sizes.tolist())}

    @cached_property
    def _expressed_per_layer(self) -> list[int]:
        """How many promoters of each layer are on, over the population."""
        expressed = self._promoters.sum(0).tolist()  # how often each unit is expressed
        return [sum(expressed[units]) for units in self._arch.layout.unit_slices]

    @cached_property
    def hidden_expressed(self) -> float:
        size = self._promoters.shape[0]
        return sum(self._expressed_per_layer[:-1]) / (size * self._arch.layout.n_hidden_units)

    @cached_property
    def output_expressed(self) -> float:
        return self._expressed_per_layer[-1] / (self._promoters.shape[0] * self._arch.n_outputs)

    @cached_property
    def mean_expressed_units(self) -> torch.Tensor:
        per_layer = torch.tensor(self._expressed_per_layer, dtype=torch.float32, device=self._promoters.device)
        return per_layer / self._promoters.shape[0]

    @cached_property
    def mutation_scale(self) -> float:
        return self._mutation_scale if self._scales is None else float(self._scales.median())

    def __repr__(self) -> str:
        fields = ", ".join(f"{name}={getattr(self, name)!r}" for name in ("generation", *SUMMARIES))
        return f"GenerationStats({fields})"
