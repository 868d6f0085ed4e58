"""WorldModel: the assembled multi-module model, built only from expressed units; and
ChangeModel, a world model that predicts the change of its inputs.

For each output, the best individual that expresses it; the distinct individuals among
those are the model's modules. Each module is a small dense network (``nn.Linear`` and
sigmoid, gains folded into the weights) predicting just the outputs it covers, so the
model needs no masks and exports with ``torch.export`` and to ONNX
(:mod:`pbga_torch.core.onnx_graph`).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch
from torch import nn

from pbga_torch.core.genome import Population

if TYPE_CHECKING:
    from pbga_torch.core.onnx_graph import Graph


class ExpressedLinear(nn.Linear):
    """An ``nn.Linear`` made of given weights ``[out, in]`` and bias ``[out]`` (fresh
    tensors, which become its parameters): no random initialization and no copy (a world
    model is assembled every iteration of the MDB, and ``nn.Linear``'s own construction
    would cost more than the assembly itself)."""

    def __init__(self, weight: torch.Tensor, bias: torch.Tensor) -> None:
        nn.Module.__init__(self)
        self.out_features, self.in_features = weight.shape
        self.weight = nn.Parameter(weight)
        self.bias = nn.Parameter(bias)


class ModuleNetwork(nn.Module):
    """One individual's expressed network, restricted to the outputs it covers.

    Args:
        population: the population it comes from.
        individual: its index there.
        outputs: the outputs it covers (sorted).
    """

    def __init__(self, population: Population, individual: int, outputs: list[int]) -> None:
        super().__init__()
        arch, layout = population.arch, population.arch.layout
        self.individual = individual
        self.outputs = outputs
        # The genes of one individual are a few hundred numbers: indexed and multiplied in
        # numpy, where an operation costs a microsecond rather than torch's several (the
        # same IEEE products, so the same weights), and handed to torch once per layer.
        device = population.device
        genes = population.genes[individual].cpu().numpy()
        promoters = population.promoters[individual].tolist()
        upstream = list(range(arch.n_inputs))
        upstream_empty = False
        layers, expressed = [], []
        for layer in range(arch.n_layers):
            unit = genes[layout.gene_slices[layer]].reshape(layout.width[layer], layout.fan_in[layer] + 2)
            if layer < arch.n_layers - 1:
                units = [u for u, on in enumerate(promoters[layout.unit_slices[layer]]) if on]
            else:
                units = outputs
            expressed.append(len(units))
            rows = unit[units]  # [len(units), fan_in + 2]: inbound weights, bias, gain
            weight = rows[:, upstream] * rows[:, -1:]
            bias = rows[:, -2] * rows[:, -1]
            if upstream_empty:
                # The layer below has no expressed unit: it stands in as one unit whose
                # outgoing weights are zero, so this layer sees only its biases.
                weight = np.zeros((len(units), 1), dtype=genes.dtype)
            if len(units) == 0:
                weight = np.zeros((1, weight.shape[1]), dtype=genes.dtype)
                bias = np.zeros(1, dtype=genes.dtype)
            layers.append(ExpressedLinear(torch.from_numpy(weight).to(device), torch.from_numpy(bias).to(device)))
            upstream_empty = len(units) == 0
            upstream = units
        self.layers = nn.ModuleList(layers)
        #: expressed units per layer of units (hidden layers, then covered outputs)
        self.expressed = expressed
        self.n_inputs = arch.n_inputs

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``x: [B, n_inputs] -> [B, len(outputs)]``."""
        for linear in self.layers:
            x = torch.sigmoid(linear(x))
        return x

    def notation(self) -> str:
        """The paper's notation, e.g. ``"6-3-2-1 -> output 1"``."""
        sizes = "-".join(str(n) for n in (self.n_inputs, *self.expressed))
        label = "output" if len(self.outputs) == 1 else "outputs"
        return f"{sizes} -> {label} {', '.join(str(k) for k in self.outputs)}"

    def onnx_nodes(self, graph: Graph, x: str) -> str:
        """Append :meth:`forward` on the value ``x`` to ``graph``; returns its output's name."""
        return graph.sigmoid_layers(x, [(linear.weight, linear.bias) for linear in self.layers])


