"""Shared helpers for the MuJoCo robot environments.

Loads the MJCF files shipped in ``pbga_torch.robots``, advances the physics for
one interaction period, reads rangefinders and samples poses in free space.

Model conventions the helpers rely on: the floor plane's size is the arena's
free area, every other world geom is an axis-aligned box (wall or obstacle), and
the robot is the first body below the world, attached by a free joint.
"""

from collections.abc import Sequence
from importlib.resources import files
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from numpy.typing import ArrayLike

from pbga_torch.core.checks import Integer, Real

_SENSORS_OFF = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
_DIVERGENCE_WARNINGS = (
    int(mujoco.mjtWarning.mjWARN_BADQACC),
    int(mujoco.mjtWarning.mjWARN_BADQPOS),
    int(mujoco.mjtWarning.mjWARN_BADQVEL),
)
#: A joint speed (m/s or rad/s) past which the simulation is taken to have exploded.
EXPLODING_SPEED = 1e3


class RobotModel:
    """A MuJoCo model and its data, with the arena geometry extracted; the geoms named in
    ``without`` are removed from the model first, and ``timestep`` (s) replaces the model
    file's physics timestep when given."""

    def __init__(self, filename: str, without: Sequence[str] = (), timestep: float | None = None):
        xml = files("pbga_torch.robots").joinpath(filename).read_text(encoding="utf-8")
        if without:
            spec = mujoco.MjSpec.from_string(xml)
            for name in without:
                spec.delete(spec.geom(name))
            self.model = spec.compile()
        else:
            self.model = mujoco.MjModel.from_xml_string(xml)
        if timestep is not None:
            self.model.opt.timestep = timestep
        self.data = mujoco.MjData(self.model)
        self.model.opt.disableflags |= _SENSORS_OFF
        world = self.model.geom_bodyid == 0
        floor = world & (self.model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE)
        boxes = np.flatnonzero(world & ~floor)
        self.floor_half_size = self.model.geom_size[np.flatnonzero(floor)[0], :2].copy()
        self.box_geoms = boxes
        self.box_low = self.model.geom_pos[boxes, :2] - self.model.geom_size[boxes, :2]
        self.box_high = self.model.geom_pos[boxes, :2] + self.model.geom_size[boxes, :2]
        self.root_body = 1
        self.timestep = float(self.model.opt.timestep)

    def sensor_indices(self, names: list[str]) -> np.ndarray:
        """Indices into ``data.sensordata`` of the named one-value sensors."""
        return np.array([self.model.sensor(name).adr[0] for name in names])

    def place(self, x: float, y: float, z: float, yaw: float) -> None:
        """Reset the simulation with the robot's free joint at the given planar pose."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:7] = [x, y, z, np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
        mujoco.mj_forward(self.model, self.data)

    def simulate(self, controls: np.ndarray, samples: int = 1) -> np.ndarray:
        """Step once per row of ``controls`` ``[n, nu]`` and read the sensors ``samples``
        times on the way, evenly spaced, the last after the last step.

        Sensors are off during the steps in between (their readings would be discarded).

        Returns:
            ``[samples, nsensordata]`` the readings, oldest first; the data's
            ``sensordata`` holds the last.
        """
        ctrl = self.data.ctrl
        ends = np.linspace(0, len(controls), samples + 1).round().astype(int)[1:]
        readings = np.empty((samples, self.model.nsensordata))
        row = 0
        for sample, end in enumerate(ends):
            for control in controls[row:end]:
                ctrl[:] = control
                mujoco.mj_step(self.model, self.data)
            row = end
            self.refresh_sensors()
            readings[sample] = self.data.sensordata
        return readings

    def hold(self, control: np.ndarray, steps: int) -> None:
        """Step ``steps`` times with the constant ``control`` ``[nu]``, then :meth:`refresh_sensors`.

        The same states as :meth:`simulate` with ``steps`` equal rows, bit for bit, with
        the loop inside MuJoCo (one call, without the GIL).
        """
        self.data.ctrl[:] = control
        mujoco.mj_step(self.model, self.data, steps)
        self.refresh_sensors()

    def refresh_sensors(self) -> None:
        """Recompute everything derived from the current state, the sensors included."""
        self.model.opt.disableflags &= ~_SENSORS_OFF
        mujoco.mj_forward(self.model, self.data)
        self.model.opt.disableflags |= _SENSORS_OFF

    def pose(self) -> tuple[float, float, float]:
        """Planar pose (x m, y m, yaw rad) of the robot's root body."""
        x, y = self.data.xpos[self.root_body, :2]
        heading = self.data.xmat[self.root_body].reshape(3, 3)[:, 0]
        return float(x), float(y), float(np.arctan2(heading[1], heading[0]))

    def touching_boxes(self) -> bool:
        """Whether any current contact involves a wall or obstacle box."""
        geoms = self.data.contact.geom[: self.data.ncon]
        return bool(np.isin(geoms, self.box_geoms).any())

    def is_free(self, x: float, y: float, margin: float) -> bool:
        """Whether (x, y) lies on the floor and at least ``margin`` from every box."""
        if abs(x) > self.floor_half_size[0] - margin or abs(y) > self.floor_half_size[1] - margin:
            return False
        point = np.array([x, y])
        gap = np.maximum(self.box_low - point, 0.0) + np.maximum(point - self.box_high, 0.0)
        return bool(np.all(np.hypot(gap[:, 0], gap[:, 1]) >= margin))

    def sample_free_point(self, rng: np.random.Generator, margin: float) -> tuple[float, float]:
        """Uniform point on the floor at least ``margin`` from every box (rejection sampling)."""
        for _ in range(10_000):
            x, y = rng.uniform(-self.floor_half_size, self.floor_half_size)
            if self.is_free(x, y, margin):
                return float(x), float(y)
        raise RuntimeError(f"no free point with margin {margin} m in the arena")


