"""The events the evaluation counts, foreseen: a contact (a collision ends an episode as a
failure) and an arrival (reaching the objective ends it as a success).

Each event has its own **event memory** (:class:`EventMemory`): the (perception, unit
action) pairs of the steps on which it happened, and as many of the steps on which it did
not, kept apart so that the rare steps are never evicted by the common ones. An **event
model**, evolved by the PBGA like the world and internal models, maps
``(perception, unit action) [B, n_p + n_a]`` to the probability ``[B, 1]`` that the event
happens on that step (:func:`event_fitness`: its error weighs both kinds of steps alike).
Weighed alike, the two kinds stand as if they were equally common: :func:`calibrated`
turns the model's output back into a probability at the rate the event has happened
(:attr:`EventMemory.odds`). The strategies' rollouts then count each event as the
evaluation does, weighed by its probability (:func:`~pbga_torch.mdb.fitness.expected_score`).
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from typing import Any

import torch

from pbga_torch.core.engine import FitnessFunction
from pbga_torch.core.express import Phenotype


class Event(enum.StrEnum):
    """An event that ends an evaluation episode."""

    contact = "contact"  #: a collision: the episode fails, its remaining steps score 0
    arrival = "arrival"  #: the objective reached: its remaining steps score the satisfaction there


class EventMemory:
    """The steps of one event: up to ``capacity`` on which it happened (positives) and up
    to ``capacity`` on which it did not (negatives), each kept first in, first out.

    Args:
        capacity: pairs kept of each kind (>= 1).
        width: ``n_p + n_a``, the width of a (perception, unit action) pair.
        device, dtype: where and how the pairs are kept.
    """

    def __init__(self, capacity: int, width: int, device: torch.device, dtype: torch.dtype) -> None:
        if capacity < 1:
            raise ValueError(f"EventMemory.capacity must be >= 1, got {capacity}")
        self.capacity = capacity
        #: ``[<= capacity, width]`` the pairs on which the event happened
        self.positives = torch.empty(0, width, device=device, dtype=dtype)
        #: ``[<= capacity, width]`` the pairs on which it did not
        self.negatives = torch.empty(0, width, device=device, dtype=dtype)
        #: steps added, and of them those on which the event happened
        self.steps = 0
        self.happened = 0

    def add(self, pair: torch.Tensor, happened: bool) -> None:
        """Keep ``pair`` ``[width]`` among the positives or the negatives, the oldest of
        that kind forgotten when it is full."""
        self.steps += 1
        self.happened += happened
        kept = self.positives if happened else self.negatives
        kept = torch.cat([kept, pair.to(kept)[None]])[-self.capacity :]
        if happened:
            self.positives = kept
        else:
            self.negatives = kept

    @property
    def ready(self) -> bool:
        """It holds pairs of both kinds, so an event model can be evolved on it."""
        return len(self.positives) > 0 and len(self.negatives) > 0

    @property
    def odds(self) -> float:
        """The odds of the event over all the steps added: happened / did not happen."""
        return self.happened / max(self.steps - self.happened, 1)

    def state_dict(self) -> dict[str, Any]:
        return {
            "positives": self.positives.clone(),
            "negatives": self.negatives.clone(),
            "steps": self.steps,
            "happened": self.happened,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        width = self.positives.shape[1]
        for name in ("positives", "negatives"):
            pairs = state[name]
            if pairs.ndim != 2 or pairs.shape[1] != width or len(pairs) > self.capacity:
                raise ValueError(
                    f"the saved event memory's {name} are {list(pairs.shape)}, this brain keeps at most "
                    f"[{self.capacity}, {width}] (mdb.event_memory)"
                )
        self.positives = state["positives"].to(self.positives)
        self.negatives = state["negatives"].to(self.negatives)
        self.steps, self.happened = int(state["steps"]), int(state["happened"])


def calibrated(model: Callable[[torch.Tensor], torch.Tensor], odds: float) -> Callable[[torch.Tensor], torch.Tensor]:
    """``model`` (``[N, width] -> [N, 1]``, evolved by :func:`event_fitness` as if the
    event happened on half the steps) with its output's odds multiplied by ``odds``, the
    event's odds over the steps lived: the probability ``[N, 1]`` of the event there."""

    def probability(pair: torch.Tensor) -> torch.Tensor:
        p = model(pair)
        return p * odds / (p * odds + 1.0 - p)

    return probability


def event_fitness(memory: EventMemory) -> FitnessFunction:
    """An event model's fitness on ``memory``: its squared error ``[P, 1]`` on the
    positives (target 1) and on the negatives (target 0), each side's mean weighing half,
    so that a model that never predicts the rare event is not a good one.

    Raises:
        ValueError: when ``memory`` is not :attr:`EventMemory.ready`.
    """
    if not memory.ready:
        raise ValueError("an event model needs an event memory with steps on which the event happened and did not")
    positives, negatives = memory.positives, memory.negatives

    def fitness(phenotype: Phenotype, output_patterns: torch.Tensor) -> torch.Tensor:
        hit = (phenotype(positives)[:, :, 0] - 1.0).square().mean(1)  # [P]
        miss = phenotype(negatives)[:, :, 0].square().mean(1)
        return ((hit + miss) / 2)[:, None]

    return fitness
