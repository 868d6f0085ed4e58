"""The prequential protocol of the replay: each pair predicted by every learner, then
stored, then learnt from; predicted changes turned back into readings and calibrated."""

from __future__ import annotations

import pytest
import torch

import pbga_torch
from pbga_torch.tasks.replay_prequential import ReplayState, prequential_step
from pbga_torch.tracking.tensorboard import NullLogger


class NoChange:
    """A learner that always predicts the change target of no change."""

    def learn(self, memory):
        self.memory = memory

    def predict(self, inputs):
        return torch.full((len(inputs), 2), 0.5)


def beside_a_tiny_pbga(**learners) -> dict:
    """Persistence, ``learners`` and a 10-individual PBGA (which the replay step logs) on
    3 inputs and 2 sensors."""
    engine = pbga_torch.PBGA(pbga_torch.Architecture(3, (4,), 2), pbga_torch.PBGAConfig(population=10))
    return {
        "persistence": pbga_torch.baselines.Persistence(2),
        **learners,
        "pbga": pbga_torch.baselines.EvolvedLearner(engine, generations=1),
    }


@pytest.mark.parametrize("predict_change", [True, False])
def test_with_predict_change_the_memory_holds_changes_and_predictions_are_readings(predict_change):
    inputs = torch.tensor([[0.2, 0.6, 1.0], [0.4, 0.5, 0.0], [0.1, 0.9, 1.0]])
    targets = torch.cat([inputs[1:, :2], torch.tensor([[0.3, 0.3]])])
    learners = beside_a_tiny_pbga(no_change=NoChange())
    memory = pbga_torch.ShortTermMemory(8, 3, 2)
    state = ReplayState.start(tuple(learners), 3, 2, torch.device("cpu"))
    for _ in range(3):
        prequential_step(learners, memory, inputs, targets, state, NullLogger(), predict_change)
    if predict_change:
        torch.testing.assert_close(memory.targets, 0.5 + (targets - inputs[:, :2]) / 2)
        # Predicting no change is predicting the current readings: persistence.
        torch.testing.assert_close(state.predictions["no_change"], state.predictions["persistence"])
    else:
        torch.testing.assert_close(memory.targets, targets)
        torch.testing.assert_close(state.predictions["no_change"], torch.full((2, 2), 0.5))


class RisingByTwoTenths(NoChange):
    """A learner that always predicts a change of +0.2 (the change target 0.6)."""

    def predict(self, inputs):
        return torch.full((len(inputs), 2), 0.6)


def test_a_calibrated_change_is_trusted_only_once_earlier_pairs_bore_it_out():
    # every pair rises by 0.2 on sensor 0 and stays on sensor 1; the learner predicts +0.2
    inputs = torch.tensor([[0.1, 0.5, 0.0], [0.3, 0.5, 0.0], [0.5, 0.5, 0.0], [0.7, 0.5, 0.0]])
    targets = torch.cat([inputs[1:, :2], torch.tensor([[0.9, 0.5]])])
    learners = beside_a_tiny_pbga(rising=RisingByTwoTenths())
    memory = pbga_torch.ShortTermMemory(8, 3, 2)
    state = ReplayState.start(tuple(learners), 4, 2, torch.device("cpu"), ("rising",), decay=1.0)
    for _ in range(4):
        prequential_step(learners, memory, inputs, targets, state, NullLogger(), True)
    predicted = state.predictions["rising"]
    # pair 1: nothing scored yet, so no change is trusted (persistence); from pair 2 on,
    # sensor 0's gain is 1 (pair 1 rose as predicted) and sensor 1's 0 (it stayed)
    torch.testing.assert_close(predicted[0], state.predictions["persistence"][0])
    torch.testing.assert_close(predicted[1:], targets[2:])
    torch.testing.assert_close(state.calibrations["rising"].gain, torch.tensor([1.0, 0.0]))


def test_an_online_world_model_predicts_as_its_engine_on_the_replays_memory_with_a_calibration():
    # the replay's PBGA is an OnlineWorldModel with its own memory and calibration; it
    # predicts what the same engine, learning from the replay's memory with its change
    # calibrated in the state, predicted before
    # sensor 0 moves by a tenth of the action less 0.05, sensor 1 stays
    actions = torch.rand(13, 1, generator=torch.Generator().manual_seed(1))
    sensor = 0.5 + (0.1 * (actions[:, 0] - 0.5)).cumsum(0)
    readings = torch.stack([sensor, torch.full_like(sensor, 0.4)], 1)
    inputs, targets = torch.cat([readings[:12], actions[:12]], 1), readings[1:]
    config = pbga_torch.PBGAConfig.online(population=10)
    online = pbga_torch.OnlineWorldModel(2, 1, hidden=(4,), config=config, generations_per_pair=2, memory_capacity=8)
    engine = pbga_torch.PBGA(pbga_torch.Architecture(3, (4,), 2), config)
    learners = {
        "persistence": pbga_torch.baselines.Persistence(2),
        "pbga": online,
        "evolved": pbga_torch.baselines.EvolvedLearner(engine, generations=2),
    }
    memory = pbga_torch.ShortTermMemory(8, 3, 2)
    state = ReplayState.start(tuple(learners), 12, 2, torch.device("cpu"), ("evolved",), decay=0.99)
    for _ in range(12):
        prequential_step(learners, memory, inputs, targets, state, NullLogger(), True)
    assert "pbga" not in state.calibrations
    torch.testing.assert_close(state.predictions["pbga"], state.predictions["evolved"], rtol=0, atol=0)
    for sums in ("predicted_by_came", "predicted_squared"):
        torch.testing.assert_close(
            getattr(online.calibration, sums), getattr(state.calibrations["evolved"], sums), rtol=0, atol=0
        )
    # some change earned a gain: the predictions are not persistence's
    assert not torch.equal(state.predictions["pbga"], state.predictions["persistence"])
