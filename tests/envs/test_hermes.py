import numpy as np
import pytest

import pbga_torch.envs  # noqa: F401  (registers the environments)
from pbga_torch.envs import hermes
from pbga_torch.envs.hermes import HermesEnv

OPEN_POSE = (-0.6, 0.1, 0.0)  # facing +x with about 1.2 m of free floor ahead


def yaw_change(env, turn, periods):
    """Unwrapped yaw change (rad) over ``periods`` steps with a constant turn."""
    total = 0.0
    yaw = env.sim.pose()[2]
    for _ in range(periods):
        env.step([turn])
        new_yaw = env.sim.pose()[2]
        total += float(np.angle(np.exp(1j * (new_yaw - yaw))))
        yaw = new_yaw
    return total


def test_walks_forward_and_stays_upright():
    env = HermesEnv()
    env.reset(seed=0, options={"pose": OPEN_POSE, "objective": (1.0, -1.0)})
    x0, y0, _ = env.sim.pose()
    for _ in range(6):
        env.step([0.0])
        torso_height = env.sim.data.xpos[env.sim.root_body, 2]
        up_axis_z = env.sim.data.xmat[env.sim.root_body][8]
        assert torso_height > 0.06
        assert up_axis_z > 0.95
    x1, y1, _ = env.sim.pose()
    assert x1 - x0 > 0.25
    assert abs(y1 - y0) < 0.1


def test_the_gait_walks_and_turns_alike_at_the_10_ms_step_and_at_a_finer_one():
    moves = {}
    for timestep in (None, 0.004):
        env = HermesEnv(timestep=timestep)
        moves[timestep] = []
        for turn in (0.0, 0.5):
            env.reset(seed=0, options={"pose": OPEN_POSE, "objective": (1.0, -1.0)})
            x0, y0, _ = env.sim.pose()
            yaw = yaw_change(env, turn, 4)
            x, y, _ = env.sim.pose()
            moves[timestep].append((np.hypot(x - x0, y - y0), yaw))
    assert HermesEnv().sim.timestep == 0.01 and HermesEnv(timestep=0.004).substeps == 125
    # 2 s of walking straight: about 0.34 m; at half turn about 63 degrees
    assert moves[None][0][0] > 0.3 and np.degrees(moves[None][1][1]) > 50
    np.testing.assert_allclose(moves[None], moves[0.004], rtol=0.05, atol=np.radians(3))


def test_turn_sign():
    env = HermesEnv()
    env.reset(seed=0, options={"pose": OPEN_POSE})
    assert yaw_change(env, 1.0, 3) > 0.5
    env.reset(seed=0, options={"pose": OPEN_POSE})
    assert yaw_change(env, -1.0, 3) < -0.5
    x, y, _ = env.sim.pose()
    assert np.hypot(x - OPEN_POSE[0], y - OPEN_POSE[1]) < 0.1


def test_reset_seed_reproduces_start_and_objective():
    env = HermesEnv()
    obs_a, _ = env.reset(seed=7)
    pose_a, goal_a = env.sim.pose(), env.objective
    env.reset(seed=8)
    assert env.objective != goal_a
    obs_b, _ = env.reset(seed=7)
    np.testing.assert_array_equal(obs_a, obs_b)
    assert env.sim.pose() == pose_a and env.objective == goal_a


def test_random_starts_and_objectives_are_free():
    env = HermesEnv()
    for seed in range(20):
        _, info = env.reset(seed=seed)
        x, y, _ = env.sim.pose()
        assert env.sim.is_free(x, y, 0.2)
        assert env.sim.is_free(*env.objective, 0.1)
        assert info["distance"] > env.reach_radius
        assert not info["collision"]


def test_ir_sees_obstacle_in_front():
    env = HermesEnv()
    box = env.sim.model.geom("obstacle_0")
    face_x = box.pos[0] - box.size[0]
    facing, _ = env.reset(seed=0, options={"pose": (face_x - 0.25, box.pos[1], 0.0)})
    front = [hermes.LEGS.index("fl") + 2, hermes.LEGS.index("fr") + 2]
    assert np.all(facing[front] < 0.6)
    for leg in ("fl", "fr"):
        site = env.sim.model.site(f"ir_{leg}").id
        origin = env.sim.data.site_xpos[site]
        direction = env.sim.data.site_xmat[site].reshape(3, 3)[:, 2]
        expected = (face_x - origin[0]) / direction[0]
        measured = facing[hermes.LEGS.index(leg) + 2] * hermes.IR_MAX_RANGE
        assert measured == pytest.approx(expected, abs=2e-3)
    away, _ = env.reset(seed=0, options={"pose": (face_x - 0.25, box.pos[1], np.pi)})
    assert np.all(away[[hermes.LEGS.index("rl") + 2, hermes.LEGS.index("rr") + 2]] < 0.6)
    assert np.all(away[front] == 1.0)


