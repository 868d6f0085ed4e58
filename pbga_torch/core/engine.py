"""PBGA: the engine's state and its generation step."""

from __future__ import annotations

import dataclasses
import weakref
from collections.abc import Callable, Mapping
from typing import Any

import torch

from pbga_torch.core import selection
from pbga_torch.core.checks import ENGINE_STATE, plain_settings, state_count, state_entry, state_tensor
from pbga_torch.core.config import PBGAConfig
from pbga_torch.core.express import Phenotype, mask_unexpressed, memory_errors
from pbga_torch.core.genome import Architecture, Population
from pbga_torch.core.memory import ShortTermMemory
from pbga_torch.core.refinement import AdamState, Inheritance, Refined, refine, refined_rows, screened_rows
from pbga_torch.core.scaling import MemoryScaling, ScaledModel, Scaling
from pbga_torch.core.stats import GenerationStats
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
    :attr:`learned`). On a memory, it then keeps the best expresser of each output so
    far (:attr:`best`), which :meth:`world_model` assembles.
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
        #: after a step on a memory, ``n_outputs`` phenotypes: row k the best expresser of
        #: output k among those of every step so far, scored again whenever the memory
        #: changed (on its held-out pairs with ``PBGAConfig.validation_share``);
        #: :meth:`world_model`'s modules are its rows. None before the first step and after
        #: a step on a fitness function.
        self.best: Population | None = None
        #: ``[n_outputs, n_outputs]`` the errors of :attr:`best`'s rows at the last step, as
        #: they were chosen on; None with :attr:`best`.
        self.best_errors: torch.Tensor | None = None
        #: the :attr:`ShortTermMemory.revision` of :attr:`memory` that :attr:`best_errors`
        #: were measured on (None: not known to be the memory's pairs as they are).
        self._best_revision: int | None = None
        #: the pairs of the memory last prepared (:meth:`_prepared`), kept while its
        #: revision does not move.
        self._prepared_pairs: _PreparedPairs | None = None
        #: the statistics handed out (:meth:`stats`) whose summaries are not all computed
        #: yet, and that someone still holds: settled before the next step or load.
        self._unsettled: weakref.WeakSet[GenerationStats] = weakref.WeakSet()

    def __getstate__(self) -> dict[str, Any]:
        """The engine's attributes for pickling and copying, without the weak references
        to the statistics it handed out (they do not pickle), which it settles first."""
        self._settle_stats()
        state = self.__dict__.copy()
        del state["_unsettled"]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._unsettled = weakref.WeakSet()

    def _settle_stats(self) -> None:
        """Compute the summaries of the statistics handed out and still held, so that they
        let go of this generation's tensors before it is replaced."""
        for stats in list(self._unsettled):
            stats.settle()
        self._unsettled.clear()

    def step(self, fitness: Fitness) -> GenerationStats:
        """One generation: breed (after the first step), then evaluate.

        Args:
            fitness: a :class:`ShortTermMemory` (errors are the MSE over it) or a callable
                ``fitness(phenotype, output_patterns) -> errors [P, n_outputs]``.
        """
        self._settle_stats()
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
            best, best_errors = self._kept_best(fitness, learned, errors)
        except Exception:
            # A failed step (bad fitness, bad memory) leaves the engine as it was.
            self.generator.set_state(generator_state)
            raise
        self.population, self.errors, self.learned, self.adam = population, errors, learned, adam
        self.best, self.best_errors = best, best_errors
        self.generation += 1
        if isinstance(fitness, ShortTermMemory):
            self._best_revision = fitness.revision
            self.memory = fitness
            self.scaling = self.memory_scaling(fitness)
        else:
            self.scaling = None  # a fitness function's errors are never scaled
        return self.stats()

    def _kept_best(
        self, fitness: Fitness, learned: Population, errors: torch.Tensor
    ) -> tuple[Population | None, torch.Tensor | None]:
        """:attr:`best` and :attr:`best_errors` after a step whose phenotypes ``learned``
        have ``errors [P, n_outputs]`` on the fitted pairs (None, None on a fitness function).

        The candidates are the best expresser of each output in ``learned`` on the choice
        pairs (the held-out ones, else the fitted ones); row k of the result is, of
        :attr:`best` and the candidates, the best on output k (:attr:`best` on a tie).
        :attr:`best` is re-scored on the choice pairs when the memory changed since it was
        scored, and keeps its errors when it did not: on a fixed memory the best error of
        each output never rises, not even by a rounding of another evaluation batch.
        """
        if not isinstance(fitness, ShortTermMemory):
            return None, None
        held_out = self.validation_pairs(fitness)
        choice = errors if held_out is None else memory_errors(learned, *held_out, self.config.eval_budget_bytes)
        rows = _ranked(choice, learned.output_patterns()).argmin(0)
        candidates, candidate_errors = learned[rows], choice.index_select(0, rows)
        if self.best is None:
            return candidates, candidate_errors
        if fitness is self.memory and fitness.revision == self._best_revision:
            previous = self.best_errors
        else:
            pairs = self.memory_pairs(fitness) if held_out is None else held_out
            previous = memory_errors(self.best, *pairs, self.config.eval_budget_bytes)
        pool = Population(
            self.arch,
            torch.cat([self.best.promoters, candidates.promoters]),
            torch.cat([self.best.genes, candidates.genes]),
        )
        pool_errors = torch.cat([previous, candidate_errors])
        rows = _ranked(pool_errors, pool.output_patterns()).argmin(0)
        return pool[rows], pool_errors.index_select(0, rows)

    def memory_scaling(self, memory: ShortTermMemory) -> MemoryScaling | None:
        """The scaling of ``memory``'s pairs with ``PBGAConfig.scaling="memory"``, else None."""
        return None if self.config.scaling == Scaling.none else self._prepared(memory).scaling

    def memory_pairs(self, memory: ShortTermMemory) -> tuple[torch.Tensor, torch.Tensor]:
        """The pairs of ``memory`` that evolution and refinement fit, as the networks see
        them: on the genes' device and dtype, scaled (:meth:`memory_scaling`), and without
        the held-out ones (:meth:`validation_pairs`).

        Raises:
            ValueError: when a value is not finite in the genes' dtype, or, without
                scaling, a target lies outside [0, 1] (the sigmoid outputs' range).
        """
        return self._prepared(memory).fitted

    def validation_pairs(self, memory: ShortTermMemory) -> tuple[torch.Tensor, torch.Tensor] | None:
        """The pairs of ``memory`` held out of the fitting, on which :attr:`best` is chosen,
        as :meth:`memory_pairs` gives the others; None without ``PBGAConfig.validation_share``
        or when the share holds out none or all of the stored pairs (all are fitted then)."""
        return None if self.config.validation_share == 0 else self._prepared(memory).validation

    def _prepared(self, memory: ShortTermMemory) -> _PreparedPairs:
        """``memory``'s pairs as the networks see them (:meth:`memory_pairs`), checked,
        moved and scaled once for each :attr:`ShortTermMemory.revision` of the memory (a
        memory whose revision has not moved holds the same pairs)."""
        prepared = self._prepared_pairs
        if prepared is not None and prepared.memory is memory and prepared.revision == memory.revision:
            return prepared
        inputs, targets = self._moved(memory)
        scaling = None
        if self.config.scaling == Scaling.none:
            outside = (targets < 0) | (targets > 1)
            if outside.any():
                raise ValueError(
                    f"the memory holds targets outside [0, 1], which the networks' sigmoid outputs cannot reach, "
                    f"at [row, column] {outside.nonzero().tolist()[:5]}: scale them, or use "
                    f'PBGAConfig(scaling="memory")'
                )
        else:
            scaling = MemoryScaling.of(inputs, targets)
            inputs, targets = scaling.inputs(inputs), scaling.targets(targets)
        held_out = None
        if self.config.validation_share > 0:
            held_out = memory.held_out(self.config.validation_share).to(self.device)
            if not 0 < int(held_out.sum()) < len(held_out):
                held_out = None  # none or all held out: all are fitted (:meth:`validation_pairs`)
        if held_out is None:
            fitted, validation = (inputs, targets), None
        else:
            fitted, validation = (inputs[~held_out], targets[~held_out]), (inputs[held_out], targets[held_out])
        prepared = _PreparedPairs(memory, memory.revision, fitted, validation, scaling)
        self._prepared_pairs = prepared
        return prepared

    def _moved(self, memory: ShortTermMemory) -> tuple[torch.Tensor, torch.Tensor]:
        """``memory``'s inputs and targets on the genes' device and in their dtype, refused
        when a value is not finite once cast (1e39 is inf in float32)."""
        genes = self.population.genes
        moved = []
        for name, values in (("inputs", memory.inputs), ("targets", memory.targets)):
            values = values.to(device=genes.device, dtype=genes.dtype)
            bad = ~torch.isfinite(values)
            if bad.any():
                raise ValueError(
                    f"the memory's {name} hold values that are not finite as {genes.dtype}, the genes' dtype, "
                    f"at [row, column] {bad.nonzero().tolist()[:5]}"
                )
            moved.append(values)
        return moved[0], moved[1]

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
        return reproduce(self.population, parents, self.config, self.generator, elites.indices), elites.indices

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
        errors = _checked_errors(errors.to(self.device), "the fitness function returned")
        # never cast to a lower precision: float64 errors that differ by 1e-9 stay apart
        return mask_unexpressed(errors.to(torch.promote_types(errors.dtype, population.genes.dtype)), patterns)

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
            (None when ``adam`` is None). An individual whose descent ends with a gene, or
            the error of an output it expresses, not finite keeps its genes, errors and
            Adam state as they were.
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
        refined_genes, refined_errors, ended = refine(
            population[rows],
            *self.memory_pairs(memory),
            self.config.refinement_steps,
            self.config.refinement_rate,
            self.config.eval_budget_bytes,
            None if adam is None else adam[rows],
        )
        return _descended(population, errors, adam, rows, refined_genes, refined_errors, ended)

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
            ``adam`` is None), from which a refinement goes on. A screening that diverged is
            discarded, as a refinement's is.
        """
        rows = screened_rows(len(population), kept, self.device)
        genes, screened_errors, ended = refine(
            population[rows],
            *self.memory_pairs(memory),
            self.config.screening_steps,
            self.config.refinement_rate,
            self.config.eval_budget_bytes,
        )
        return _descended(population, errors, adam, rows, genes, screened_errors, ended)

    def _check_memory(self, memory: ShortTermMemory) -> None:
        if (memory.n_inputs, memory.n_outputs) != (self.arch.n_inputs, self.arch.n_outputs):
            raise ValueError(
                f"memory pairs are {memory.n_inputs} -> {memory.n_outputs} but the architecture "
                f"is {self.arch.n_inputs} -> {self.arch.n_outputs}"
            )
        if len(memory) == 0:
            raise ValueError("the short-term memory is empty: add action-perception pairs before stepping")

    def stats(self) -> GenerationStats:
        """Summary of the current population and errors, each computed when it is first
        read (:class:`GenerationStats`)."""
        if self.errors is None:
            raise RuntimeError("stats() needs errors: call step() first")
        stats = GenerationStats(self.population, self.errors, self.generation, self.config.mutation_scale)
        self._unsettled.add(stats)
        return stats

    def world_model(self) -> WorldModel | ScaledModel:
        """The assembled multi-module model: after a step on a memory, of :attr:`best`
        (its individuals are rows of it), else of the current phenotypes (:attr:`learned`);
        with ``PBGAConfig.scaling="memory"`` and a memory, a :class:`ScaledModel` in the
        memory's units."""
        if self.errors is None:
            raise RuntimeError("world_model() needs errors: call step() first")
        if self.best is None:
            model = WorldModel.assemble(self.learned, self.errors)
        else:
            model = WorldModel.assemble(self.best, self.best_errors)
        return model if self.scaling is None else ScaledModel(model, self.scaling)

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume exactly: population, errors, generation, the
        random generator's state, the short-term memory, the best expressers so far
        (:attr:`best`, :attr:`best_errors`) and, with Baldwinian refinement, the refined
        genes. Plain tensors and numbers: it loads with ``torch.load(weights_only=True)``."""
        learned = None if self.learned is self.population else self.learned.genes.clone()
        best = None
        if self.best is not None:
            best = {
                "promoters": self.best.promoters.clone(),
                "genes": self.best.genes.clone(),
                "errors": self.best_errors.clone(),
                # whether the errors were measured on the saved memory's pairs as they are
                "scored": self.memory is not None and self.memory.revision == self._best_revision,
            }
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
            "best": best,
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
            ValueError: naming a key that is missing or holds the wrong kind, shape or
                range of value (``genes``, ``memory.inputs``, ``errors`` with a NaN or a
                negative value, ``generator`` that is no generator's state), the
                architecture, the population size or (when strict) the first setting
                that differs.
        """
        self._check_state(state, strict)
        self._settle_stats()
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
        best = state["best"]
        if best is not None:
            best_errors = best["errors"].to(self.device)
            best = Population(self.arch, best["promoters"].to(self.device), best["genes"].to(self.device, dtype))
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
        self.best, self.best_errors = best, None if best is None else best_errors
        scored = best is not None and memory is not None and state["best"]["scored"]
        self._best_revision = memory.revision if scored else None
        self.errors = None if state["errors"] is None else state["errors"].to(self.device)
        self.generation = int(state["generation"])
        self.generator.set_state(state["generator"])

    def _check_state(self, state: dict[str, Any], strict: bool) -> None:
        """Refuse a state with a missing key or a value of the wrong kind, shape or range,
        of another architecture, population size or kind of mutation scales, with a memory
        that this engine's cannot take, and when ``strict`` one saved under other settings."""
        if not isinstance(state, Mapping):
            raise ValueError(f"the saved engine state must be a dict, got {type(state).__name__}")
        arch = state_entry(state, "arch", Mapping)
        for key in ("n_inputs", "hidden", "n_outputs"):
            state_entry(arch, key, object, "arch.")
        try:
            saved = Architecture(**{**arch, "hidden": tuple(arch["hidden"])})
        except (TypeError, ValueError) as error:
            raise ValueError(f"the saved engine state's arch is not an architecture: {error}") from None
        if saved != self.arch:
            raise ValueError(f"the saved engine has architecture {saved}, this one {self.arch}")
        layout, genes, size = self.arch.layout, state_entry(state, "genes", torch.Tensor), self.config.population
        n_genes, n_outputs = layout.n_genes, self.arch.n_outputs
        if genes.dim() == 2 and genes.shape[1] == n_genes and genes.shape[0] != size:
            raise ValueError(f"the saved population has {genes.shape[0]} individuals, this engine's config says {size}")
        state_tensor(state, "genes", (size, n_genes), floating=True)
        state_tensor(state, "promoters", (size, layout.n_units), dtype=torch.bool)
        errors = state_tensor(state, "errors", (size, n_outputs), floating=True, optional=True)
        if errors is not None:
            _checked_errors(errors, f"{ENGINE_STATE}'s errors hold")
        state_tensor(state, "learned_genes", (size, n_genes), floating=True, optional=True, required=False)
        generator = self.generator.get_state()
        saved_generator = state_tensor(state, "generator", tuple(generator.shape), dtype=generator.dtype)
        try:
            torch.Generator(self.device).set_state(saved_generator)
        except (RuntimeError, ValueError) as error:
            raise ValueError(
                f"{ENGINE_STATE}'s generator is not a state of a {self.device} generator: {error}"
            ) from None
        state_count(state, "generation", 0)
        config = state_entry(state, "config", Mapping)
        if strict:
            ours = plain_settings(self.config)
            for name, value in config.items():
                if ours.get(name) != value:
                    raise ValueError(
                        f"the saved engine has PBGAConfig.{name}={value!r}, this one {ours.get(name)!r} "
                        f"(load_state_dict(state, strict=False) keeps this engine's settings)"
                    )
        scales = state_tensor(state, "mutation_scales", (size,), floating=True, optional=True, required=False)
        if (scales is None) != (not self.config.mutation_adaptation):
            raise ValueError(
                f"the saved engine {'has' if scales is not None else 'has no'} self-adaptive mutation scales, "
                f"but this one's PBGAConfig.mutation_adaptation is {self.config.mutation_adaptation}"
            )
        scaling = state_entry(state, "scaling", Mapping, optional=True, required=False)
        if scaling is not None:
            for key in ("input_mean", "input_std", "target_low", "target_span"):
                width = self.arch.n_inputs if key.startswith("input") else n_outputs
                state_tensor(scaling, key, (width,), floating=True, where="scaling.")
        adam = state_entry(state, "adam", Mapping, optional=True, required=False)
        if adam is not None:
            for key, shape in (("first", (size, n_genes)), ("second", (size, n_genes)), ("steps", (size,))):
                state_tensor(adam, key, shape, floating=True, where="adam.")
        best = state_entry(state, "best", Mapping, optional=True)
        if best is not None:
            state_tensor(best, "promoters", (n_outputs, layout.n_units), dtype=torch.bool, where="best.")
            state_tensor(best, "genes", (n_outputs, n_genes), floating=True, where="best.")
            best_errors = state_tensor(best, "errors", (n_outputs, n_outputs), floating=True, where="best.")
            _checked_errors(best_errors, f"{ENGINE_STATE}'s best.errors hold")
            state_entry(best, "scored", bool, "best.")
        memory = state_entry(state, "memory", Mapping, optional=True)
        if memory is not None:
            self._check_memory_state(memory)

    def _check_memory_state(self, memory: Mapping[str, Any]) -> None:
        """Refuse a saved memory (:meth:`ShortTermMemory.state_dict`) with a missing key or a
        value of the wrong kind, shape or range (:meth:`ShortTermMemory.check_state`), of
        pairs other than the architecture's, or one that the attached memory cannot take."""
        sizes = {key: state_count(memory, key, 1, "memory.") for key in ("capacity", "n_inputs", "n_outputs")}
        if (sizes["n_inputs"], sizes["n_outputs"]) != (self.arch.n_inputs, self.arch.n_outputs):
            raise ValueError(
                f"the saved memory's pairs are {sizes['n_inputs']} -> {sizes['n_outputs']} but the architecture "
                f"is {self.arch.n_inputs} -> {self.arch.n_outputs}"
            )
        if self.memory is not None:
            for key in ("capacity", "n_inputs", "n_outputs", "policy", "scaled"):
                value = state_entry(memory, key, object, "memory.")
                if value != getattr(self.memory, key):
                    raise ValueError(f"saved memory has {key}={value!r}, this one {getattr(self.memory, key)!r}")
        ShortTermMemory.check_state(memory, ENGINE_STATE, "memory.")


