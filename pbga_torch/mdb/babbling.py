"""Motor babbling: experience lived before the Darwinist loop, acted at random.

Before the first iteration, the robot acts ``MDBConfig.babbling_steps`` times with
random unit actions, in episodes of at most ``MDBConfig.babbling_episode_steps`` steps,
each from the environment's random reset pose. Every step is remembered as the loop
remembers it (:meth:`~pbga_torch.mdb.brain.MDB.remember`: the short-term memory, the
satisfaction memory and the event memories, which keep the rare contacts and arrivals),
and after every babbling episode the brain evolves once on what it holds
(:meth:`~pbga_torch.mdb.brain.MDB.evolve`), so that the loop's first iteration starts
from models of that experience. The actions are random, not a controller's: the brain is
shown no demonstration of the task.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from pbga_torch.mdb.body import Robot
from pbga_torch.mdb.brain import MDB
from pbga_torch.tracking.progress import Progress


@dataclass(frozen=True)
class Babbling:
    """What a babbling lived: its steps (simulator faults and bad readings included),
    episodes, contacts (collisions) and arrivals (the body's success on a step)."""

    steps: int
    episodes: int
    contacts: int
    arrivals: int


def babble(brain: MDB, robot: Robot, generator: torch.Generator, progress: Progress | None = None) -> Babbling:
    """Act ``brain.config.babbling_steps`` random unit actions (uniform in [0, 1], drawn
    through ``generator``) with ``robot``, whose episodes should end after at most
    ``babbling_episode_steps`` steps (:class:`~pbga_torch.mdb.body.Robot`'s
    ``episode_steps``); remember every transition and evolve the brain after each episode
    and after the last step. Leaves ``brain.iterations`` at 0, so the loop's exploration
    schedule is the same as without babbling. ``progress``, when given, counts the steps
    (its total should be ``babbling_steps``) with the contacts and arrivals so far.
    """
    steps = brain.config.babbling_steps
    episodes = contacts = arrivals = 0
    for step in range(steps):
        unit = torch.rand(brain.body.n_actions, generator=generator, dtype=torch.float64)
        transition = robot.step(unit.numpy())
        brain.remember(transition)
        contacts += transition.collision
        arrivals += transition.success
        if transition.episode_end or step == steps - 1:
            episodes += 1
            if len(brain.memory):  # empty only when every step so far was refused
                brain.evolve(robot.perception)
        if progress is not None:
            progress.update(f"episodes {episodes} contacts {contacts} arrivals {arrivals}")
    return Babbling(steps, episodes, contacts, arrivals)
