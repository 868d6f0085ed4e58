"""What one iteration of the Darwinist loop returns: what happened in the world
(:class:`Iteration`) and what its three evolutions ended with (:class:`Evolution`)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from pbga_torch.core.stats import GenerationStats
from pbga_torch.core.world_model import ChangeModel, WorldModel
from pbga_torch.mdb.body import Transition


@dataclass(frozen=True)
class Evolution:
    """What one iteration's three evolutions ended with.

    Attributes:
        world_model, internal_model, strategy: the last generation's stats of each engine.
        predicted_satisfaction: mean satisfaction the current strategy is predicted to reach
            over the horizon.
        model: the assembled world model the strategies were scored on.
        seconds: wall time of each part: ``"world_models"``, ``"internal_models"`` and
            ``"event_models"`` (their generations), ``"assembly"`` (of the world model and the strategies' fitness)
            and ``"strategies"`` (their generations, the rollouts included).
    """

    world_model: GenerationStats
    internal_model: GenerationStats
    strategy: GenerationStats
    predicted_satisfaction: float
    model: WorldModel | ChangeModel
    seconds: dict[str, float] = dataclasses.field(default_factory=dict)


@dataclass(frozen=True)
class Iteration:
    """One iteration of the loop.

    Attributes:
        index: iterations done, this one included.
        transitions: what happened in the world.
        evolution: the three evolutions' results.
        exploration: the chance of a random action it acted with.
        wall_time: seconds of wall-clock time it took (acting and evolving).
        evolution_time: of which evolving (all three evolutions).
        simulated_time: simulated seconds it covered.
    """

    index: int
    transitions: list[Transition]
    evolution: Evolution
    exploration: float
    wall_time: float
    evolution_time: float
    simulated_time: float

    @property
    def satisfaction(self) -> float:
        """Mean satisfaction of the usable transitions."""
        return float(np.mean([t.satisfaction for t in self.transitions if t.usable]))
