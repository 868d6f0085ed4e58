import numpy as np
import pytest

import pbga_torch.envs  # noqa: F401  (registers the environments)
from pbga_torch.envs import pioneer
from pbga_torch.envs.mujoco_model import rangefinder_distances
from pbga_torch.envs.pioneer import PioneerEnv
from pbga_torch.mdb import MDBConfig

OPEN_POSE = (-1.5, -1.0, 0.0)  # facing +x with 3.7 m of free floor ahead


def sonar_range(obs, index):
    """Range (m) of sonar ``index`` in an observation."""
    return obs[pioneer.SONARS][index] * pioneer.SONAR_MAX_RANGE


def test_forward_action_moves_forward():
    env = PioneerEnv()
    env.reset(seed=0, options={"pose": OPEN_POSE})
    for _ in range(4):
        obs, _, terminated, _, _ = env.step([1.0, 0.0])
    x, y, yaw = env.sim.pose()
    assert x - OPEN_POSE[0] > 0.35
    assert abs(y - OPEN_POSE[1]) < 0.02 and abs(yaw) < 0.02
    assert obs[pioneer.LINEAR_SPEED] > 0.95
    assert obs[pioneer.ANGULAR_SPEED] == pytest.approx(0.5, abs=0.02)
    assert not terminated


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_angular_action_rotates(sign):
    env = PioneerEnv()
    env.reset(seed=0, options={"pose": OPEN_POSE})
    for _ in range(2):
        obs, *_ = env.step([0.0, sign])
    x, y, yaw = env.sim.pose()
    assert sign * yaw > 0.5
    assert np.hypot(x - OPEN_POSE[0], y - OPEN_POSE[1]) < 0.02
    assert sign * (obs[pioneer.ANGULAR_SPEED] - 0.5) > 0.45
    assert obs[pioneer.LINEAR_SPEED] == pytest.approx(0.5, abs=0.02)


def test_virtual_sensors_are_min_of_frontal_sonar_pairs():
    env = PioneerEnv()
    for seed in range(10):
        obs, _ = env.reset(seed=seed)
        sonars = obs[pioneer.SONARS]
        for sensor, (a, b) in enumerate(pioneer.VIRTUAL_SENSOR_SONARS):
            assert obs[sensor] == min(sonars[a], sonars[b])
        np.testing.assert_array_equal(pioneer.world_model_perception(obs), obs[:4])
    assert [pioneer.SONAR_ANGLES[i] for pair in pioneer.VIRTUAL_SENSOR_SONARS for i in pair] == [
        90,
        50,
        30,
        10,
        -10,
        -30,
        -50,
        -90,
    ]


def test_sonar_reads_true_distance_to_wall():
    env = PioneerEnv()
    south_wall = env.sim.model.geom("wall_south")
    wall_y = south_wall.pos[1] + south_wall.size[1]
    obs, _ = env.reset(seed=0, options={"pose": (-1.0, wall_y + 0.6, 0.0)})
    for index in (7, 8):  # both sonars facing -90 degrees, straight at the south wall
        site_y = env.sim.data.site_xpos[env.sim.model.site(f"sonar_{index}").id, 1]
        assert sonar_range(obs, index) == pytest.approx(site_y - wall_y, abs=2e-3)
        assert sonar_range(obs, index) == pytest.approx(0.6 - 0.16, abs=5e-3)
    assert obs[pioneer.RIGHT] * pioneer.SONAR_MAX_RANGE == pytest.approx(0.44, abs=5e-3)


def test_out_of_range_and_misses_read_max_range():
    np.testing.assert_array_equal(rangefinder_distances(np.array([-1.0, 0.2, 5.0]), 3.0), [3.0, 0.2, 3.0])
    env = PioneerEnv()
    obs, _ = env.reset(seed=0, options={"pose": (-1.0, -1.9, 0.0)})
    assert obs[pioneer.SONARS][0] == 1.0  # +90 degrees: the north wall is 4.1 m away


def test_collision_terminates_or_is_reported():
    for terminate in (True, False):
        env = PioneerEnv(terminate_on_collision=terminate)
        env.reset(seed=0, options={"pose": (-2.0, -1.0, 0.0)})
        for _ in range(8):
            _, _, terminated, _, info = env.step([-1.0, 0.0])
            if info["collision"]:
                break
        assert info["collision"]
        assert terminated is terminate


def test_reset_seed_reproduces_pose_in_free_space():
    env = PioneerEnv()
    obs_a, _ = env.reset(seed=11)
    pose_a = env.sim.pose()
    obs_b, _ = env.reset(seed=11)
    np.testing.assert_array_equal(obs_a, obs_b)
    assert env.sim.pose() == pose_a
    for seed in range(20):
        _, info = env.reset(seed=seed)
        x, y, _ = env.sim.pose()
        assert env.sim.is_free(x, y, 0.35) and not info["collision"]


def test_truncates_after_step_budget():
    env = PioneerEnv(max_steps=2)
    env.reset(seed=0, options={"pose": OPEN_POSE})
    assert env.step([0.0, 0.0])[3] is False
    assert env.step([0.0, 0.0])[3] is True


