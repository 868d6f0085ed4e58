"""Scaling by the memory's statistics (pbga_torch/core/scaling.py, PBGAConfig.scaling)."""

import io
from typing import Any

import numpy as np
import onnxruntime
import pytest
import torch

import pbga_torch as pb
from pbga_torch.core.scaling import MARGIN, MemoryScaling
from tests.core.test_engine import ARCH, engine_state, stream


def in_user_units(n: int = 120) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`stream`'s function with inputs in the hundreds and targets in the tens."""
    x, y = stream(n)
    return 100.0 + 900.0 * x, torch.stack([10.0 + 10.0 * y[:, 0], -5.0 + 2.0 * y[:, 1]], 1)


def memory_of(x: torch.Tensor, y: torch.Tensor) -> pb.ShortTermMemory:
    memory = pb.ShortTermMemory(len(x), x.shape[1], y.shape[1], scaled=True)
    memory.add(x, y)
    return memory


def test_the_scaling_standardizes_inputs_fills_the_target_range_and_inverts():
    x, y = in_user_units()
    scaling = MemoryScaling.of(x, y)
    scaled = scaling.inputs(x)
    torch.testing.assert_close(scaled.mean(0), torch.zeros(3), atol=1e-4, rtol=0)
    torch.testing.assert_close(scaled.std(0, correction=0), torch.ones(3), atol=1e-4, rtol=0)
    targets = scaling.targets(y)
    torch.testing.assert_close(targets.min(0).values, torch.full((2,), MARGIN))
    torch.testing.assert_close(targets.max(0).values, torch.full((2,), 1 - MARGIN))
    torch.testing.assert_close(scaling.predictions(targets), y)


def test_constant_columns_keep_their_own_units():
    x = torch.tensor([[1.0, 7.0], [3.0, 7.0]])
    y = torch.tensor([[2.0], [2.0]])
    scaling = MemoryScaling.of(x, y)
    assert torch.isfinite(scaling.inputs(x)).all() and scaling.input_std[1] == 1.0
    assert scaling.target_span[0] == 1.0 and scaling.targets(y)[0, 0] == MARGIN


def evolved(x: torch.Tensor, y: torch.Tensor, scaling: str, generations: int = 60, **settings: Any) -> pb.PBGA:
    """An engine of PBGAConfig's defaults but ``settings``, evolved on the pairs."""
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=100, scaling=scaling, **settings), seed=0)
    memory = memory_of(x, y)
    for _ in range(generations):
        engine.step(memory)
    return engine


def test_an_engine_learns_pairs_in_the_users_units_and_its_model_answers_in_them():
    """The sigmoid outputs cannot reach targets in the tens: without scaling such a memory
    is refused; scaled, the error falls well below the targets' variance."""
    x, y = in_user_units()
    with pytest.raises(ValueError, match=r"targets outside \[0, 1\]"):
        evolved(x, y, "none")
    model = evolved(x, y, "memory").world_model()
    with torch.no_grad():
        relative = ((model(x) - y).square().mean(0) / y.var(0, correction=0)).max().item()
    assert relative < 0.5
    assert isinstance(model, pb.ScaledModel) and len(model.describe()) == len(model.networks) >= 1


def test_a_scaled_evolution_does_not_depend_on_the_units():
    """The same pairs in other units (inputs x 900 + 100, targets x 10 + 10 and x 2 - 5)
    give the same evolution: the same promoters, and errors equal to rounding. Evolution
    alone: Adam's steps, from gradients that differ by rounding, would let selection part
    the two runs at the first near tie."""
    x, y = stream(120)
    unit = evolved(x, y, "memory", 30, refinement_steps=0)
    other = evolved(*in_user_units(), "memory", 30, refinement_steps=0)
    assert torch.equal(unit.population.promoters, other.population.promoters)
    torch.testing.assert_close(unit.errors, other.errors, rtol=1e-3, atol=1e-6)


def test_errors_are_in_scaled_units_and_refinement_descends_on_them():
    x, y = in_user_units()
    memory = memory_of(x, y)
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=60, scaling="memory", refinement_steps=10), seed=1)
    for _ in range(5):
        stats = engine.step(memory)
    scaling = engine.scaling
    model = engine.world_model()
    best = engine.errors.argmin(0)
    with torch.no_grad():
        # The world model's error on each output, scaled back, is the best's error so far.
        scaled_error = (scaling.targets(model(x)) - scaling.targets(y)).square().mean(0)
    torch.testing.assert_close(scaled_error, engine.best_errors.diagonal(), rtol=1e-4, atol=1e-6)
    assert (engine.best_errors.diagonal() <= stats.best_error).all()
    assert torch.equal(engine.errors[best, torch.arange(2)], stats.best_error)


def test_the_scaling_is_saved_with_the_engine_and_refused_by_an_unscaled_one():
    x, y = in_user_units(40)
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=30, scaling="memory"), seed=2)
    engine.step(memory_of(x, y))
    state = engine_state(engine)
    resumed = pb.PBGA(ARCH, pb.PBGAConfig(population=30, scaling="memory"), seed=9)
    resumed.load_state_dict(state)
    with torch.no_grad():
        torch.testing.assert_close(resumed.world_model()(x), engine.world_model()(x), rtol=0, atol=0)
    with pytest.raises(ValueError, match="scaling"):
        pb.PBGA(ARCH, pb.PBGAConfig(population=30), seed=2).load_state_dict(state)


def test_a_fitness_function_is_not_scaled():
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=20, scaling="memory"), seed=3)
    engine.step(lambda phenotype, patterns: torch.zeros(len(phenotype), 2))
    assert engine.scaling is None


def test_the_scaled_model_exports_to_onnx_with_its_scaling(tmp_path):
    x, y = in_user_units(40)
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=30, scaling="memory"), seed=4)
    for _ in range(3):
        engine.step(memory_of(x, y))
    model = engine.world_model()
    path = model.save_onnx(tmp_path / "scaled.onnx")
    session = onnxruntime.InferenceSession(str(path))
    exported = session.run(None, {"perception": x.numpy()})[0]
    with torch.no_grad():
        np.testing.assert_allclose(exported, model(x).numpy(), rtol=1e-5, atol=1e-4)
    buffer = io.BytesIO()
    torch.save(model.state_dict(), buffer)  # the scaling travels as buffers
    assert {"input_mean", "input_std", "target_low", "target_span"} <= set(model.state_dict())
