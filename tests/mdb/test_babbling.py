"""Motor babbling: random steps before the loop, remembered as the loop remembers them."""

from __future__ import annotations

import io
import logging

import torch

from pbga_torch.mdb.babbling import babble
from pbga_torch.mdb.body import Robot
from pbga_torch.mdb.events import Event
from pbga_torch.tracking.progress import Progress
from tests.mdb.test_brain import LINE_BODY, LineRobot, line_brain


def babbled(seed: int = 0, progress: Progress | None = None, **settings):
    brain, _ = line_brain(events=True, event_memory=20, babbling_steps=90, babbling_episode_steps=10, **settings)
    robot = Robot(LineRobot(), LINE_BODY, seed=seed + 1, episode_steps=brain.config.babbling_episode_steps)
    return brain, babble(brain, robot, torch.Generator().manual_seed(seed), progress)


def test_babbling_remembers_every_step_in_short_episodes_and_evolves_after_each():
    brain, lived = babbled()
    assert lived.steps == 90 and len(brain.memory) == len(brain.satisfaction_memory) == 90
    arrival = brain.event_memories[Event.arrival]
    assert arrival.steps == 90 and arrival.happened == lived.arrivals > 0
    assert lived.episodes >= 9  # at most 10 steps each, and an arrival ends one sooner
    assert brain.world_models.generation == lived.episodes * brain.config.generations_per_iteration
    assert brain.strategy is not None
    assert brain.iterations == 0 and brain.exploration == brain.config.exploration


def test_babbling_acts_at_random_through_its_generator():
    brain, _ = babbled()
    generator = torch.Generator().manual_seed(0)
    draws = torch.cat([torch.rand(1, generator=generator, dtype=torch.float64) for _ in range(90)])
    assert torch.allclose(brain.memory.inputs[:, 1].double(), draws, atol=1e-6)  # not a strategy's actions
    other, _ = babbled(seed=1)
    assert not torch.equal(other.memory.inputs, brain.memory.inputs)


def test_babbling_counts_its_steps_on_the_progress_with_what_it_lived(caplog):
    caplog.set_level(logging.INFO, logger="pbga_torch.progress")
    with Progress(90, "babbling line", "log", every=30, stream=io.StringIO()) as progress:
        _, lived = babbled(progress=progress)
    assert progress.done == 90
    lines = [r.getMessage() for r in caplog.records]
    assert [line.split()[2] for line in lines] == ["30/90", "60/90", "90/90"]
    assert lines[-1].endswith(f"episodes {lived.episodes} contacts {lived.contacts} arrivals {lived.arrivals}")
