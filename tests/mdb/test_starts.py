"""The start perceptions of the strategies' rollouts."""

from __future__ import annotations

import numpy as np
import torch

from pbga_torch.mdb import Body, MDBConfig
from pbga_torch.mdb.starts import start_perceptions

# perception (distance, ir): the second entry a range reading
BODY = Body((0, 1), 1, lambda obs: obs[..., 0], proximity=(1,))


def remembered() -> torch.Tensor:
    """100 perceptions, 5 of them near something (reading 0.1)."""
    memory = torch.full((100, 2), 0.9)
    memory[:, 0] = torch.linspace(0, 1, 100)
    memory[::20, 1] = 0.1
    return memory


def test_the_near_perceptions_are_oversampled_and_the_current_one_comes_first():
    config = MDBConfig(start_perceptions=17, near_starts=0.5, near_reading=0.3, current_start=True)
    starts = start_perceptions(remembered(), BODY, config, torch.Generator().manual_seed(0), np.array([0.4, 0.6]))
    assert starts.shape == (17, 2)
    torch.testing.assert_close(starts[0], torch.tensor([0.4, 0.6]))
    assert int((starts[1:, 1] < 0.3).sum()) >= 8  # of 16 draws, 5% of the memory


def test_without_near_starts_or_the_current_perception_the_draw_is_uniform():
    config = MDBConfig(start_perceptions=16, near_starts=0.0, current_start=False)
    generator = torch.Generator().manual_seed(0)
    starts = start_perceptions(remembered(), BODY, config, generator, np.array([0.4, 0.6]))
    picks = torch.randint(100, (16,), generator=torch.Generator().manual_seed(0))
    assert torch.equal(starts, remembered()[picks])


def test_a_memory_with_nothing_near_is_drawn_from_uniformly():
    far = remembered()
    far[:, 1] = 0.9
    config = MDBConfig(start_perceptions=16, near_starts=0.5, current_start=False)
    starts = start_perceptions(far, BODY, config, torch.Generator().manual_seed(0))
    picks = torch.randint(100, (16,), generator=torch.Generator().manual_seed(0))
    assert torch.equal(starts, far[picks])
