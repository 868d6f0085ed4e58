"""The fitness functions of the MDB's evolutions."""

from __future__ import annotations

import numpy as np
import torch

from pbga_torch.core.express import Phenotype
from pbga_torch.core.genome import Architecture, Population
from pbga_torch.mdb import MDBConfig
from pbga_torch.mdb.fitness import Foresight, calibrated_world, expected_score, strategy_fitness
from tests.mdb.test_brain import line_brain


def test_world_models_can_be_scored_over_several_steps_of_their_own_predictions():
    brain, robot = line_brain(predict_change=True)
    for _ in range(12):
        brain.iterate(robot)
    assert brain.world_model_fitness() is brain.memory  # world_model_steps=1: the one-step errors
    brain.config = MDBConfig(**{**brain.config.__dict__, "world_model_steps": 3})
    fitness = brain.world_model_fitness()
    # By hand: every run of 3 consecutive pairs (none across a reset), each individual's
    # own predictions fed back.
    order = brain.memory.added_at.argsort()
    inputs, targets = brain.memory.inputs[order], brain.memory.targets[order]
    following = inputs[:, :1] + 2 * targets - 1
    population = brain.world_models.population
    expected = []
    for individual in range(len(population)):
        phenotype = Phenotype(population[individual : individual + 1])
        errors = []
        for start in range(len(inputs) - 2):
            if not all(abs(float(following[start + t, 0] - inputs[start + t + 1, 0])) < 1e-5 for t in range(2)):
                continue
            position = inputs[start, :1]
            for t in range(3):
                x = torch.cat([position, inputs[start + t, 1:]])[None, None]
                position = (position + 2 * phenotype(x)[0, 0] - 1).clamp(0.0, 1.0)
                errors.append(float((position - following[start + t]).square()))
        expected.append(np.mean(errors))
    with torch.no_grad():
        got = fitness(Phenotype(population), population.output_patterns())
    modelled = population.output_patterns()[:, 0].numpy()  # the engine masks the others
    assert modelled.sum() > len(population) / 2
    np.testing.assert_allclose(got[modelled, 0].numpy(), np.array(expected)[modelled], rtol=1e-4)
    brain.iterate(robot)  # and the brain evolves on it
    assert brain.world_models.errors.shape == (len(population), 1)


def constant_world(perception: float):
    return lambda pair: torch.full((len(pair), 1), perception)


def test_an_expected_score_counts_a_contact_as_the_rest_of_the_episode_lost():
    starts = torch.full((3, 1), 0.5)
    policy = lambda perception: torch.full((len(perception), 1), 0.5)  # noqa: E731
    score = lambda predicted, action: predicted[:, 0]  # noqa: E731
    contact = lambda pair: torch.full((len(pair), 1), 0.1)  # noqa: E731
    got = expected_score(policy, starts, constant_world(0.5), score, 2, Foresight(4, contact=contact))
    # step 0: 0.9 * 0.5; step 1: 0.81 * 0.5; after the horizon, 2 steps of 0.5 at 0.81
    torch.testing.assert_close(got, torch.full((3,), (0.45 + 0.405 + 0.81) / 4))
    certain = lambda pair: torch.ones(len(pair), 1)  # noqa: E731
    torch.testing.assert_close(
        expected_score(policy, starts, constant_world(0.5), score, 2, Foresight(4, certain)), torch.zeros(3)
    )
    arrived = expected_score(policy, starts, constant_world(0.8), score, 2, Foresight(4, arrival=certain))
    torch.testing.assert_close(arrived, torch.full((3,), 0.8))  # the first step's satisfaction, for all 4


def test_a_strategy_is_scored_by_the_mean_less_a_multiple_of_the_spread_over_the_world_models():
    population = Population.random(Architecture(1, (2,), 1), 4, torch.Generator().manual_seed(0))
    score = lambda predicted, action: predicted[:, 0]  # noqa: E731
    worlds = [constant_world(0.2), constant_world(0.6)]
    fitness = strategy_fitness(torch.full((2, 1), 0.5), 1, worlds, score, 3, pessimism=2.0)
    errors = fitness(Phenotype(population), population.output_patterns())
    # mean 0.4, standard deviation 0.2
    torch.testing.assert_close(errors, torch.full((4, 1), 1 - (0.4 - 2 * 0.2)))
    alone = strategy_fitness(torch.full((2, 1), 0.5), 1, worlds[:1], score, 3, pessimism=2.0)
    torch.testing.assert_close(alone(Phenotype(population), population.output_patterns()), torch.full((4, 1), 0.8))


def test_a_calibrated_world_scales_each_predicted_change_by_its_gain():
    def world(x):  # every perception moves up by 0.4, whatever the action
        return x[:, :2] + 0.4

    x = torch.tensor([[0.1, 0.5, 0.9], [0.2, 0.3, 0.0]])
    calibrated = calibrated_world(world, torch.tensor([0.0, 0.5]))
    torch.testing.assert_close(calibrated(x), torch.tensor([[0.1, 0.7], [0.2, 0.5]]))
    torch.testing.assert_close(calibrated_world(world, torch.ones(2))(x), world(x))
