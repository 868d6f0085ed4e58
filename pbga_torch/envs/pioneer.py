"""Pioneer 2 differential-drive robot: follow the walls of an L-shaped room.

Action: ``Box(-1, 1, (2,))``, (linear, angular) speed as fractions of
:data:`MAX_LINEAR_SPEED` (m/s, positive forward) and :data:`MAX_ANGULAR_SPEED`
(rad/s, positive counter-clockwise), held for one interaction period
(``period`` s) as wheel-velocity targets.

Observation: ``Box(0, 1, (22,), float32)``; ranges are divided by
:data:`SONAR_MAX_RANGE` (1.0: nothing within range), speeds map
[-max, max] to [0, 1] (0.5: standing still).

======  ======================================================================
0-3     virtual sensors left, front-left, front-right, right: the minimum of
        the frontal sonar pairs in :data:`VIRTUAL_SENSOR_SONARS`
4-19    sonars 0-15, facing :data:`SONAR_ANGLES` (degrees, 0 ahead,
        positive to the left): 0-7 the front arc from left to right, 8-15 the
        back arc from right to left
20      measured linear speed (forward velocity of the chassis)
21      measured angular speed (yaw rate of the chassis)
======  ======================================================================

Each sonar measures from its mount on the chassis edge. The episode terminates
when the robot touches a wall (with ``terminate_on_collision``; ``info["collision"]``
reports it either way) and truncates after ``max_steps`` steps. ``info["wall_in_range"]``
says whether the followed wall is within :data:`WALL_BAND` of ``wall_distance`` (between
0.25 and 0.75 m at the default 0.5 m: the wall term of the satisfaction is above 0.5),
and ``info["position"]`` is the robot's (x, y) in m. The reward is
:meth:`PioneerEnv.satisfaction`.

For the Multilevel Darwinist Brain: the world model maps
``world_model_perception(obs)`` (the 4 virtual sensors) and
``pbga_torch.mdb.body.action_to_unit(action)`` (linear, angular speed command; the measured speeds
are ``obs[SPEEDS]``) to the next ``world_model_perception``; the satisfaction
model predicts :func:`satisfaction`. Every one of these lies in [0, 1].

``reset(options=...)`` accepts ``"pose": (x, y, yaw)`` to place the robot instead
of sampling a pose in free space.
"""

import gymnasium as gym
import numpy as np
from numpy.typing import ArrayLike

from pbga_torch.core.checks import Flag, OneOf, Real
from pbga_torch.envs.mujoco_model import RobotEnv, rangefinder_distances, unit_interval

__all__ = [
    "ANGULAR_SPEED",
    "FRONT_LEFT",
    "FRONT_RIGHT",
    "LEFT",
    "LINEAR_SPEED",
    "MAX_ANGULAR_SPEED",
    "MAX_LINEAR_SPEED",
    "RIGHT",
    "SONARS",
    "SONAR_ANGLES",
    "SONAR_MAX_RANGE",
    "SPEEDS",
    "VIRTUAL_SENSORS",
    "VIRTUAL_SENSOR_SONARS",
    "WALL_BAND",
    "WORLD_MODEL_PERCEPTION",
    "PioneerEnv",
    "hand_controller",
    "satisfaction",
    "world_model_perception",
]

LEFT, FRONT_LEFT, FRONT_RIGHT, RIGHT = 0, 1, 2, 3
VIRTUAL_SENSORS = slice(0, 4)
WORLD_MODEL_PERCEPTION = VIRTUAL_SENSORS
SONARS = slice(4, 20)
LINEAR_SPEED = 20
ANGULAR_SPEED = 21
SPEEDS = slice(20, 22)

SONAR_ANGLES = (90, 50, 30, 10, -10, -30, -50, -90, -90, -130, -150, -170, 170, 150, 130, 90)
VIRTUAL_SENSOR_SONARS = ((0, 1), (2, 3), (4, 5), (6, 7))
SONAR_MAX_RANGE = 3.0
MAX_LINEAR_SPEED = 0.5
MAX_ANGULAR_SPEED = 1.5

