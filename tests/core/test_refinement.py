import dataclasses
import math

import pytest
import torch

import pbga_torch as pb
from benchmarks import neutrality
from pbga_torch.core.express import Phenotype, memory_errors
from pbga_torch.core.genome import Population
from pbga_torch.core.refinement import RefinedDraw, refine, refined_rows
from tests.core.test_engine import ARCH, engine_state, filled_memory, stream
from tests.populations import random_population

BUDGET = 2**30


def expressed_gene_mask(population: Population) -> torch.Tensor:
    """``[P, n_genes]`` True for every gene that the phenotype uses: the weights of expressed
    connections, and the bias and gain of expressed units."""
    layout, arch = population.arch.layout, population.arch
    masks, upstream = [], torch.ones(len(population), arch.n_inputs, dtype=torch.bool)
    for layer in range(arch.n_layers):
        units = layout.layer_promoters(population.promoters, layer)  # [P, width]
        inbound = torch.cat([upstream, torch.ones(len(population), 2, dtype=torch.bool)], 1)  # [P, fan_in + 2]
        masks.append((units[:, :, None] & inbound[:, None, :]).flatten(1))
        upstream = units
    return torch.cat(masks, 1)


def test_refinement_changes_only_expressed_genes_and_lowers_the_error():
    population = random_population(ARCH, 50, seed=1)
    x, y = stream(30)
    genes, errors, _ = refine(population, x, y, steps=20, rate=0.01, budget_bytes=BUDGET)
    used = expressed_gene_mask(population)
    # Introns (unexpressed units, connections from them) come out exactly as they went in.
    assert torch.equal(genes[~used], population.genes[~used])
    # Expressed genes move, save those of units whose signal reaches no expressed output.
    assert (genes[used] != population.genes[used]).float().mean() > 0.75
    start = memory_errors(population, x, y, BUDGET)
    patterns = population.output_patterns()
    assert torch.equal(torch.isinf(errors), ~patterns)
    # The returned errors are those of the returned genes.
    again = memory_errors(Population(ARCH, population.promoters, genes), x, y, BUDGET)
    torch.testing.assert_close(errors, again)
    summed = lambda e: torch.where(patterns, e, 0.0).sum(1)  # noqa: E731
    expressing = patterns.any(1)
    fell = summed(errors)[expressing] < summed(start)[expressing]
    assert fell.float().mean() > 0.9


def test_refinement_of_a_batch_is_that_of_each_individual_alone_and_ignores_chunking():
    population = random_population(ARCH, 12, seed=2)
    x, y = stream(20)
    together, errors, _ = refine(population, x, y, steps=5, rate=0.02, budget_bytes=BUDGET)
    chunked, chunked_errors, _ = refine(population, x, y, steps=5, rate=0.02, budget_bytes=1)
    torch.testing.assert_close(chunked, together)
    torch.testing.assert_close(chunked_errors, errors)
    for k in (0, 5, 11):
        alone, _, _ = refine(population[k : k + 1], x, y, steps=5, rate=0.02, budget_bytes=BUDGET)
        torch.testing.assert_close(alone[0], together[k])


def run(config: pb.PBGAConfig, generations: int, seed: int = 0) -> pb.PBGA:
    engine = pb.PBGA(ARCH, config, seed=seed)
    memory = filled_memory(40)
    for _ in range(generations):
        engine.step(memory)
    return engine


