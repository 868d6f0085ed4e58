"""The event memories and the event models' fitness."""

from __future__ import annotations

import pytest
import torch

from pbga_torch.core.express import Phenotype
from pbga_torch.core.genome import Architecture, Population
from pbga_torch.mdb.events import EventMemory, calibrated, event_fitness


def test_the_rare_steps_are_kept_however_many_common_ones_follow():
    memory = EventMemory(3, 2, torch.device("cpu"), torch.float32)
    memory.add(torch.tensor([0.1, 0.2]), happened=True)
    for k in range(50):
        memory.add(torch.tensor([0.5, k / 50]), happened=False)
    assert memory.positives.tolist() == [pytest.approx([0.1, 0.2])]
    assert len(memory.negatives) == 3
    assert memory.negatives[:, 1].tolist() == pytest.approx([47 / 50, 48 / 50, 49 / 50])  # the newest


def test_an_event_model_is_fit_only_on_both_kinds_of_steps():
    memory = EventMemory(4, 1, torch.device("cpu"), torch.float32)
    memory.add(torch.tensor([0.5]), happened=False)
    assert not memory.ready
    with pytest.raises(ValueError, match="happened and did not"):
        event_fitness(memory)
    memory.add(torch.tensor([0.9]), happened=True)
    assert memory.ready


def test_the_event_fitness_weighs_the_rare_event_as_much_as_the_common_steps():
    memory = EventMemory(10, 1, torch.device("cpu"), torch.float32)
    memory.add(torch.tensor([0.9]), happened=True)
    for _ in range(9):
        memory.add(torch.tensor([0.1]), happened=False)
    population = Population.random(Architecture(1, (2,), 1), 6, torch.Generator().manual_seed(0))
    phenotype = Phenotype(population)
    errors = event_fitness(memory)(phenotype, population.output_patterns())
    with torch.no_grad():
        on_positive = (phenotype(torch.tensor([[0.9]]))[:, 0, 0] - 1).square()
        on_negative = phenotype(torch.tensor([[0.1]]))[:, 0, 0].square()
    torch.testing.assert_close(errors[:, 0], (on_positive + on_negative) / 2)


def test_an_event_memory_refuses_a_state_of_another_size():
    memory = EventMemory(2, 3, torch.device("cpu"), torch.float32)
    memory.add(torch.zeros(3), happened=True)
    state = memory.state_dict()
    again = EventMemory(2, 3, torch.device("cpu"), torch.float32)
    again.load_state_dict(state)
    assert torch.equal(again.positives, memory.positives)
    with pytest.raises(ValueError, match=r"mdb\.event_memory"):
        EventMemory(2, 4, torch.device("cpu"), torch.float32).load_state_dict(state)


def test_an_event_models_output_is_calibrated_to_the_events_odds():
    memory = EventMemory(5, 1, torch.device("cpu"), torch.float32)
    for k in range(40):
        memory.add(torch.tensor([k / 40]), happened=k % 10 == 0)
    assert (memory.steps, memory.happened) == (40, 4)
    assert memory.odds == pytest.approx(4 / 36)
    half = calibrated(lambda pair: torch.full((len(pair), 1), 0.5), memory.odds)
    # a model as unsure as the balanced memory allows says the event's own rate
    torch.testing.assert_close(half(torch.zeros(3, 1)), torch.full((3, 1), 0.1))
    sure = calibrated(lambda pair: torch.ones(len(pair), 1), memory.odds)
    torch.testing.assert_close(sure(torch.zeros(2, 1)), torch.ones(2, 1))
