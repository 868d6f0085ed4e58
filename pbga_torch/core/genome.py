"""The genome of a PBGA population: maximum architecture, gene layout and neutral init.

A genome is a string of *units*. Every hidden neuron and every output neuron is a unit;
a unit's genes are a promoter gene (on/off), its inbound weights (one per unit of the
previous layer at its maximum width, or per input for the first hidden layer), a bias
and the gain of its sigmoid. The whole population lives in two tensors:

- ``promoters: [P, n_units]`` bool, units in layer order;
- ``genes: [P, n_genes]`` float, unit after unit, each unit's block being
  ``[w_0 .. w_{fan_in-1}, bias, gain]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import torch

from pbga_torch.core.checks import WIDTHS, Integer, check_settings, setting


@dataclass(frozen=True)
class Architecture:
    """The maximum network an individual can express.

    Args:
        n_inputs: width of the input layer (inputs are always expressed).
        hidden: maximum width of each hidden layer, one or more layers, e.g. ``(8, 8)``.
        n_outputs: number of output units, one per modelled output.
    """

    n_inputs: int = setting(rule=Integer(low=1))
    hidden: tuple[int, ...] = setting(rule=WIDTHS)
    n_outputs: int = setting(rule=Integer(low=1))

    def __post_init__(self) -> None:
        check_settings(self)

    @property
    def widths(self) -> tuple[int, ...]:
        """Widths of every layer, inputs first: ``(n_inputs, *hidden, n_outputs)``."""
        return (self.n_inputs, *self.hidden, self.n_outputs)

    @property
    def n_layers(self) -> int:
        """Number of layers of units (hidden layers plus the output layer)."""
        return len(self.hidden) + 1

    @cached_property
    def layout(self) -> GeneLayout:
        return GeneLayout(self)

    def __str__(self) -> str:
        return "-".join(str(w) for w in self.widths)


class GeneLayout:
    """Where each layer's units and genes sit in the population tensors.

    For layer ``l`` (0 = first hidden layer, last = outputs) of width ``w`` and fan-in
    ``f``, its promoters are ``promoters[:, unit_slices[l]]`` and its genes
    ``genes[:, gene_slices[l]]``, which reshape to ``[P, w, f + 2]``.
    """

    def __init__(self, arch: Architecture) -> None:
        widths = arch.widths
        self.fan_in: tuple[int, ...] = widths[:-1]
        self.width: tuple[int, ...] = widths[1:]
        unit_slices, gene_slices, gene_unit = [], [], []
        unit, gene = 0, 0
        for fan_in, width in zip(self.fan_in, self.width):
            unit_slices.append(slice(unit, unit + width))
            gene_slices.append(slice(gene, gene + width * (fan_in + 2)))
            gene_unit.append(torch.arange(unit, unit + width).repeat_interleave(fan_in + 2))
            unit += width
            gene += width * (fan_in + 2)
        self.unit_slices: tuple[slice, ...] = tuple(unit_slices)
        self.gene_slices: tuple[slice, ...] = tuple(gene_slices)
        self.n_units: int = unit
        self.n_genes: int = gene
        self.n_hidden_units: int = unit - arch.n_outputs
        #: gene_unit[g] is the unit that gene g belongs to: [n_genes] long
        self.gene_unit: torch.Tensor = torch.cat(gene_unit)
        #: True for the gain gene of every unit: [n_genes] bool
        self.is_gain: torch.Tensor = torch.cat(
            [torch.arange(w * (f + 2)) % (f + 2) == f + 1 for f, w in zip(self.fan_in, self.width)]
        )

    def layer_genes(self, genes: torch.Tensor, layer: int) -> torch.Tensor:
        """View of one layer's genes: ``genes [P, n_genes] -> [P, width, fan_in + 2]``."""
        return genes[:, self.gene_slices[layer]].unflatten(1, (self.width[layer], self.fan_in[layer] + 2))

    def layer_promoters(self, promoters: torch.Tensor, layer: int) -> torch.Tensor:
        """One layer's promoters: ``[P, n_units] -> [P, width]``."""
        return promoters[:, self.unit_slices[layer]]