class WorldModel(nn.Module):
    """A multi-module model: ``model(x) -> [B, n_outputs]``, each output from the module
    (individual) that is best at it.

    Attributes:
        networks: the ModuleNetworks, one per distinct individual.
        individuals: their indices in the population they were assembled from.
    """

    def __init__(self, modules: list[ModuleNetwork], n_outputs: int) -> None:
        super().__init__()
        self.networks = nn.ModuleList(modules)
        concatenated = [k for m in modules for k in m.outputs]
        order = torch.tensor([concatenated.index(k) for k in range(n_outputs)])
        self.register_buffer("order", order, persistent=False)
        self.n_outputs = n_outputs
        self.n_inputs = modules[0].n_inputs
        self.eval()

    @classmethod
    def assemble(cls, population: Population, errors: torch.Tensor) -> WorldModel:
        """Pick the best expresser of each output and compact them into modules.

        Args:
            population: P individuals.
            errors: ``[P, n_outputs]``, +inf where not expressed.

        Of an output's expressers, one with the lowest error is picked, the first of those
        tied; when every expresser's error is +inf (or NaN), the first expresser. An
        individual never covers an output it does not express.

        Raises:
            ValueError: when some output is expressed by no individual.
        """
        patterns = population.output_patterns()
        missing = (~patterns.any(0)).nonzero().squeeze(1).tolist()
        if missing:
            raise ValueError(f"no individual expresses output(s) {missing}; evolve longer or enlarge the population")
        largest = torch.finfo(errors.dtype).max
        ranking = torch.where(patterns, errors.nan_to_num(nan=largest, posinf=largest), float("inf"))
        best = ranking.argmin(0).tolist()
        covers: dict[int, list[int]] = {}
        for output, individual in enumerate(best):
            covers.setdefault(individual, []).append(output)
        modules = [ModuleNetwork(population, i, outs) for i, outs in covers.items()]
        return cls(modules, population.arch.n_outputs)

    @property
    def individuals(self) -> list[int]:
        return [m.individual for m in self.networks]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``x: [B, n_inputs] -> [B, n_outputs]``."""
        return torch.cat([m(x) for m in self.networks], 1)[:, self.order]

    def describe(self) -> list[str]:
        """Each module in the paper's notation, e.g. ``["6-2-2-1 -> output 0", ...]``."""
        return [m.notation() for m in self.networks]

    def batched(self) -> BatchedWorldModel:
        """This model's function in a few batched operations, for large batches (the
        strategies' rollouts); equal to it up to float rounding."""
        return BatchedWorldModel(self)

    def onnx_nodes(self, graph: Graph, x: str) -> str:
        """Append :meth:`forward` on the value ``x`` to ``graph``; returns its output's name."""
        return graph.gathered([module.onnx_nodes(graph, x) for module in self.networks], self.order)

    def save_onnx(self, path: str | Path) -> Path:
        """Export to ONNX, input ``perception`` ``[batch, n_inputs]``, output
        ``prediction`` ``[batch, n_outputs]`` with the batch size free; returns the path
        (:func:`pbga_torch.core.onnx_graph.save_onnx`)."""
        from pbga_torch.core.onnx_graph import save_onnx  # onnx only when exporting

        return save_onnx(self, Path(path))