def test_satisfaction():
    ideal = np.full(22, 1.0)
    ideal[pioneer.RIGHT] = 0.5 / pioneer.SONAR_MAX_RANGE
    assert pioneer.satisfaction(ideal, wall_distance=0.5, side="right") == pytest.approx(1.0)
    stopped = ideal.copy()
    stopped[pioneer.LINEAR_SPEED] = 0.5
    assert pioneer.satisfaction(stopped) == pytest.approx(1 / 2)
    assert pioneer.satisfaction(ideal, side="left") == 0.0  # no wall on the left
    drifting = ideal.copy()
    drifting[pioneer.RIGHT] = 0.75 / pioneer.SONAR_MAX_RANGE  # the wall term at 1/2
    assert pioneer.satisfaction(drifting) == pytest.approx(1 / 2)
    env = PioneerEnv(wall_distance=0.5, follow_side="right")
    assert env.satisfaction(ideal) == pytest.approx(1.0)
    values = pioneer.satisfaction(np.random.default_rng(0).uniform(0, 1, (100, 22)))
    assert values.shape == (100,) and np.all((values >= 0) & (values <= 1))
    with pytest.raises(ValueError, match="side"):
        pioneer.satisfaction(ideal, side="up")


def test_no_satisfaction_without_the_followed_wall_in_range():
    """Clear ahead and full speed forward in open space earns nothing."""
    open_space = np.full(22, 1.0)
    assert pioneer.satisfaction(open_space) == 0.0
    open_space[pioneer.RIGHT] = 1.0 / pioneer.SONAR_MAX_RANGE  # twice the wall distance
    assert pioneer.satisfaction(open_space) == 0.0


def horizon_score(env: PioneerEnv, policy, seed: int, steps: int) -> float:
    """Mean satisfaction of ``steps`` steps of ``policy`` from ``reset(seed=seed)``, a
    collision scoring 0 for the steps left."""
    obs, _ = env.reset(seed=seed)
    total = 0.0
    for _ in range(steps):
        obs, reward, terminated, _, info = env.step(policy(obs))
        if info["collision"]:
            break
        total += reward
        if terminated:
            break
    return total / steps


def test_at_the_mdb_horizon_the_wall_follower_scores_above_spinning():
    """In the simulator, over the MDB's rollout horizon from the evaluation's kind of
    start poses, following the wall beats a constant full-speed turn either way."""
    env = PioneerEnv()
    horizon, starts = MDBConfig().horizon, range(20)
    follower = np.mean([horizon_score(env, pioneer.hand_controller, k, horizon) for k in starts])
    for turn in (-1.0, 1.0):
        spin = np.array([1.0, turn])  # full speed ahead, full turn
        spinning = np.mean([horizon_score(env, lambda obs, spin=spin: spin, k, horizon) for k in starts])
        assert follower > spinning + 0.05, (follower, turn, spinning)


def ranges(left: float = 3.0, front: float = 3.0, right: float = 3.0) -> np.ndarray:
    """An observation whose virtual sensors read these ranges (m), standing still."""
    obs = np.full(22, 0.5)
    obs[pioneer.VIRTUAL_SENSORS] = np.array([left, front, front, right]) / pioneer.SONAR_MAX_RANGE
    return obs.astype(np.float32)


def test_hand_controller_follows_the_wall_and_turns_away_from_what_is_ahead():
    control = pioneer.hand_controller
    np.testing.assert_allclose(control(ranges(right=0.5)), [1.0, 0.0], atol=1e-6)  # on course
    np.testing.assert_array_equal(control(ranges()), [1.0, 0.0])  # no wall yet: straight on
    linear, angular = control(ranges(right=0.7))
    assert linear == 1.0 and -1.0 < angular < 0.0  # back towards the wall
    assert control(ranges(right=0.3))[1] > 0.0
    np.testing.assert_allclose(control(ranges(front=0.25, right=0.5)), [0.0, 1.0], atol=1e-6)  # turn in place
    assert 0.0 < control(ranges(front=0.8, right=0.5))[0] < 1.0
    np.testing.assert_allclose(control(ranges(left=0.7), side="left"), -control(ranges(right=0.7)) * [-1, 1])
    assert control(ranges(right=1.0), wall_distance=1.0)[1] == pytest.approx(0.0, abs=1e-6)
    assert control(ranges()).dtype == np.float64
    random = np.random.default_rng(0).uniform(0.0, 1.0, (200, 22)).astype(np.float32)
    assert all(np.all(np.abs(control(obs)) <= 1.0) for obs in random)
    with pytest.raises(ValueError, match="side"):
        control(ranges(), side="up")


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"period": 20.0}, "period"),
        ({"max_steps": -1}, "max_steps"),
        ({"wall_distance": 0.0}, "wall_distance"),
        ({"follow_side": "up"}, "follow_side"),
        ({"terminate_on_collision": 1}, "terminate_on_collision"),
        ({"render_mode": "rgb_array"}, "render_mode"),
    ],
)
def test_bad_arguments(kwargs, name):
    with pytest.raises(ValueError, match=name):
        PioneerEnv(**kwargs)