@dataclass
class Population:
    """A whole population as tensors on one device.

    Attributes:
        arch: the maximum architecture.
        promoters: ``[P, n_units]`` bool, True where the unit is expressed.
        genes: ``[P, n_genes]`` float, inbound weights, bias and gain of every unit.
        mutation_scales: ``[P]`` float, each individual's own mutation scale, inherited and
            mutated with its genes (self-adaptive mutation); None where every individual
            mutates with the config's ``mutation_scale``.
    """

    arch: Architecture
    promoters: torch.Tensor
    genes: torch.Tensor
    mutation_scales: torch.Tensor | None = None

    def __post_init__(self) -> None:
        layout = self.arch.layout
        if self.promoters.dim() != 2 or self.promoters.shape[1] != layout.n_units:
            raise ValueError(f"promoters must have shape [P, {layout.n_units}], got {list(self.promoters.shape)}")
        if self.genes.shape != (self.promoters.shape[0], layout.n_genes):
            raise ValueError(
                f"genes must have shape [{self.promoters.shape[0]}, {layout.n_genes}], got {list(self.genes.shape)}"
            )
        if self.mutation_scales is not None and self.mutation_scales.shape != (self.promoters.shape[0],):
            raise ValueError(
                f"mutation_scales must have shape [{self.promoters.shape[0]}], got {list(self.mutation_scales.shape)}"
            )

    @classmethod
    def random(
        cls,
        arch: Architecture,
        size: int,
        generator: torch.Generator,
        promoter_probability: float = 0.5,
        init_scale: float = 1.0,
        dtype: torch.dtype = torch.float32,
    ) -> Population:
        """Neutral initialization: each promoter on with ``promoter_probability``,
        weights and biases uniform in ``[-init_scale, init_scale]``, gains 1.

        The distribution of sizes and output patterns is the binomial one that the
        promoter probability gives; nothing else depends on the network's size.
        """
        layout = arch.layout
        device = generator.device
        promoters = torch.rand(size, layout.n_units, generator=generator, device=device) < promoter_probability
        genes = (torch.rand(size, layout.n_genes, generator=generator, device=device, dtype=dtype) * 2 - 1) * init_scale
        genes[:, layout.is_gain.to(device)] = 1.0
        return cls(arch, promoters, genes)

    def __len__(self) -> int:
        return self.promoters.shape[0]

    @property
    def device(self) -> torch.device:
        return self.genes.device

    def output_patterns(self) -> torch.Tensor:
        """Which outputs each individual models (its species): ``[P, n_outputs]`` bool."""
        return self.arch.layout.layer_promoters(self.promoters, -1)

    def expressed_units(self) -> torch.Tensor:
        """Expressed units per layer: ``[P, n_layers]`` long (hidden layers, then outputs)."""
        layout = self.arch.layout
        return torch.stack([layout.layer_promoters(self.promoters, l).sum(1) for l in range(self.arch.n_layers)], 1)

    def pattern_codes(self) -> torch.Tensor:
        """Output pattern as an integer, bit k set when output k is modelled: ``[P]`` long."""
        return pattern_codes(self.output_patterns())

    def __getitem__(self, idx: slice | torch.Tensor) -> Population:
        """The individuals at ``idx`` (a slice, which gives views, or ``[K]`` long)."""
        if isinstance(idx, torch.Tensor) and idx.dtype == torch.long:
            # index_select rather than indexing: the same rows, faster on the CPU
            scales = None if self.mutation_scales is None else self.mutation_scales.index_select(0, idx)
            return Population(self.arch, self.promoters.index_select(0, idx), self.genes.index_select(0, idx), scales)
        scales = None if self.mutation_scales is None else self.mutation_scales[idx]
        return Population(self.arch, self.promoters[idx], self.genes[idx], scales)

    def clone(self) -> Population:
        scales = None if self.mutation_scales is None else self.mutation_scales.clone()
        return Population(self.arch, self.promoters.clone(), self.genes.clone(), scales)

    def with_genes(self, genes: torch.Tensor) -> Population:
        """The same individuals (promoters, mutation scales) with other ``genes [P, n_genes]``."""
        return Population(self.arch, self.promoters, genes, self.mutation_scales)


def pattern_codes(output_patterns: torch.Tensor) -> torch.Tensor:
    """``output_patterns [P, n_outputs]`` bool as integers, bit k set when output k is
    modelled: ``[P]`` long."""
    bits = 2 ** torch.arange(output_patterns.shape[1], device=output_patterns.device)
    return (output_patterns.long() * bits).sum(1)


def pattern_name(code: int, n_outputs: int) -> str:
    """The output pattern ``code`` as a bit string, output 0 first, e.g. ``"1010"``."""
    return "".join("1" if code >> k & 1 else "0" for k in range(n_outputs))