class BatchedWorldModel:
    """A :class:`WorldModel`'s function with its modules' layers stacked, so that a forward
    pass is one matmul, a batched matmul per further layer and a gather, whatever the number
    of modules (faster than the modules one after the other on large batches; see
    docs/experiments/speed.md). Modules narrower than the widest are padded with units whose
    weights and bias are 0: their outputs (0.5) meet zero weights in the next layer.

    It is not an ``nn.Module``: the world model itself is what is saved and exported.

    Args:
        model: the assembled model (its parameters are copied).
    """

    def __init__(self, model: WorldModel) -> None:
        modules = list(model.networks)
        first = modules[0].layers[0].weight
        self.n_inputs, self.n_outputs = model.n_inputs, model.n_outputs
        #: per layer, ``[M, width, fan_in]`` and ``[M, width, 1]`` (M modules, padded)
        self.weights: list[torch.Tensor] = []
        self.biases: list[torch.Tensor] = []
        for layer in range(len(modules[0].layers)):
            linears = [m.layers[layer] for m in modules]
            width = max(linear.out_features for linear in linears)
            fan_in = max(linear.in_features for linear in linears)
            weight = first.new_zeros(len(modules), width, fan_in)
            bias = first.new_zeros(len(modules), width, 1)
            for k, linear in enumerate(linears):
                weight[k, : linear.out_features, : linear.in_features] = linear.weight.detach()
                bias[k, : linear.out_features, 0] = linear.bias.detach()
            self.weights.append(weight)
            self.biases.append(bias)
        width = self.weights[-1].shape[1]
        row = {output: k * width + position for k, m in enumerate(modules) for position, output in enumerate(m.outputs)}
        #: ``[n_outputs]`` the row of each output among the ``[M * width]`` last activations
        self.rows = torch.tensor([row[output] for output in range(model.n_outputs)], device=first.device)

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        """``x: [B, n_inputs] -> [B, n_outputs]``."""
        first = self.weights[0]
        modules, width, fan_in = first.shape
        hidden = (first.reshape(modules * width, fan_in) @ x.T).view(modules, width, -1)
        hidden = hidden.add_(self.biases[0]).sigmoid_()  # [M, width, B]
        for weight, bias in zip(self.weights[1:], self.biases[1:]):
            hidden = torch.baddbmm(bias, weight, hidden).sigmoid_()
        return hidden.reshape(-1, hidden.shape[-1])[self.rows].T


class ChangeModel(nn.Module):
    """A world model that predicts the change of perceptions that are also its inputs.

    Its ``model`` (a :class:`WorldModel`, outputs in [0, 1] like every PBGA network) was
    evolved on targets :func:`change_targets`: 0.5 + (next - current) / 2, so its output
    ``y`` stands for the change ``2 y - 1`` in [-1, 1], which this model adds back to the
    current value and clips to [0, 1]. A model that outputs 0.5 predicts no change: the
    persistence a one-step world model is most often close to, and which a multi-step
    rollout drifts from more slowly.

    Args:
        model: the assembled model of the changes.
        current: for each output, the input index that holds its current value.
    """

    def __init__(self, model: WorldModel, current: list[int]) -> None:
        super().__init__()
        if len(current) != model.n_outputs:
            raise ValueError(f"ChangeModel needs one current-value input per output ({model.n_outputs}), got {current}")
        self.model = model
        self.register_buffer("current", torch.tensor(current), persistent=False)
        self.n_inputs, self.n_outputs = model.n_inputs, model.n_outputs
        self.eval()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``x: [B, n_inputs] -> [B, n_outputs]``, the next values."""
        return changed(x[:, self.current], self.model(x)).clamp(0.0, 1.0)

    def describe(self) -> list[str]:
        """The modules of the change model, as :meth:`WorldModel.describe`."""
        return self.model.describe()

    def batched(self) -> Callable[[torch.Tensor], torch.Tensor]:
        """This model's function for large batches, as :meth:`WorldModel.batched`:
        ``x: [B, n_inputs] -> [B, n_outputs]``."""
        changes, n = self.model.batched(), len(self.current)
        # the usual first n inputs as a slice, a view rather than a copy
        first = torch.equal(self.current, torch.arange(n, device=self.current.device))
        current = slice(0, n) if first else self.current
        return lambda x: changed(x[:, current], changes(x)).clamp_(0.0, 1.0)

    def onnx_nodes(self, graph: Graph, x: str) -> str:
        """Append :meth:`forward` on the value ``x`` to ``graph``; returns its output's name."""
        return graph.changed(x, self.current, self.model.onnx_nodes(graph, x))

    save_onnx = WorldModel.save_onnx


def change_targets(current: torch.Tensor, following: torch.Tensor) -> torch.Tensor:
    """The targets of a :class:`ChangeModel`'s evolution: ``0.5 + (following - current) / 2``
    (``[..., n]`` each, values in [0, 1]), in [0, 1]."""
    return 0.5 + (following - current) / 2


def changed(current: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """The inverse of :func:`change_targets`: the values ``current + 2 targets - 1`` that
    change targets (or a change model's outputs) ``[..., n]`` lead to from ``current``."""
    return torch.add(current, targets, alpha=2).sub_(1)
