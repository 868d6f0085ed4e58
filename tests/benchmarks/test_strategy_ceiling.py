"""The search of the strategies' class on the simulator (benchmarks/strategy_ceiling.py):
its imitation of the hand controller, its score, its held-out episodes, what it writes."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from benchmarks import strategy_ceiling
from pbga_torch.mdb.evaluation import Controller, Episode, evaluate
from pbga_torch.tasks.mdb import evaluation_seed


def test_the_imitation_fits_the_hand_controller_on_its_own_observations():
    strategies = strategy_ceiling.Strategies(["robot=hermes"])
    parameters, fit = strategies.imitation(episodes=3, steps=40, adam_steps=1500)
    assert fit["pairs"] > 40
    assert fit["mse"] < 0.2 * fit["variance"]
    # The fitted network, played as a policy, turns as the hand controller does.
    policy = strategy_ceiling.DenseStrategy(strategies.networks, parameters, tuple(strategies.run.body.perception))(0)
    hand = Controller(strategies.run.settings.robot.hand_controller)(0)
    observations = [strategies.run.env.reset(seed=strategy_ceiling.IMITATION_RESETS + k)[0] for k in range(3)]
    turns = np.array([policy(o) for o in observations])
    assert turns.shape == (3, 1)
    np.testing.assert_allclose(turns, np.array([hand(o) for o in observations]), atol=0.15)


def test_the_training_score_is_the_success_rate_plus_half_the_mean_episode_score():
    episodes = [Episode(True, 0.8, False, False, 30), Episode(False, 0.2, True, False, 10)]
    assert strategy_ceiling.training_score(episodes) == pytest.approx(0.5 + 0.5 * 0.5)


def test_a_network_plays_the_episodes_evaluate_plays():
    strategies = strategy_ceiling.Strategies(["robot=hermes"])
    generator = torch.Generator().manual_seed(1)
    parameters = torch.randn(strategies.networks.n_parameters, generator=generator).numpy()
    played = strategies.play(parameters, [evaluation_seed(0) + k for k in range(3)], 30)
    policy = strategy_ceiling.DenseStrategy(strategies.networks, parameters, tuple(strategies.run.body.perception))
    expected = evaluate(policy, strategies.run.env, strategies.run.body, 3, 30, evaluation_seed(0))
    assert strategy_ceiling.summary(played) == {
        "success": expected.success,
        "satisfaction": expected.satisfaction,
        "collisions": expected.collisions,
    }


def test_bad_counts_are_refused_before_anything_runs(capsys):
    with pytest.raises(SystemExit):
        strategy_ceiling.main(["--popsize", "0"])
    assert "--popsize must be >= 1, got 0" in capsys.readouterr().err


@pytest.mark.slow
def test_the_search_writes_its_held_out_table(tmp_path, capsys):
    pytest.importorskip("evotorch")
    overrides = ["mdb.evaluation_episodes=3", "mdb.evaluation_steps=30"]
    strategy_ceiling.main(
        [*overrides, "--generations=1", "--popsize=4", "--episodes=2", "--imitation-episodes=2", "--seeds", "0", "1"]
        + [f"--out={tmp_path}"]
    )
    [written] = tmp_path.iterdir()
    searched = "episodes-2_generations-1"
    assert written.name == f"hermes_seed0_mdb.evaluation_episodes-3_mdb.evaluation_steps-30_{searched}.json"
    result = json.loads(written.read_text())
    assert len(result["training_curve"]) == 1
    assert set(result["held_out"]) == {"0", "1"}
    networks = {"imitation", "search centre", "search best on training", "hand_controller"}
    assert set(result["held_out"]["0"]) == networks
    # The hand controller's row is the run's baseline on the run's evaluation episodes.
    strategies = strategy_ceiling.Strategies(overrides)
    hand = Controller(strategies.run.settings.robot.hand_controller)
    expected = evaluate(hand, strategies.run.env, strategies.run.body, 3, 30, evaluation_seed(1))
    assert result["held_out"]["1"]["hand_controller"]["success"] == expected.success
    assert result["held_out"]["1"]["hand_controller"]["satisfaction"] == pytest.approx(expected.satisfaction)
    assert "| mean success |" in capsys.readouterr().out
