"""Hermes II hexapod: walk to an objective (beacon) by steering a tripod gait.

A central pattern generator (:func:`tripod_gait`) sets the 12 position
actuators every physics step (10 ms, `timestep` to change it); the agent only
chooses how much to turn.

Action: ``Box(-1, 1, (1,))``, the amount of turn held for one interaction period
(``period`` s): 0 walks straight, +1 turns in place to the left
(counter-clockwise seen from above), -1 to the right, values between curve.

Observation: ``Box(0, 1, (11,), float32)``

====  ==========================================================================
0     distance to the objective / arena diagonal (:attr:`HermesEnv.max_distance`)
1     angle to the objective, (angle + pi) / (2 pi): 0.5 straight ahead, above
      0.5 to the left
2-7   IR range / :data:`IR_MAX_RANGE`, legs front-left, middle-left, rear-left,
      front-right, middle-right, rear-right (1.0: nothing within range): the
      nearest of ``ir_samples`` readings spread over the interaction period
8-10  virtual IR sensors left, front, right: the minimum of the front-left and
      middle-left readings, of the two front ones, of the front-right and
      middle-right ones (:data:`VIRTUAL_IR`)
====  ==========================================================================

The IR sensors sit on the legs, which swing with the gait, so one reading sees an
obstacle or misses it by the gait's phase: nearing a box, the front reading at each
period's end can alternate between nothing in range and the box. ``ir_samples=n``
keeps the nearest range of n readings spread over each period, as a sensor that holds
its nearest reading until it is read: the default, 8 (one every 62.5 ms at the 0.5 s
period), holds what the legs sweep past; 1 reads once, at the period's end (the paper's
sensing). With held readings, world models predict the virtual IR sensors near obstacles
(see docs/experiments/mdb_diagnoses.md and docs/experiments/mdb_sensing.md).

The arena has three box obstacles (``obstacles=False`` removes them, leaving an open
arena where the objective is always reached by turning and walking).

Distance and angle come from a virtual sensor with Gaussian noise
(``distance_noise`` m, ``angle_noise`` rad standard deviations); ``info`` holds the
noise-free ``distance`` (m), ``angle`` (rad in [-pi, pi), positive to the left),
``position`` (x, y m), ``reached`` (distance within ``reach_radius``) and ``collision`` (a robot geom, leg or
foot or torso, touching a wall or an obstacle). The episode terminates when the
objective is reached or, with ``terminate_on_collision``, when the robot touches a
wall or an obstacle, and truncates after ``max_steps`` steps. The reward is
:func:`satisfaction`.

For the Multilevel Darwinist Brain, two tasks:

- the paper's: the world model maps ``world_model_perception(obs)`` (distance, angle,
  :data:`WORLD_MODEL_PERCEPTION`) and ``pbga_torch.mdb.body.action_to_unit(turn)`` to the next
  ``world_model_perception``; the satisfaction is :func:`satisfaction`;
- with obstacles: the perception adds the virtual IR sensors
  (:data:`OBSTACLE_PERCEPTION`: distance, angle, left, front, right), and the
  satisfaction, :func:`obstacle_satisfaction`, falls to 0 as the robot walks into an
  obstacle (its front virtual IR sensor nears one).

Every one of these lies in [0, 1].

``reset(options=...)`` accepts ``"pose": (x, y, yaw)`` and ``"objective": (x, y)``
to place the robot and the beacon instead of sampling them.
"""

import gymnasium as gym
import numpy as np
from numpy.typing import ArrayLike

from pbga_torch.core.checks import Flag, Integer, OneOf, Real
from pbga_torch.envs.mujoco_model import RobotEnv, rangefinder_distances, unit_interval, wrap_angle

__all__ = [
    "ANGLE",
    "CLEARANCE",
    "CLEARANCE_SENSORS",
    "DISTANCE",
    "FRONT_IR",
    "IR_MAX_RANGE",
    "IR_SENSORS",
    "LEFT_IR",
    "LEGS",
    "OBSTACLES",
    "OBSTACLE_PERCEPTION",
    "RIGHT_IR",
    "VIRTUAL_IR",
    "WORLD_MODEL_PERCEPTION",
    "HermesEnv",
    "hand_controller",
    "obstacle_satisfaction",
    "satisfaction",
    "tripod_gait",
    "world_model_perception",
]