def test_a_fresh_descent_is_torch_adam_and_a_carried_state_continues_it():
    """From a fresh state, refinement is ``torch.optim.Adam`` on the summed expressed errors;
    and 6 steps then 6 more from the state where the first 6 ended are the 12 steps of one
    descent (each individual counts its own steps in Adam's bias corrections)."""
    population = random_population(ARCH, 6, seed=4)
    x, y = stream(20)
    genes, _, state = refine(population, x, y, steps=6, rate=0.02, budget_bytes=BUDGET)
    reference = population.genes.clone().requires_grad_(True)
    optimizer = torch.optim.Adam([reference], lr=0.02)
    expressed = population.output_patterns().float()
    for _ in range(6):
        optimizer.zero_grad()
        predictions = Phenotype(population.with_genes(reference)).units_by_samples(x)  # [P, n_outputs, B]
        ((predictions - y.T).square().mean(2) * expressed).sum().backward()
        optimizer.step()
    torch.testing.assert_close(genes, reference.detach(), rtol=1e-5, atol=1e-6)
    assert torch.equal(state.steps, torch.full((6,), 6.0))
    whole, whole_errors, whole_state = refine(population, x, y, steps=12, rate=0.02, budget_bytes=BUDGET)
    halves, halves_errors, halves_state = refine(
        population.with_genes(genes), x, y, steps=6, rate=0.02, budget_bytes=BUDGET, state=state
    )
    torch.testing.assert_close(halves, whole, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(halves_errors, whole_errors)
    torch.testing.assert_close(halves_state.second, whole_state.second)
    fresh_again, _, _ = refine(population.with_genes(genes), x, y, steps=6, rate=0.02, budget_bytes=BUDGET)
    assert not torch.allclose(fresh_again, whole, rtol=1e-5, atol=1e-6)  # the state matters


def test_an_elite_carries_its_adam_state_and_offspring_start_fresh():
    config = pb.PBGAConfig(population=30, refinement_steps=4, refined_per_output=1)
    engine = run(config, 5)
    assert engine.adam is not None
    steps = engine.adam.steps
    # A lineage refined in several generations has taken 4 steps in each; a refined
    # offspring 4; the others none.
    assert set(steps.unique().tolist()) <= {0.0, 4.0, 8.0, 12.0, 16.0, 20.0}
    assert (steps > 4).any()
    assert int((steps > 0).sum()) <= 2 * ARCH.n_outputs  # this generation's refined, the last one's elites
    assert pb.PBGA(ARCH, dataclasses.replace(config, inheritance="baldwinian"), seed=0).adam is None


@pytest.mark.parametrize("per_output", [1, 3, 100])
def test_the_best_refined_per_output_expressers_of_each_output_are_refined_and_no_others(per_output):
    config = pb.PBGAConfig(population=40, refinement_steps=2, refined_per_output=per_output)
    engine = pb.PBGA(ARCH, config, seed=3)
    memory = filled_memory(40)
    population = engine.population
    population.genes[5] = population.genes[4]  # a tie: 4 and 5 are one individual twice
    population.promoters[5] = population.promoters[4]
    assert population.output_patterns()[4].any()
    errors = engine.evaluate(memory, population)
    errors[4:6] = torch.where(torch.isfinite(errors[4]), 0.0, torch.inf)  # and the best of their outputs
    refined, refined_errors, _ = engine.refine(memory, population, errors)
    changed = set((refined.genes != population.genes).any(1).nonzero().flatten().tolist())
    expected = set()
    for output in range(ARCH.n_outputs):
        expressers = torch.isfinite(errors[:, output]).nonzero().flatten().tolist()
        # lowest error first; of tied individuals the lower index
        expected |= set(sorted(expressers, key=lambda k: (float(errors[k, output]), k))[:per_output])
    assert changed == expected
    assert 4 in changed and (5 in changed) == (per_output > 1)
    unchanged = sorted(set(range(len(population))) - changed)
    assert torch.equal(refined_errors[unchanged], errors[unchanged])


def test_lamarckian_refinement_writes_the_refined_genes_back_and_beats_evolution_alone():
    base = pb.PBGAConfig(population=60, refinement_steps=0)
    alone = run(base, 30)
    refined = run(dataclasses.replace(base, refinement_steps=10, refinement_rate=0.02), 30)
    assert refined.learned is refined.population
    torch.testing.assert_close(refined.evaluate(refined.memory), refined.errors)
    assert refined.errors.min(0).values.sum() < 0.5 * alone.errors.min(0).values.sum()


def test_baldwinian_refinement_scores_the_refined_phenotypes_and_keeps_the_genes():
    config = pb.PBGAConfig(population=60, refinement_steps=10, inheritance="baldwinian", refined="population")
    engine = run(config, 5)
    assert engine.learned is not engine.population
    assert torch.equal(engine.learned.promoters, engine.population.promoters)
    assert not torch.equal(engine.learned.genes, engine.population.genes)
    torch.testing.assert_close(engine.evaluate(engine.memory, engine.learned), engine.errors)
    # The world model is built from the phenotypes that the errors score.
    model = engine.world_model()
    x = engine.memory.inputs
    best = engine.errors.argmin(0)
    learned_predictions = Phenotype(engine.learned[best])(x)
    with torch.no_grad():
        predictions = model(x)
    for output, individual in enumerate(range(len(best))):
        torch.testing.assert_close(predictions[:, output], learned_predictions[individual, :, output])


@pytest.mark.parametrize(
    "changes",
    [
        {"inheritance": "lamarckian", "refined": "population"},
        {"inheritance": "baldwinian", "refined": "population"},
        {"screening_steps": 2},
        {"refined_draw": "participation"},
    ],
)
def test_a_refined_run_resumes_exactly(changes):
    """Lamarckian or Baldwinian refinement, screening or the participation draw."""
    config = pb.PBGAConfig(population=40, refinement_steps=3, **changes)
    whole = run(config, 8)
    first = run(config, 4)
    resumed = pb.PBGA(ARCH, config, seed=99)
    resumed.load_state_dict(engine_state(first))
    for _ in range(4):
        resumed.step(resumed.memory)
    assert torch.equal(resumed.population.genes, whole.population.genes)
    assert torch.equal(resumed.learned.genes, whole.learned.genes)
    assert torch.equal(resumed.errors, whole.errors)


def test_refinement_is_not_used_with_a_fitness_function():
    config = pb.PBGAConfig(population=20, refinement_steps=5)
    engine = pb.PBGA(ARCH, config, seed=0)
    plain = pb.PBGA(ARCH, dataclasses.replace(config, refinement_steps=0), seed=0)
    fitness = lambda phenotype, patterns: torch.ones(len(phenotype), 2)  # noqa: E731
    for _ in range(3):
        engine.step(fitness)
        plain.step(fitness)
    assert torch.equal(engine.population.genes, plain.population.genes)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("refinement_steps", -1, "refinement_steps"),
        ("refinement_rate", 0.0, "refinement_rate"),
        ("inheritance", "darwinian", "inheritance"),
        ("refined", "best", "refined"),
        ("refined_draw", "largest", "refined_draw"),
        ("screening_steps", -1, "screening_steps"),
        ("screening_inheritance", "darwinian", "screening_inheritance"),
    ],
)
def test_bad_refinement_settings_are_refused(field, value, message):
    with pytest.raises(ValueError, match=message):
        pb.PBGAConfig(**{field: value})


