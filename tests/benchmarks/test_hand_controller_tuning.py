"""The hand controller's tuning (benchmarks/hand_controller_tuning.py): the grid, the
constants it passes, its order, and what it writes."""

from __future__ import annotations

import functools
import json

import pytest

from benchmarks import hand_controller_tuning as tuning
from pbga_torch.envs import hermes, pioneer
from pbga_torch.tasks.mdb_evaluations import evaluation_seed


def test_the_grid_is_every_combination_in_order():
    assert tuning.grid({"a": (1, 2), "b": (3, 4, 5)}) == [{"a": a, "b": b} for a in (1, 2) for b in (3, 4, 5)]


def test_constants_are_passed_over_the_configured_ones():
    configured = functools.partial(pioneer.hand_controller, wall_distance=0.7, side="left", gain=1.0)
    made = tuning.with_constants(configured, {"gain": 4.0})
    assert made.func is pioneer.hand_controller
    assert made.keywords == {"wall_distance": 0.7, "side": "left", "gain": 4.0}
    assert tuning.with_constants(hermes.hand_controller, {"alert": 0.5}).keywords == {"alert": 0.5}


def test_more_successes_rank_first_then_fewer_collisions_then_satisfaction():
    rows = [
        {"success": 0.8, "collisions": 1, "satisfaction": 0.9},
        {"success": 0.9, "collisions": 5, "satisfaction": 0.1},
        {"success": 0.8, "collisions": 0, "satisfaction": 0.2},
        {"success": 0.8, "collisions": 0, "satisfaction": 0.3},
    ]
    assert sorted(rows, key=tuning.rank, reverse=True) == [rows[1], rows[3], rows[2], rows[0]]


def test_training_episodes_are_apart_from_every_evaluation():
    assert evaluation_seed(0) >= tuning.TRAINING_SEED + 1000


def test_the_tuned_constants_are_the_best_on_the_training_episodes():
    overrides = ["robot=hermes", "mdb.evaluation_episodes=2", "mdb.evaluation_steps=4"]
    results = tuning.tune(overrides, {"full_turn": (0.5, 1.0), "alert": (1.0,)}, 2, [0])
    assert [r["constants"]["full_turn"] for r in results["training"]] != []
    assert results["tuned"] == results["training"][0]["constants"]
    assert sorted(results["training"], key=tuning.rank, reverse=True) == results["training"]
    assert set(results["evaluations"]) == {"configured", "tuned"}
    assert set(results["evaluations"]["tuned"]) == {"0"}


def test_a_robot_without_a_grid_is_refused_by_name():
    with pytest.raises(SystemExit, match="hermes_paper"):
        tuning.tune(["robot=hermes_paper"], None, 1, [0])


@pytest.mark.slow
def test_the_command_writes_its_table(tmp_path, every_file_has_provenance):
    argv = ["--training-episodes=1", "--seeds", "0", f"--out={tmp_path}"]
    tuning.main([*argv, "--", "robot=pioneer", "mdb.evaluation_episodes=1", "mdb.evaluation_steps=2"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hand_controller_tuning.json", "hand_controller_tuning.md"]
    every_file_has_provenance(tmp_path)
    written = json.loads((tmp_path / "hand_controller_tuning.json").read_text())
    assert written["robot"] == "pioneer" and len(written["training"]) == 12