DISTANCE = 0
ANGLE = 1
WORLD_MODEL_PERCEPTION = slice(0, 2)
IR_SENSORS = slice(2, 8)
VIRTUAL_IR = slice(8, 11)
LEFT_IR, FRONT_IR, RIGHT_IR = 8, 9, 10
OBSTACLE_PERCEPTION = (DISTANCE, ANGLE, LEFT_IR, FRONT_IR, RIGHT_IR)
#: Obstacle geoms of ``hermes.xml`` (``HermesEnv(obstacles=False)`` removes them).
OBSTACLES = ("obstacle_0", "obstacle_1", "obstacle_2")
#: :func:`obstacle_satisfaction` is cut below this virtual IR reading (0.15 m).
CLEARANCE = 0.3
#: The readings :func:`obstacle_satisfaction`'s clearance can look at.
CLEARANCE_SENSORS = OneOf(("front", "nearest"))

LEGS = ("fl", "ml", "rl", "fr", "mr", "rr")
IR_MAX_RANGE = 0.5
GAIT_FREQUENCY = 1.5
SWING_AMPLITUDE = 0.35
LIFT_AMPLITUDE = 0.3

_TRIPOD = np.array([0, 1, 0, 1, 0, 1])
_LEFT_LEGS = np.array([True, True, True, False, False, False])
_START_HEIGHT = 0.085
_SETTLE_STEPS = 50
_ROBOT_CLEARANCE = 0.25
_OBJECTIVE_CLEARANCE = 0.1
_MIN_START_SEPARATION = 0.3


def tripod_gait(turn: float, times: np.ndarray) -> np.ndarray:
    """Actuator targets (rad), shape (len(times), 12), of the tripod gait at ``times`` (s).

    Columns alternate swing and lift per leg, in :data:`LEGS` order. Legs
    front-left, rear-left and middle-right move together, half a cycle apart
    from the other three. Each foot is lifted during the half cycle in which its
    swing target rises, so with a positive stride it steps forward through the
    air and pushes back on the ground. ``turn`` scales the stride of each side:
    left legs by clip(1 - 2 turn, -1, 1), right legs by clip(1 + 2 turn, -1, 1);
    a negative stride walks that side backward.
    """
    stride = np.where(_LEFT_LEGS, np.clip(1 - 2 * turn, -1, 1), np.clip(1 + 2 * turn, -1, 1))
    phase = 2 * np.pi * GAIT_FREQUENCY * np.asarray(times)[:, None] + np.pi * _TRIPOD
    targets = np.empty((phase.shape[0], 2 * len(LEGS)))
    targets[:, 0::2] = SWING_AMPLITUDE * stride * np.sin(phase)
    targets[:, 1::2] = LIFT_AMPLITUDE * np.maximum(np.cos(phase), 0.0)
    return targets


def world_model_perception(obs: ArrayLike) -> ArrayLike:
    """The (distance, angle) part of observations, shape (..., 2)."""
    return obs[..., WORLD_MODEL_PERCEPTION]


def satisfaction(obs: ArrayLike) -> ArrayLike:
    """Closeness to the objective in [0, 1]: (1 - distance) * (1 - |angle| / (2 pi)).

    1 on the objective facing it, half of the closeness when facing away, 0 at the
    arena diagonal. ``obs`` has shape (..., 11); works on numpy arrays and tensors.
    """
    facing = 1 - abs(2 * obs[..., ANGLE] - 1)
    return (1 - obs[..., DISTANCE]) * (0.5 + 0.5 * facing)


