import copy
import pickle

import pytest
import torch

import pbga_torch as pb
from pbga_torch.core.stats import SUMMARIES, GenerationStats
from tests.core.test_engine import ARCH, filled_memory
from tests.populations import random_population


def test_stats_report_errors_species_and_expression():
    memory = filled_memory(40)
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=50), seed=2)
    stats = engine.step(memory)
    assert stats.generation == 1
    assert sum(stats.species.values()) == 50
    codes = engine.population.pattern_codes()
    assert stats.species.get("10", 0) == int((codes == 1).sum())
    assert stats.species.get("01", 0) == int((codes == 2).sum())
    finite = torch.isfinite(engine.errors)
    torch.testing.assert_close(stats.best_error, engine.errors.min(0).values)
    torch.testing.assert_close(stats.mean_error[0], engine.errors[finite[:, 0], 0].mean())
    assert stats.output_expressed == pytest.approx(float(engine.population.output_patterns().float().mean()))
    assert stats.mean_expressed_units.shape == (3,)


def test_the_mutation_scale_is_the_individuals_median_or_the_given_one():
    population = random_population(ARCH, 5, seed=0)
    errors = torch.rand(5, ARCH.n_outputs)
    assert GenerationStats(population, errors, 3, 0.7).mutation_scale == 0.7
    population.mutation_scales = torch.tensor([0.1, 0.5, 0.2, 0.9, 0.3])
    stats = GenerationStats(population, errors, 3, 0.7)
    assert (stats.generation, stats.mutation_scale) == (3, pytest.approx(0.3))


def summaries(stats: GenerationStats) -> dict:
    return {name: getattr(stats, name) for name in ("generation", *SUMMARIES)}


def assert_same(first: dict, second: dict) -> None:
    assert first.keys() == second.keys()
    for name, value in first.items():
        if isinstance(value, torch.Tensor):
            torch.testing.assert_close(value, second[name], rtol=0, atol=0, equal_nan=True)
        else:
            assert value == second[name], name


def test_stats_read_after_later_steps_or_a_load_are_those_of_their_step():
    memory = filled_memory(40)
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=50, refinement_steps=2), seed=3)
    twin = pb.PBGA(ARCH, pb.PBGAConfig(population=50, refinement_steps=2), seed=3)
    late = [engine.step(memory) for _ in range(3)]
    assert [stats._errors is None for stats in late] == [True, True, False]  # settled by the next step
    saved = engine.state_dict()
    held = engine.step(memory)
    engine.load_state_dict(saved)
    read = [summaries(twin.step(memory)) for _ in range(4)]
    for stats, expected in zip([*late, held], read):
        assert stats._errors is None  # settled by the next step or the load
        assert_same(summaries(stats), expected)


def test_stats_nobody_holds_are_never_computed(monkeypatch):
    computed = []
    monkeypatch.setattr(GenerationStats, "settle", lambda self: computed.append(self.generation))
    memory = filled_memory(40)
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=20, refinement_steps=0), seed=0)
    for _ in range(3):
        engine.step(memory)
    kept = engine.step(memory)
    engine.step(memory)
    assert computed == [kept.generation]


def test_an_engine_with_stats_handed_out_copies_and_pickles():
    memory = filled_memory(40)
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=20, refinement_steps=0), seed=0)
    stats = engine.step(memory)
    expected = summaries(engine.stats())
    for twin in (copy.deepcopy(engine), pickle.loads(pickle.dumps(engine))):
        assert_same(summaries(twin.stats()), expected)
        twin.step(memory)
    assert_same(summaries(stats), expected)
