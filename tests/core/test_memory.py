import pytest
import torch

import pbga_torch as pb


def pairs(n: int, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    generator = torch.Generator().manual_seed(seed)
    return torch.rand(n, 3, generator=generator), torch.rand(n, 2, generator=generator)


def snapshot(memory: pb.ShortTermMemory) -> dict:
    return memory.state_dict()


def assert_same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        if isinstance(a[key], torch.Tensor):
            assert torch.equal(a[key], b[key]), key
        else:
            assert a[key] == b[key], key


def test_single_pairs_and_batches_are_stored():
    memory = pb.ShortTermMemory(capacity=10, n_inputs=3, n_outputs=2)
    x, y = pairs(4)
    memory.add(x[0], y[0])
    memory.add(x[1:], y[1:])
    assert len(memory) == 4
    assert torch.equal(memory.inputs, x) and torch.equal(memory.targets, y)


def test_fifo_replaces_the_oldest_pairs():
    memory = pb.ShortTermMemory(capacity=5, n_inputs=3, n_outputs=2, policy="fifo")
    x, y = pairs(12)
    for i in range(7):
        memory.add(x[i], y[i])
    assert len(memory) == 5
    assert {tuple(r) for r in memory.inputs.tolist()} == {tuple(r) for r in x[2:7].tolist()}
    memory.add(x[7:12], y[7:12])
    assert {tuple(r) for r in memory.inputs.tolist()} == {tuple(r) for r in x[7:12].tolist()}


def test_a_batch_larger_than_the_capacity_keeps_its_last_pairs():
    memory = pb.ShortTermMemory(capacity=3, n_inputs=3, n_outputs=2)
    x, y = pairs(8)
    memory.add(x, y)
    assert {tuple(r) for r in memory.inputs.tolist()} == {tuple(r) for r in x[5:].tolist()}


def test_diverse_replaces_the_pair_of_the_same_situation_even_with_room_left():
    """After (0, 0), (0.3, 1), (0.9, 0.5), the world changes at input 0: (0, 1)."""
    memory = pb.ShortTermMemory(capacity=3, n_inputs=1, n_outputs=1, policy="diverse")
    memory.add(torch.tensor([[0.0], [0.3], [0.9]]), torch.tensor([[0.0], [1.0], [0.5]]))
    memory.add(torch.tensor([0.0]), torch.tensor([1.0]))
    assert sorted(zip(memory.inputs.squeeze(1).tolist(), memory.targets.squeeze(1).tolist())) == [
        (0.0, 1.0),
        (pytest.approx(0.3), 1.0),
        (pytest.approx(0.9), 0.5),
    ]
    small = pb.ShortTermMemory(capacity=5, n_inputs=1, n_outputs=1, policy="diverse")
    small.add(torch.tensor([[0.0], [0.3]]), torch.tensor([[0.0], [1.0]]))
    small.add(torch.tensor([0.0]), torch.tensor([1.0]))
    assert len(small) == 2 and small.targets.squeeze(1).tolist() == [1.0, 1.0]


def test_diverse_measures_similarity_in_input_space_scaled_per_input():
    # Input 1 spans 100 times the range of input 0: unscaled, it would decide alone.
    memory = pb.ShortTermMemory(capacity=3, n_inputs=2, n_outputs=1, policy="diverse")
    memory.add(torch.tensor([[0.0, 0.0], [1.0, 0.0], [0.5, 100.0]]), torch.zeros(3, 1))
    memory.add(torch.tensor([0.9, 40.0]), torch.tensor([1.0]))  # near (1, 0) in scaled units, not (0.5, 100)
    assert sorted(memory.inputs[:, 0].tolist()) == pytest.approx([0.0, 0.5, 0.9])
    assert 100.0 in memory.inputs[:, 1].tolist()


def test_diverse_replaces_the_most_similar_stored_pair():
    memory = pb.ShortTermMemory(capacity=3, n_inputs=1, n_outputs=1, policy="diverse")
    memory.add(torch.tensor([[0.0], [0.5], [1.0]]), torch.tensor([[0.0], [0.5], [1.0]]))
    memory.add(torch.tensor([0.45]), torch.tensor([0.5]))
    assert sorted(memory.inputs.squeeze(1).tolist()) == pytest.approx([0.0, 0.45, 1.0])
    # A run of near-duplicates keeps replacing one slot: the rare pairs stay.
    for value in torch.linspace(0.4, 0.6, 20):
        memory.add(value[None], value[None])
    kept = sorted(memory.inputs.squeeze(1).tolist())
    assert kept[0] == 0.0 and kept[2] == 1.0


@pytest.mark.parametrize(
    "inputs, targets, message",
    [
        (torch.zeros(4), torch.zeros(2), r"inputs must have shape \[3\] or \[B, 3\], got \[4\]"),
        (torch.zeros(2, 3), torch.zeros(2, 5), r"targets must have shape \[2\] or \[B, 2\], got \[2, 5\]"),
        (torch.zeros(1, 2, 3), torch.zeros(2), r"inputs must have shape .* got \[1, 2, 3\]"),
        (torch.zeros(3, 3), torch.zeros(2, 2), "same number of pairs, got 3 inputs and 2 targets"),
        (
            torch.tensor([[0.0, float("nan"), 0.0]]),
            torch.zeros(1, 2),
            r"inputs holds values that are not finite .* \[\[0, 1\]\]",
        ),
        (
            torch.zeros(2, 3),
            torch.tensor([[0.0, 0.0], [float("inf"), 0.0]]),
            r"targets holds values that are not finite .* \[\[1, 0\]\]",
        ),
        (
            torch.tensor([[0.0, 1e39, 0.0]], dtype=torch.float64),
            torch.zeros(1, 2),
            r"inputs holds values that are not finite as torch.float32 .* \[\[0, 1\]\]",
        ),
    ],
)
@pytest.mark.parametrize("policy", ["fifo", "diverse"])
def test_bad_pairs_are_refused_and_nothing_is_stored(inputs, targets, message, policy):
    memory = pb.ShortTermMemory(capacity=4, n_inputs=3, n_outputs=2, policy=policy)
    memory.add(*pairs(2))
    before = snapshot(memory)
    with pytest.raises(ValueError, match=message):
        memory.add(inputs, targets)
    assert_same(snapshot(memory), before)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(capacity=0), "capacity must be an integer >= 1, got 0"),
        (dict(n_inputs=0), "n_inputs must be an integer >= 1"),
        (dict(n_outputs=2.5), "n_outputs must be an integer >= 1, got 2.5"),
        (dict(policy="lifo"), r"policy must be one of \['fifo', 'diverse'\], got 'lifo'"),
    ],
)
def test_invalid_settings_are_refused(kwargs, message):
    settings = dict(capacity=4, n_inputs=3, n_outputs=2) | kwargs
    with pytest.raises(ValueError, match=message):
        pb.ShortTermMemory(**settings)


