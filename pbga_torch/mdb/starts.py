"""The start perceptions of the strategies' rollouts: drawn from the short-term memory,
with the perceptions near something oversampled (few of the robot's steps are, and those
are where a strategy fails) and the robot's current perception among them."""

from __future__ import annotations

import numpy as np
import torch

from pbga_torch.mdb.body import Body
from pbga_torch.mdb.config import MDBConfig


def start_perceptions(
    remembered: torch.Tensor,
    body: Body,
    config: MDBConfig,
    generator: torch.Generator,
    current: np.ndarray | None = None,
) -> torch.Tensor:
    """``config.start_perceptions`` start perceptions ``[S, n_p]``: ``current`` ``[n_p]``
    first with ``config.current_start`` (when given), then draws from ``remembered``
    ``[N, n_p]`` (N >= 1) with replacement: a ``config.near_starts`` share of them among
    the perceptions with some ``body.proximity`` reading below ``config.near_reading``
    (while there are any), the others from all of them, all through ``generator``."""
    count = config.start_perceptions
    starts = []
    if config.current_start and current is not None:
        starts.append(torch.as_tensor(current, dtype=remembered.dtype, device=remembered.device)[None])
        count -= 1
    near = torch.zeros(len(remembered), dtype=torch.bool, device=remembered.device)
    if body.proximity and config.near_starts > 0:
        columns = [body.perception.index(i) for i in body.proximity]
        near = (remembered[:, columns] < config.near_reading).any(1)
    n_near = round(config.near_starts * count) if bool(near.any()) else 0
    uniform = torch.randint(len(remembered), (count - n_near,), generator=generator, device=remembered.device)
    starts.append(remembered[uniform])
    if n_near:
        candidates = remembered[near]
        picks = torch.randint(len(candidates), (n_near,), generator=generator, device=remembered.device)
        starts.append(candidates[picks])
    return torch.cat(starts)
