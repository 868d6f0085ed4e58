"""Several world models from one population."""

from __future__ import annotations

import pytest
import torch

import pbga_torch as pb
from pbga_torch.mdb.ensemble import ranked_world_models


def stepped_engine() -> pb.PBGA:
    engine = pb.PBGA(pb.Architecture(2, (4,), 2), pb.PBGAConfig(population=30, refinement_steps=0), seed=3)
    memory = pb.ShortTermMemory(40, 2, 2)
    x = torch.rand(40, 2, generator=torch.Generator().manual_seed(1))
    memory.add(x, torch.stack([x[:, 0] * x[:, 1], 1 - x[:, 0]], 1))
    engine.step(memory)
    return engine


def test_the_first_ranked_model_is_the_engines_own_and_the_next_ones_take_the_runners_up():
    engine = stepped_engine()
    models = ranked_world_models(engine, 3)
    assert len(models) == 3
    x = torch.rand(5, 2, generator=torch.Generator().manual_seed(0))
    torch.testing.assert_close(models[0](x), engine.world_model()(x))
    errors = engine.errors.masked_fill(~engine.learned.output_patterns(), float("inf"))
    for rank, model in enumerate(models[1:], start=1):
        for network in model.networks:
            for output in network.outputs:
                assert int(errors[:, output].argsort()[rank]) == network.individual
    assert not torch.allclose(models[0](x), models[1](x))


def test_there_are_no_more_ranked_models_than_expressers():
    engine = stepped_engine()
    most = int(engine.learned.output_patterns().sum(0).max())
    assert len(ranked_world_models(engine, most + 5)) == most
    with pytest.raises(ValueError, match="count >= 1"):
        ranked_world_models(engine, 0)
    with pytest.raises(RuntimeError, match="step"):
        ranked_world_models(pb.PBGA(pb.Architecture(2, (4,), 2), pb.PBGAConfig(population=30)), 2)
