"""The fitness functions the MDB scores its evolutions by, beyond the memory's one-step
errors: world models over several steps of their own predictions
(:func:`multi_step_fitness`) and strategies by the satisfaction their rollouts through the
world models earn (:func:`strategy_fitness`), the events the evaluation counts included
(:func:`expected_score`)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import torch

from pbga_torch.core.engine import FitnessFunction
from pbga_torch.core.express import Phenotype
from pbga_torch.core.memory import ShortTermMemory
from pbga_torch.core.world_model import changed
from pbga_torch.mdb.body import Body
from pbga_torch.mdb.config import Scorer
from pbga_torch.mdb.strategy import unit_actions

#: ``perceptions [N, n_p] -> unit actions [N, n_a]``.
BatchPolicy = Callable[[torch.Tensor], torch.Tensor]
#: ``(perception, unit action) [N, n_p + n_a] -> next perception [N, n_p]`` (or, for an
#: internal model, ``(next perception, unit action) -> satisfaction [N, 1]``).
Model = Callable[[torch.Tensor], torch.Tensor]
#: ``(predicted perceptions [N, n_p], unit actions [N, n_a]) -> satisfaction [N]``.
StepScore = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]


@dataclass(frozen=True)
class Foresight:
    """The events a rollout counts as the evaluation does (:mod:`~pbga_torch.mdb.events`).

    Attributes:
        episode_steps: the steps of the episode a rollout stands for (the evaluation's).
        contact: ``(perception, unit action) [N, n_p + n_a] -> [N, 1]`` the probability of
            a collision on that step, or None (none foreseen).
        arrival: the same for reaching the objective, or None.
    """

    episode_steps: int
    contact: Model | None = None
    arrival: Model | None = None


def multi_step_fitness(memory: ShortTermMemory, n_perceptions: int, steps: int) -> ShortTermMemory | FitnessFunction:
    """The world models' fitness over ``steps`` k steps of their own predictions, on a
    memory of changes (``MDBConfig.predict_change``): a function that gives each
    individual its mean squared error, per perception, over k steps of its predictions fed
    back, from every run of k consecutive pairs in ``memory`` (one that no reset or wrap
    breaks); the perceptions it does not model are taken from the record at each step,
    the actions as they were taken. ``memory`` itself (the one-step errors) with k = 1 or
    while it holds no such run."""
    k = steps
    if k == 1 or len(memory) < k:
        return memory
    n_p = n_perceptions
    order = torch.argsort(memory.added_at)
    inputs, targets = memory.inputs[order], memory.targets[order]
    perception, action = inputs[:, :n_p], inputs[:, n_p:]
    following = changed(perception, targets)  # [N, n_p] the next perceptions
    # pair t + 1 continues pair t: its perception is where pair t led
    links = (following[:-1] - perception[1:]).abs().amax(1) < 1e-5  # [N - 1]
    window = links.unfold(0, k - 1, 1).all(1)  # [N - k + 1] runs of k pairs
    starts = torch.nonzero(window).flatten()
    if len(starts) == 0:
        return memory
    runs = starts[:, None] + torch.arange(k, device=starts.device)  # [S, k]

    def fitness(phenotype: Phenotype, output_patterns: torch.Tensor) -> torch.Tensor:
        population = len(phenotype)
        state = perception[runs[:, 0]].expand(population, -1, -1)  # [P, S, n_p]
        modelled = output_patterns[:, None, :]
        total = torch.zeros(population, n_p, dtype=state.dtype, device=state.device)
        for t in range(k):
            x = torch.cat([state, action[runs[:, t]].expand(population, -1, -1)], 2)
            predicted = changed(state, phenotype(x)).clamp_(0.0, 1.0)
            truth = following[runs[:, t]]
            total += (predicted - truth).square().mean(1)
            state = torch.where(modelled, predicted, truth)
        return total / k

    return fitness


def calibrated_world(world_model: Model, gain: torch.Tensor) -> Model:
    """``world_model`` with each predicted change scaled by ``gain [n_p]`` (in [0, 1]):
    ``x [N, n_p + n_a] -> current + gain (predicted - current)`` ``[N, n_p]``, the current
    perceptions being the first ``n_p`` inputs."""
    n_p = len(gain)
    return lambda x: torch.lerp(x[:, :n_p], world_model(x), gain)


def step_score(scorer: Scorer, body: Body, obs_dim: int, internal_model: Model | None) -> StepScore:
    """What scores a predicted step: the body's satisfaction of the observation the
    predicted perception stands for, or with ``Scorer.internal_model`` ``internal_model``
    on ``(predicted perception, unit action)``."""
    if scorer == Scorer.internal_model:
        assert internal_model is not None, "Scorer.internal_model scores with an internal model"
        return lambda predicted, action: internal_model(torch.cat([predicted, action], 1))[:, 0]
    return lambda predicted, action: body.predicted_satisfaction(predicted, action, obs_dim)


def rollout_satisfaction(
    policy: BatchPolicy, starts: torch.Tensor, world_model: Model, score: StepScore, horizon: int
) -> torch.Tensor:
    """The satisfaction ``policy`` is predicted to earn from each of ``starts``
    ``[N, n_p]``, summed over ``horizon`` steps of ``world_model``, each step scored by
    ``score``; ``[N]``."""
    perception = starts
    total = torch.zeros(len(starts), dtype=starts.dtype, device=starts.device)
    for _ in range(horizon):
        action = policy(perception)
        predicted = world_model(torch.cat([perception, action], 1))  # [N, n_p]
        total += score(predicted, action)
        perception = predicted
    return total


def expected_score(
    policy: BatchPolicy, starts: torch.Tensor, world_model: Model, score: StepScore, horizon: int, foresight: Foresight
) -> torch.Tensor:
    """The mean score per step of an episode of ``foresight.episode_steps`` that
    ``policy`` is expected to earn from each of ``starts`` ``[N, n_p]``, as the evaluation
    scores it (:mod:`~pbga_torch.mdb.episodes`), over ``horizon`` steps of
    ``world_model``; ``[N]``.

    On step t the rollout goes on with the probability it has gone on so far (its
    survival). A contact there, with probability c, ends it and scores 0 for the rest; an
    arrival, with probability a (1 - c), ends it and scores that step's satisfaction for
    the rest (this step included); otherwise the step scores its satisfaction. After the
    horizon the rollout still going scores its last satisfaction for the rest of the
    episode, so a foreseen crash costs the whole rest of it.
    """
    steps = foresight.episode_steps
    perception = starts
    total = torch.zeros(len(starts), dtype=starts.dtype, device=starts.device)
    survival = torch.ones_like(total)
    satisfaction = total
    for t in range(horizon):
        action = policy(perception)
        pair = torch.cat([perception, action], 1)
        predicted = world_model(pair)  # [N, n_p]
        satisfaction = score(predicted, action)
        clear = 1.0 if foresight.contact is None else 1.0 - foresight.contact(pair)[:, 0]
        arrived = 0.0 if foresight.arrival is None else foresight.arrival(pair)[:, 0]
        rest = steps - t  # this step and those after it
        total += survival * clear * satisfaction * (arrived * rest + (1.0 - arrived))
        survival = survival * clear * (1.0 - arrived)
        perception = predicted
    total += survival * satisfaction * max(steps - horizon, 0)
    return total / max(steps, horizon)


def strategy_fitness(
    starts: torch.Tensor,
    n_actions: int,
    world_models: Sequence[Model],
    score: StepScore,
    horizon: int,
    foresight: Foresight | None = None,
    pessimism: float = 0.0,
) -> FitnessFunction:
    """The strategies' fitness: each candidate is rolled ``horizon`` steps through each of
    ``world_models`` from every one of ``starts`` ``[B, n_p]``, and scored there by the
    mean predicted satisfaction (:func:`rollout_satisfaction`), or with ``foresight`` by
    its expected score, the events counted (:func:`expected_score`). Its error, on each of
    the ``n_actions`` actions, is 1 - (the mean of its scores over the models - ``pessimism``
    times their standard deviation), so that a strategy cannot win on one model's mistake.

    Returns:
        ``fitness(phenotype, output_patterns) -> errors [P, n_actions]``.
    """

    # Inference mode skips autograd's bookkeeping on the rollouts' many small operations
    # (the errors it returns are only compared, never differentiated).
    @torch.inference_mode()
    def fitness(phenotype: Phenotype, output_patterns: torch.Tensor) -> torch.Tensor:
        population, batch = len(phenotype), starts.shape[0]

        def policy(perception: torch.Tensor) -> torch.Tensor:  # [P * B, n_p] -> [P * B, n_a]
            actions = unit_actions(phenotype(perception.reshape(population, batch, -1)), output_patterns)
            return actions.reshape(population * batch, -1)

        repeated = starts.repeat(population, 1)
        scores = []
        for world_model in world_models:
            if foresight is None:
                total = rollout_satisfaction(policy, repeated, world_model, score, horizon) / horizon
            else:
                total = expected_score(policy, repeated, world_model, score, horizon, foresight)
            scores.append(total.reshape(population, batch).mean(1))
        stacked = torch.stack(scores)  # [M, P]
        value = stacked.mean(0) - pessimism * stacked.std(0, correction=0)
        return (1.0 - value)[:, None].expand(population, n_actions)

    return fitness
