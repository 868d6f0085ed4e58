"""The learners set beside PBGA: persistence, least squares, the Adam MLP, the engine as a
learner and the fixed-topology GA."""

from __future__ import annotations

import copy
from typing import Any

import pytest
import torch

import pbga_torch as pb
from pbga_torch import baselines

ARCH = pb.Architecture(n_inputs=6, hidden=(8, 8), n_outputs=4)


def memory_of(inputs: torch.Tensor, targets: torch.Tensor) -> pb.ShortTermMemory:
    memory = pb.ShortTermMemory(len(inputs), inputs.shape[1], targets.shape[1])
    memory.add(inputs, targets)
    return memory


def smooth_pairs(n: int = 64, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    x = torch.rand(n, 6, generator=torch.Generator().manual_seed(seed))
    return x, torch.sigmoid(2 * x[:, :4] - x[:, 4:5] + 0.5 * x[:, 5:6] - 0.7)


def test_persistence_predicts_the_current_perception():
    x = torch.rand(5, 6)
    assert torch.equal(baselines.Persistence(4).predict(x), x[:, :4])


def test_least_squares_recovers_an_affine_map_and_clips_to_the_unit_range():
    x = torch.rand(40, 6, generator=torch.Generator().manual_seed(1))
    weights = torch.rand(6, 4, generator=torch.Generator().manual_seed(2)) * 0.2
    y = x @ weights + 0.1
    learner = baselines.LeastSquares(4)
    with pytest.raises(RuntimeError, match="learn"):
        learner.predict(x)
    learner.learn(memory_of(x, y))
    assert torch.allclose(learner.predict(x), y, atol=1e-5)
    assert learner.predict(torch.full((1, 6), 100.0)).max() == 1.0


def test_least_squares_fits_a_memory_smaller_than_its_inputs():
    x, y = smooth_pairs(3)
    learner = baselines.LeastSquares(4)
    learner.learn(memory_of(x, y))  # minimum-norm solution: exact on the three pairs
    assert torch.allclose(learner.predict(x), y, atol=1e-5)


def test_the_adam_mlp_has_the_maximum_architecture_learns_and_repeats_with_its_seed():
    x, y = smooth_pairs()
    memory = memory_of(x, y)
    mlp = baselines.AdamMLP(ARCH, 200, 0.01, torch.Generator().manual_seed(0))
    linears = [m for m in mlp.network if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linears] == [(6, 8), (8, 8), (8, 4)]
    before = (mlp.predict(x) - y).square().mean()
    mlp.learn(memory)
    assert (mlp.predict(x) - y).square().mean() < before / 2
    again = baselines.AdamMLP(ARCH, 200, 0.01, torch.Generator().manual_seed(0))
    again.learn(memory)
    assert torch.equal(again.predict(x), mlp.predict(x))


def test_equal_compute_counts_an_adam_step_as_three_forward_passes():
    assert baselines.equal_compute_steps(100, 3) == 100
    assert baselines.equal_compute_steps(1, 1) == 1


def test_the_fixed_topology_ga_keeps_every_unit_on_while_its_weights_evolve():
    config = baselines.fixed_topology_config(pb.PBGAConfig(population=40))
    assert (config.promoter_probability, config.promoter_mutation_rate, config.promoter_crossover_rate) == (
        1.0,
        0.0,
        0.0,
    )
    assert config.mutation_rate == pb.PBGAConfig().mutation_rate  # the other operators are unchanged
    engine = pb.PBGA(ARCH, config, seed=3)
    start = engine.population.genes.clone()
    memory = memory_of(*smooth_pairs())
    for _ in range(30):
        engine.step(memory)
        assert engine.population.promoters.all()
    assert not torch.equal(engine.population.genes, start)
    assert all(module.startswith("6-8-8-") for module in engine.world_model().describe())


def test_the_evolved_learner_steps_its_engine_and_predicts_with_the_world_model():
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=30), seed=0)
    learner = baselines.EvolvedLearner(engine, generations=4)
    x, y = smooth_pairs(16)
    with pytest.raises(RuntimeError, match="learn"):
        learner.predict(x)
    learner.learn(memory_of(x, y))
    assert engine.generation == 4
    assert torch.allclose(learner.predict(x), engine.world_model()(x))


def learner(name: str, seed: int) -> baselines.Learner:
    if name == "persistence":
        return baselines.Persistence(4)
    if name == "least_squares":
        return baselines.LeastSquares(4)
    if name == "adam_mlp":
        return baselines.AdamMLP(ARCH, 20, 0.01, torch.Generator().manual_seed(seed))
    return baselines.EvolvedLearner(pb.PBGA(ARCH, pb.PBGAConfig(population=20), seed=seed), generations=2)


@pytest.mark.parametrize("name", ["persistence", "least_squares", "adam_mlp", "pbga"])
def test_a_learner_restored_from_its_state_dict_goes_on_as_the_one_saved(name):
    """Saved after one memory, restored into a learner built another way (other seed),
    it predicts and then learns from a second memory exactly as the saved one; the saved
    state is a snapshot that neither learner's learning changes."""
    x, y = smooth_pairs(32)
    first, second = memory_of(x[:16], y[:16]), memory_of(x, y)
    saved = learner(name, seed=0)
    saved.learn(first)
    state = saved.state_dict()
    snapshot = copy.deepcopy(state)
    restored = learner(name, seed=1)
    restored.load_state_dict(state)
    assert torch.equal(restored.predict(x), saved.predict(x))
    saved.learn(second)
    restored.learn(second)
    assert torch.equal(restored.predict(x), saved.predict(x))
    assert equal_states(state, snapshot)


def equal_states(a: Any, b: Any) -> bool:
    """Nested state dicts equal, tensors by value."""
    if isinstance(a, torch.Tensor):
        return isinstance(b, torch.Tensor) and torch.equal(a, b)
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(equal_states(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(equal_states(x, y) for x, y in zip(a, b))
    return a == b