def rangefinder_distances(readings: np.ndarray, max_range: float) -> np.ndarray:
    """Map raw rangefinder readings to [0, max_range] m; misses (-1) read ``max_range``."""
    return np.where((readings < 0.0) | (readings > max_range), max_range, readings)


def wrap_angle(angle: ArrayLike) -> np.ndarray:
    """Wrap angles to [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def unit_interval(value: ArrayLike, low: float, high: float) -> np.ndarray:
    """Affine map of [low, high] onto [0, 1], clipped."""
    return np.clip((np.asarray(value, dtype=np.float64) - low) / (high - low), 0.0, 1.0)


class RobotEnv(gym.Env):
    """A MuJoCo robot that holds each action for one interaction period.

    Args:
        model_file: its MJCF file in ``pbga_torch.robots``.
        period: interaction period in s, in [0.01, 10]; rounded to whole physics steps
            (``substeps``).
        max_steps: steps before truncation, in [1, 10**7].
        render_mode: only None (the environments do not render).
        without: geoms of the model file to leave out (an arena's optional obstacles).
        timestep: the physics timestep (s), in [0.0001, 0.05] and at most ``period``;
            None keeps the model file's.
    """

    metadata: ClassVar[dict[str, list[str]]] = {"render_modes": []}

    def __init__(
        self,
        model_file: str,
        period: float,
        max_steps: int,
        render_mode: str | None,
        without: Sequence[str] = (),
        timestep: float | None = None,
    ) -> None:
        self.period = Real(0.01, 10.0).check("period", period)
        self.max_steps = Integer(1, 10**7).check("max_steps", max_steps)
        if timestep is not None:
            Real(1e-4, min(0.05, self.period)).check("timestep", timestep)
        if render_mode is not None:
            raise ValueError(f"render_mode must be None (no rendering), got {render_mode!r}")
        self.render_mode = None
        self.sim = RobotModel(model_file, without, timestep)
        self.substeps = max(1, round(self.period / self.sim.timestep))
        self._steps = 0
        self._warnings = 0  # MuJoCo divergence warnings seen (see physics_fault)

    def physics_fault(self) -> str | None:
        """Why the simulation can no longer be trusted, or None: a NaN or infinite state,
        a state exploding past :data:`EXPLODING_SPEED`, MuJoCo's own divergence warnings
        (it resets the data when the accelerations blow up) since the last check, or the
        robot flipped over. An environment reports it as ``info["fault"]`` and ends the
        episode."""
        data = self.sim.data
        if not (np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()):
            return "simulator: NaN or infinite state"
        if np.abs(data.qvel).max(initial=0.0) > EXPLODING_SPEED:
            return f"simulator: exploding state (|qvel| > {EXPLODING_SPEED:g})"
        warnings = sum(int(data.warning[w].number) for w in _DIVERGENCE_WARNINGS)
        diverged, self._warnings = warnings > self._warnings, warnings
        if diverged:
            return "simulator: MuJoCo warned of divergence (bad qacc, qpos or qvel)"
        if data.xmat[self.sim.root_body, 8] < 0.0:
            return "simulator: the robot flipped over"
        return None

    def get_state(self) -> dict[str, Any]:
        """Everything the next steps depend on, to resume an episode exactly: MuJoCo's
        integration state (time, positions, velocities, actuator and control values,
        solver warm start), the model's site positions (where the objective was placed),
        the step count, the environment's random generator and :meth:`extra_state`."""
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        physics = np.empty(mujoco.mj_stateSize(self.sim.model, spec))
        mujoco.mj_getState(self.sim.model, self.sim.data, physics, spec)
        return {
            "physics": physics,
            "site_pos": self.sim.model.site_pos.copy(),
            "steps": self._steps,
            "warnings": self._warnings,
            "np_random": self.np_random.bit_generator.state,
            **self.extra_state(),
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`get_state` returned (on an environment built with the same
        arguments)."""
        mujoco.mj_setState(self.sim.model, self.sim.data, state["physics"], mujoco.mjtState.mjSTATE_INTEGRATION)
        self.sim.model.site_pos[:] = state["site_pos"]
        self._steps = int(state["steps"])
        self._warnings = int(state["warnings"])
        self.np_random.bit_generator.state = state["np_random"]
        self.set_extra_state(state)
        self.sim.refresh_sensors()

    def extra_state(self) -> dict[str, Any]:
        """A subclass's own state for :meth:`get_state` (none here)."""
        return {}

    def set_extra_state(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`extra_state` returned."""

    def start_pose(self, options: dict, clearance: float) -> tuple[float, float, float]:
        """``options["pose"]`` (x, y, yaw) if given, else a random pose at least
        ``clearance`` m from walls and obstacles (from ``self.np_random``)."""
        if "pose" in options:
            x, y, yaw = options["pose"]
            return x, y, yaw
        x, y = self.sim.sample_free_point(self.np_random, clearance)
        return x, y, self.np_random.uniform(-np.pi, np.pi)

    def settle(self, x: float, y: float, z: float, yaw: float, physics_steps: int) -> None:
        """Place the robot, let it settle with zero controls, and restart the step count."""
        self.sim.place(x, y, z, yaw)
        self.sim.hold(np.zeros(self.sim.model.nu), physics_steps)
        self._steps = 0
        self._warnings = sum(int(self.sim.data.warning[w].number) for w in _DIVERGENCE_WARNINGS)