_SETTLE_STEPS = 25
_ROBOT_CLEARANCE = 0.4


#: The side of the wall to follow.
SIDES = OneOf(("right", "left"))
#: ``info["wall_in_range"]``: the followed wall within this fraction of ``wall_distance``.
WALL_BAND = 0.5


def world_model_perception(obs: ArrayLike) -> ArrayLike:
    """The 4 virtual sensors of observations, shape (..., 4)."""
    return obs[..., WORLD_MODEL_PERCEPTION]


def satisfaction(obs: ArrayLike, wall_distance: float = 0.5, side: str = "right") -> np.ndarray:
    """Wall-following satisfaction in [0, 1]: wall (clear + forward) / 2, of three terms.

    - wall: 1 - |d - wall_distance| / wall_distance (clipped at 0), with d (m) the
      ``side`` virtual sensor's range;
    - clear: front range (min of front-left, front-right) / (2 wall_distance), at most 1;
    - forward: linear speed as a fraction of the maximum forward speed (0 backward).

    The wall term gates the others: without the followed wall in range nothing satisfies,
    so driving or spinning in open space earns 0.

    ``obs`` is an array of shape (..., 22); ``side`` is "right" or "left".
    """
    side = SIDES.check("side", side)
    obs = np.asarray(obs, dtype=np.float64)
    side_range = obs[..., RIGHT if side == "right" else LEFT] * SONAR_MAX_RANGE
    front_range = np.minimum(obs[..., FRONT_LEFT], obs[..., FRONT_RIGHT]) * SONAR_MAX_RANGE
    wall = np.clip(1 - np.abs(side_range - wall_distance) / wall_distance, 0.0, 1.0)
    clear = np.clip(front_range / (2 * wall_distance), 0.0, 1.0)
    forward = np.clip(2 * obs[..., LINEAR_SPEED] - 1, 0.0, 1.0)
    return wall * (clear + forward) / 2


def hand_controller(
    observation: np.ndarray,
    wall_distance: float = 0.5,
    side: str = "right",
    gain: float = 2.0,
    search: float = 2.0,
    brake: float = 2.0,
) -> np.ndarray:
    """A reactive wall follower, no learning: the action (linear, angular) ``[2]`` (float64)
    for one observation ``[22]``, keeping the ``side`` wall at ``wall_distance`` m.

    - follow: steer to bring the side virtual sensor's range d (m) to ``wall_distance``,
      clip(``gain`` (d - wall_distance) / wall_distance, -1, 1) of the angular speed that
      turns towards the wall (away from it when negative); 0 while d > ``search``
      wall_distance (no wall to follow yet: drive straight until one is met);
    - blocked: 0 while the front range (min of front-left, front-right) is at least
      ``brake`` wall_distance, rising linearly to 1 at wall_distance / 2;
    - linear = 1 - blocked and angular = (1 - blocked) follow + blocked (away from the
      wall), so the robot slows down and turns in place when the front closes in.

    The defaults are tuned on training episodes (``benchmarks/hand_controller_tuning.py``;
    see docs/experiments/mdb_sensing.md).
    """
    side = SIDES.check("side", side)
    obs = np.asarray(observation, dtype=np.float64)
    towards_wall = -1.0 if side == "right" else 1.0  # the sign of an angular speed that turns to the wall
    wall = obs[RIGHT if side == "right" else LEFT] * SONAR_MAX_RANGE
    front = min(obs[FRONT_LEFT], obs[FRONT_RIGHT]) * SONAR_MAX_RANGE
    follow = 0.0 if wall > search * wall_distance else np.clip(gain * (wall - wall_distance) / wall_distance, -1.0, 1.0)
    blocked = np.clip((brake * wall_distance - front) / ((brake - 0.5) * wall_distance), 0.0, 1.0)
    return np.array([1 - blocked, towards_wall * ((1 - blocked) * follow - blocked)])


