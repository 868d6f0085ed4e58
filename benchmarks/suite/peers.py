"""The learners the suite sets side by side, each a :class:`pbga_torch.baselines.Learner`
(``learn(memory)``, ``predict(inputs)``) on the same short-term memory.

- ``pbga``: :class:`pbga_torch.PBGA`, its :class:`~pbga_torch.PBGAConfig` built from the
  learner's ``config`` overrides (any field, passed as they are); it predicts with
  ``engine.world_model()``, assembled when a prediction is asked for.
- ``fixed_ga``: the same engine without promoters
  (:func:`pbga_torch.baselines.fixed_topology_config`).
- ``snes``, ``cmaes``, ``ga``: EvoTorch's SNES, CMA-ES and genetic algorithm (simulated
  binary crossover and Gaussian mutation) on the fixed maximum sigmoid network
  (:class:`DenseNetworks`), the whole population evaluated in one batched forward pass;
  their fitness is the mean over outputs of the MSE on the memory. They need the
  ``bench`` extra (``pip install -e ".[bench]"``).
- ``adam``: full-batch Adam on a dense network of the maximum size
  (:class:`pbga_torch.baselines.AdamMLP`).
- ``multistart_adam``: K networks of the maximum hidden layers per output, each with
  that output alone, all trained by full-batch Adam in one batched computation; the best
  of each output's K on the training pairs predicts it (:class:`MultiStartAdam`).
- ``least_squares``: an affine map fitted once (:class:`pbga_torch.baselines.LeastSquares`).
- ``persistence``: the next perception is the current one, on tasks whose first inputs
  are the outputs' current values.

One ``learn`` call is one unit of work: on a fixed memory, and on a stream whose budget
is learning time (``seconds_per_pair``), one generation or one Adam step; on a stream
budgeted in generations, the task's ``generations_per_pair`` generations, or the Adam
steps that cost as many forward-pass sample-evaluations
(:func:`pbga_torch.baselines.equal_compute_steps`; the multi-start's divided by its
networks).
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import torch

from benchmarks.suite.tasks import Memory, Task
from pbga_torch import baselines
from pbga_torch.core.checks import POSITIVE, PROBABILITY, Integer, Text, check_settings, setting
from pbga_torch.core.config import PBGAConfig
from pbga_torch.core.engine import PBGA
from pbga_torch.core.genome import Architecture
from pbga_torch.core.memory import ShortTermMemory
from pbga_torch.tasks.settings import ConfigError, checked

EVOTORCH_MISSING = 'the EvoTorch peers (snes, cmaes, ga) need evotorch: pip install -e ".[bench]"'


class NotApplicable(ValueError):
    """A learner that does not apply to a task (persistence on a synthetic function)."""


@dataclass(frozen=True)
class EvolvedSettings:
    """``pbga`` and ``fixed_ga``.

    Attributes:
        name: the learner.
        config: :class:`~pbga_torch.PBGAConfig` fields; a null value keeps the field's default.
    """

    name: str = setting(rule=Text())
    config: dict[str, Any] = setting(factory=dict)

    def __post_init__(self) -> None:
        check_settings(self)

    def pbga_config(self) -> PBGAConfig:
        """The engine's settings (for ``fixed_ga``, before its promoters are fixed on).

        Raises:
            ConfigError: naming ``learner.config.<field>``.
        """
        return checked(PBGAConfig, {k: v for k, v in self.config.items() if v is not None}, "learner.config")


@dataclass(frozen=True)
class DistributionSettings:
    """``snes`` and ``cmaes``: a Gaussian search distribution over the network's parameters.

    Attributes:
        name: the learner.
        popsize: samples per generation (>= 2).
        init_bound: the distribution's initial centre is uniform in [-init_bound, init_bound] (> 0).
        stdev_init: its initial standard deviation (> 0).
    """

    name: str = setting(rule=Text())
    popsize: int = setting(200, Integer(low=2))
    init_bound: float = setting(1.0, POSITIVE)
    stdev_init: float = setting(0.5, POSITIVE)

    def __post_init__(self) -> None:
        check_settings(self)


@dataclass(frozen=True)
class GASettings:
    """``ga``: EvoTorch's elitist genetic algorithm.

    Attributes:
        name: the learner.
        popsize: individuals (>= 2, even: crossover makes children in pairs).
        init_bound: initial parameters uniform in [-init_bound, init_bound] (> 0).
        tournament_size: candidates per parent (>= 1).
        eta: the simulated binary crossover's distribution index (> 0; larger: children
            nearer their parents).
        mutation_stdev: the Gaussian mutation's standard deviation (> 0).
        mutation_probability: chance that a parameter is mutated, in [0, 1].
    """

    name: str = setting(rule=Text())
    popsize: int = setting(200, Integer(low=2))
    init_bound: float = setting(1.0, POSITIVE)
    tournament_size: int = setting(4, Integer(low=1))
    eta: float = setting(15.0, POSITIVE)
    mutation_stdev: float = setting(0.1, POSITIVE)
    mutation_probability: float = setting(0.1, PROBABILITY)

    def __post_init__(self) -> None:
        check_settings(self)
        if self.popsize % 2:
            raise ValueError(f"GASettings.popsize must be even, got {self.popsize}")


@dataclass(frozen=True)
class AdamSettings:
    """``adam``.

    Attributes:
        name: the learner.
        learning_rate: Adam's step size (> 0).
    """

    name: str = setting(rule=Text())
    learning_rate: float = setting(1e-2, POSITIVE)

    def __post_init__(self) -> None:
        check_settings(self)


@dataclass(frozen=True)
class MultiStartSettings:
    """``multistart_adam``.

    Attributes:
        name: the learner.
        starts: K, the networks trained for each output (>= 1).
        learning_rate: Adam's step size (> 0).
    """

    name: str = setting(rule=Text())
    starts: int = setting(8, Integer(low=1))
    learning_rate: float = setting(1e-2, POSITIVE)

    def __post_init__(self) -> None:
        check_settings(self)


@dataclass(frozen=True)
class PlainSettings:
    """``least_squares`` and ``persistence``: nothing to set."""

    name: str = setting(rule=Text())

    def __post_init__(self) -> None:
        check_settings(self)


LearnerSettings = (
    EvolvedSettings | DistributionSettings | GASettings | AdamSettings | MultiStartSettings | PlainSettings
)
LEARNERS: dict[str, type] = {
    "pbga": EvolvedSettings,
    "fixed_ga": EvolvedSettings,
    "snes": DistributionSettings,
    "cmaes": DistributionSettings,
    "ga": GASettings,
    "adam": AdamSettings,
    "multistart_adam": MultiStartSettings,
    "least_squares": PlainSettings,
    "persistence": PlainSettings,
}
#: The evolutionary peers of PBGA (the best of them is the table's reference).
EVOLUTIONARY = ("fixed_ga", "snes", "cmaes", "ga")
#: The learners that need evotorch (the bench extra).
EVOTORCH_LEARNERS = ("snes", "cmaes", "ga")


def learner_settings(node: Any) -> LearnerSettings:
    """The checked settings of a ``learner`` node.

    Raises:
        ConfigError: naming ``learner.<field>``.
    """
    name = node.get("name")
    if name not in LEARNERS:
        raise ConfigError(f"learner.name must be one of {list(LEARNERS)}, got {name!r}")
    settings = checked(LEARNERS[name], node, "learner")
    if isinstance(settings, EvolvedSettings):
        settings.pbga_config()
    return settings


@dataclass(frozen=True)
class Peer:
    """A learner and how it spends a budget.

    Attributes:
        learner: ``learn(memory)``, ``predict(inputs [B, n_inputs]) -> [B, n_outputs]``.
        anytime: more ``learn`` calls improve it; False: one call is its whole answer on a
            fixed memory (least squares, persistence).
    """

    learner: Any
    anytime: bool


def make_peer(settings: LearnerSettings, task: Task, seed: int, population: int) -> Peer:
    """The learner of ``settings`` on ``task``'s maximum architecture, seeded by ``seed``.

    Args:
        population: PBGA's population, which sets the Adam steps of equal compute on a stream.

    Raises:
        NotApplicable: persistence on a task whose inputs do not hold the outputs' current values.
        ModuleNotFoundError: an EvoTorch peer without evotorch (naming the ``bench`` extra).
    """
    arch, fixed = task.arch, isinstance(task, Memory)
    generations = 1 if fixed or task.seconds_per_pair is not None else task.generations_per_pair
    name = settings.name
    if name in ("pbga", "fixed_ga"):
        config = settings.pbga_config()
        if name == "fixed_ga":
            config = baselines.fixed_topology_config(config)
        return Peer(baselines.EvolvedLearner(PBGA(arch, config, seed=seed), generations), anytime=True)
    if name in EVOTORCH_LEARNERS:
        return Peer(EvoTorchPeer(settings, arch, seed, generations, re_evaluate=not fixed), anytime=True)
    if name in ("adam", "multistart_adam"):
        timed = fixed or task.seconds_per_pair is not None
        steps = 1 if timed else baselines.equal_compute_steps(population, generations)
        generator = torch.Generator().manual_seed(seed)
        if name == "adam":
            return Peer(baselines.AdamMLP(arch, steps, settings.learning_rate, generator), anytime=True)
        steps = max(1, steps // (settings.starts * arch.n_outputs))
        return Peer(MultiStartAdam(arch, settings.starts, steps, settings.learning_rate, generator), anytime=True)
    if name == "least_squares":
        return Peer(baselines.LeastSquares(arch.n_outputs), anytime=False)
    if not task.persistence:
        raise NotApplicable(
            f"learner persistence needs a task whose first inputs are the current values of its outputs "
            f"(a recorded or stream task); {task.name} is not one"
        )
    return Peer(baselines.Persistence(arch.n_outputs), anytime=False)


class DenseNetworks:
    """P dense sigmoid networks of one architecture, each a row of a ``[P, n_parameters]``
    tensor: layer by layer, its weights ``[width, fan_in]`` (row-major), then its biases
    ``[width]``. Every unit is ``sigmoid(w . x + b)``, as in PBGA and the Adam MLP.

    Args:
        arch: the maximum architecture.
    """

    def __init__(self, arch: Architecture) -> None:
        self.layers = list(zip(arch.widths[1:], arch.widths[:-1]))
        self.n_parameters = sum(width * (fan_in + 1) for width, fan_in in self.layers)

    def forward(self, parameters: torch.Tensor, inputs: torch.Tensor) -> torch.Tensor:
        """``parameters [P, n_parameters]``, ``inputs [B, n_inputs] -> [P, n_outputs, B]``
        (activations laid out ``[P, units, B]``, as PBGA's, so that every layer is one matmul)."""
        p = len(parameters)
        h, offset = inputs.T, 0
        for layer, (width, fan_in) in enumerate(self.layers):
            weights = parameters[:, offset : offset + width * fan_in].reshape(p, width, fan_in)
            offset += width * fan_in
            biases = parameters[:, offset : offset + width, None]
            offset += width
            h = (weights.reshape(p * width, fan_in) @ h).view(p, width, -1) if layer == 0 else torch.bmm(weights, h)
            h = h.add_(biases).sigmoid_()
        return h

    def errors(self, parameters: torch.Tensor, inputs: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
        """Per-output MSE ``[P, n_outputs]`` over ``inputs [B, n_inputs]``, ``targets [B, n_outputs]``."""
        return (self.forward(parameters, inputs) - targets.T).square().mean(2)


def require_evotorch() -> ModuleType:
    """The ``evotorch`` module.

    Raises:
        ModuleNotFoundError: naming the ``bench`` extra that installs it.
    """
    log = logging.getLogger("evotorch")
    # On import EvoTorch warns that logging is configured already when it is (under Hydra).
    log.setLevel(logging.ERROR)
    try:
        import evotorch
    except ImportError as error:
        raise ModuleNotFoundError(EVOTORCH_MISSING) from error
    # Kept above INFO, at which EvoTorch reports every problem it builds.
    log.setLevel(logging.WARNING)
    return evotorch


class EvoTorchPeer:
    """An EvoTorch searcher over the parameters of one :class:`DenseNetworks` network.

    Its fitness is the mean over outputs of the MSE on the memory that the last ``learn``
    was given; it predicts with the best network of its last population on that memory
    (for SNES and CMA-ES, the distribution's centre when that is better).

    Args:
        settings: which searcher, and its settings.
        arch: the maximum architecture.
        seed: seeds the problem's generator, which every sample of the searcher draws from.
        generations: searcher steps per ``learn``.
        re_evaluate: the GA evaluates its parents again every generation (on a stream,
            where the memory changes; on a fixed memory their errors stay true).
    """

    def __init__(
        self,
        settings: DistributionSettings | GASettings,
        arch: Architecture,
        seed: int,
        generations: int,
        re_evaluate: bool,
    ) -> None:
        evotorch = require_evotorch()
        from evotorch.algorithms import CMAES, SNES, GeneticAlgorithm
        from evotorch.operators import GaussianMutation, SimulatedBinaryCrossOver

        self.networks = DenseNetworks(arch)
        self.generations = generations
        self.memory: ShortTermMemory | None = None
        self.best: torch.Tensor | None = None  # [n_parameters], the network that predicts
        problem = evotorch.Problem(
            "min",
            self.fitness,
            solution_length=self.networks.n_parameters,
            initial_bounds=(-settings.init_bound, settings.init_bound),
            vectorized=True,
            seed=seed,
            dtype=torch.float32,
            device="cpu",
        )
        with warnings.catch_warnings():
            # EvoTorch copies its sampled initial centre with torch.tensor(tensor), and says so.
            warnings.filterwarnings("ignore", message="To copy construct from a tensor", category=UserWarning)
            if settings.name == "snes":
                self.searcher = SNES(problem, stdev_init=settings.stdev_init, popsize=settings.popsize)
            elif settings.name == "cmaes":
                self.searcher = CMAES(problem, stdev_init=settings.stdev_init, popsize=settings.popsize)
            else:
                crossover = SimulatedBinaryCrossOver(
                    problem, tournament_size=settings.tournament_size, eta=settings.eta
                )
                mutation = GaussianMutation(
                    problem, stdev=settings.mutation_stdev, mutation_probability=settings.mutation_probability
                )
                self.searcher = GeneticAlgorithm(
                    problem, operators=[crossover, mutation], popsize=settings.popsize, re_evaluate=re_evaluate
                )

    def fitness(self, parameters: torch.Tensor) -> torch.Tensor:
        """``parameters [P, n_parameters] -> [P]``, the mean over outputs of the MSE on the memory."""
        # EvoTorch hands out its solutions as read-only tensors, whose results stay read-only.
        parameters = parameters.as_subclass(torch.Tensor)
        return self.networks.errors(parameters, self.memory.inputs, self.memory.targets).mean(1)

    def learn(self, memory: ShortTermMemory) -> None:
        self.memory = memory
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="To copy construct from a tensor", category=UserWarning)
            for _ in range(self.generations):
                self.searcher.step()
        self.best = None

    def predict(self, inputs: torch.Tensor) -> torch.Tensor:
        if self.memory is None:
            raise RuntimeError("predict() needs learn() first")
        if self.best is None:
            population = self.searcher.population
            candidates = population.values[population.evals[:, 0].argmin()][None]
            if "center" in self.searcher.status:
                candidates = torch.cat([candidates, self.searcher.status["center"][None]])
            candidates = candidates.as_subclass(torch.Tensor).clone()
            self.best = candidates[self.fitness(candidates).argmin()]
        with torch.no_grad():
            return self.networks.forward(self.best[None], inputs)[0].T


class MultiStartAdam:
    """K dense sigmoid networks per output, each of the maximum hidden layers and a single
    output unit, trained by full-batch Adam in one batched computation: every step is one
    forward and one backward pass of all ``K n_outputs`` networks (:class:`DenseNetworks`).
    Adam's update is elementwise, so each network trains as it would alone. Output j is
    predicted by the one of its K networks with the least MSE on the training pairs of the
    last ``learn``.

    Args:
        arch: the maximum architecture.
        starts: K, the networks of each output.
        steps_per_learn: Adam steps per ``learn`` call.
        learning_rate: Adam's step size.
        generator: for the initial weights, uniform in +-1/sqrt(fan-in) as
            :class:`~pbga_torch.baselines.AdamMLP`'s.
    """

    def __init__(
        self, arch: Architecture, starts: int, steps_per_learn: int, learning_rate: float, generator: torch.Generator
    ) -> None:
        self.networks = DenseNetworks(Architecture(n_inputs=arch.n_inputs, hidden=arch.hidden, n_outputs=1))
        self.starts, self.n_outputs = starts, arch.n_outputs
        self.steps_per_learn = steps_per_learn
        # Row k n_outputs + j: the k-th network of output j.
        parameters = torch.empty(starts * arch.n_outputs, self.networks.n_parameters)
        offset = 0
        for width, fan_in in self.networks.layers:
            size = width * (fan_in + 1)  # the weights, then the biases
            bound = 1.0 / fan_in**0.5
            parameters[:, offset : offset + size].uniform_(-bound, bound, generator=generator)
            offset += size
        self.parameters = parameters.requires_grad_()
        self.optimizer = torch.optim.Adam([self.parameters], lr=learning_rate)
        self.memory: ShortTermMemory | None = None
        self.chosen: torch.Tensor | None = None  # [n_outputs] rows of the predicting networks

    def errors(self, inputs: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
        """The MSE of every network on its output, ``[K n_outputs]``, for ``inputs [B,
        n_inputs]`` and ``targets [B, n_outputs]``."""
        predicted = self.networks.forward(self.parameters, inputs)[:, 0]  # [K n_outputs, B]
        return (predicted - targets.T.repeat(self.starts, 1)).square().mean(1)

    def learn(self, memory: ShortTermMemory) -> None:
        self.memory = memory
        for _ in range(self.steps_per_learn):
            self.optimizer.zero_grad()
            self.errors(memory.inputs, memory.targets).sum().backward()
            self.optimizer.step()
        self.chosen = None

    def predict(self, inputs: torch.Tensor) -> torch.Tensor:
        if self.memory is None:
            raise RuntimeError("predict() needs learn() first")
        with torch.no_grad():
            if self.chosen is None:
                errors = self.errors(self.memory.inputs, self.memory.targets).view(self.starts, self.n_outputs)
                self.chosen = errors.argmin(0) * self.n_outputs + torch.arange(self.n_outputs)
            return self.networks.forward(self.parameters[self.chosen], inputs)[:, 0].T
