"""PBGA: the engine's state and its generation step."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any

import torch

from pbga_torch.core import selection
from pbga_torch.core.checks import is_int, plain_settings
from pbga_torch.core.config import PBGAConfig
from pbga_torch.core.express import Phenotype, mask_unexpressed, memory_errors
from pbga_torch.core.genome import Architecture, Population
from pbga_torch.core.memory import ShortTermMemory
from pbga_torch.core.refinement import AdamState, Inheritance, Refined, refine, refined_rows, screened_rows
from pbga_torch.core.scaling import MemoryScaling, ScaledModel, Scaling
from pbga_torch.core.stats import GenerationStats, generation_stats
from pbga_torch.core.variation import reproduce
from pbga_torch.core.world_model import WorldModel

#: ``fitness(phenotype, output_patterns) -> errors [P, n_outputs]``, lower is better.
FitnessFunction = Callable[[Phenotype, torch.Tensor], torch.Tensor]
Fitness = ShortTermMemory | FitnessFunction


class PBGA:
    """The statistically neutral Promoter Based Genetic Algorithm.

    Args:
        arch: the maximum architecture.
        config: settings (defaults if None).
        seed: seed of the engine's only random generator.
        device: where the population lives and is evaluated.

    Each :meth:`step` breeds the next generation from the errors of the previous step
    (nothing the first time), then evaluates the whole population, elites included, on
    the fitness as it is now, and, on a memory, screens every offspring and refines the
    refined set by gradient when the config asks (``screening_steps``,
    ``refinement_steps``); afterwards :attr:`population` and :attr:`errors` belong
    together (with Baldwinian refinement or screening, :attr:`errors` are those of
    :attr:`learned`).
    """

    def __init__(
        self,
        arch: Architecture,
        config: PBGAConfig | None = None,
        seed: int = 0,
        device: str | torch.device = "cpu",
    ) -> None:
        if not isinstance(arch, Architecture):
            raise TypeError(f"arch must be a pbga_torch.Architecture, got {type(arch).__name__}")
        self.arch = arch
        self.config = config if config is not None else PBGAConfig()
        if not isinstance(self.config, PBGAConfig):
            raise TypeError(f"config must be a pbga_torch.PBGAConfig, got {type(self.config).__name__}")
        if self.config.elitism and self.config.population <= arch.n_outputs:
            raise ValueError(
                f"PBGAConfig.population ({self.config.population}) must exceed the {arch.n_outputs} outputs "
                f"of the architecture when elitism is on: up to one elite per output, and at least one offspring"
            )
        self.device = torch.device(device)
        self.generator = torch.Generator(self.device).manual_seed(seed)
        self.population = Population.random(
            arch,
            self.config.population,
            self.generator,
            self.config.promoter_probability,
            self.config.init_scale,
            self.config.torch_dtype,
        )
        if self.config.mutation_adaptation:
            self.population.mutation_scales = torch.full(
                (self.config.population,), self.config.mutation_scale, dtype=self.config.torch_dtype, device=self.device
            )
        #: ``[P, n_outputs]`` errors of :attr:`population` at the last step (None before).
        self.errors: torch.Tensor | None = None
        #: the phenotypes that :attr:`errors` score: :attr:`population` itself, or with
        #: Baldwinian refinement or screening the population with its learnt genes.
        self.learned: Population = self.population
        self.generation = 0
        #: the short-term memory last stepped on; saved with the engine.
        self.memory: ShortTermMemory | None = None
        #: with ``PBGAConfig.scaling="memory"``, the statistics :attr:`errors` were
        #: measured with (of the memory last stepped on); else None.
        self.scaling: MemoryScaling | None = None
        #: with Lamarckian refinement, Adam's state of each individual of :attr:`population`
        #: (an elite's is carried into the next generation; offspring start fresh); else None.
        self.adam: AdamState | None = None

    def step(self, fitness: Fitness) -> GenerationStats:
        """One generation: breed (after the first step), then evaluate.

        Args:
            fitness: a :class:`ShortTermMemory` (errors are the MSE over it) or a callable
                ``fitness(phenotype, output_patterns) -> errors [P, n_outputs]``.
        """
        generator_state = self.generator.get_state()
        adam = None
        try:
            population, kept = self._breed() if self.errors is not None else (self.population, None)
            errors = self.evaluate(fitness, population)
            learned = population
            config = self.config
            if (config.refinement_steps or config.screening_steps) and isinstance(fitness, ShortTermMemory):
                if config.inheritance == Inheritance.lamarckian:
                    adam = (
                        AdamState.fresh(population.genes)
                        if self.adam is None or kept is None
                        else self.adam.carried(kept, len(population))
                    )
                if config.screening_steps:
                    learned, errors, adam = self.screen(fitness, population, errors, kept, adam)
                    if config.screening_inheritance == Inheritance.lamarckian:
                        population = learned
                if config.refinement_steps:
                    screened = learned
                    learned, errors, adam = self.refine(fitness, screened, errors, adam)
                    if config.inheritance == Inheritance.lamarckian and population is screened:
                        population = learned
                    elif config.inheritance == Inheritance.lamarckian:
                        offspring = screened_rows(len(population), kept, self.device)
                        population, adam = _written_back(population, screened, learned, adam, offspring)
        except Exception:
            # A failed step (bad fitness, bad memory) leaves the engine as it was.
            self.generator.set_state(generator_state)
            raise
        self.population, self.errors, self.learned, self.adam = population, errors, learned, adam
        self.generation += 1
        if isinstance(fitness, ShortTermMemory):
            self.memory = fitness
            self.scaling = self.memory_scaling(fitness)
        return self.stats()

    def memory_scaling(self, memory: ShortTermMemory) -> MemoryScaling | None:
        """The scaling of ``memory``'s pairs with ``PBGAConfig.scaling="memory"``, else None."""
        return None if self.config.scaling == Scaling.none else MemoryScaling.of(*self._moved(memory))

    def memory_pairs(self, memory: ShortTermMemory) -> tuple[torch.Tensor, torch.Tensor]:
        """``memory``'s inputs and targets as the networks see them: on the genes' device
        and dtype, and scaled (:meth:`memory_scaling`)."""
        inputs, targets = self._moved(memory)
        if self.config.scaling == Scaling.none:
            return inputs, targets
        scaling = MemoryScaling.of(inputs, targets)
        return scaling.inputs(inputs), scaling.targets(targets)

    def _moved(self, memory: ShortTermMemory) -> tuple[torch.Tensor, torch.Tensor]:
        """``memory``'s inputs and targets on the genes' device and in their dtype."""
        genes = self.population.genes
        return (
            memory.inputs.to(device=genes.device, dtype=genes.dtype),
            memory.targets.to(device=genes.device, dtype=genes.dtype),
        )

    def breed(self) -> Population:
        """The next generation from :attr:`population` and :attr:`errors`: elites, then
        offspring of the per-output neutral selection."""
        return self._breed()[0]

    def _breed(self) -> tuple[Population, torch.Tensor]:
        """:meth:`breed`'s generation, and the individuals ``[E]`` whose copies are its
        first rows (the elites)."""
        if self.errors is None:
            raise RuntimeError("breed() needs errors: call step() first")
        # Selection's many small operations are mostly dispatch overhead, which inference
        # mode (no autograd bookkeeping) cuts; what it returns are indices, read outside
        # it. The genes are made outside it, so that they stay ordinary tensors.
        with torch.inference_mode():
            errors, patterns = self.errors, self.population.output_patterns()
            if self.config.selection == "single_objective":
                # one process on each individual's best error; one expressing nothing is null
                errors = errors.min(1, keepdim=True).values
                patterns = torch.isfinite(errors)
            weights = selection.participation_weights(patterns)
            elites = (
                selection.select_elites(errors, patterns, weights, self.generator)
                if self.config.elitism
                else selection.Elites.none(patterns.shape[1], self.device)
            )
            candidate_weights, draws = selection.charged_draws(weights, patterns, elites.charge)
            parents = selection.select_parents(
                selection.ranking_errors(errors, patterns),
                candidate_weights,
                draws,
                self.config.population - len(elites.indices),
                self.config.tournament_size,
                self.generator,
            )
        offspring = reproduce(self.population, parents, self.config, self.generator)
        kept = self.population[elites.indices]
        population = Population(
            self.arch,
            torch.cat([kept.promoters, offspring.promoters]),
            torch.cat([kept.genes, offspring.genes]),
            None if kept.mutation_scales is None else torch.cat([kept.mutation_scales, offspring.mutation_scales]),
        )
        return population, elites.indices

    def evaluate(self, fitness: Fitness, population: Population | None = None) -> torch.Tensor:
        """Errors ``[P, n_outputs]`` of ``population`` (default: the current one), +inf
        where an output is not expressed."""
        population = self.population if population is None else population
        if isinstance(fitness, ShortTermMemory):
            self._check_memory(fitness)
            # A memory on another device or in another dtype is moved, not refused.
            genes = population.genes
            errors = memory_errors(population, *self.memory_pairs(fitness), self.config.eval_budget_bytes)
            if torch.isnan(errors).any():
                individuals = torch.isnan(errors).any(1).nonzero().squeeze(1).tolist()[:10]
                raise ValueError(
                    f"the memory gave NaN errors for individuals {individuals} "
                    f"(inputs too large for {genes.dtype} once weighted?)"
                )
            return errors
        if not callable(fitness):
            raise TypeError(f"fitness must be a ShortTermMemory or a callable, got {type(fitness).__name__}")
        patterns = population.output_patterns()
        errors = fitness(Phenotype(population), patterns)
        expected = (len(population), self.arch.n_outputs)
        if not isinstance(errors, torch.Tensor) or tuple(errors.shape) != expected:
            shape = list(errors.shape) if isinstance(errors, torch.Tensor) else type(errors).__name__
            raise ValueError(f"the fitness function must return errors of shape {list(expected)}, got {shape}")
        if torch.isnan(errors).any():
            raise ValueError(
                f"the fitness function returned NaN errors for individuals "
                f"{torch.isnan(errors).any(1).nonzero().squeeze(1).tolist()[:10]}"
            )
        return mask_unexpressed(errors.to(population.genes.dtype), patterns)

    def refine(
        self,
        memory: ShortTermMemory,
        population: Population,
        errors: torch.Tensor,
        adam: AdamState | None = None,
    ) -> tuple[Population, torch.Tensor, AdamState | None]:
        """Gradient refinement (:func:`pbga_torch.core.refinement.refine`) of the
        ``refined`` individuals of ``population`` on ``memory``.

        Args:
            errors: ``[P, n_outputs]`` of ``population`` on ``memory``.
            adam: Adam's state of every individual to go on from (None: fresh).

        Returns:
            the population with the refined genes in place, its errors ``[P, n_outputs]``,
            and ``adam`` with the refined individuals' states where their descents ended
            (None when ``adam`` is None).
        """
        if self.config.refined == Refined.elites:
            rows = refined_rows(
                errors,
                population.output_patterns(),
                self.config.refined_per_output,
                self.config.refined_draw,
                self.generator,
            )
        else:
            rows = torch.arange(len(population), device=self.device)
        genes = population.genes
        refined_genes, refined_errors, ended = refine(
            population[rows],
            *self.memory_pairs(memory),
            self.config.refinement_steps,
            self.config.refinement_rate,
            self.config.eval_budget_bytes,
            None if adam is None else adam[rows],
        )
        genes, errors = genes.clone(), errors.clone()
        genes[rows], errors[rows] = refined_genes, refined_errors
        return population.with_genes(genes), errors, None if adam is None else adam.with_rows(rows, ended)

    def screen(
        self,
        memory: ShortTermMemory,
        population: Population,
        errors: torch.Tensor,
        kept: torch.Tensor | None,
        adam: AdamState | None = None,
    ) -> tuple[Population, torch.Tensor, AdamState | None]:
        """Screening: ``PBGAConfig.screening_steps`` Adam steps, from a fresh state, on
        every offspring of ``population`` (the rows after the ``kept [E]`` elites' copies;
        every row when ``kept`` is None), on ``memory``.

        Returns:
            the population with the screened genes in place, its errors ``[P, n_outputs]``,
            and ``adam`` with the offspring's states where their screening ended (None when
            ``adam`` is None), from which a refinement goes on.
        """
        rows = screened_rows(len(population), kept, self.device)
        genes, screened_errors, ended = refine(
            population[rows],
            *self.memory_pairs(memory),
            self.config.screening_steps,
            self.config.refinement_rate,
            self.config.eval_budget_bytes,
        )
        all_genes, errors = population.genes.clone(), errors.clone()
        all_genes[rows], errors[rows] = genes, screened_errors
        return population.with_genes(all_genes), errors, None if adam is None else adam.with_rows(rows, ended)

    def _check_memory(self, memory: ShortTermMemory) -> None:
        if (memory.n_inputs, memory.n_outputs) != (self.arch.n_inputs, self.arch.n_outputs):
            raise ValueError(
                f"memory pairs are {memory.n_inputs} -> {memory.n_outputs} but the architecture "
                f"is {self.arch.n_inputs} -> {self.arch.n_outputs}"
            )
        if len(memory) == 0:
            raise ValueError("the short-term memory is empty: add action-perception pairs before stepping")

    def stats(self) -> GenerationStats:
        """Summary of the current population and errors."""
        if self.errors is None:
            raise RuntimeError("stats() needs errors: call step() first")
        return generation_stats(self.population, self.errors, self.generation, self.config.mutation_scale)

    def world_model(self) -> WorldModel | ScaledModel:
        """The assembled multi-module model of the current population; with
        ``PBGAConfig.scaling="memory"``, a :class:`ScaledModel` in the memory's units."""
        if self.errors is None:
            raise RuntimeError("world_model() needs errors: call step() first")
        model = WorldModel.assemble(self.learned, self.errors)
        return model if self.scaling is None else ScaledModel(model, self.scaling)

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume exactly: population, errors, generation, the
        random generator's state and the short-term memory (and, with Baldwinian
        refinement, the refined genes)."""
        learned = None if self.learned is self.population else self.learned.genes.clone()
        return {
            "arch": dataclasses.asdict(self.arch),
            "config": plain_settings(self.config),
            "promoters": self.population.promoters.clone(),
            "genes": self.population.genes.clone(),
            "mutation_scales": (
                None if self.population.mutation_scales is None else self.population.mutation_scales.clone()
            ),
            "errors": None if self.errors is None else self.errors.clone(),
            "generation": self.generation,
            "generator": self.generator.get_state(),
            "memory": None if self.memory is None else self.memory.state_dict(),
            "learned_genes": learned,
            "scaling": None if self.scaling is None else self.scaling.state_dict(),
            "adam": None if self.adam is None else self.adam.state_dict(),
        }

    def load_state_dict(self, state: dict[str, Any], strict: bool = True) -> None:
        """Restore a state from :meth:`state_dict`.

        Args:
            state: from :meth:`state_dict`.
            strict: refuse a state saved under other settings (any :class:`PBGAConfig`
                field); False takes the population, errors, generator and memory of such
                a state and keeps this engine's settings. The architecture and the
                population size must match either way.

        A saved memory is loaded into :attr:`memory` in place when there is one, else a
        new memory is made; a state saved without a memory leaves none attached. The
        whole state is checked before anything is restored, so that a refused one leaves
        the engine as it was.

        Raises:
            ValueError: naming a key that is missing or holds the wrong kind or shape of
                value (``genes``, ``memory.inputs``), the architecture, the population
                size or (when strict) the first setting that differs.
        """
        self._check_state(state, strict)
        dtype = self.config.torch_dtype
        scales = state.get("mutation_scales")
        population = Population(
            self.arch,
            state["promoters"].to(self.device),
            state["genes"].to(self.device, dtype),
            None if scales is None else scales.to(self.device, dtype),
        )
        learned = state.get("learned_genes")
        learned = population if learned is None else population.with_genes(learned.to(self.device, dtype))
        scaling, adam = state.get("scaling"), state.get("adam")
        scaling = None if scaling is None else MemoryScaling.from_state_dict(scaling, self.device, dtype)
        adam = None if adam is None else AdamState.from_state_dict(adam, self.device, dtype)
        memory = self.memory
        if state["memory"] is None:
            memory = None
        elif memory is None:
            memory = ShortTermMemory.from_state_dict(state["memory"], self.device)
        else:
            memory.load_state_dict(state["memory"])  # checked to fit it: the copies cannot fail
        self.memory, self.population, self.learned, self.scaling, self.adam = memory, population, learned, scaling, adam
        self.errors = None if state["errors"] is None else state["errors"].to(self.device)
        self.generation = int(state["generation"])
        self.generator.set_state(state["generator"])

    def _check_state(self, state: dict[str, Any], strict: bool) -> None:
        """Refuse a state with a missing key or a value of the wrong kind or shape, of
        another architecture, population size or kind of mutation scales, with a memory
        that this engine's cannot take, and when ``strict`` one saved under other settings."""
        if not isinstance(state, Mapping):
            raise ValueError(f"the saved engine state must be a dict, got {type(state).__name__}")
        arch = _entry(state, "arch", Mapping)
        for key in ("n_inputs", "hidden", "n_outputs"):
            _entry(arch, key, object, "arch.")
        try:
            saved = Architecture(**{**arch, "hidden": tuple(arch["hidden"])})
        except (TypeError, ValueError) as error:
            raise ValueError(f"the saved engine state's arch is not an architecture: {error}") from None
        if saved != self.arch:
            raise ValueError(f"the saved engine has architecture {saved}, this one {self.arch}")
        layout, genes, size = self.arch.layout, _entry(state, "genes", torch.Tensor), self.config.population
        n_genes, n_outputs = layout.n_genes, self.arch.n_outputs
        if genes.dim() == 2 and genes.shape[1] == n_genes and genes.shape[0] != size:
            raise ValueError(f"the saved population has {genes.shape[0]} individuals, this engine's config says {size}")
        _tensor(state, "genes", (size, n_genes), floating=True)
        _tensor(state, "promoters", (size, layout.n_units), dtype=torch.bool)
        _tensor(state, "errors", (size, n_outputs), floating=True, optional=True)
        _tensor(state, "learned_genes", (size, n_genes), floating=True, optional=True, required=False)
        generator = self.generator.get_state()
        _tensor(state, "generator", tuple(generator.shape), dtype=generator.dtype)
        _count(state, "generation", 0)
        config = _entry(state, "config", Mapping)
        if strict:
            ours = plain_settings(self.config)
            for name, value in config.items():
                if ours.get(name) != value:
                    raise ValueError(
                        f"the saved engine has PBGAConfig.{name}={value!r}, this one {ours.get(name)!r} "
                        f"(load_state_dict(state, strict=False) keeps this engine's settings)"
                    )
        scales = _tensor(state, "mutation_scales", (size,), floating=True, optional=True, required=False)
        if (scales is None) != (not self.config.mutation_adaptation):
            raise ValueError(
                f"the saved engine {'has' if scales is not None else 'has no'} self-adaptive mutation scales, "
                f"but this one's PBGAConfig.mutation_adaptation is {self.config.mutation_adaptation}"
            )
        scaling = _entry(state, "scaling", Mapping, optional=True, required=False)
        if scaling is not None:
            for key in ("input_mean", "input_std", "target_low", "target_span"):
                width = self.arch.n_inputs if key.startswith("input") else n_outputs
                _tensor(scaling, key, (width,), floating=True, where="scaling.")
        adam = _entry(state, "adam", Mapping, optional=True, required=False)
        if adam is not None:
            for key, shape in (("first", (size, n_genes)), ("second", (size, n_genes)), ("steps", (size,))):
                _tensor(adam, key, shape, floating=True, where="adam.")
        memory = _entry(state, "memory", Mapping, optional=True)
        if memory is not None:
            self._check_memory_state(memory)

    def _check_memory_state(self, memory: Mapping[str, Any]) -> None:
        """Refuse a saved memory (:meth:`ShortTermMemory.state_dict`) with a missing key or a
        value of the wrong kind or shape, of pairs other than the architecture's, or one
        that the attached memory cannot take."""
        sizes = {key: _count(memory, key, 1, "memory.") for key in ("capacity", "n_inputs", "n_outputs")}
        if (sizes["n_inputs"], sizes["n_outputs"]) != (self.arch.n_inputs, self.arch.n_outputs):
            raise ValueError(
                f"the saved memory's pairs are {sizes['n_inputs']} -> {sizes['n_outputs']} but the architecture "
                f"is {self.arch.n_inputs} -> {self.arch.n_outputs}"
            )
        capacity, policy = sizes["capacity"], _entry(memory, "policy", str, "memory.")
        if self.memory is not None:
            for key, value in (*sizes.items(), ("policy", policy)):
                if value != getattr(self.memory, key):
                    raise ValueError(f"saved memory has {key}={value!r}, this one {getattr(self.memory, key)!r}")
        _tensor(memory, "inputs", (capacity, sizes["n_inputs"]), floating=True, where="memory.")
        _tensor(memory, "targets", (capacity, sizes["n_outputs"]), floating=True, where="memory.")
        _count(memory, "size", 0, "memory.", high=capacity)
        _count(memory, "next", 0, "memory.", high=capacity - 1)
        if "stamps" in memory:
            _tensor(memory, "stamps", (capacity,), dtype=torch.long, where="memory.")
            _count(memory, "added", 0, "memory.")