class PioneerEnv(RobotEnv):
    """Pioneer 2 with a 16-sonar ring in an L-shaped room (one inner corner).

    Args:
        period, max_steps, timestep, render_mode: as for :class:`RobotEnv`.
        wall_distance: side distance (m) to keep from the wall, in (0, 1.5].
        follow_side: "right" or "left", the side that keeps the wall.
        terminate_on_collision: end the episode when the robot touches a wall.
    """

    def __init__(
        self,
        period: float = 0.25,
        max_steps: int = 1000,
        wall_distance: float = 0.5,
        follow_side: str = "right",
        terminate_on_collision: bool = True,
        timestep: float | None = None,
        render_mode: str | None = None,
    ):
        super().__init__("pioneer.xml", period, max_steps, render_mode, timestep=timestep)
        self.wall_distance = Real(0.0, SONAR_MAX_RANGE / 2, low_open=True).check("wall_distance", wall_distance)
        self.follow_side = SIDES.check("follow_side", follow_side)
        self.terminate_on_collision = Flag().check("terminate_on_collision", terminate_on_collision)

        model = self.sim.model
        self.wheel_radius = float(model.geom("wheel_left").size[0])
        self.wheel_track = float(model.body("wheel_left").pos[1] - model.body("wheel_right").pos[1])
        self._sonars = self.sim.sensor_indices([f"sonar_{i}" for i in range(len(SONAR_ANGLES))])
        self._linear_velocity = model.sensor("linear_velocity").adr[0]  # velocimeter x
        self._yaw_rate = model.sensor("angular_velocity").adr[0] + 2  # gyro z
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.observation_space = gym.spaces.Box(0.0, 1.0, (22,), np.float32)

    def satisfaction(self, obs: ArrayLike) -> np.ndarray:
        """:func:`satisfaction` with this environment's wall distance and side."""
        return satisfaction(obs, self.wall_distance, self.follow_side)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        x, y, yaw = self.start_pose(options or {}, _ROBOT_CLEARANCE)
        self.settle(x, y, self.wheel_radius, yaw, _SETTLE_STEPS)
        return self._observe()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        linear, angular = np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[:2], -1.0, 1.0)
        speed = linear * MAX_LINEAR_SPEED
        turn = angular * MAX_ANGULAR_SPEED * self.wheel_track / 2
        wheels = np.array([speed - turn, speed + turn]) / self.wheel_radius
        self.sim.hold(wheels, self.substeps)
        self._steps += 1
        obs, info = self._observe()
        info["fault"] = self.physics_fault()
        terminated = (self.terminate_on_collision and info["collision"]) or info["fault"] is not None
        return obs, float(self.satisfaction(obs)), terminated, self._steps >= self.max_steps, info

    def _observe(self) -> tuple[np.ndarray, dict]:
        readings = self.sim.data.sensordata
        sonars = rangefinder_distances(readings[self._sonars], SONAR_MAX_RANGE) / SONAR_MAX_RANGE
        virtual = [min(sonars[a], sonars[b]) for a, b in VIRTUAL_SENSOR_SONARS]
        speeds = [
            unit_interval(readings[self._linear_velocity], -MAX_LINEAR_SPEED, MAX_LINEAR_SPEED),
            unit_interval(readings[self._yaw_rate], -MAX_ANGULAR_SPEED, MAX_ANGULAR_SPEED),
        ]
        obs = np.concatenate([virtual, sonars, speeds]).astype(np.float32)
        side_range = virtual[RIGHT if self.follow_side == "right" else LEFT] * SONAR_MAX_RANGE
        in_range = abs(side_range - self.wall_distance) <= WALL_BAND * self.wall_distance
        x, y, _ = self.sim.pose()
        return obs, {"collision": self.sim.touching_boxes(), "wall_in_range": bool(in_range), "position": (x, y)}
