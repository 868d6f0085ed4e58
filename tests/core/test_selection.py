import math

import pytest
import torch

import pbga_torch as pb
from pbga_torch.core import selection
from tests.populations import random_population

# Neutrality under a flat fitness. Setting: P individuals, promoter flip rate MU, 300
# generations; statistics are time averages over generations FROM..300, then over SEEDS.
P, MU, GENERATIONS, FROM, SEEDS, Z = 400, 0.05, 300, 100, 8, 4.0
ARCH = pb.Architecture(n_inputs=4, hidden=(6, 6), n_outputs=3)


def tolerance(p: float) -> float:
    """Z standard errors of the seed-mean of a time-averaged frequency with expectation p.

    Under neutral drift a promoter frequency behaves like a Wright-Fisher locus with N = P
    and symmetric mutation MU: stationary Beta(2N MU, 2N MU), variance p(1-p)/(1 + 4 N MU).
    Successive generations are correlated with lambda = (1 - 2 MU)(1 - 1/N), so a time
    average over T generations has variance v (1 + lambda) / (1 - lambda) / T. Loci are
    treated as fully linked (no averaging gain over units) and an output pattern as one
    locus of frequency p: both overstate the variance, so the test errs towards passing a
    neutral algorithm, yet a biased one misses by far more (see the broken variant).
    """
    variance = p * (1 - p) / (1 + 4 * P * MU)
    lam = (1 - 2 * MU) * (1 - 1 / P)
    time_average = variance * (1 + lam) / (1 - lam) / (GENERATIONS - FROM)
    return Z * math.sqrt(time_average / SEEDS)


def flat_fitness(phenotype: pb.Phenotype, patterns: torch.Tensor) -> torch.Tensor:
    return torch.zeros(len(phenotype), ARCH.n_outputs)


def neutral_drift_statistics() -> tuple[float, float, torch.Tensor]:
    """Mean hidden and output expressed fractions, and each output pattern's share."""
    config = pb.PBGAConfig(population=P, promoter_mutation_rate=MU, promoter_crossover_rate=0.2)
    hidden, output, shares = [], [], []
    n_hidden = ARCH.layout.n_hidden_units
    for seed in range(SEEDS):
        engine = pb.PBGA(ARCH, config, seed=seed)
        for generation in range(GENERATIONS):
            engine.step(flat_fitness)
            if generation >= FROM:
                promoters = engine.population.promoters.float()
                hidden.append(promoters[:, :n_hidden].mean())
                output.append(promoters[:, n_hidden:].mean())
                codes = engine.population.pattern_codes()
                shares.append(torch.bincount(codes, minlength=2**ARCH.n_outputs) / P)
    return float(torch.stack(hidden).mean()), float(torch.stack(output).mean()), torch.stack(shares).mean(0)


def assert_neutral(hidden: float, output: float, shares: torch.Tensor) -> None:
    assert abs(hidden - 0.5) < tolerance(0.5), f"hidden expressed fraction drifted to {hidden:.4f}"
    assert abs(output - 0.5) < tolerance(0.5), f"output expressed fraction drifted to {output:.4f}"
    expected = 1 / 2**ARCH.n_outputs
    for code, share in enumerate(shares.tolist()):
        name = pb.core.genome.pattern_name(code, ARCH.n_outputs)
        assert abs(share - expected) < tolerance(expected), f"pattern {name} share drifted to {share:.4f}"


@pytest.mark.slow
def test_flat_fitness_keeps_sizes_and_output_patterns_neutral():
    assert_neutral(*neutral_drift_statistics())