@dataclasses.dataclass(frozen=True)
class _PreparedPairs:
    """A memory's pairs as the networks see them, at one revision of the memory.

    Attributes:
        memory: the memory, and ``revision`` its :attr:`ShortTermMemory.revision` then.
        fitted: the pairs evolution and refinement fit, ``([N, n_inputs], [N, n_outputs])``.
        validation: the held-out pairs, or None (:meth:`PBGA.validation_pairs`).
        scaling: with ``PBGAConfig.scaling="memory"``, the statistics of all the pairs; else None.
    """

    memory: ShortTermMemory
    revision: int
    fitted: tuple[torch.Tensor, torch.Tensor]
    validation: tuple[torch.Tensor, torch.Tensor] | None
    scaling: MemoryScaling | None


def _descended(
    population: Population,
    errors: torch.Tensor,
    adam: AdamState | None,
    rows: torch.Tensor,
    genes: torch.Tensor,
    descended_errors: torch.Tensor,
    ended: AdamState,
) -> tuple[Population, torch.Tensor, AdamState | None]:
    """``population``, its ``errors [P, n_outputs]`` and ``adam`` with the ``rows [R]``
    replaced by where their descents ended (``genes [R, n_genes]``, ``descended_errors
    [R, n_outputs]``, ``ended``). A descent that diverged (a gene, or the error of an output
    the individual expresses, not finite) is discarded: that row keeps its genes, errors and
    Adam state."""
    expressed = population.output_patterns()[rows]
    sound = torch.isfinite(genes).all(1) & (torch.isfinite(descended_errors) | ~expressed).all(1)
    rows = rows[sound]
    all_genes, errors = population.genes.clone(), errors.clone()
    all_genes[rows], errors[rows] = genes[sound], descended_errors[sound]
    return population.with_genes(all_genes), errors, None if adam is None else adam.with_rows(rows, ended[sound])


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


