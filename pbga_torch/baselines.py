"""The learners set beside PBGA on the same memory (the replay, ``task=replay``, and the
world-model suite), and the interface they share with it.

Every learner sees the same :class:`~pbga_torch.core.memory.ShortTermMemory` and answers two
calls: ``learn(memory)`` after each new pair and ``predict(inputs)``; ``state_dict()`` and
``load_state_dict()`` save and restore all it has learnt, so that a replay resumed from a
checkpoint predicts and learns as the uninterrupted one. Compute is equated
in forward-pass sample-evaluations: one PBGA generation costs ``P * len(memory)`` of them
(every individual on every stored pair), and one full-batch Adam step costs about
:data:`ADAM_STEP_COST` ``* len(memory)`` (the forward pass, and a backward pass of about
twice its cost), so the Adam MLP gets ``P * generations / ADAM_STEP_COST`` steps per pair.
"""

from __future__ import annotations

import copy
import dataclasses
from typing import Any, Protocol

import torch
from torch import nn

from pbga_torch.core.config import PBGAConfig
from pbga_torch.core.engine import PBGA
from pbga_torch.core.genome import Architecture
from pbga_torch.core.memory import ShortTermMemory
from pbga_torch.core.world_model import WorldModel

#: Forward-pass sample-evaluations of one Adam step per sample: forward + backward (~2x).
ADAM_STEP_COST = 3


class Learner(Protocol):
    """What the replay asks of a model of the world."""

    def learn(self, memory: ShortTermMemory) -> None:
        """Update from the short-term memory as it is now."""

    def predict(self, inputs: torch.Tensor) -> torch.Tensor:
        """``inputs [B, n_inputs] -> [B, n_outputs]``."""

    def state_dict(self) -> dict[str, Any]:
        """All the learner has learnt (tensors and plain values, for ``torch.save``)."""

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore a state from :meth:`state_dict` of a learner built the same way."""


class Persistence:
    """Next perception = current perception: the first ``n_outputs`` inputs, unchanged.

    Args:
        n_outputs: how many of the leading inputs are the perception.
    """

    def __init__(self, n_outputs: int) -> None:
        self.n_outputs = n_outputs

    def learn(self, memory: ShortTermMemory) -> None:
        """Nothing to learn."""

    def predict(self, inputs: torch.Tensor) -> torch.Tensor:
        return inputs[:, : self.n_outputs]

    def state_dict(self) -> dict[str, Any]:
        """Nothing learnt."""
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Nothing to restore."""