@pytest.mark.slow
def test_biased_selection_fails_the_neutrality_test(monkeypatch):
    """Counting an individual once per expressed output (weight 1 in each of its
    processes instead of 1/m) favours individuals that model more outputs."""

    def once_per_output(patterns: torch.Tensor) -> torch.Tensor:
        expressed = patterns.to(torch.float64)
        return torch.where(patterns.any(1, keepdim=True), expressed, 1.0 / patterns.shape[1])

    monkeypatch.setattr(selection, "participation_weights", once_per_output)
    statistics = neutral_drift_statistics()
    with pytest.raises(AssertionError, match="drifted"):
        assert_neutral(*statistics)
    assert statistics[1] > 0.5 + 5 * tolerance(0.5)


def test_participation_weights_sum_to_one_per_individual():
    patterns = torch.tensor([[1, 0, 1], [0, 0, 0], [1, 1, 1], [0, 1, 0]], dtype=torch.bool)
    weights = selection.participation_weights(patterns)
    torch.testing.assert_close(weights.sum(1), torch.ones(4, dtype=torch.float64))
    torch.testing.assert_close(weights[0], torch.tensor([0.5, 0.0, 0.5], dtype=torch.float64))
    torch.testing.assert_close(weights[1], torch.full((3,), 1 / 3, dtype=torch.float64))


def test_each_individual_is_drawn_equally_often_when_errors_tie():
    population = random_population(ARCH, 300, seed=0)
    patterns = population.output_patterns()
    errors = selection.ranking_errors(torch.where(patterns, 0.0, float("inf")), patterns)
    weights = selection.participation_weights(patterns)
    generator = torch.Generator().manual_seed(0)
    draws = torch.zeros(300)
    repeats = 400
    for _ in range(repeats):
        parents = selection.select_parents(errors, weights, 300, 3, generator)
        draws += torch.bincount(parents.flatten(), minlength=300)
    per_draw = draws / repeats  # expectation 2 for everyone
    codes = population.pattern_codes()
    for code in codes.unique():
        group = per_draw[codes == code]
        # each count is a sum of 240 000 Bernoulli draws of p = 1/300: sd ~ 0.0707 per run of 400
        assert abs(group.mean() - 2.0) < 4 * math.sqrt(2.0 / repeats / len(group)), int(code)


def test_tournaments_prefer_lower_error_within_the_process():
    patterns = torch.tensor([[1, 0], [1, 0], [0, 1], [0, 1]], dtype=torch.bool)
    errors = torch.tensor([[0.1, float("inf")], [0.9, float("inf")], [float("inf"), 0.2], [float("inf"), 0.8]])
    weights = selection.participation_weights(patterns)
    parents = selection.select_parents(errors, weights, 4000, 2, torch.Generator().manual_seed(1))
    counts = torch.bincount(parents.flatten(), minlength=4).float()
    # With tournaments of two, the better of each process wins 3/4 of its draws.
    assert counts[0] / (counts[0] + counts[1]) == pytest.approx(0.75, abs=0.02)
    assert counts[2] / (counts[2] + counts[3]) == pytest.approx(0.75, abs=0.02)


def test_individuals_that_model_nothing_rank_as_the_worst_expresser():
    patterns = torch.tensor([[1, 0], [1, 1], [0, 0]], dtype=torch.bool)
    errors = torch.tensor([[0.3, float("inf")], [0.5, 0.2], [float("inf"), float("inf")]])
    ranked = selection.ranking_errors(errors, patterns)
    torch.testing.assert_close(ranked[2], torch.tensor([0.5, 0.2]))
    torch.testing.assert_close(ranked[:2], errors[:2])


def test_elites_are_the_best_expresser_of_each_output():
    patterns = torch.tensor([[1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 0]], dtype=torch.bool)
    errors = torch.tensor([[0.3, 9, 9], [0.1, 0.4, 9], [9, 0.2, 9], [9, 9, 9]]).masked_fill(~patterns, float("inf"))
    weights = selection.participation_weights(patterns)
    elites = selection.select_elites(errors, patterns, weights, torch.Generator().manual_seed(0))
    assert elites.tolist() == [1, 2]  # output 2 is expressed by nobody
