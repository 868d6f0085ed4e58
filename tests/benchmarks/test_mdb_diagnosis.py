"""The MDB diagnosis (benchmarks/mdb_diagnosis.py): its rollouts of a policy through the
world model, the hand controller on perceptions alone, and what it writes."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch

from benchmarks import mdb_diagnosis
from pbga_torch.mdb import Robot
from pbga_torch.mdb.body import action_to_unit


def trained(robot: str, iterations: int = 3) -> tuple[mdb_diagnosis.Diagnosis, object]:
    diagnosis = mdb_diagnosis.Diagnosis([f"robot={robot}", f"mdb.iterations={iterations}", "pbga.population=20"])
    brain = diagnosis.brain()
    body_robot = Robot(diagnosis.env, diagnosis.body, diagnosis.seed)
    while brain.iterations < iterations:
        brain.iterate(body_robot)
    return diagnosis, brain


def test_the_hand_controller_is_rolled_only_when_it_reads_the_perception_alone():
    hermes, hermes_brain = trained("hermes", 1)
    assert mdb_diagnosis.perception_policy(hermes.settings, hermes_brain) is not None  # the virtual IR
    legs = dataclasses.replace(hermes.settings.robot, hand_controller=lambda o: np.array([1.0 - 2 * o[2]]))
    assert mdb_diagnosis.perception_policy(dataclasses.replace(hermes.settings, robot=legs), hermes_brain) is None
    pioneer, brain = trained("pioneer", 1)
    policy = mdb_diagnosis.perception_policy(pioneer.settings, brain)
    perceptions = torch.rand(5, 4)
    observations = np.zeros((5, 22))
    observations[:, :4] = perceptions.numpy()
    expected = np.stack([action_to_unit(pioneer.settings.robot.hand_controller(o)) for o in observations])
    np.testing.assert_allclose(policy(perceptions).numpy(), expected, rtol=1e-6)


def test_the_predicted_satisfaction_follows_the_world_model_from_every_remembered_perception():
    _, brain = trained("pioneer")
    stop = torch.tensor([0.5, 0.5])  # no speed, no turn
    model, body = brain.world_model(), brain.body
    perception, total = brain.memory.inputs[:, :4], 0.0
    with torch.no_grad():
        for _ in range(brain.config.horizon):
            action = stop.expand(len(perception), -1)
            perception = model(torch.cat([perception, action], 1))
            total += float(body.predicted_satisfaction(perception, action, 22).mean())
    predicted = mdb_diagnosis.predicted_satisfaction(brain, lambda p: stop.expand(len(p), -1))
    assert predicted == pytest.approx(total / brain.config.horizon)
    # Standing still earns no forward term: at most the wall and clear terms, 2/3.
    assert predicted <= 2 / 3 + 1e-6


@pytest.mark.slow
def test_the_diagnosis_writes_its_three_parts(tmp_path, capsys):
    overrides = ["robot=pioneer", "mdb.iterations=3", "mdb.evaluation_episodes=2", "pbga.population=20"]
    mdb_diagnosis.main([*overrides, "--generations=2", "--pairs=40", "--pbga-generations=2", f"--out={tmp_path}"])
    [written] = tmp_path.iterdir()
    assert written.name == "pioneer_seed0_mdb.iterations-3_mdb.evaluation_episodes-2_pbga.population-20.json"
    result = json.loads(written.read_text())
    after, more = result["after the run"], result["more experience"]
    assert [row["generations"] for row in after["search"]] == [0, 2]
    assert [row["generations"] for row in more["search"]] == [2]  # fresh strategies: no "before"
    assert set(after["ranking"]) == {"MDB strategy", "straight", "hand_controller"}
    assert after["ranking"]["hand_controller"]["success"] in (0.0, 0.5, 1.0)  # of 2 episodes
    assert len(more["world model errors"]) == 4 and more["reference MLP error"] > 0
    printed = capsys.readouterr().out
    assert "more experience" in printed and "hand_controller" in printed