class LeastSquares:
    """An affine map refit on the whole memory after every pair (minimum-norm solution
    while the memory has fewer pairs than inputs), predictions clipped to [0, 1], the
    targets' range.

    Args:
        n_outputs: width of a target.
    """

    def __init__(self, n_outputs: int) -> None:
        self.n_outputs = n_outputs
        self.coefficients: torch.Tensor | None = None  # [n_inputs + 1, n_outputs]

    def learn(self, memory: ShortTermMemory) -> None:
        design = _with_bias(memory.inputs.double())
        self.coefficients = torch.linalg.pinv(design) @ memory.targets.double()

    def predict(self, inputs: torch.Tensor) -> torch.Tensor:
        if self.coefficients is None:
            raise RuntimeError("predict() needs learn() first")
        return (_with_bias(inputs.double()) @ self.coefficients).clamp(0.0, 1.0).to(inputs.dtype)

    def state_dict(self) -> dict[str, Any]:
        """The last fit, which :meth:`predict` uses until the next :meth:`learn`."""
        return {"coefficients": None if self.coefficients is None else self.coefficients.clone()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.coefficients = state["coefficients"]


class AdamMLP:
    """A dense network of the PBGA's maximum architecture (every unit a sigmoid, as in
    PBGA), trained by full-batch Adam on the memory, warm-started from pair to pair.

    Args:
        arch: the maximum architecture of the PBGA it is compared with.
        steps_per_learn: Adam steps per ``learn`` call (see :func:`equal_compute_steps`).
        learning_rate: Adam's step size.
        generator: for the initial weights; the network lives on its device. Training
            draws nothing random, so the weights and Adam's moments are the whole state.
    """

    def __init__(
        self, arch: Architecture, steps_per_learn: int, learning_rate: float, generator: torch.Generator
    ) -> None:
        layers: list[nn.Module] = []
        for fan_in, width in zip(arch.widths[:-1], arch.widths[1:]):
            linear = nn.Linear(fan_in, width, device=generator.device)
            bound = 1.0 / fan_in**0.5
            with torch.no_grad():
                linear.weight.uniform_(-bound, bound, generator=generator)
                linear.bias.uniform_(-bound, bound, generator=generator)
            layers += [linear, nn.Sigmoid()]
        self.network = nn.Sequential(*layers)
        self.steps_per_learn = steps_per_learn
        self.optimizer = torch.optim.Adam(self.network.parameters(), lr=learning_rate)

    def learn(self, memory: ShortTermMemory) -> None:
        inputs, targets = memory.inputs, memory.targets
        for _ in range(self.steps_per_learn):
            self.optimizer.zero_grad()
            loss = (self.network(inputs) - targets).square().mean()
            loss.backward()
            self.optimizer.step()

    def predict(self, inputs: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            return self.network(inputs)

    def state_dict(self) -> dict[str, Any]:
        """The network's weights and the optimizer's state (step counts and moments), copied:
        both modules hand out their live tensors, which the next :meth:`learn` changes."""
        return copy.deepcopy({"network": self.network.state_dict(), "optimizer": self.optimizer.state_dict()})

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.network.load_state_dict(state["network"])
        # Adam would keep the given moment tensors and update them in place.
        self.optimizer.load_state_dict(copy.deepcopy(state["optimizer"]))


class EvolvedLearner:
    """A PBGA engine as a learner: ``generations`` steps on the memory per ``learn``,
    predictions by the engine's world model after the last of them (``PBGA.world_model``).

    Args:
        engine: the PBGA (or the fixed-topology GA from :func:`fixed_topology_config`).
        generations: engine steps per ``learn`` call.
    """

    def __init__(self, engine: PBGA, generations: int) -> None:
        self.engine = engine
        self.generations = generations
        self._model: WorldModel | None = None
        self._assembled_at = -1  # the engine generation _model was assembled at

    @property
    def model(self) -> WorldModel | None:
        """The engine's world model at its last generation (None before any ``learn``), assembled
        when first asked for: a learner stepped many times between predictions (the
        suite's fixed memories) assembles it only for the generations it predicts with."""
        if self.engine.errors is None:
            return None
        if self._assembled_at != self.engine.generation:
            self._model, self._assembled_at = self.engine.world_model(), self.engine.generation
        return self._model

    def learn(self, memory: ShortTermMemory) -> None:
        for _ in range(self.generations):
            self.engine.step(memory)

    def predict(self, inputs: torch.Tensor) -> torch.Tensor:
        model = self.model
        if model is None:
            raise RuntimeError("predict() needs learn() first")
        with torch.no_grad():
            return model(inputs.to(self.engine.population.genes.dtype)).to(inputs.dtype)

    def state_dict(self) -> dict[str, Any]:
        """The engine's state (:meth:`~pbga_torch.core.engine.PBGA.state_dict`: population,
        errors, generation, its generator); the world model is assembled from it again."""
        return {"engine": self.engine.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.engine.load_state_dict(state["engine"])
        self._assembled_at = -1


def predicts_change(learner: Learner, predict_change: bool) -> bool:
    """Whether ``learner``'s predictions are changes (:func:`~pbga_torch.core.world_model.change_targets`)
    to turn back into readings: every learner's when a stream learns the change, but
    persistence's, which are the readings themselves."""
    return predict_change and not isinstance(learner, Persistence)


def fixed_topology_config(config: PBGAConfig) -> PBGAConfig:
    """The same GA without promoters: every promoter on at birth and never changed.

    With ``promoter_probability = 1`` every promoter starts on (a uniform draw in [0, 1)
    is always below 1); with ``promoter_mutation_rate = 0`` none ever flips, and with
    ``promoter_crossover_rate = 0`` every offspring copies its first parent's promoters,
    which are all on. So every individual expresses the whole maximum network in every
    generation, and weights, biases and gains evolve under the same operators and rates.
    """
    return dataclasses.replace(
        config, promoter_probability=1.0, promoter_mutation_rate=0.0, promoter_crossover_rate=0.0
    )


def equal_compute_steps(population: int, generations: int) -> int:
    """Adam steps per pair that cost what ``generations`` PBGA generations of
    ``population`` individuals cost on the same memory (at least 1)."""
    return max(1, round(population * generations / ADAM_STEP_COST))


def _with_bias(inputs: torch.Tensor) -> torch.Tensor:
    return torch.cat([inputs, torch.ones_like(inputs[:, :1])], 1)
