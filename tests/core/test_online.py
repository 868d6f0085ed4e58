"""OnlineWorldModel: a stream of perceptions learnt as the replay learns it (change targets
in a short-term memory, a few generations a pair, calibrated changes), in the user's units."""

from __future__ import annotations

import io
import re
from pathlib import Path

import pytest
import torch

import pbga_torch as pb
from pbga_torch.core.calibration import ChangeCalibration, prequential_prediction
from pbga_torch.core.online import ONLINE_ENGINE, OnlineWorldModel
from pbga_torch.core.world_model import change_targets

SMALL = pb.PBGAConfig.online(population=12, mutation_scale=0.1)
GUIDE = Path(__file__).resolve().parents[2] / "docs" / "guide" / "online.md"


def stream(steps: int = 12, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """``perceptions [steps, 2]`` in [0, 1] that the ``actions [steps, 1]`` move: the first
    perception changes by a tenth of the action less 0.05 (kept in [0.05, 0.95]), the
    second drifts back towards 0.5."""
    generator = torch.Generator().manual_seed(seed)
    actions = torch.rand(steps, 1, generator=generator)
    perceptions = torch.empty(steps, 2)
    perceptions[0] = torch.tensor([0.2, 0.8])
    for t in range(1, steps):
        previous = perceptions[t - 1]
        perceptions[t] = torch.stack(
            [(previous[0] + 0.1 * (actions[t - 1, 0] - 0.5)).clamp(0.05, 0.95), 0.5 + 0.7 * (previous[1] - 0.5)]
        )
    return perceptions, actions


def test_a_stream_is_learnt_as_the_engine_memory_and_calibration_of_the_replay_learn_it():
    perceptions, actions = stream()
    online = OnlineWorldModel(2, 1, hidden=(3,), config=SMALL, generations_per_pair=2, memory_capacity=6)
    engine = pb.PBGA(pb.Architecture(3, (3,), 2), SMALL, seed=0)
    memory = pb.ShortTermMemory(6, 3, 2)
    calibration = ChangeCalibration.start(2, 0.99)
    for t in range(len(perceptions) - 1):
        inputs, following = torch.cat([perceptions[t], actions[t]])[None], perceptions[t + 1 : t + 2]
        current = inputs[:, :2]
        online.observe(perceptions[t], actions[t])
        if t > 0:
            expected = prequential_prediction(current, engine.world_model()(inputs), following, calibration)
            torch.testing.assert_close(online.predict(perceptions[t], actions[t]), expected[0], rtol=0, atol=0)
        memory.add(inputs, change_targets(current, following))
        for _ in range(2):
            engine.step(memory)
    online.observe(perceptions[-1], actions[-1])
    torch.testing.assert_close(online.memory.targets, memory.targets, rtol=0, atol=0)
    torch.testing.assert_close(online.engine.errors, engine.errors, rtol=0, atol=0)
    torch.testing.assert_close(online.calibration.gain, calibration.gain, rtol=0, atol=0)
    assert online.engine.generation == 2 * (len(perceptions) - 1)


def test_before_any_pair_and_before_its_changes_earned_trust_it_predicts_persistence():
    perceptions, actions = stream(3)
    online = OnlineWorldModel(2, 1, hidden=(3,), config=SMALL)
    assert online.model is None
    torch.testing.assert_close(online.predict(perceptions[0], actions[0]), perceptions[0])
    online.observe(perceptions[0], actions[0])
    online.observe(perceptions[1], actions[1])  # the first pair: a model, no scored prediction yet
    assert online.model is not None
    torch.testing.assert_close(online.calibration.gain, torch.zeros(2))
    torch.testing.assert_close(online.predict(perceptions[1], actions[1]), perceptions[1])


def test_perceptions_and_actions_in_their_own_units_give_the_scaled_streams_predictions():
    perceptions, actions = stream()
    scaled = OnlineWorldModel(2, 1, hidden=(3,), config=SMALL)
    metres = OnlineWorldModel(2, 1, hidden=(3,), config=SMALL, perception_range=(0.0, 5.0), action_ranges=[(-1.0, 1.0)])
    for t in range(len(perceptions)):
        scaled.observe(perceptions[t], actions[t])
        metres.observe(5.0 * perceptions[t], 2.0 * actions[t] - 1.0)
    torch.testing.assert_close(metres.memory.targets, scaled.memory.targets)
    batch = metres.predict(5.0 * perceptions, 2.0 * actions - 1.0)
    assert batch.shape == (len(perceptions), 2)
    torch.testing.assert_close(batch, 5.0 * scaled.predict(perceptions, actions))


def test_observe_pair_learns_pairs_that_do_not_follow_each_other():
    perceptions, actions = stream()
    online = OnlineWorldModel(2, 1, hidden=(3,), config=SMALL)
    for t in (0, 4, 8):
        online.observe_pair(perceptions[t], actions[t], perceptions[t + 1])
    expected = torch.stack([change_targets(perceptions[t], perceptions[t + 1]) for t in (0, 4, 8)])
    torch.testing.assert_close(online.memory.targets, expected)
    assert online.engine.generation == 9


def test_remember_pair_stores_and_calibrates_as_observe_pair_and_leaves_the_generations_to_the_caller():
    perceptions, actions = stream()
    observed = OnlineWorldModel(2, 1, hidden=(3,), config=SMALL, generations_per_pair=2)
    remembered = OnlineWorldModel(2, 1, hidden=(3,), config=SMALL, generations_per_pair=2)
    for t in range(8):
        pair = perceptions[t], actions[t], perceptions[t + 1]
        observed.observe_pair(*pair)
        inputs, targets = remembered.stored_pair(*pair)
        remembered.remember_pair(*pair)
        assert remembered.engine.generation == 2 * t
        torch.testing.assert_close(remembered.memory.inputs[t], inputs, rtol=0, atol=0)
        torch.testing.assert_close(remembered.memory.targets[t], targets, rtol=0, atol=0)
        for _ in range(2):
            remembered.engine.step(remembered.memory)
    torch.testing.assert_close(remembered.memory.targets, observed.memory.targets, rtol=0, atol=0)
    torch.testing.assert_close(remembered.engine.errors, observed.engine.errors, rtol=0, atol=0)
    torch.testing.assert_close(remembered.calibration.gain, observed.calibration.gain, rtol=0, atol=0)
    assert bool((observed.calibration.gain > 0).any())


def test_the_stored_pair_is_in_unit_terms_the_change_or_with_predict_change_off_the_next_perception():
    ranges = {"perception_range": (0.0, 2.0), "action_ranges": [(-1.0, 1.0)]}
    perception, action, following = torch.tensor([0.5, 1.0]), torch.tensor([0.0]), torch.tensor([1.0, 1.0])
    inputs, targets = OnlineWorldModel(2, 1, config=SMALL, **ranges).stored_pair(perception, action, following)
    torch.testing.assert_close(inputs, torch.tensor([0.25, 0.5, 0.5]))
    torch.testing.assert_close(targets, torch.tensor([0.625, 0.5]))  # changes +0.25 and 0 in [0, 1] units
    plain = OnlineWorldModel(2, 1, config=SMALL, predict_change=False, **ranges)
    torch.testing.assert_close(plain.stored_pair(perception, action, following)[1], torch.tensor([0.5, 0.5]))
    plain.remember_pair(perception, action, torch.tensor([2.0, 0.0]))
    torch.testing.assert_close(plain.memory.targets, torch.tensor([[1.0, 0.0]]))
    assert plain.engine.errors is None


def test_without_predict_change_the_memory_holds_the_next_perceptions_and_nothing_is_calibrated():
    perceptions, _ = stream()
    online = OnlineWorldModel(2, hidden=(3,), config=SMALL, predict_change=False)
    for perception in perceptions[:4]:
        online.observe(perception)
    assert online.calibration is None
    torch.testing.assert_close(online.memory.targets, perceptions[1:4])
    torch.testing.assert_close(online.predict(perceptions[3]), online.model(perceptions[3][None])[0])


def test_a_state_saved_as_plain_data_and_loaded_goes_on_as_the_uninterrupted_model():
    perceptions, actions = stream(16)
    whole = OnlineWorldModel(2, 1, hidden=(3,), config=SMALL)
    for t in range(8):
        whole.observe(perceptions[t], actions[t])
    buffer = io.BytesIO()
    torch.save(whole.state_dict(), buffer)
    buffer.seek(0)
    resumed = OnlineWorldModel(2, 1, hidden=(3,), config=SMALL)
    resumed.load_state_dict(torch.load(buffer, weights_only=True))
    for t in range(8, 16):
        whole.observe(perceptions[t], actions[t])
        resumed.observe(perceptions[t], actions[t])
        torch.testing.assert_close(
            resumed.predict(perceptions[t], actions[t]), whole.predict(perceptions[t], actions[t])
        )
    assert resumed.engine.memory is resumed.memory


def test_a_state_of_other_calibration_or_memory_settings_is_refused_before_anything_changes():
    perceptions, actions = stream(3)
    calibrated = OnlineWorldModel(2, 1, hidden=(3,), config=SMALL)
    uncalibrated = OnlineWorldModel(2, 1, hidden=(3,), config=SMALL, calibrate=False)
    calibrated.observe(perceptions[0], actions[0])
    calibrated.observe(perceptions[1], actions[1])
    with pytest.raises(ValueError, match="saved with a calibration"):
        uncalibrated.load_state_dict(calibrated.state_dict())
    assert uncalibrated.engine.errors is None and len(uncalibrated.memory) == 0
    smaller = OnlineWorldModel(2, 1, hidden=(3,), config=SMALL, memory_capacity=50)
    with pytest.raises(ValueError, match="saved memory has capacity=200, this one 50"):
        smaller.load_state_dict(calibrated.state_dict())
    assert smaller.engine.errors is None and len(smaller.memory) == 0


def test_the_defaults_are_the_apps_online_settings():
    online = OnlineWorldModel(4, 2)
    assert online.engine.config == ONLINE_ENGINE == pb.PBGAConfig.online(population=100, mutation_scale=0.1)
    assert online.engine.arch == pb.Architecture(6, (8, 8), 4)
    assert (online.generations_per_pair, online.memory.capacity, online.memory.policy) == (3, 200, "fifo")
    assert online.predict_change and online.calibration.decay == 0.99


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n_perceptions": 0}, r"OnlineWorldModel.n_perceptions must be an integer >= 1"),
        ({"generations_per_pair": 0}, r"OnlineWorldModel.generations_per_pair must be an integer >= 1"),
        ({"calibration_decay": 0.0}, r"OnlineWorldModel.calibration_decay must be"),
        ({"perception_range": (1.0, 1.0)}, r"OnlineWorldModel.perception_range must be \[low, high\]"),
        ({"action_ranges": [(0.0, 1.0)]}, r"OnlineWorldModel.action_ranges must hold one \(low, high\) per action"),
        ({"memory_policy": "lifo"}, r"OnlineWorldModel.memory_policy must be one of"),
    ],
)
def test_settings_are_checked_when_built_naming_what_is_wrong(kwargs, message):
    with pytest.raises(ValueError, match=message):
        OnlineWorldModel(**{"n_perceptions": 2, "n_actions": 2, **kwargs})