def _written_back(
    population: Population, screened: Population, learned: Population, adam: AdamState, offspring: torch.Tensor
) -> tuple[Population, AdamState]:
    """Lamarckian refinement after Baldwinian screening: ``population`` with the genes of
    ``learned`` in the rows that refinement moved from ``screened``, and ``adam`` with a
    fresh state in the ``offspring [O]`` rows it did not move (screened alone, their genes
    stay as they were bred)."""
    refined = (learned.genes != screened.genes).any(1)
    screened_alone = torch.zeros_like(refined)
    screened_alone[offspring] = True
    screened_alone &= ~refined
    genes = torch.where(refined[:, None], learned.genes, population.genes)
    return population.with_genes(genes), adam.with_rows(screened_alone, AdamState.fresh(genes[screened_alone]))


def _entry(
    state: Mapping[str, Any], key: str, kind: type, where: str = "", optional: bool = False, required: bool = True
) -> Any:
    """``state[key]``, refused when it is missing (unless not ``required``: None then) or
    not a ``kind`` (or None, when ``optional``), naming the key as ``where + key``.

    Raises:
        ValueError: "the saved engine state has no <key>" or "... <key> must be ..., got ...".
    """
    if key not in state:
        if required:
            raise ValueError(f"the saved engine state has no {where}{key}")
        return None
    value = state[key]
    if (value is None and optional) or isinstance(value, kind):
        return value
    expected = "a dict" if kind is Mapping else f"a {kind.__name__}"
    raise ValueError(
        f"the saved engine state's {where}{key} must be {'None or ' if optional else ''}{expected}, "
        f"got {type(value).__name__}"
    )