def test_virtual_ir_sensors_are_the_nearest_of_their_legs():
    env = HermesEnv()
    box = env.sim.model.geom("obstacle_0")
    facing, _ = env.reset(seed=0, options={"pose": (box.pos[0] - box.size[0] - 0.25, box.pos[1], 0.0)})
    fl, ml, _, fr, mr, _ = facing[hermes.IR_SENSORS]
    np.testing.assert_array_equal(facing[hermes.VIRTUAL_IR], [min(fl, ml), min(fl, fr), min(fr, mr)])
    assert facing[9] < 0.6  # the front one sees the box


def test_ir_samples_keep_the_nearest_reading_of_the_period():
    """Walking straight at a box, the front reading at each period's end misses it once
    as the legs swing (1.0 after 0.83); the nearest of 8 readings over the period falls
    steadily. The physics is the same either way."""
    box = HermesEnv().sim.model.geom("obstacle_0")
    start = {"pose": (box.pos[0] - box.size[0] - 0.6, box.pos[1], 0.0)}
    walked = {}
    for samples in (1, 8):
        env = HermesEnv(ir_samples=samples)
        observations = [env.reset(seed=0, options=start)[0]]
        poses = []
        for _ in range(6):
            observations.append(env.step(np.array([0.0]))[0])
            poses.append(env.sim.pose())
        walked[samples] = np.array(observations), np.array(poses)
    (once, once_poses), (held, held_poses) = walked[1], walked[8]
    np.testing.assert_array_equal(once_poses, held_poses)
    assert np.all(held <= once)  # the last of the 8 readings is the single one
    front = hermes.VIRTUAL_IR.start + 1
    assert np.any(np.diff(once[:, front]) > 0)
    assert np.all(np.diff(held[:, front]) <= 0)
    assert held[-1, front] < 0.2


def test_without_obstacles_the_arena_is_open():
    env = HermesEnv(obstacles=False)
    box = HermesEnv().sim.model.geom("obstacle_0")
    facing, _ = env.reset(seed=0, options={"pose": (box.pos[0] - box.size[0] - 0.25, box.pos[1], 0.0)})
    assert np.all(facing[hermes.IR_SENSORS] == 1.0) and len(env.sim.box_geoms) == 4
    with pytest.raises(ValueError, match="obstacles must be true or false"):
        HermesEnv(obstacles="no")


def test_obstacle_satisfaction_falls_to_zero_as_the_robot_walks_into_an_obstacle():
    clear = np.array([0.0, 0.5] + [1.0] * 9)
    close = clear.copy()
    close[hermes.FRONT_IR] = hermes.CLEARANCE / 2
    touching = clear.copy()
    touching[hermes.FRONT_IR] = 0.0
    values = hermes.obstacle_satisfaction(np.stack([clear, close, touching]))
    np.testing.assert_allclose(values, [1.0, 0.5, 0.0])
    far = np.array([0.5, 0.5] + [1.0] * 9)
    assert hermes.obstacle_satisfaction(far) == pytest.approx(hermes.satisfaction(far))


def test_obstacle_satisfaction_does_not_punish_arriving_beside_a_wall():
    beside = np.array([0.0, 0.5] + [1.0] * 9)
    beside[[hermes.LEFT_IR, hermes.RIGHT_IR]] = 0.0  # touching on both sides, clear ahead
    assert hermes.obstacle_satisfaction(beside) == 1.0
    assert hermes.obstacle_satisfaction(beside, clearance="front") == 1.0
    # the nearest of the three, as before
    assert hermes.obstacle_satisfaction(beside, clearance="nearest") == 0.0
    half = beside.copy()
    half[[hermes.LEFT_IR, hermes.RIGHT_IR]] = hermes.CLEARANCE / 2
    assert hermes.obstacle_satisfaction(half, clearance="nearest") == pytest.approx(0.5)
    with pytest.raises(ValueError, match="clearance"):
        hermes.obstacle_satisfaction(beside, clearance="left")


def test_held_readings_are_the_default():
    assert HermesEnv().ir_samples == 8


