"""The MDB's strategy scoring in the simulator (benchmarks/mdb_oracle.py): its scores follow
the evaluation's rules, and what it writes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from benchmarks import mdb_oracle
from benchmarks.mdb_diagnosis import Diagnosis
from pbga_torch.mdb import Robot
from pbga_torch.mdb.body import action_to_unit


def start_state(diagnosis: Diagnosis, pose: tuple[float, float, float], objective: tuple[float, float]) -> dict:
    """A remembered state of Hermes placed at ``pose`` with its objective at ``objective``."""
    robot = Robot(diagnosis.settings.robot.make_env(), diagnosis.body, 0)
    robot.observation, _ = robot.env.reset(options={"pose": pose, "objective": objective})
    return robot.state_dict()


def test_a_collision_scores_zero_from_there_on_and_reaching_holds_its_score():
    diagnosis = Diagnosis(["robot=hermes", "pbga.population=20"])
    # Facing the east wall (its inside edge at x = 1.2 m) 0.3 m away, the objective behind it.
    into_the_wall = start_state(diagnosis, (0.9, -1.0, 0.0), (-0.9, -1.0))
    # Facing the objective 0.4 m ahead in the open.
    towards_it = start_state(diagnosis, (0.0, -1.0, 0.0), (0.4, -1.0))
    simulated = mdb_oracle.Simulated(diagnosis, [into_the_wall, towards_it], 1)
    straight = action_to_unit(np.array([0.0]))
    walk = lambda observations: np.tile(straight, (len(observations), 1))  # noqa: E731
    crash = simulated.scores(walk, np.array([0]), 20)[0]
    assert (crash[:3] > 0).all()
    assert crash[-1] == 0.0
    first_zero = int(np.flatnonzero(crash == 0.0)[0])
    assert (crash[first_zero:] == 0.0).all()
    arrive = simulated.scores(walk, np.array([1]), 20)[0]
    reached = int(np.argmax(arrive >= arrive.max()))
    assert reached < 19 and (arrive[reached:] == arrive[reached]).all()
    # Two starts average their scores step by step.
    both = simulated.scores(walk, np.array([0, 1]), 20)[0]
    np.testing.assert_allclose(both, (crash + arrive) / 2)


def test_turning_towards_the_objective_reads_the_angle_alone():
    ahead, left = np.full(11, 0.5), np.full(11, 0.5)
    left[1] = 0.625  # 45 degrees to the left
    assert mdb_oracle.goal_only(ahead) == pytest.approx([0.5])
    assert mdb_oracle.goal_only(left) == pytest.approx([1.0])


@pytest.mark.slow
def test_the_oracle_writes_its_ranking_and_search(tmp_path, capsys):
    overrides = ["mdb.iterations=3", "mdb.evaluation_episodes=2", "mdb.strategy_population=4", "pbga.population=20"]
    mdb_oracle.main([*overrides, "--horizons", "1", "3", "--generations=2", "--every=1", f"--out={tmp_path}"])
    [written] = tmp_path.iterdir()
    result = json.loads(written.read_text())
    assert set(result["ranking"]) == {"MDB strategy", "hand_controller", "straight", "turn towards the objective"}
    assert set(result["ranking"]["straight"]["simulated"]) == {"1", "3"}
    assert [row["generations"] for row in result["search"]] == [0, 1, 2]
    assert [row["scored by"] for row in result["search"]] == ["world model", "simulator", "simulator"]
    assert "strategies searched on the simulated fitness" in capsys.readouterr().out
