import dataclasses

import pytest
import torch

import pbga_torch as pb
from pbga_torch.core.express import memory_errors
from pbga_torch.core.refinement import refine
from tests.core.test_engine import ARCH, engine_state, filled_memory, stream
from tests.populations import random_population

BUDGET = 2**30


def expressed_gene_mask(population: pb.Population) -> torch.Tensor:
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
    genes, errors = refine(population, x, y, steps=20, rate=0.01, budget_bytes=BUDGET)
    used = expressed_gene_mask(population)
    # Introns (unexpressed units, connections from them) come out exactly as they went in.
    assert torch.equal(genes[~used], population.genes[~used])
    # Expressed genes move, save those of units whose signal reaches no expressed output.
    assert (genes[used] != population.genes[used]).float().mean() > 0.75
    start = memory_errors(population, x, y, BUDGET)
    patterns = population.output_patterns()
    assert torch.equal(torch.isinf(errors), ~patterns)
    # The returned errors are those of the returned genes.
    again = memory_errors(pb.Population(ARCH, population.promoters, genes), x, y, BUDGET)
    torch.testing.assert_close(errors, again)
    summed = lambda e: torch.where(patterns, e, 0.0).sum(1)  # noqa: E731
    expressing = patterns.any(1)
    fell = summed(errors)[expressing] < summed(start)[expressing]
    assert fell.float().mean() > 0.9


def test_refinement_of_a_batch_is_that_of_each_individual_alone_and_ignores_chunking():
    population = random_population(ARCH, 12, seed=2)
    x, y = stream(20)
    together, errors = refine(population, x, y, steps=5, rate=0.02, budget_bytes=BUDGET)
    chunked, chunked_errors = refine(population, x, y, steps=5, rate=0.02, budget_bytes=1)
    torch.testing.assert_close(chunked, together)
    torch.testing.assert_close(chunked_errors, errors)
    for k in (0, 5, 11):
        alone, _ = refine(population[k : k + 1], x, y, steps=5, rate=0.02, budget_bytes=BUDGET)
        torch.testing.assert_close(alone[0], together[k])


def run(config: pb.PBGAConfig, generations: int, seed: int = 0) -> pb.PBGA:
    engine = pb.PBGA(ARCH, config, seed=seed)
    memory = filled_memory(40)
    for _ in range(generations):
        engine.step(memory)
    return engine


def test_lamarckian_refinement_writes_the_refined_genes_back_and_beats_evolution_alone():
    base = pb.PBGAConfig(population=60)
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
    learned_predictions = pb.Phenotype(engine.learned[best])(x)
    with torch.no_grad():
        predictions = model(x)
    for output, individual in enumerate(range(len(best))):
        torch.testing.assert_close(predictions[:, output], learned_predictions[individual, :, output])


@pytest.mark.parametrize("inheritance", ["lamarckian", "baldwinian"])
def test_a_refined_run_resumes_exactly(inheritance):
    config = pb.PBGAConfig(population=40, refinement_steps=3, inheritance=inheritance, refined="population")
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
    ],
)
def test_bad_refinement_settings_are_refused(field, value, message):
    with pytest.raises(ValueError, match=message):
        pb.PBGAConfig(**{field: value})