def _checked_errors(errors: torch.Tensor, what: str) -> torch.Tensor:
    """``errors [P, n_outputs]``, refused unless they are real floating-point values, none
    NaN, -inf or negative (+inf, for an output not expressed, is allowed); ``what`` begins
    the refusal ("the fitness function returned").

    Raises:
        ValueError: "<what> ... errors for individuals [...]", naming the first ten rows.
    """
    if not errors.is_floating_point():
        raise ValueError(f"{what} errors of dtype {str(errors.dtype).removeprefix('torch.')}: they must be real floats")
    for name, bad in (("NaN", torch.isnan(errors)), ("negative", errors < 0)):
        if bad.any():
            rows = bad.any(1).nonzero().squeeze(1).tolist()[:10]
            raise ValueError(f"{what} {name} errors for individuals {rows}: errors must be >= 0 or +inf")
    return errors


def _ranked(errors: torch.Tensor, patterns: torch.Tensor) -> torch.Tensor:
    """``errors [K, n_outputs]`` as a ranking of expressers: an output's expressers by their
    error, one whose error is not finite after every finite one, and those who do not
    express it after all of them."""
    largest = torch.finfo(errors.dtype).max
    return torch.where(patterns, errors.nan_to_num(nan=largest, posinf=largest), float("inf"))