def obstacle_satisfaction(obs: ArrayLike, reached: float | None = None, clearance: str = "front") -> ArrayLike:
    """:func:`satisfaction` times the clearance: a virtual IR reading over
    :data:`CLEARANCE`, at most 1, so it falls linearly to 0 from 0.15 m to touching.
    ``obs`` has shape (..., 11); numpy arrays or tensors (the result is a numpy array
    with ``reached``).

    ``clearance`` (:data:`CLEARANCE_SENSORS`): which reading, ``"front"`` (the default) the
    front virtual IR sensor's, what the robot walks into, so that arriving beside a wall or
    a box is not punished; ``"nearest"`` the nearest of the three (left, front, right).

    ``reached``: a distance reading at or below which the satisfaction is 1, the objective
    reached (:attr:`HermesEnv.reach_radius` over :attr:`HermesEnv.max_distance`, 0.2 /
    3.394 = 0.0589 in the default arena); None (the default): no step at the objective,
    where :func:`satisfaction` reaches 0.94 at the reach radius.
    """
    clearance = CLEARANCE_SENSORS.check("clearance", clearance)
    if clearance == "front":
        seen = obs[..., FRONT_IR]
    else:
        seen = np.minimum(np.minimum(obs[..., LEFT_IR], obs[..., FRONT_IR]), obs[..., RIGHT_IR])
    value = satisfaction(obs) * np.clip(seen / CLEARANCE, 0.0, 1.0)
    return value if reached is None else np.where(obs[..., DISTANCE] <= reached, 1.0, value)


def hand_controller(
    observation: np.ndarray, full_turn: float = np.pi / 4, alert: float = 1.0, side_guard: float = 1.0
) -> np.ndarray:
    """A reactive rule, no learning: the turn ``[1]`` (float64) for one observation ``[11]``.

    With proximity p = clip((``alert`` - IR reading) / ``alert``, 0, 1) (0: nothing nearer
    than ``alert`` of the range, 1: touching), a side's proximity that of its virtual IR
    sensor (the largest of its front and middle legs'), and front that of the front one
    (the largest of the two front legs'); it reads nothing but the angle and the virtual
    IR sensors, so it can also be rolled through a world model of the obstacle task's
    perception:

    - towards: the objective's angle / ``full_turn`` (rad), clipped to [-1, 1], times
      1 - ``side_guard`` times the proximity of the side it turns to, at least 0 (no
      turning into what is beside the robot);
    - away: +1 (left) if the right side is the closer one, -1 if the left one is (the
      objective's side on a tie);
    - turn = (1 - front) towards + front away, so what is ahead wins the closer it is.

    The defaults are tuned on training episodes (``benchmarks/hand_controller_tuning.py``;
    see docs/experiments/mdb_sensing.md).
    """
    angle = 2 * np.pi * float(observation[ANGLE]) - np.pi
    readings = np.asarray(observation[VIRTUAL_IR], dtype=np.float64)
    left, front, right = np.clip((alert - readings) / alert, 0.0, 1.0)
    towards = np.clip(angle / full_turn, -1.0, 1.0)
    towards *= max(0.0, 1 - side_guard * (left if towards > 0 else right))
    away = np.sign(right - left) or np.sign(angle) or 1.0
    return np.array([(1 - front) * towards + front * away])