def _count(state: Mapping[str, Any], key: str, low: int, where: str = "", high: int | None = None) -> int:
    """``state[key]`` (:func:`_entry`), refused unless it is an integer in ``[low, high]``."""
    value = _entry(state, key, object, where)
    if not is_int(value) or value < low or (high is not None and value > high):
        bounds = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise ValueError(f"the saved engine state's {where}{key} must be an integer {bounds}, got {value!r}")
    return int(value)


def _tensor(
    state: Mapping[str, Any],
    key: str,
    shape: tuple[int, ...],
    dtype: torch.dtype | None = None,
    floating: bool = False,
    where: str = "",
    optional: bool = False,
    required: bool = True,
) -> torch.Tensor | None:
    """``state[key]`` (:func:`_entry`), refused unless it is a tensor of ``shape``, of
    ``dtype`` or, with ``floating``, of a floating-point dtype."""
    value = _entry(state, key, torch.Tensor, where, optional, required)
    if value is None:
        return None
    wrong_dtype = (dtype is not None and value.dtype != dtype) or (floating and not value.is_floating_point())
    if tuple(value.shape) != shape or wrong_dtype:
        kind = "floating-point" if floating else str(dtype).removeprefix("torch.")
        raise ValueError(
            f"the saved engine state's {where}{key} must be a {kind} tensor of shape {list(shape)}, "
            f"got {str(value.dtype).removeprefix('torch.')} {list(value.shape)}"
        )
    return value