def exchangeable_errors(patterns: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """``[P, n_outputs]`` errors drawn uniformly and independently, +inf where not expressed."""
    return torch.rand(patterns.shape, generator=generator).masked_fill(~patterns, torch.inf)


def inclusion_by_outputs(draw: RefinedDraw, repeats: int = 400) -> dict[int, tuple[float, float]]:
    """Under errors that do not depend on the output pattern, each expresser's chance to be
    refined, by the number m of outputs it expresses: ``{m: (rate, standard error)}``."""
    population = random_population(ARCH, 300, seed=5)
    patterns = population.output_patterns()
    outputs = patterns.sum(1)
    generator = torch.Generator().manual_seed(7)
    counts = torch.zeros(len(population))
    for _ in range(repeats):
        counts[refined_rows(exchangeable_errors(patterns, generator), patterns, 8, draw, generator)] += 1
    rates = {}
    for m in range(1, ARCH.n_outputs + 1):
        group = counts[outputs == m] / repeats
        rate = float(group.mean())
        rates[m] = (rate, math.sqrt(rate * (1 - rate) / (repeats * len(group))))
    return rates


def assert_one_chance(rates: dict[int, tuple[float, float]]) -> None:
    """Every group's rate within 4 standard errors of the groups' mean."""
    overall = sum(rate for rate, _ in rates.values()) / len(rates)
    for m, (rate, error) in rates.items():
        assert abs(rate - overall) < 4 * error * math.sqrt(1 + 1 / len(rates)), (m, rates)


def test_the_participation_draw_gives_every_expresser_one_chance_whatever_its_outputs():
    """Each expresser is refined with the same probability whether it expresses one output
    or both, within 4 standard errors (a binomial count over 400 draws of the refined set)."""
    assert_one_chance(inclusion_by_outputs(RefinedDraw.participation))


def test_the_per_output_draw_gives_an_individual_one_chance_per_output():
    """The check above fails on the per-output draw: an individual expressing both outputs
    is refined about twice as often as one expressing one."""
    rates = inclusion_by_outputs(RefinedDraw.per_output)
    assert rates[2][0] > 1.5 * rates[1][0], rates
    with pytest.raises(AssertionError):
        assert_one_chance(rates)


def test_the_participation_draw_refines_refined_per_output_for_each_output_among_expressers():
    population = random_population(ARCH, 300, seed=6)
    patterns = population.output_patterns()
    generator = torch.Generator().manual_seed(0)
    for per_output in (1, 8, 40):
        rows = refined_rows(exchangeable_errors(patterns, generator), patterns, per_output, "participation", generator)
        assert len(rows) == per_output * ARCH.n_outputs
        assert bool(patterns[rows].any(1).all()) and torch.equal(rows, rows.unique())
    nobody = torch.zeros_like(patterns)
    assert len(refined_rows(exchangeable_errors(nobody, generator), nobody, 8, "participation", generator)) == 0


def test_the_participation_draw_refines_the_best_competitors_of_each_output():
    # One output, so every expresser competes on it: the refined are its lowest errors.
    patterns = torch.tensor([[1], [1], [1], [0], [1]], dtype=torch.bool)
    errors = torch.tensor([[0.4], [0.1], [0.3], [torch.inf], [0.2]])
    rows = refined_rows(errors, patterns, 2, RefinedDraw.participation, torch.Generator().manual_seed(0))
    assert rows.tolist() == [1, 4]


def test_screening_gives_every_offspring_its_steps_and_leaves_the_elites():
    config = pb.PBGAConfig(population=30, screening_steps=4)
    engine = pb.PBGA(ARCH, config, seed=1)
    memory = filled_memory(40)
    population = engine.population
    errors = engine.evaluate(memory, population)
    kept = torch.tensor([7, 2, 9])  # the first three rows are elites' copies
    screened, screened_errors, _ = engine.screen(memory, population, errors, kept)
    assert torch.equal(screened.genes[:3], population.genes[:3]) and torch.equal(screened_errors[:3], errors[:3])
    alone, alone_errors, _ = refine(population[3:], *engine.memory_pairs(memory), 4, config.refinement_rate, BUDGET)
    torch.testing.assert_close(screened.genes[3:], alone)
    torch.testing.assert_close(screened_errors[3:], alone_errors)
    torch.testing.assert_close(engine.evaluate(memory, screened), screened_errors)
    first, _, _ = engine.screen(memory, population, errors, None)
    assert not torch.equal(first.genes[:3], population.genes[:3])  # the first generation has no elites


@pytest.mark.parametrize("inheritance", ["baldwinian", "lamarckian"])
def test_screening_alone_scores_the_screened_phenotypes_and_writes_back_only_when_lamarckian(inheritance):
    config = pb.PBGAConfig(population=40, refinement_steps=0, screening_steps=3, screening_inheritance=inheritance)
    engine = run(config, 4)
    torch.testing.assert_close(engine.evaluate(engine.memory, engine.learned), engine.errors)
    assert (engine.learned is engine.population) == (inheritance == "lamarckian")
    assert torch.equal(engine.learned.promoters, engine.population.promoters)
    if inheritance == "baldwinian":
        moved = (engine.learned.genes != engine.population.genes).any(1)
        assert int(moved.sum()) >= len(engine.population) - ARCH.n_outputs - 5  # the offspring, save null ones


def test_lamarckian_refinement_after_baldwinian_screening_writes_back_the_refined_alone():
    """The refined rows carry their learnt genes and the Adam state of screening then
    refinement; rows that screening alone moved keep their bred genes and a fresh state."""
    config = pb.PBGAConfig(population=40, refinement_steps=6, screening_steps=2, refined_per_output=3)
    engine = run(config, 5)
    torch.testing.assert_close(engine.evaluate(engine.memory, engine.learned), engine.errors)
    written = (engine.learned.genes == engine.population.genes).all(1)
    steps = engine.adam.steps
    assert (~written).sum() > 10 and bool((steps[~written] == 0).all())
    refined_offspring = written & (steps > 0) & (steps < 2 + 6 + 1)
    assert bool(refined_offspring.any()) and bool((steps[refined_offspring] == 2 + 6).all())
    assert set(steps[written & (steps > 0)].tolist()) <= {6.0 * k + 2 for k in range(1, 6)} | {
        6.0 * k for k in range(1, 6)
    }


#: Neutrality with refinement on (benchmarks/neutrality.py's learning fitness: every
#: expressed output has error 1 before learning and 1 / (1 + steps) after, whatever the
#: genes): per setting, LEARNING_SEEDS runs of LEARNING_GENERATIONS generations at P = 100,
#: each reduced to its time average after LEARNING_BURN_IN. z = 3.0 per check keeps the
#: false-alarm rate of the three settings' checks below 1% for a neutral engine.
LEARNING_SEEDS, LEARNING_GENERATIONS, LEARNING_BURN_IN, LEARNING_Z = 16, 200, 50, 3.0


_LEARNING_RUNS: dict[tuple, list[neutrality.Drift]] = {}


def learning_runs(variant: str, changes: dict[str, object]) -> list[neutrality.Drift]:
    """The LEARNING_SEEDS runs of a setting under the learning fitness, made once per test
    process: the hidden-size test and the output-pattern test below read the same runs
    (they share an xdist group, so one worker makes them)."""
    key = (variant, tuple(sorted(changes.items())))
    if key not in _LEARNING_RUNS:
        _LEARNING_RUNS[key] = neutrality.drift_runs(
            100, True, LEARNING_SEEDS, LEARNING_GENERATIONS, LEARNING_BURN_IN, variant, 2, "learning", changes
        )
    return _LEARNING_RUNS[key]


@pytest.mark.slow
@pytest.mark.xdist_group("learning_drift")
@pytest.mark.parametrize(
    "changes",
    [
        {"refined_draw": "per_output"},
        {"refined_draw": "participation"},
        {"refined_draw": "participation", "screening_steps": 5},
    ],
)
def test_refinement_and_screening_keep_hidden_sizes_neutral_when_learning_helps_whatever_the_genes(changes):
    """Which individuals are refined and screened is all that this fitness rewards, and it
    must not depend on their hidden units: the fraction of hidden promoters on stays within
    z standard errors of 0.5 (a standard error of about 0.007 with 16 seeds, so a bias of
    0.035 fails with probability about 0.9). Refining the largest individuals first (the
    test below) drives it to about 0.95."""
    mean, error = neutrality.mean_and_error(learning_runs("current", changes))
    assert abs(mean.hidden - 0.5) < LEARNING_Z * error.hidden, (mean.hidden, error.hidden)


@pytest.mark.slow
def test_refining_the_largest_individuals_first_fails_the_hidden_neutrality_check():
    runs = neutrality.drift_runs(
        100, True, 4, LEARNING_GENERATIONS, LEARNING_BURN_IN, "largest_refined_first", 2, "learning"
    )
    mean, error = neutrality.mean_and_error(runs)
    assert abs(mean.hidden - 0.5) > LEARNING_Z * error.hidden and mean.hidden > 0.8, (mean.hidden, error.hidden)


def expressed_outputs(variant: str, changes: dict[str, str]) -> tuple[float, float]:
    """The outputs of an expresser under the learning fitness: mean and standard error."""
    mean, error = neutrality.mean_and_error(learning_runs(variant, changes))
    return mean.expressed_outputs, error.expressed_outputs


@pytest.mark.slow
@pytest.mark.xdist_group("learning_drift")
def test_the_participation_draw_favours_no_output_pattern_and_the_per_output_draw_does():
    """Individuals that express nothing cannot learn, so under the learning fitness the
    output promoters rise whatever the refined set; the reference is a refined set of the
    same size drawn uniformly among the expressers. The participation draw's outputs of an
    expresser lie within z combined standard errors of the reference's (about 0.03 with 16
    seeds); the per-output draw's, about 0.27 above it, do not."""
    reference, reference_error = expressed_outputs("uniform_refined", {})

    def within(value: float, error: float) -> bool:
        return abs(value - reference) < LEARNING_Z * math.hypot(error, reference_error)

    assert within(*expressed_outputs("current", {"refined_draw": "participation"}))
    assert not within(*expressed_outputs("current", {"refined_draw": "per_output"}))
