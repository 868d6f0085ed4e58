"""The policies an evaluation plays: the baselines, on a corridor and on each robot."""

from __future__ import annotations

import numpy as np
import pytest

from pbga_torch.envs import hermes, pioneer
from pbga_torch.envs.changes import STEERING, MirroredSteering
from pbga_torch.envs.hermes import HermesEnv
from pbga_torch.envs.pioneer import PioneerEnv
from pbga_torch.mdb import Body, Evaluation
from pbga_torch.mdb.body import action_to_unit
from pbga_torch.mdb.evaluation import evaluate
from pbga_torch.mdb.policies import BASELINES, MirroredPolicy, baseline_policies
from tests.mdb.test_episodes import CORRIDOR, HERMES, Corridor


def test_the_baselines_play_the_same_way_on_the_same_episodes():
    policies = baseline_policies(1, [1.0], lambda observation: np.array([-1.0]), seed=4)
    assert tuple(policies) == BASELINES
    random_runs = [evaluate(policies["random"], Corridor(), CORRIDOR, 5, 20, seed=0) for _ in range(2)]
    assert random_runs[0] == random_runs[1]
    assert policies["straight"](0)(np.zeros(1)).tolist() == [1.0]
    assert policies["hand_controller"](0)(np.zeros(1)).tolist() == [0.0]
    with pytest.raises(ValueError, match=r"straight action must have 2 entries, got \[1.0\]"):
        baseline_policies(2, [1.0], lambda observation: np.zeros(2), seed=0)


PIONEER = Body((0, 1, 2, 3), 2, pioneer.satisfaction, (20, 21), success="wall_in_range", success_share=0.75)
ROBOTS = {
    "hermes": (HermesEnv, HERMES, [0.0], hermes.hand_controller),
    "pioneer": (PioneerEnv, PIONEER, [1.0, 0.0], pioneer.hand_controller),
}


def baselines_on(robot: str, episodes: int) -> dict[str, Evaluation]:
    make_env, body, straight, controller = ROBOTS[robot]
    policies = baseline_policies(body.n_actions, straight, controller, seed=0)
    env = make_env()
    return {name: evaluate(policy, env, body, episodes, 100, 1_000_000) for name, policy in policies.items()}


@pytest.fixture(scope="module", params=["hermes", "pioneer"])
def ten_episodes(request):
    """The baselines on the first 10 evaluation episodes of seed 0, on each robot."""
    return request.param, baselines_on(request.param, 10)


@pytest.mark.xdist_group("ten_episodes")
def test_the_hand_controller_beats_random_and_straight_actions(ten_episodes):
    _, results = ten_episodes
    hand, others = results["hand_controller"], (results["random"], results["straight"])
    assert hand.collisions <= 1 and results["straight"].collisions >= 8
    assert hand.success >= 0.7 and all(hand.success >= r.success + 0.5 for r in others)
    assert all(hand.satisfaction >= r.satisfaction + 0.15 for r in others)


@pytest.mark.xdist_group("ten_episodes")
def test_the_inverted_hand_controller_does_worse(ten_episodes):
    """The comparison above can fail: steering the wrong way loses the objective (Hermes)
    or the wall (Pioneer)."""
    robot, results = ten_episodes
    make_env, body, _, controller = ROBOTS[robot]
    flip = np.array([-1.0]) if robot == "hermes" else np.array([1.0, -1.0])
    inverted = evaluate(
        lambda episode: lambda observation: action_to_unit(flip * controller(observation)),
        make_env(),
        body,
        10,
        100,
        1_000_000,
    )
    assert inverted.success <= results["hand_controller"].success - 0.5


@pytest.mark.parametrize("robot", ["hermes", "pioneer"])
def test_a_mirrored_policy_plays_as_the_policy_on_a_mirrored_robot(robot):
    make_env, body, _, controller = ROBOTS[robot]
    hand = baseline_policies(body.n_actions, [0.0] * body.n_actions, controller, seed=0)["hand_controller"]
    mirrored_env = MirroredSteering(make_env(), STEERING)
    mirrored_env.mirrored = True
    on_the_mirrored_robot = evaluate(hand, mirrored_env, body, 4, 40, 1_000_000)
    assert evaluate(MirroredPolicy(hand, STEERING), make_env(), body, 4, 40, 1_000_000) == on_the_mirrored_robot
    # and it is another robot: the hand controller's success or satisfaction differs
    intact = evaluate(hand, make_env(), body, 4, 40, 1_000_000)
    assert intact.satisfaction > on_the_mirrored_robot.satisfaction + 0.1


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["hermes", "pioneer"])
def test_the_baselines_over_50_episodes(robot):
    results = baselines_on(robot, 50)
    hand = results["hand_controller"]
    # Hermes at its 10 ms physics step: 6 collisions, success 0.86 (3 and 0.90 at 4 ms)
    assert hand.collisions <= 6 and hand.success >= 0.7
    assert all(hand.success >= r.success + 0.6 for r in (results["random"], results["straight"]))
