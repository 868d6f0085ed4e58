"""The memory-floor benchmark (benchmarks/memory_floor.py): Adam stopped at its lowest
held-out check, and the recorded history that ``--history`` adds to each pair."""

from __future__ import annotations

import pytest
import torch

from benchmarks import memory_floor
from benchmarks.suite.tasks import build, load_task_settings


def test_the_memory_floor_reports_the_lowest_of_its_checks(capsys):
    task = build(load_task_settings("pioneer_hand"))
    result = memory_floor.oracle_stopped(task, (4, 4), 0.5, seed=0)
    assert result["lowest"] <= result["final"] and 0 < result["lowest_at"] <= result["steps"]
    assert len(result["per_output"]) == 4 and sum(result["per_output"]) / 4 == pytest.approx(result["lowest"])
    memory_floor.main(["--tasks", "hermes_hand", "--hidden", "3", "3", "--seconds", "0.2", "--history", "1"])
    assert "hermes_hand hidden (3, 3) history 1: lowest held-out error" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        memory_floor.main(["--tasks", "wall_stride5", "--seconds", "0.2"])
    with pytest.raises(SystemExit):  # a synthetic task has no perception to look back on
        memory_floor.main(["--tasks", "shared_4x4", "--seconds", "0.2", "--history", "1"])


def test_the_history_is_the_previous_pairs_of_the_same_episode():
    # perception (2 entries, the second circular) and one action; the pairs 0 -> 1 -> 2
    # continue each other (1 -> 2 across the wrap of the circular entry), 3 starts anew
    inputs = torch.tensor([[0.1, 0.9, 0.5], [0.2, 0.95, 0.6], [0.3, 0.02, 0.7], [0.8, 0.5, 0.1]])
    targets = torch.tensor([[0.2, 0.95], [0.3, 1.02], [0.4, 0.1], [0.7, 0.4]])
    history = memory_floor.history_inputs(inputs, targets, 2)
    assert history.shape == (4, 9)
    expected_previous = [[0, 0], [0, 0], [1, 0], [3, 3]]  # the pairs whose inputs stand one and two back
    for row, (one, two) in enumerate(expected_previous):
        assert torch.equal(history[row], torch.cat([inputs[row], inputs[one], inputs[two]]))


def test_history_is_refused_where_the_inputs_are_no_perception():
    with pytest.raises(ValueError, match="needs a robot memory"):
        memory_floor.with_history(build(load_task_settings("shared_4x4")), 1)