def test_obstacle_satisfaction_is_one_at_the_objective_when_asked():
    env = HermesEnv()
    at_radius = env.reach_radius / env.max_distance  # the distance reading at the reach radius
    facing_away = np.array([at_radius, 0.0] + [1.0] * 6 + [0.1] * 3)  # an obstacle close by too
    beyond = facing_away.copy()
    beyond[hermes.DISTANCE] = at_radius + 1e-3
    values = hermes.obstacle_satisfaction(np.stack([facing_away, beyond]), reached=at_radius)
    np.testing.assert_allclose(values, [1.0, hermes.obstacle_satisfaction(beyond)])
    assert hermes.obstacle_satisfaction(facing_away) < 0.2  # without it, the same reading is far from 1
    # The configuration's value is the default arena's reading at the default reach radius.
    assert at_radius == pytest.approx(0.0589, abs=1e-4)


def test_objective_reading_and_info():
    env = HermesEnv()
    x, y, _yaw = OPEN_POSE
    obs, info = env.reset(seed=0, options={"pose": OPEN_POSE, "objective": (x, y + 0.8)})
    assert info["distance"] == pytest.approx(0.8, abs=0.02)
    assert info["angle"] == pytest.approx(np.pi / 2, abs=0.05)
    assert obs[hermes.DISTANCE] == pytest.approx(info["distance"] / env.max_distance, abs=1e-6)
    assert obs[hermes.ANGLE] == pytest.approx(0.75, abs=0.01)
    assert not info["reached"]
    np.testing.assert_array_equal(hermes.world_model_perception(obs), obs[:2])
    assert env.observation_space.contains(obs)


def test_sensor_noise_is_seeded():
    env = HermesEnv(distance_noise=0.05, angle_noise=0.1)
    obs_a, info = env.reset(seed=3)
    obs_b, _ = env.reset(seed=3)
    np.testing.assert_array_equal(obs_a, obs_b)
    assert obs_a[hermes.DISTANCE] != pytest.approx(info["distance"] / env.max_distance, abs=1e-4)


def test_terminates_on_reaching_and_truncates():
    env = HermesEnv(max_steps=2)
    x, y, _ = OPEN_POSE
    env.reset(seed=0, options={"pose": OPEN_POSE, "objective": (x + 0.15, y)})
    _, reward, terminated, truncated, info = env.step([0.0])
    assert terminated and info["reached"] and not truncated
    assert 0.9 < reward <= 1.0
    env.reset(seed=0, options={"pose": OPEN_POSE, "objective": (1.0, -1.0)})
    assert env.step([0.0])[3] is False
    assert env.step([0.0])[3] is True


def test_satisfaction():
    far_away = np.array([1.0, 0.0] + [1.0] * 9)
    near_facing = np.array([0.0, 0.5] + [1.0] * 9)
    near_behind = np.array([0.0, 1.0] + [1.0] * 9)
    assert hermes.satisfaction(near_facing) == 1.0
    assert hermes.satisfaction(near_behind) == 0.5
    assert hermes.satisfaction(far_away) == 0.0
    batch = np.random.default_rng(0).uniform(0, 1, (100, 11))
    values = hermes.satisfaction(batch)
    assert values.shape == (100,) and np.all((values >= 0) & (values <= 1))


def test_collision_terminates_or_is_reported():
    east = HermesEnv().sim.model.geom("wall_east")
    facing_wall = (east.pos[0] - east.size[0] - 0.3, 0.0, 0.0)  # the front legs 0.1 m from the wall
    for terminate in (True, False):
        env = HermesEnv(terminate_on_collision=terminate)
        _, info = env.reset(seed=0, options={"pose": facing_wall, "objective": (-1.0, -1.0)})
        assert not info["collision"]
        steps, terminated = 0, False
        while not info["collision"] and steps < 5:
            assert not terminated
            _, _, terminated, _, info = env.step([0.0])
            steps += 1
        assert info["collision"] and terminated is terminate
        if not terminate:  # it walks on into the wall
            assert not any(env.step([0.0])[2] for _ in range(3))


def observation(angle: float = 0.0, ir: dict[str, float] | None = None) -> np.ndarray:
    """An observation about 1 m from the objective, ``angle`` rad off (positive to the left),
    IR readings (fractions of the range) by leg, nothing seen by the others."""
    fl, ml, rl, fr, mr, rr = [(ir or {}).get(leg, 1.0) for leg in hermes.LEGS]
    virtual = [min(fl, ml), min(fl, fr), min(fr, mr)]  # as HermesEnv reduces them
    return np.array([0.3, (angle + np.pi) / (2 * np.pi), fl, ml, rl, fr, mr, rr, *virtual], np.float32)


def turn(angle: float = 0.0, ir: dict[str, float] | None = None) -> float:
    """The hand controller's turn for :func:`observation`."""
    return float(hermes.hand_controller(observation(angle, ir))[0])


