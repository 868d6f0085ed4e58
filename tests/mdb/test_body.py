"""What the brain knows of its robot: unit actions, circular perceptions, the satisfaction
of predicted perceptions."""

import numpy as np
import pytest
import torch

from pbga_torch.envs import hermes, pioneer
from pbga_torch.mdb import Body, Robot
from pbga_torch.mdb.body import action_to_unit, unit_to_action
from pbga_torch.tasks.app import compose_config
from pbga_torch.tasks.checkpoints import check_plain
from pbga_torch.tasks.robot import RobotConfig
from pbga_torch.tasks.settings import checked


def test_actions_and_unit_actions_map_onto_each_other_and_clip():
    np.testing.assert_allclose(action_to_unit([-1.0, 0.0, 1.0]), [0.0, 0.5, 1.0])
    np.testing.assert_allclose(unit_to_action([0.0, 0.5, 1.0]), [-1.0, 0.0, 1.0])
    np.testing.assert_allclose(unit_to_action(action_to_unit([-0.3, 0.7])), [-0.3, 0.7])
    np.testing.assert_allclose(unit_to_action([-0.5, 1.5]), [-1.0, 1.0])


def test_predicted_satisfaction_reads_the_action_back_where_the_body_says():
    body = Body(tuple(range(4)), 2, pioneer.satisfaction, action_feedback=(20, 21))
    perception = torch.tensor([[0.2, 0.9, 0.9, 1 / 6]])
    forward = body.predicted_satisfaction(perception, torch.tensor([[1.0, 0.5]]), 22)
    still = body.predicted_satisfaction(perception, torch.tensor([[0.5, 0.5]]), 22)
    assert float(forward - still) == pytest.approx(1 / 2, abs=1e-6)


def test_circular_perceptions_continue_across_the_wrap():
    body = Body((0, 1), 1, hermes.satisfaction, circular=(1,))
    across_up = body.continued(np.array([0.5, 0.98]), np.array([0.4, 0.03]))
    across_down = body.continued(np.array([0.5, 0.02]), np.array([0.4, 0.97]))
    inside = body.continued(np.array([0.5, 0.40]), np.array([0.4, 0.45]))
    np.testing.assert_allclose(across_up, [0.4, 1.0])
    np.testing.assert_allclose(across_down, [0.4, 0.0])
    np.testing.assert_allclose(inside, [0.4, 0.45])


def test_body_needs_one_feedback_index_per_action():
    with pytest.raises(ValueError, match=r"Body\.action_feedback"):
        Body((0, 1, 2, 3), 2, pioneer.satisfaction, action_feedback=(20,))
    with pytest.raises(ValueError, match=r"Body\.circular must be perception indices"):
        Body((0, 1), 1, hermes.satisfaction, circular=(5,))


def test_a_robots_state_is_plain_data_and_resumes_the_episode_exactly():
    config = checked(RobotConfig, compose_config([]).robot, "robot")
    robots = []
    for _ in range(2):
        env = config.make_env()
        robots.append(Robot(env, config.body(env), seed=0))
    first, second = robots
    action = np.full(first.body.n_actions, 0.7)
    first.step(action)
    state = first.state_dict()
    check_plain(state)
    second.load_state_dict(state)
    assert np.array_equal(first.step(action).next_perception, second.step(action).next_perception)


def test_a_robot_resets_its_training_episodes_after_their_steps():
    from tests.mdb.test_brain import LINE_BODY, LineRobot

    def away(robot: Robot) -> np.ndarray:  # from the middle, where the line robot's episode ends
        return np.array([0.0 if robot.perception[0] < 0.5 else 1.0])

    robot = Robot(LineRobot(), LINE_BODY, seed=0, episode_steps=3)
    ends = [robot.step(away(robot)).episode_end for _ in range(7)]
    assert ends == [False, False, True, False, False, True, False]
    unbounded = Robot(LineRobot(), LINE_BODY, seed=0)  # the line robot truncates at 40 steps
    assert not any(unbounded.step(away(unbounded)).episode_end for _ in range(7))


def test_proximity_readings_must_be_perceptions():
    with pytest.raises(ValueError, match=r"Body\.proximity must be perception indices"):
        Body((0, 1), 1, hermes.satisfaction, proximity=(5,))
