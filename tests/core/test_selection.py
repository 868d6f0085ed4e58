import itertools
import math

import pytest
import torch

import pbga_torch as pb
from benchmarks import neutrality
from pbga_torch.core import selection
from pbga_torch.core.genome import pattern_name
from tests.populations import random_population

ARCH = pb.Architecture(n_inputs=4, hidden=(6, 6), n_outputs=3)

#: Neutrality at the default settings (the neutrality study runs the same measurement:
#: docs/experiments/neutrality.md): per setting, SEEDS[P] runs of GENERATIONS generations under a flat
#: fitness, each reduced to its time average after BURN_IN; the test compares the mean
#: over seeds with its neutral value, in units of the standard error over seeds.
GENERATIONS, BURN_IN = 500, 100
SEEDS = {100: 64, 400: 32}
#: 2 settings x 10 statistics (hidden and output fractions, 8 pattern shares): z = 3.48
#: is a two-sided Bonferroni bound that keeps the false-alarm rate of the whole test
#: below 1% for a neutral engine.
Z = 3.48


def assert_neutral(runs: list[neutrality.Drift], label: str) -> dict[str, float]:
    """Each statistic's mean over seeds within Z standard errors of neutral.

    Returns:
        the standard error of each statistic (hidden and output fractions, pattern shares).
    """
    mean, error = neutrality.mean_and_error(runs)
    checks = {"hidden": (mean.hidden, error.hidden, 0.5), "output": (mean.output, error.output, 0.5)}
    for code, (share, share_error) in enumerate(zip(mean.shares, error.shares)):
        checks[f"pattern {pattern_name(code, ARCH.n_outputs)}"] = (share, share_error, 1 / 2**ARCH.n_outputs)
    for name, (value, standard_error, neutral) in checks.items():
        assert abs(value - neutral) < Z * standard_error, (
            f"{label}: {name} drifted to {value:.4f} (neutral {neutral:.4f}, standard error {standard_error:.4f})"
        )
    return {name: standard_error for name, (_, standard_error, _) in checks.items()}


def power(bias: float, standard_error: float) -> float:
    """Probability that a statistic biased by ``bias`` leaves the Z band (normal approximation)."""
    return 0.5 * (1 + math.erf((bias / standard_error - Z) / math.sqrt(2)))


@pytest.mark.slow
@pytest.mark.parametrize(("population", "elitism"), [(100, True), (400, False)])
def test_the_defaults_keep_sizes_and_output_patterns_neutral_under_a_flat_fitness(population, elitism):
    """Power, checked on the measured standard errors: a bias of 0.04 in the expressed
    output fraction, the hidden fraction or any pattern share (half the drift of the
    uncharged elitism, 0.5 to 0.58) fails this test with probability 0.9 or more (the
    output fraction has the largest standard error, about 0.0075 at both sizes: power
    about 0.97), a bias of 0.06 with probability above 0.999. Each size runs once, one
    with elitism and one without; the neutrality study measures all four settings."""
    runs = neutrality.drift_runs(population, elitism, SEEDS[population], GENERATIONS, BURN_IN, jobs=2)
    errors = assert_neutral(runs, f"P={population}, elitism={elitism}")
    weakest = max(errors, key=errors.get)  # the largest standard error, the weakest check
    assert power(0.04, errors[weakest]) >= 0.9, (weakest, errors[weakest])


@pytest.mark.slow
def test_the_previous_elitism_fails_the_neutrality_test():
    """Elite copies on top of the neutral draws, nothing charged to their processes (the
    engine before this test): the output promoters drift up to about 0.6."""
    runs = neutrality.drift_runs(100, True, 16, 300, BURN_IN, variant="previous_elitism", jobs=2)
    with pytest.raises(AssertionError, match="drifted"):
        assert_neutral(runs, "previous elitism")


@pytest.mark.slow
def test_counting_an_individual_once_per_output_fails_the_neutrality_test(monkeypatch):
    """Weight 1 in each of its processes instead of 1/m favours individuals that model
    more outputs."""

    def once_per_output(patterns: torch.Tensor) -> torch.Tensor:
        expressed = patterns.to(torch.float64)
        return torch.where(patterns.any(1, keepdim=True), expressed, 1.0 / patterns.shape[1])

    monkeypatch.setattr(selection, "participation_weights", once_per_output)
    runs = neutrality.drift_runs(100, False, 16, 300, BURN_IN)
    with pytest.raises(AssertionError, match="drifted"):
        assert_neutral(runs, "once per output")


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
    candidate, quota = selection.charged_draws(weights, patterns, torch.zeros(3, dtype=torch.float64))
    generator = torch.Generator().manual_seed(0)
    draws = torch.zeros(300)
    repeats = 400
    for _ in range(repeats):
        parents = selection.select_parents(errors, candidate, quota, 300, 3, generator)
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
    candidate, quota = selection.charged_draws(weights, patterns, torch.zeros(2, dtype=torch.float64))
    parents = selection.select_parents(errors, candidate, quota, 4000, 2, torch.Generator().manual_seed(1))
    counts = torch.bincount(parents.flatten(), minlength=4).float()
    # With tournaments of two, the better of each process wins 3/4 of its draws.
    assert counts[0] / (counts[0] + counts[1]) == pytest.approx(0.75, abs=0.02)
    assert counts[2] / (counts[2] + counts[3]) == pytest.approx(0.75, abs=0.02)