class HermesEnv(RobotEnv):
    """Hermes II hexapod in a walled arena with three box obstacles and a beacon.

    Args:
        period, max_steps, timestep, render_mode: as for :class:`RobotEnv`.
        distance_noise: standard deviation (m) of the distance reading, in [0, 1].
        angle_noise: standard deviation (rad) of the angle reading, in [0, pi].
        reach_radius: distance (m) from the torso centre to the beacon that counts
            as reaching it, in (0, 1].
        terminate_on_collision: end the episode when the robot touches a wall or an
            obstacle.
        obstacles: the three box obstacles are in the arena (False: an open arena).
        ir_samples: IR readings spread over each interaction period, of which the
            observation keeps the nearest range per sensor (>= 1; 1: the reading at
            the period's end).
    """

    def __init__(
        self,
        period: float = 0.5,
        max_steps: int = 400,
        distance_noise: float = 0.0,
        angle_noise: float = 0.0,
        reach_radius: float = 0.2,
        terminate_on_collision: bool = True,
        obstacles: bool = True,
        ir_samples: int = 8,
        timestep: float | None = None,
        render_mode: str | None = None,
    ):
        self.obstacles = Flag().check("obstacles", obstacles)
        self.ir_samples = Integer(low=1).check("ir_samples", ir_samples)
        super().__init__(
            "hermes.xml", period, max_steps, render_mode, without=() if obstacles else OBSTACLES, timestep=timestep
        )
        self.distance_noise = Real(0.0, 1.0).check("distance_noise", distance_noise)
        self.angle_noise = Real(0.0, np.pi).check("angle_noise", angle_noise)
        self.reach_radius = Real(0.0, 1.0, low_open=True).check("reach_radius", reach_radius)
        self.terminate_on_collision = Flag().check("terminate_on_collision", terminate_on_collision)

        self.max_distance = float(2 * np.hypot(*self.sim.floor_half_size))
        self._ir = self.sim.sensor_indices([f"ir_{leg}" for leg in LEGS])
        self._objective_site = self.sim.model.site("objective").id
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.observation_space = gym.spaces.Box(0.0, 1.0, (11,), np.float32)
        self._gait_time = 0.0

    @property
    def objective(self) -> tuple[float, float]:
        """Beacon position (x, y) in m."""
        x, y = self.sim.model.site_pos[self._objective_site, :2]
        return float(x), float(y)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        options = options or {}
        x, y, yaw = self.start_pose(options, _ROBOT_CLEARANCE)
        goal = options["objective"] if "objective" in options else self._sample_objective(x, y)
        self.sim.model.site_pos[self._objective_site, :2] = goal
        self.settle(x, y, _START_HEIGHT, yaw, _SETTLE_STEPS)
        self._gait_time = 0.0
        return self._observe()

    def extra_state(self) -> dict[str, float]:
        return {"gait_time": self._gait_time}

    def set_extra_state(self, state: dict[str, float]) -> None:
        self._gait_time = float(state["gait_time"])

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        turn = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], -1.0, 1.0))
        times = self._gait_time + self.sim.timestep * np.arange(self.substeps)
        readings = self.sim.simulate(tripod_gait(turn, times), self.ir_samples)
        self._gait_time += self.sim.timestep * self.substeps
        self._steps += 1
        obs, info = self._observe(readings[:, self._ir])
        info["fault"] = self.physics_fault()
        collided = self.terminate_on_collision and info["collision"]
        terminated = info["reached"] or collided or info["fault"] is not None
        return obs, float(satisfaction(obs)), terminated, self._steps >= self.max_steps, info

    def _sample_objective(self, x: float, y: float) -> tuple[float, float]:
        for _ in range(1000):
            goal = self.sim.sample_free_point(self.np_random, _OBJECTIVE_CLEARANCE)
            if np.hypot(goal[0] - x, goal[1] - y) > self.reach_radius + _MIN_START_SEPARATION:
                return goal
        raise RuntimeError("no objective position far enough from the start")

    def _observe(self, ir_readings: np.ndarray | None = None) -> tuple[np.ndarray, dict]:
        """The observation and ``info`` now; the IR ranges the nearest of ``ir_readings``
        ``[samples, 6]`` (raw rangefinder readings), else of the current ones."""
        if ir_readings is None:
            ir_readings = self.sim.data.sensordata[None, self._ir]
        x, y, yaw = self.sim.pose()
        goal_x, goal_y = self.objective
        distance = float(np.hypot(goal_x - x, goal_y - y))
        angle = float(wrap_angle(np.arctan2(goal_y - y, goal_x - x) - yaw))
        sensed_distance = distance + self.np_random.normal(0.0, self.distance_noise)
        sensed_angle = wrap_angle(angle + self.np_random.normal(0.0, self.angle_noise))
        fl, ml, rl, fr, mr, rr = rangefinder_distances(ir_readings, IR_MAX_RANGE).min(0) / IR_MAX_RANGE
        obs = np.concatenate(
            [
                unit_interval([sensed_distance], 0.0, self.max_distance),
                unit_interval([sensed_angle], -np.pi, np.pi),
                [fl, ml, rl, fr, mr, rr],
                [min(fl, ml), min(fl, fr), min(fr, mr)],
            ]
        ).astype(np.float32)
        reached = distance <= self.reach_radius
        return obs, {
            "distance": distance,
            "angle": angle,
            "reached": reached,
            "collision": self.sim.touching_boxes(),
            "position": (x, y),
        }
