"""Several world models from one PBGA population, so that a strategy is judged by models
that may disagree rather than by one model's mistakes.

The first model of :func:`ranked_world_models` is the engine's own
:meth:`~pbga_torch.core.engine.PBGA.world_model` (the best expresser of each output so
far); the k-th after it takes each output from the individual of the current population
whose error on it ranks k-th among those that express it (k = 1 the runner-up). The strategies' fitness scores a
candidate through each of them and takes the mean minus a multiple of their spread
(:func:`~pbga_torch.mdb.fitness.strategy_fitness`).
"""

from __future__ import annotations

from pbga_torch.core.engine import PBGA
from pbga_torch.core.scaling import ScaledModel
from pbga_torch.core.world_model import ModuleNetwork, WorldModel


def ranked_world_models(engine: PBGA, count: int) -> list[WorldModel | ScaledModel]:
    """Up to ``count`` world models of ``engine``: its own :meth:`~pbga_torch.core.engine.PBGA.world_model`,
    then models from its current population (its :attr:`~pbga_torch.core.engine.PBGA.learned`
    individuals, their errors and output patterns): model k >= 1 takes each output from
    its k-th best expresser (0 the best), or its worst where fewer than k + 1 individuals
    express it. As many models as the output with the most expressers allows, at most
    ``count``; in the memory's units as the engine's own model.

    Raises:
        RuntimeError: before the engine's first step.
        ValueError: when ``count`` < 1 or some output is expressed by no individual.
    """
    if count < 1:
        raise ValueError(f"ranked_world_models needs count >= 1, got {count}")
    if engine.errors is None:
        raise RuntimeError("ranked_world_models needs errors: call step() first")
    population = engine.learned
    patterns = population.output_patterns()  # [P, n_outputs]
    expressers = patterns.sum(0)  # [n_outputs]
    missing = (expressers == 0).nonzero().squeeze(1).tolist()
    if missing:
        raise ValueError(f"no individual expresses output(s) {missing}; evolve longer or enlarge the population")
    order = engine.errors.masked_fill(~patterns, float("inf")).argsort(0)  # [P, n_outputs] best first
    models: list[WorldModel | ScaledModel] = [engine.world_model()]
    for rank in range(1, min(count, int(expressers.max()))):
        picks = [int(order[min(rank, int(n) - 1), k]) for k, n in enumerate(expressers.tolist())]
        covers: dict[int, list[int]] = {}
        for output, individual in enumerate(picks):
            covers.setdefault(individual, []).append(output)
        model = WorldModel([ModuleNetwork(population, i, outs) for i, outs in covers.items()], len(picks))
        models.append(model if engine.scaling is None else ScaledModel(model, engine.scaling))
    return models