def tournament_odds(errors: list[float], weights: list[float], size: int, ties_to_first_index: bool) -> torch.Tensor:
    """Each individual's chance to win a tournament of ``size`` weighted draws, by
    enumerating every sequence of draws: the lowest error wins, among equals the first
    drawn (or, for the broken rule, the lowest index)."""
    odds = torch.zeros(len(errors), dtype=torch.float64)
    total = sum(weights)
    for draws in itertools.product(range(len(errors)), repeat=size):
        best = min(errors[i] for i in draws)
        tied = [i for i in draws if errors[i] == best]
        odds[min(tied) if ties_to_first_index else tied[0]] += math.prod(weights[i] / total for i in draws)
    return odds


def test_tournament_winners_follow_the_tournament_they_stand_for():
    # One process of four: two tie for the best error, the weights differ. The winner is
    # sampled directly (its level, then a member); it must match T literal draws.
    errors, weights, size = [0.1, 0.1, 0.5, 0.9], [1.0, 3.0, 2.0, 1.0], 3
    n_offspring = 20_000
    parents = selection.select_parents(
        torch.tensor(errors)[:, None],
        torch.tensor(weights, dtype=torch.float64)[:, None],
        torch.tensor([2.0 * n_offspring], dtype=torch.float64),
        n_offspring,
        size,
        torch.Generator().manual_seed(0),
    )
    counts = torch.bincount(parents.flatten(), minlength=4).double()

    def chi_square(odds: torch.Tensor) -> float:
        expected = odds * counts.sum()
        return float(((counts - expected).square() / expected).sum())

    # 3 degrees of freedom: 16.27 is the 0.999 quantile, so a correct sampler fails 1 in 1 000.
    assert chi_square(tournament_odds(errors, weights, size, ties_to_first_index=False)) < 16.27
    # The test can tell: ties given to the lower index (0 wins 0.37 instead of 0.23) fail it.
    assert chi_square(tournament_odds(errors, weights, size, ties_to_first_index=True)) > 16.27


def test_individuals_that_model_nothing_rank_as_the_worst_expresser():
    patterns = torch.tensor([[1, 0], [1, 1], [0, 0]], dtype=torch.bool)
    errors = torch.tensor([[0.3, float("inf")], [0.5, 0.2], [float("inf"), float("inf")]])
    ranked = selection.ranking_errors(errors, patterns)
    torch.testing.assert_close(ranked[2], torch.tensor([0.5, 0.2]))
    torch.testing.assert_close(ranked[:2], errors[:2])


def test_a_null_individual_never_outranks_an_expresser_with_an_infinite_error():
    patterns = torch.tensor([[1], [1], [0]], dtype=torch.bool)
    errors = torch.tensor([[0.3], [float("inf")], [float("inf")]])  # a fitness gave expresser 1 +inf
    ranked = selection.ranking_errors(errors, patterns)
    assert ranked[2, 0] == float("inf") and not ranked[2, 0] < ranked[1, 0]


def test_elites_are_the_best_expresser_of_each_output():
    patterns = torch.tensor([[1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 0]], dtype=torch.bool)
    errors = torch.tensor([[0.3, 9, 9], [0.1, 0.4, 9], [9, 0.2, 9], [9, 9, 9]]).masked_fill(~patterns, float("inf"))
    weights = selection.participation_weights(patterns)
    elites = selection.select_elites(errors, patterns, weights, torch.Generator().manual_seed(0))
    assert elites.indices.tolist() == [1, 2]  # output 2 is expressed by nobody
    assert elites.charge.tolist() == [1.0, 1.0, 0.0]


def test_an_elite_best_on_two_outputs_is_kept_once_and_charged_half_to_each():
    patterns = torch.tensor([[1, 1], [1, 1], [0, 1]], dtype=torch.bool)
    errors = torch.tensor([[0.1, 0.2], [0.5, 0.6], [float("inf"), 0.9]])
    weights = selection.participation_weights(patterns)
    elites = selection.select_elites(errors, patterns, weights, torch.Generator().manual_seed(0))
    assert elites.indices.tolist() == [0] and elites.charge.tolist() == [0.5, 0.5]


def test_charged_processes_draw_what_the_elites_leave_and_hand_nulls_their_share():
    patterns = torch.tensor([[1, 0], [1, 0], [0, 1], [0, 0]], dtype=torch.bool)
    weights = selection.participation_weights(patterns)
    charge = torch.tensor([1.0, 0.0], dtype=torch.float64)
    candidate, draws = selection.charged_draws(weights, patterns, charge)
    # Process 0: W = 2.5 (two expressers, the null's 1/2), less the elite's 2 half-shares.
    torch.testing.assert_close(draws, torch.tensor([3.0, 3.0], dtype=torch.float64))
    # Its expressers' weight 2 is scaled by 1 - 1/2; the null keeps its 1/2.
    torch.testing.assert_close(candidate[:, 0], torch.tensor([0.5, 0.5, 0.0, 0.5], dtype=torch.float64))
    torch.testing.assert_close(candidate[:, 1], weights[:, 1])


def test_stratified_draws_give_each_process_its_quota():
    patterns = torch.tensor([[1, 0], [0, 1], [0, 1]], dtype=torch.bool)
    weights = selection.participation_weights(patterns)
    candidate, draws = selection.charged_draws(weights, patterns, torch.zeros(2, dtype=torch.float64))
    errors = torch.zeros(3, 2)
    for seed in range(20):
        parents = selection.select_parents(errors, candidate, draws, 3, 2, torch.Generator().manual_seed(seed))
        # 6 draws: exactly 2 from process 0 (individual 0 only), 4 from process 1.
        assert int((parents == 0).sum()) == 2