def test_a_step_of_the_wrong_width_or_without_its_action_is_refused_naming_it():
    online = OnlineWorldModel(2, 1, hidden=(3,), config=SMALL)
    with pytest.raises(ValueError, match="an action of 1 values is needed"):
        online.observe(torch.zeros(2))
    with pytest.raises(ValueError, match="expected 2 perception values and 1 action values"):
        online.observe(torch.zeros(3), torch.zeros(1))
    with pytest.raises(ValueError, match="built with n_actions=0"):
        OnlineWorldModel(2, hidden=(3,), config=SMALL).observe(torch.zeros(2), torch.zeros(1))
    assert len(online.memory) == 0


@pytest.mark.slow
def test_at_its_defaults_it_beats_persistence_on_a_stream_whose_change_the_action_sets():
    perceptions, actions = stream(300, seed=1)
    online = OnlineWorldModel(2, 1)
    errors = {"online": 0.0, "persistence": 0.0}
    for t in range(len(perceptions) - 1):
        online.observe(perceptions[t], actions[t])
        predicted = online.predict(perceptions[t], actions[t])
        errors["online"] += float((predicted - perceptions[t + 1]).square().mean())
        errors["persistence"] += float((perceptions[t] - perceptions[t + 1]).square().mean())
    assert errors["online"] < 0.5 * errors["persistence"]


def test_the_guides_example_runs_on_a_stretch_of_the_shipped_log(tmp_path, monkeypatch):
    from pbga_torch.data.streams import StreamConfig, load_stream

    example = re.search(r"## A stream in a few lines.*?```python\n(.*?)```", GUIDE.read_text(), re.S).group(1)
    stream = load_stream(StreamConfig(path="wall-following/sensor_readings_4.data"))
    metres = 5.0 * stream.perceptions[:6]
    speeds = stream.actions[:6] * torch.tensor([1.0, 2.0]) - torch.tensor([0.5, 1.0])
    monkeypatch.chdir(tmp_path)
    namespace = {"robot": list(zip(metres, speeds))}
    exec(compile(example, str(GUIDE), "exec"), namespace)
    assert namespace["model"].engine.generation == 15 and namespace["predicted"].shape == (4,)
    assert (tmp_path / "online.pt").stat().st_size > 0