def test_hand_controller_turns_to_the_objective_and_away_from_obstacles():
    assert turn(0.0) == 0.0
    assert turn(np.pi / 2) == 1.0 and turn(-np.pi / 2) == -1.0
    assert 0.0 < turn(np.pi / 8) < 1.0
    assert turn(0.0, {"fl": 0.2}) < -0.5  # something ahead on the left: turn right
    assert turn(0.0, {"fr": 0.2}) > 0.5
    assert turn(np.pi / 2, {"ml": 0.1}) < 0.2  # no turning into what is beside it
    blocked = {"fl": 0.2, "fr": 0.2}  # a wall straight ahead: away, to the objective's side
    assert turn(0.3, blocked) > 0.5 and turn(-0.3, blocked) < -0.5
    action = hermes.hand_controller(observation())
    assert action.shape == (1,) and action.dtype == np.float64
    random = np.random.default_rng(0).uniform(0.0, 1.0, (200, 11)).astype(np.float32)
    assert all(-1.0 <= hermes.hand_controller(obs)[0] <= 1.0 for obs in random)


@pytest.mark.parametrize(
    "constants",
    [
        {},
        {"full_turn": np.pi / 4, "alert": 1.0, "side_guard": 1.0},
        {"full_turn": 1.2, "alert": 0.6, "side_guard": 1.5},
    ],
)
def test_hand_controller_reads_the_legs_through_the_virtual_ir_sensors(constants):
    """The rule on the six legs' proximities (a side: the nearer of its front and middle
    legs; front: the nearer front leg), linear in the reading below ``alert``, is the rule
    on the virtual sensors, exactly."""
    full_turn, alert, side_guard = (
        constants.get(name, default)
        for name, default in (("full_turn", np.pi / 4), ("alert", 1.0), ("side_guard", 1.0))
    )

    def on_the_legs(obs: np.ndarray) -> float:
        angle = 2 * np.pi * float(obs[hermes.ANGLE]) - np.pi
        fl, ml, _, fr, mr, _ = np.clip((alert - obs[hermes.IR_SENSORS].astype(np.float64)) / alert, 0.0, 1.0)
        left, right, front = max(fl, ml), max(fr, mr), max(fl, fr)
        towards = np.clip(angle / full_turn, -1.0, 1.0)
        towards *= max(0.0, 1 - side_guard * (left if towards > 0 else right))
        away = np.sign(right - left) or np.sign(angle) or 1.0
        return (1 - front) * towards + front * away

    rng = np.random.default_rng(1)
    for _ in range(500):
        legs = dict(zip(hermes.LEGS, np.where(rng.random(6) < 0.5, 1.0, rng.random(6))))
        obs = observation(rng.uniform(-np.pi, np.pi), legs)
        assert hermes.hand_controller(obs, **constants)[0] == pytest.approx(on_the_legs(obs), abs=1e-12)
    blind = observation(0.2, {"fl": 0.3})
    blind[hermes.VIRTUAL_IR] = 1.0  # the legs alone do not steer it
    assert hermes.hand_controller(blind, **constants)[0] == hermes.hand_controller(observation(0.2), **constants)[0]


def test_hand_controller_proximity_is_linear_in_the_reading():
    ahead = observation(0.0)
    ahead[hermes.VIRTUAL_IR] = [1.0, 0.5, 1.0]  # half the range ahead, nothing beside
    # proximity ahead 0.5 (linear; the square root would be 0.71): half away, to the left
    assert hermes.hand_controller(ahead, alert=1.0)[0] == pytest.approx(1.0 * 0.5)
    assert hermes.hand_controller(ahead, alert=0.5)[0] == 0.0  # nothing nearer than alert
    assert hermes.hand_controller(ahead, alert=0.8)[0] == pytest.approx(0.3 / 0.8)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"period": 0.0}, "period"),
        ({"max_steps": 0}, "max_steps"),
        ({"max_steps": 2.5}, "max_steps"),
        ({"distance_noise": -0.1}, "distance_noise"),
        ({"angle_noise": 4.0}, "angle_noise"),
        ({"reach_radius": 0.0}, "reach_radius"),
        ({"terminate_on_collision": 1}, "terminate_on_collision"),
        ({"ir_samples": 0}, "ir_samples"),
        ({"timestep": 0.0}, "timestep"),
        ({"timestep": 0.6}, "timestep"),  # longer than the period
        ({"render_mode": "human"}, "render_mode"),
    ],
)
def test_bad_arguments(kwargs, name):
    with pytest.raises(ValueError, match=name):
        HermesEnv(**kwargs)
