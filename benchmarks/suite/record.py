"""Record the suite's robot tasks (``kind: recorded`` in ``conf/task/``) into
``benchmarks/suite/data/<name>.npz``.

    python -m benchmarks.suite.record                      # every recorded task
    python -m benchmarks.suite.record hermes_hand          # one, by name

A pair is what the MDB stores (:meth:`pbga_torch.mdb.MDB.remember` without the change
targets): inputs ``[perception, unit action]``, target the next perception, continued
across the wrap of a circular entry (:meth:`pbga_torch.mdb.Body.continued`). The robot
runs its episodes one after the other (:class:`pbga_torch.mdb.Robot` resets an ended one);
a step the simulator refused (a fault or a bad reading) gives no pair. The training, the
validation and the test set are recorded from their own seeds, so the validation and
test episodes are held out.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import mujoco
import numpy as np
import torch
from omegaconf import OmegaConf

import pbga_torch
import pbga_torch.configs
import pbga_torch.envs  # registers the robots with gymnasium
from benchmarks.suite.tasks import CONF, DATA, RecordedTask, load_task_settings
from pbga_torch.mdb import Robot
from pbga_torch.mdb.body import action_to_unit
from pbga_torch.tasks.robot import RobotConfig
from pbga_torch.tasks.settings import checked

ROBOTS = Path(pbga_torch.configs.__file__).resolve().parent / "robot"


def robot_config(settings: RecordedTask) -> RobotConfig:
    """The ``pbga`` app's robot config named by the task, with the task's episode length."""
    path = ROBOTS / f"{settings.robot}.yaml"
    if not path.is_file():
        raise ValueError(
            f"task {settings.name}: robot {settings.robot!r} is not one of {sorted(ROBOTS.glob('*.yaml'))}"
        )
    # The robot's interpolations (${robot.env_kwargs.wall_distance}) resolve under "robot".
    node = OmegaConf.create({"robot": OmegaConf.load(path)}).robot
    node.env_kwargs.max_steps = settings.max_steps
    return checked(RobotConfig, node, "robot")


def record_pairs(settings: RecordedTask, seed: int, pairs: int) -> tuple[np.ndarray, np.ndarray, dict[str, int]]:
    """``pairs`` pairs of the task's robot and policy from ``seed``.

    Returns:
        inputs ``[pairs, n_perceptions + n_actions]``, targets ``[pairs, n_perceptions]``
        (float32), and counts of the episodes, collisions and refused steps.
    """
    config = robot_config(settings)
    env = config.make_env()
    body = config.body(env)
    robot = Robot(env, body, seed)
    generator = torch.Generator().manual_seed(seed)
    inputs, targets = [], []
    counts = {"episodes": 1, "collisions": 0, "refused_steps": 0}
    while len(inputs) < pairs:
        if settings.policy == "random":
            unit = torch.rand(body.n_actions, generator=generator, dtype=torch.float64).numpy()
        else:
            unit = action_to_unit(config.hand_controller(robot.observation))
        transition = robot.step(unit)
        counts["episodes"] += transition.episode_end
        if not transition.usable:
            counts["refused_steps"] += 1
            continue
        counts["collisions"] += transition.collision
        inputs.append(np.concatenate([transition.perception, transition.unit_action]))
        targets.append(body.continued(transition.perception, transition.next_perception))
    env.close()
    return np.asarray(inputs, dtype=np.float32), np.asarray(targets, dtype=np.float32), counts


def record(settings: RecordedTask) -> Path:
    """Record a task's training, validation and test sets into its data file; returns the path."""
    train_inputs, train_targets, train_counts = record_pairs(settings, settings.train_seed, settings.train_pairs)
    valid_inputs, valid_targets, valid_counts = record_pairs(settings, settings.valid_seed, settings.valid_pairs)
    test_inputs, test_targets, test_counts = record_pairs(settings, settings.test_seed, settings.test_pairs)
    config = robot_config(settings)
    meta = {
        "recording": settings.recording(),
        "perception_names": list(config.perception_names),
        "counts": {"train": train_counts, "valid": valid_counts, "test": test_counts},
        "versions": {"pbga_torch": pbga_torch.__version__, "mujoco": mujoco.__version__},
    }
    DATA.mkdir(exist_ok=True)
    np.savez_compressed(
        settings.path,
        train_inputs=train_inputs,
        train_targets=train_targets,
        valid_inputs=valid_inputs,
        valid_targets=valid_targets,
        test_inputs=test_inputs,
        test_targets=test_targets,
        meta=np.array(json.dumps(meta)),
    )
    return settings.path


def recorded_task_names() -> list[str]:
    """The names of the ``kind: recorded`` task files."""
    return sorted(p.stem for p in (CONF / "task").glob("*.yaml") if OmegaConf.load(p).get("kind") == "recorded")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("names", nargs="*", help="recorded tasks to record (default: all)")
    args = parser.parse_args(argv)
    names = args.names or recorded_task_names()
    for name in names:
        settings = load_task_settings(name)
        if not isinstance(settings, RecordedTask):
            parser.error(
                f"task {name} is not a recorded task (kind: recorded); recorded tasks: {recorded_task_names()}"
            )
        path = record(settings)
        print(f"{name}: {path} ({path.stat().st_size // 1024} KiB)")


if __name__ == "__main__":
    main()
