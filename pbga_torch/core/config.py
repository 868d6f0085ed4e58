"""PBGAConfig: every setting of the engine, checked once when it is built
(:mod:`pbga_torch.core.checks`)."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from pbga_torch.core.checks import POSITIVE, PROBABILITY, Flag, Integer, OneOf, check_settings, setting

DTYPES = {"float32": torch.float32, "float64": torch.float64}


@dataclass(frozen=True)
class PBGAConfig:
    """Settings of a PBGA engine; every field has a default that works out of the box.

    Attributes:
        population: number of individuals P (>= 2).
        promoter_probability: chance that a promoter is on at initialization, in [0, 1].
            0.5 keeps initialization neutral.
        init_scale: initial weights and biases are uniform in [-init_scale, init_scale].
        crossover_rate: chance, per offspring, that its weights, biases and gains come
            from both parents (unit by unit, each unit's genes from one parent), in [0, 1].
        promoter_crossover_rate: the same for its promoter genes, in [0, 1]. Switching a
            promoter switches a whole unit, so it is normally much lower.
        mutation_rate: chance, per weight, bias or gain gene, of a Gaussian perturbation.
        mutation_scale: standard deviation of that perturbation (> 0).
        promoter_mutation_rate: chance, per promoter gene, that it flips, in [0, 1].
        tournament_size: candidates per parent draw in each per-output selection (>= 1).
        elitism: the best individual for each output survives unchanged.
        eval_budget_bytes: activations of one evaluation chunk stay under this (>= 1);
            the population is evaluated in chunks when it would not fit.
        dtype: "float32" or "float64" for the genes and the evaluation.
    """

    population: int = setting(400, Integer(low=2))
    promoter_probability: float = setting(0.5, PROBABILITY)
    init_scale: float = setting(2.0, POSITIVE)
    crossover_rate: float = setting(0.1, PROBABILITY)
    promoter_crossover_rate: float = setting(0.05, PROBABILITY)
    mutation_rate: float = setting(0.1, PROBABILITY)
    mutation_scale: float = setting(0.5, POSITIVE)
    promoter_mutation_rate: float = setting(0.01, PROBABILITY)
    tournament_size: int = setting(2, Integer(low=1))
    elitism: bool = setting(True, Flag())
    eval_budget_bytes: int = setting(256 * 2**20, Integer(low=1))
    dtype: str = setting("float32", OneOf(tuple(DTYPES)))

    def __post_init__(self) -> None:
        check_settings(self)

    @property
    def torch_dtype(self) -> torch.dtype:
        return DTYPES[self.dtype]