@pytest.mark.parametrize("policy", ["fifo", "diverse"])
def test_state_dict_round_trip(policy):
    memory = pb.ShortTermMemory(capacity=4, n_inputs=3, n_outputs=2, policy=policy)
    memory.add(*pairs(6))
    restored = pb.ShortTermMemory.from_state_dict(memory.state_dict())
    assert_same(restored.state_dict(), memory.state_dict())
    x, y = pairs(1, seed=3)
    memory.add(x, y)
    restored.add(x, y)
    assert_same(restored.state_dict(), memory.state_dict())


def rows(tensor: torch.Tensor) -> list[tuple[float, ...]]:
    return [tuple(r) for r in tensor.tolist()]


def test_keep_newest_keeps_the_last_pairs_in_order_and_fifo_goes_on_from_them():
    memory = pb.ShortTermMemory(capacity=5, n_inputs=3, n_outputs=2, policy="fifo")
    x, y = pairs(12)
    memory.add(x[:8], y[:8])  # the ring wrapped: slots hold pairs 5, 6, 7, 3, 4
    memory.keep_newest(3)
    assert rows(memory.inputs) == rows(x[5:8]) and rows(memory.targets) == rows(y[5:8])
    memory.add(x[8:11], y[8:11])  # room for two, then the oldest kept (5) goes
    assert len(memory) == 5 and sorted(rows(memory.inputs)) == sorted(rows(x[6:11]))
    memory.keep_newest(10)  # more than it holds: all of them
    assert len(memory) == 5
    memory.keep_newest(0)
    assert len(memory) == 0
    with pytest.raises(ValueError, match="keep_newest n must be an integer >= 0"):
        memory.keep_newest(-1)


def test_added_at_counts_the_pairs_in_the_order_they_came():
    memory = pb.ShortTermMemory(capacity=3, n_inputs=3, n_outputs=2, policy="fifo")
    x, y = pairs(5)
    memory.add(x[:3], y[:3])
    memory.add(x[3:], y[3:])  # the ring wrapped: slots hold pairs 3, 4, 2
    assert memory.added_at.tolist() == [3, 4, 2]
    assert rows(memory.inputs[memory.added_at.argmax()][None]) == rows(x[4:5])
    x, y = pairs(4)
    memory.add(x, y)  # more than it holds: pairs 5 and 6 are replaced by 7 and 8 at once
    stamps = memory.added_at
    assert sorted(stamps.tolist()) == [6, 7, 8]
    assert rows(memory.inputs[stamps.argsort()]) == rows(x[1:])
    memory.add(x[0], y[0])
    assert memory.added_at.max() == 9


def test_keep_newest_in_a_diverse_memory_keeps_the_pairs_written_last():
    memory = pb.ShortTermMemory(capacity=3, n_inputs=3, n_outputs=2, policy="diverse")
    x, y = pairs(3)
    memory.add(x, y)
    memory.add(x[0], y[1])  # the same situation as pair 0: it is rewritten, the newest now
    memory.keep_newest(2)
    assert rows(memory.inputs) == rows(torch.stack([x[2], x[0]]))
    assert rows(memory.targets) == rows(torch.stack([y[2], y[1]]))


