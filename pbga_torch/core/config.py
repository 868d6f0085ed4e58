"""PBGAConfig: every setting of the engine, checked once when it is built
(:mod:`pbga_torch.core.checks`)."""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any

import torch

from pbga_torch.core.checks import POSITIVE, PROBABILITY, Flag, Integer, OneOf, Real, check_settings, setting
from pbga_torch.core.refinement import Inheritance, Refined, RefinedDraw
from pbga_torch.core.scaling import Scaling


class Selection(enum.StrEnum):
    """How parents and elites are selected."""

    per_output = "per_output"  #: one neutral process per output's error (VEGA-like), the paper's
    single_objective = "single_objective"  #: one process on each individual's best error


class DType(enum.StrEnum):
    """The floating-point type of the genes and of the evaluation."""

    float32 = "float32"
    float64 = "float64"


TORCH_DTYPES = {DType.float32: torch.float32, DType.float64: torch.float64}


@dataclass(frozen=True)
class PBGAConfig:
    """Settings of a PBGA engine; every field has a default that works out of the box.

    Two sets of settings, named by what they are for:

    - :meth:`offline`, the fields' own defaults (``PBGAConfig()``): fitting a world model to
      a fixed memory of pairs, as the world-model task suite does. The operator rates
      (``init_scale`` to ``tournament_size``) are those tuned on that suite, and gradient
      refinement is on (``refinement_steps=30`` on the ``refined_per_output=8`` best
      expressers of each output), which lowers the error at equal learning time.
    - :meth:`online`, the ``pbga`` app's (``pbga=online``, ``configs/pbga/online.yaml``):
      world models learnt while the memory changes under them, as in the MDB and the replay
      of a robot's log. Evolution alone, with the rates those tasks were developed with:
      refinement fits a small online memory closely rather than the world it samples.

    See docs/experiments/task_suite.md for the offline set, and
    docs/experiments/mdb_robots.md and docs/experiments/replay.md for the online one.

    Attributes:
        population: number of individuals P (>= 2).
        promoter_probability: chance that a promoter is on at initialization, in [0, 1].
            0.5 keeps initialization neutral.
        init_scale: initial weights and biases are uniform in [-init_scale, init_scale].
        crossover_rate: chance, per offspring, that its units come from both parents,
            each unit whole (its promoter, weights, bias and gain) from one of them, in
            [0, 1].
        promoter_crossover_rate: chance, per offspring, of a second crossover of its
            promoters alone, each from either parent, in [0, 1]. It can switch on the
            other parent's unselected intron; 0 (the default) keeps every unit whole, as
            in the paper, where the promoter heads its unit's block.
        mutation_rate: chance, per weight, bias or gain gene, of a Gaussian perturbation.
        mutation_scale: standard deviation of that perturbation (> 0); with
            ``mutation_adaptation``, every individual's starting one.
        mutation_adaptation: self-adaptive mutation, as in evolution strategies: the
            learning rate τ (>= 0) of each individual's own mutation scale, which an
            offspring inherits (the geometric mean of its parents' when they are crossed)
            and multiplies by ``exp(τ N(0, 1))`` before mutating its genes with it, so the
            scale fits the task and shrinks as the models converge. 0 keeps
            ``mutation_scale`` for everyone.
        promoter_mutation_rate: chance, per promoter gene, that it flips, in [0, 1].
        tournament_size: candidates per parent draw in each per-output selection (>= 1).
        selection: ``"per_output"`` (the paper's: a neutral selection process per
            output, on its error; :mod:`pbga_torch.core.selection`) or
            ``"single_objective"`` (one process on each individual's lowest error, for a
            fitness whose columns all hold one score, such as the MDB's strategies; an
            individual expressing no output ranks last).
        elitism: the best expresser of each output survives unchanged (an individual
            best on several outputs once); the elites are charged to their outputs'
            selection processes so that the generation stays neutral
            (:mod:`pbga_torch.core.selection`). Needs ``population`` > the outputs.
        refinement_steps: gradient refinement (:mod:`pbga_torch.core.refinement`): Adam
            steps per generation on the expressed genes of the ``refined`` individuals, over
            the short-term memory, after they are evaluated (>= 0; 0 turns it off, for
            evolution alone). With Lamarckian inheritance an elite keeps its Adam state into
            the next generation, so its descent goes on where it stopped. It needs a
            memory: a fitness function gives no gradient, and refinement is not used with one.
        refinement_rate: Adam's step size for the refinement (> 0).
        refined: :class:`Refined`, ``"elites"`` (the best ``refined_per_output``
            expressers of each output) or ``"population"`` (every individual).
        refined_per_output: with ``refined="elites"``, how many of the best expressers of
            each output are refined (>= 1): with 1 only the current best, whose lineage
            then keeps its architecture, since an offspring that expresses another unit
            is judged before any refinement and seldom beats a refined elite; with more
            (8 by default), such an offspring gets the gradient steps that can make its
            extra unit pay.
        inheritance: :class:`Inheritance`, ``"lamarckian"`` (refined genes are written
            back and inherited) or ``"baldwinian"`` (they give the fitness and the world
            model only).
        scaling: :class:`~pbga_torch.core.scaling.Scaling`, what a memory's evolution
            sees: ``"none"`` (the default: the pairs as they are; targets in [0, 1]) or
            ``"memory"`` (inputs standardized and targets min-max scaled by the memory's
            statistics at each evaluation, errors in scaled units, and the world model
            in the user's units; :mod:`pbga_torch.core.scaling`). A fitness function is
            never scaled.
        eval_budget_bytes: activations of one evaluation chunk stay under this (>= 1);
            the population is evaluated in chunks when it would not fit.
        dtype: :class:`DType` (``"float32"`` or ``"float64"``) of the genes and the evaluation.
        refined_draw: :class:`~pbga_torch.core.refinement.RefinedDraw`, how ``refined="elites"``
            counts an individual that expresses m outputs: ``"per_output"`` (it is among the
            ``refined_per_output`` best of each of its m outputs, m chances) or
            ``"participation"`` (among the best of one of them, drawn with the selection's
            weight 1/m: one chance, as in the selection; each output then refines
            ``refined_per_output`` in expectation, in proportion to its competitors).
        screening_steps: Baldwinian screening: Adam steps (>= 0; 0 turns it off) that every
            offspring takes on the short-term memory, from a fresh Adam state, after it is
            evaluated and before the ``refined`` individuals are chosen and refined, so that
            a new unit is judged after a little learning instead of at its random start.
            Batched over the offspring as the refinement is; the refined then go on from the
            screened genes. It needs a memory, as refinement does.
        screening_inheritance: :class:`Inheritance` of the screened genes of offspring that
            are not refined afterwards: ``"baldwinian"`` (only their error after screening
            counts, for the selection and the world model; the genes stay) or
            ``"lamarckian"`` (written back). Refined individuals follow ``inheritance``.
        validation_share: the share of a memory's pairs held out of the fitting, in
            [0, 1): evolution and refinement fit the others, and the world model's modules
            (``PBGA.best``) are chosen on these (:meth:`ShortTermMemory.held_out
            <pbga_torch.core.memory.ShortTermMemory.held_out>` says which). 0 (the
            default) holds out none: everything is fitted and chosen on every pair.
    """

    population: int = setting(400, Integer(low=2))
    promoter_probability: float = setting(0.5, PROBABILITY)
    init_scale: float = setting(2.0, POSITIVE)
    crossover_rate: float = setting(0.058, PROBABILITY)
    promoter_crossover_rate: float = setting(0.0, PROBABILITY)
    mutation_rate: float = setting(0.068, PROBABILITY)
    mutation_scale: float = setting(1.5, POSITIVE)
    mutation_adaptation: float = setting(0.049, Real(low=0.0))
    promoter_mutation_rate: float = setting(0.036, PROBABILITY)
    tournament_size: int = setting(6, Integer(low=1))
    selection: Selection = setting(Selection.per_output, OneOf(Selection))
    elitism: bool = setting(True, Flag())
    refinement_steps: int = setting(30, Integer(low=0))
    refinement_rate: float = setting(0.01, POSITIVE)
    refined: Refined = setting(Refined.elites, OneOf(Refined))
    refined_per_output: int = setting(8, Integer(low=1))
    inheritance: Inheritance = setting(Inheritance.lamarckian, OneOf(Inheritance))
    scaling: Scaling = setting(Scaling.none, OneOf(Scaling))
    eval_budget_bytes: int = setting(256 * 2**20, Integer(low=1))
    dtype: DType = setting(DType.float32, OneOf(DType))
    refined_draw: RefinedDraw = setting(RefinedDraw.per_output, OneOf(RefinedDraw))
    screening_steps: int = setting(0, Integer(low=0))
    screening_inheritance: Inheritance = setting(Inheritance.baldwinian, OneOf(Inheritance))
    validation_share: float = setting(0.0, Real(0.0, 1.0, high_open=True, noun="a share"))

    def __post_init__(self) -> None:
        check_settings(self)

    @classmethod
    def offline(cls, **changes: Any) -> PBGAConfig:
        """The settings for fitting a world model to a fixed memory: the fields' defaults,
        with ``changes`` (field values) applied."""
        return cls(**changes)

    @classmethod
    def online(cls, **changes: Any) -> PBGAConfig:
        """The settings for world models learnt online, from a memory that changes as they
        learn (the ``pbga`` app's ``configs/pbga/online.yaml``): evolution alone, with
        smaller mutations of a fixed scale, rarer promoter flips, more crossover and
        weaker selection than the offline set; ``changes`` (field values) applied on top."""
        online = dict(
            crossover_rate=0.1,
            mutation_rate=0.1,
            mutation_scale=0.5,
            mutation_adaptation=0.0,
            promoter_mutation_rate=0.01,
            tournament_size=2,
            refinement_steps=0,
        )
        return cls(**{**online, **changes})

    @property
    def torch_dtype(self) -> torch.dtype:
        return TORCH_DTYPES[self.dtype]