def test_a_memory_saved_without_ages_loads_them_in_fifo_order():
    memory = pb.ShortTermMemory(capacity=4, n_inputs=3, n_outputs=2)
    x, y = pairs(6)
    memory.add(x, y)
    state = memory.state_dict()
    del state["stamps"], state["added"]
    restored = pb.ShortTermMemory.from_state_dict(state)
    restored.keep_newest(2)
    memory.keep_newest(2)
    assert rows(restored.inputs) == rows(memory.inputs) == rows(x[4:])


@pytest.mark.parametrize(
    "inputs, targets, message",
    [
        (torch.zeros(1, 3), torch.tensor([[0.5, 1.5]]), r"targets must lie in \[0, 1\].* \[\[0, 1\]\]"),
        (torch.zeros(1, 3), torch.tensor([[-0.1, 0.5]]), r"targets must lie in \[0, 1\].* \[\[0, 0\]\]"),
        (torch.zeros(1, 3, dtype=torch.bool), torch.zeros(1, 2), "inputs must be real numbers, got bool"),
        (torch.zeros(1, 3), torch.zeros(1, 2, dtype=torch.complex64), "targets must be real numbers, got complex64"),
    ],
)
def test_targets_out_of_the_unit_range_bool_and_complex_values_are_refused(inputs, targets, message):
    memory = pb.ShortTermMemory(capacity=4, n_inputs=3, n_outputs=2)
    memory.add(*pairs(2))
    before = snapshot(memory)
    with pytest.raises(ValueError, match=message):
        memory.add(inputs, targets)
    assert_same(snapshot(memory), before)


def test_a_scaled_memory_takes_targets_of_any_range_and_the_unit_range_holds_its_ends():
    scaled = pb.ShortTermMemory(capacity=4, n_inputs=3, n_outputs=2, scaled=True)
    scaled.add(torch.zeros(2, 3), torch.tensor([[-5.0, 40.0], [0.0, 1.0]]))
    assert len(scaled) == 2
    unit = pb.ShortTermMemory(capacity=4, n_inputs=3, n_outputs=2)
    unit.add(torch.zeros(2, 3), torch.tensor([[0.0, 1.0], [1.0, 0.0]]))
    assert len(unit) == 2


def test_a_memory_of_another_dtype_than_a_real_float_is_refused():
    with pytest.raises(ValueError, match=r"dtype must be a real floating-point torch dtype, got torch\.int64"):
        pb.ShortTermMemory(4, 3, 2, dtype=torch.int64)


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("targets", torch.zeros(4, 3), r"the saved memory's targets must be a floating-point tensor of shape \[4, 2\]"),
        ("inputs", torch.zeros(4, 3, dtype=torch.long), r"inputs must be a floating-point tensor"),
        ("size", 5, r"the saved memory's size must be an integer in \[0, 4\], got 5"),
        ("next", 4, r"next must be an integer in \[0, 3\]"),
        ("targets", torch.full((4, 2), 3.0), r"the saved memory's targets must lie in \[0, 1\]"),
        ("inputs", torch.full((4, 3), float("inf")), "inputs hold values that are not finite"),
        ("scaled", None, "scaled must be a bool, got NoneType"),
        ("policy", "lifo", r"policy must be one of \['fifo', 'diverse'\], got 'lifo'"),
        ("capacity", 5, "saved memory has capacity=5, this one 4"),
    ],
)
def test_a_saved_memory_with_a_wrong_value_is_refused_and_nothing_is_loaded(key, value, message):
    memory = pb.ShortTermMemory(capacity=4, n_inputs=3, n_outputs=2)
    memory.add(*pairs(3))
    before = snapshot(memory)
    other = pb.ShortTermMemory(capacity=4, n_inputs=3, n_outputs=2)
    other.add(*pairs(4, seed=1))
    state = other.state_dict()
    state[key] = value
    if key == "capacity":
        state["inputs"], state["targets"], state["stamps"] = torch.zeros(5, 3), torch.zeros(5, 2), torch.zeros(5).long()
    with pytest.raises(ValueError, match=message):
        memory.load_state_dict(state)
    assert_same(snapshot(memory), before)


def test_one_pair_in_each_five_is_held_out_at_a_fifth_and_stays_on_its_side():
    memory = pb.ShortTermMemory(capacity=10, n_inputs=3, n_outputs=2)
    x, y = pairs(23)
    memory.add(x[:10], y[:10])
    held = memory.held_out(0.2)
    assert held.tolist() == [t % 5 == 4 for t in range(10)]
    memory.add(x[10:23], y[10:23])  # the ring wrapped: pairs 13 to 22 are stored
    assert memory.held_out(0.2).tolist() == [t % 5 == 4 for t in memory.added_at.tolist()]
    assert not memory.held_out(0.0).any()
