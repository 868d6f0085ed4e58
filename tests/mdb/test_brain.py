"""The Darwinist loop: on a tiny robot on a line for its logic, and briefly on each MuJoCo robot."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

import pbga_torch as pb
import pbga_torch.envs
from pbga_torch.core.express import Phenotype
from pbga_torch.core.online import OnlineWorldModel
from pbga_torch.core.world_model import ChangeModel
from pbga_torch.envs import hermes, pioneer
from pbga_torch.mdb import MDB, Body, MDBConfig, Robot, Transition, evaluate, greedy_policy
from pbga_torch.mdb.events import Event


class LineRobot(gym.Env):
    """A robot on a line in [0, 1] that moves up to 0.08 per period; it is satisfied at the
    middle and succeeds within 0.05 of it."""

    period = 0.5
    observation_space = gym.spaces.Box(0.0, 1.0, (1,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.position = self.np_random.uniform(0.0, 1.0)
        self.steps = 0
        return self._observe()

    def step(self, action):
        self.position = float(np.clip(self.position + 0.08 * np.clip(action[0], -1, 1), 0.0, 1.0))
        self.steps += 1
        obs, info = self._observe()
        return obs, float(line_satisfaction(obs)), info["reached"], self.steps >= 40, info

    def _observe(self):
        return np.array([self.position], dtype=np.float32), {"reached": abs(self.position - 0.5) < 0.05}


def line_satisfaction(obs):
    return 1.0 - 2.0 * abs(obs[..., 0] - 0.5)


LINE_BODY = Body((0,), 1, line_satisfaction, success="reached")

SMALL = pb.PBGAConfig(population=100, refinement_steps=0)  # unrefined, like the online set the app runs


def line_brain(seed: int = 0, **settings) -> tuple[MDB, Robot]:
    config = MDBConfig(
        **{
            "iterations": 40,
            "generations_per_iteration": 4,
            "start_perceptions": 8,
            "horizon": 4,
            "exploration": 0.3,
            **settings,
        }
    )
    return MDB(LINE_BODY, 1, config, SMALL, seed=seed), Robot(LineRobot(), LINE_BODY, seed=seed)


def memory_mse(model: pb.WorldModel, memory: pb.ShortTermMemory) -> float:
    with torch.no_grad():
        return float((model(memory.inputs) - memory.targets).square().mean())


def test_iterations_fill_memory_and_world_models_learn():
    brain, robot = line_brain()
    first = brain.iterate(robot)
    early_model = brain.world_models.world_model()
    for _ in range(39):
        last = brain.iterate(robot)
    assert len(brain.memory) == len(brain.satisfaction_memory) == 40
    assert first.index == 1 and last.index == brain.iterations == 40
    assert memory_mse(brain.world_models.world_model(), brain.memory) < 0.5 * memory_mse(early_model, brain.memory)
    assert brain.world_models.generation == 40 * brain.config.generations_per_iteration
    assert last.simulated_time == pytest.approx(0.5)
    assert 0.0 < last.evolution_time <= last.wall_time
    assert 0.0 <= last.evolution.predicted_satisfaction <= 1.0


def test_memories_hold_action_perception_and_satisfaction_pairs():
    brain, robot = line_brain(predict_change=False)
    iteration = brain.iterate(robot)
    step = iteration.transitions[0]
    expected = torch.tensor(np.concatenate([step.perception, step.unit_action]), dtype=torch.float32)
    torch.testing.assert_close(brain.memory.inputs[0], expected)
    torch.testing.assert_close(brain.memory.targets[0], torch.as_tensor(step.next_perception))
    torch.testing.assert_close(
        brain.satisfaction_memory.targets[0, 0], torch.tensor(float(line_satisfaction(step.next_perception)))
    )


def test_exploration_decays_and_the_strategy_acts_in_the_unit_interval():
    brain, robot = line_brain(exploration=0.8, exploration_decay=0.5)
    assert brain.exploration == pytest.approx(0.8)
    brain.iterate(robot)
    brain.iterate(robot)
    assert brain.exploration == pytest.approx(0.2)
    actions = np.array([brain.act(np.array([p]), explore=False) for p in np.linspace(0, 1, 11)])
    assert actions.shape == (11, 1) and np.all((actions >= 0) & (actions <= 1))


def test_the_greedy_policy_acts_as_the_brain_without_exploration():
    brain, robot = line_brain()
    brain.iterate(robot)
    policy = greedy_policy(brain)(0)
    for position in np.linspace(0, 1, 7):
        np.testing.assert_array_equal(policy(np.array([position])), brain.act(np.array([position]), explore=False))


def test_greedy_acting_leaves_the_random_stream_alone():
    brain, robot = line_brain()
    brain.iterate(robot)
    state = brain.generator.get_state()
    evaluate(greedy_policy(brain), LineRobot(), LINE_BODY, episodes=2, max_steps=5, seed=7)
    assert torch.equal(state, brain.generator.get_state())


def test_a_seed_gives_the_same_run_again():
    runs = []
    for _ in range(2):
        brain, robot = line_brain(seed=3)
        errors = [brain.iterate(robot).evolution.world_model.best_error for _ in range(5)]
        runs.append(torch.stack(errors))
    torch.testing.assert_close(runs[0], runs[1], rtol=0, atol=0)


def test_strategies_learn_to_reach_the_middle():
    """Over three seeds: satisfaction always improves, and in at least two of them the
    strategy reaches the middle in every episode after 40 iterations (one seed's run
    can still be caught short; seeds 0-5 gave 0.7, 1, 1, 1, 1, 1)."""
    reached = 0
    for seed in range(3):
        brain, robot = line_brain(seed)
        env = LineRobot()
        brain.iterate(robot)
        early = evaluate(greedy_policy(brain), env, LINE_BODY, episodes=20, max_steps=30, seed=100)
        for _ in range(39):
            brain.iterate(robot)
        late = evaluate(greedy_policy(brain), env, LINE_BODY, episodes=20, max_steps=30, seed=100)
        assert late.satisfaction > early.satisfaction, seed
        reached += late.success == 1.0
    assert reached >= 2


def test_an_iteration_times_the_parts_of_its_evolution():
    brain, robot = line_brain()
    iteration = brain.iterate(robot)
    seconds = iteration.evolution.seconds
    assert set(seconds) == {"world_models", "internal_models", "event_models", "assembly", "strategies"}
    assert all(s > 0 for s in seconds.values())
    assert sum(seconds.values()) <= iteration.evolution_time <= iteration.wall_time


def test_the_strategies_have_their_own_population_size():
    brain, _ = line_brain(strategy_population=30)
    assert len(brain.strategies.population) == 30
    assert len(brain.world_models.population) == len(brain.internal_models.population) == SMALL.population


def test_a_state_of_another_strategy_population_is_refused_and_changes_nothing():
    saved, robot = line_brain(strategy_population=30)
    for _ in range(3):
        saved.iterate(robot)
    brain, robot = line_brain(seed=1)
    for _ in range(2):
        brain.iterate(robot)
    genes, memory = brain.world_models.population.genes.clone(), brain.memory.inputs.clone()
    with pytest.raises(ValueError, match=r"the saved strategies are 30, this brain's mdb.strategy_population is 100"):
        brain.load_state_dict(saved.state_dict())
    assert brain.iterations == 2 and torch.equal(brain.memory.inputs, memory)
    assert torch.equal(brain.world_models.population.genes, genes)


def test_a_state_of_another_version_is_refused_naming_what_it_lacks_and_changes_nothing():
    saved, robot = line_brain()
    saved.iterate(robot)
    state = saved.state_dict()
    del state["world_model_calibration"], state["event_memories"]
    brain, robot = line_brain(seed=1)
    brain.iterate(robot)
    genes = brain.world_models.population.genes.clone()
    with pytest.raises(ValueError, match=r"has no event_memories, world_model_calibration: it was saved by another"):
        brain.load_state_dict(state)
    assert brain.iterations == 1 and torch.equal(brain.world_models.population.genes, genes)


def test_the_internal_model_can_score_strategies():
    brain, robot = line_brain(scorer="internal_model")
    for _ in range(40):
        iteration = brain.iterate(robot)
    assert brain.internal_models.generation == 40 * brain.config.generations_per_iteration
    # It explains at least half of the satisfaction's variance (6 seeds: 0.03-0.43 of it).
    variance = float(brain.satisfaction_memory.targets.var(unbiased=False))
    assert memory_mse(brain.internal_models.world_model(), brain.satisfaction_memory) < 0.5 * variance
    assert 0.0 <= iteration.evolution.predicted_satisfaction <= 1.0


def test_with_predict_change_the_memory_holds_changes_and_the_model_adds_them_back():
    brain, robot = line_brain(predict_change=True)
    iteration = brain.iterate(robot)
    step = iteration.transitions[0]
    expected = 0.5 + (step.next_perception - step.perception) / 2
    torch.testing.assert_close(brain.memory.targets[0], torch.as_tensor(expected, dtype=torch.float32))
    torch.testing.assert_close(brain.next_perceptions()[0], torch.as_tensor(step.next_perception))
    assert isinstance(brain.world_model(), ChangeModel)
    plain, plain_robot = line_brain(predict_change=False)
    plain.iterate(plain_robot)
    assert not isinstance(plain.world_model(), ChangeModel)
    early = brain.world_model()
    for _ in range(29):
        brain.iterate(robot)
    with torch.no_grad():
        errors = [
            float((m(brain.memory.inputs) - brain.next_perceptions()).square().mean())
            for m in (early, brain.world_model())
        ]
    assert errors[1] < 0.5 * errors[0]


def test_the_memory_holds_continued_targets():
    body = Body((0,), 1, line_satisfaction, circular=(0,))
    brain = MDB(body, 1, MDBConfig(predict_change=False), SMALL)
    brain.remember(Transition(np.array([0.95]), np.array([1.0]), np.array([0.05]), 0.5, False, False))
    torch.testing.assert_close(brain.memory.targets[0], torch.tensor([1.0]))
    changes = MDB(body, 1, MDBConfig(predict_change=True), SMALL)
    changes.remember(Transition(np.array([0.95]), np.array([1.0]), np.array([0.05]), 0.5, False, False))
    torch.testing.assert_close(changes.memory.targets[0], torch.tensor([0.525]))  # the change +0.05, not -0.9


def test_the_world_models_are_an_online_world_model_of_the_brains_settings_stepped_on_its_fitness():
    brain, robot = line_brain(memory_capacity=3, memory_policy="diverse")
    online = brain.online_world_model
    assert brain.world_models is online.engine and brain.memory is online.memory
    seed = int(np.random.SeedSequence(0).generate_state(4 + len(Event))[0])
    settings = {"memory_capacity": 3, "memory_policy": "diverse", "calibrate": False, "seed": seed}
    alone = OnlineWorldModel(1, 1, hidden=(8, 8), config=SMALL, **settings)
    assert online.calibration is None
    assert online.generations_per_pair == brain.config.generations_per_iteration  # one pair an iteration
    for _ in range(6):
        for step in brain.iterate(robot).transitions:
            alone.remember_pair(step.perception, step.unit_action, step.next_perception)
        for _ in range(brain.config.generations_per_iteration):
            alone.engine.step(alone.memory)
    torch.testing.assert_close(brain.memory.targets, alone.memory.targets, rtol=0, atol=0)
    torch.testing.assert_close(brain.world_models.errors, alone.engine.errors, rtol=0, atol=0)
    torch.testing.assert_close(brain.world_models.population.genes, alone.engine.population.genes, rtol=0, atol=0)


def test_with_calibrate_change_the_strategies_roll_through_the_changes_the_world_model_earned():
    brain, robot = line_brain(calibrate_change=True)
    assert line_brain()[0].online_world_model.calibration is None
    for _ in range(10):
        brain.iterate(robot)
    calibration = brain.online_world_model.calibration
    assert 0.0 < float(calibration.gain[0]) <= 1.0  # earned on the pairs predicted before they were learnt
    population = brain.strategies.population
    phenotype, patterns = Phenotype(population), population.output_patterns()
    model = brain.world_model()
    earned = brain.strategy_fitness(model)(phenotype, patterns)
    assert len(set(earned[:, 0].tolist())) > 1
    # Changes that earned nothing move no robot: every strategy is rolled in place, scored alike.
    calibration.predicted_by_came.zero_()
    untrusted = brain.strategy_fitness(model)(phenotype, patterns)
    assert len(set(untrusted[:, 0].tolist())) == 1


def test_the_calibration_is_saved_with_the_brain_and_a_state_without_one_is_refused():
    brain, robot = line_brain(calibrate_change=True)
    for _ in range(6):
        brain.iterate(robot)
    resumed = line_brain(calibrate_change=True)[0]
    resumed.load_state_dict(brain.state_dict())
    torch.testing.assert_close(resumed.online_world_model.calibration.gain, brain.online_world_model.calibration.gain)
    plain = line_brain()[0]
    with pytest.raises(ValueError, match=r"calibrated, this brain's mdb\.calibrate_change is False"):
        plain.load_state_dict(brain.state_dict())
    assert plain.online_world_model.calibration is None and len(plain.memory) == 0


def app_engine_config(population: int) -> pb.PBGAConfig:
    """The engine settings the ``pbga`` app gives the MDB: the online set
    (``configs/pbga/online.yaml``, which ``tests/core/test_config.py`` checks against it)."""
    return pb.PBGAConfig.online(population=population)


@pytest.mark.parametrize(
    ("env_id", "body", "obs_dim"),
    [
        ("pbga_torch/Hermes-v0", Body((0, 1), 1, hermes.satisfaction, success="reached", circular=(1,)), 11),
        ("pbga_torch/Pioneer-v0", Body((0, 1, 2, 3), 2, pioneer.satisfaction, (20, 21)), 22),
    ],
    ids=["hermes", "pioneer"],
)
def test_a_short_run_on_each_robot(env_id, body, obs_dim):
    config = MDBConfig(iterations=12, start_perceptions=8, horizon=4, memory_capacity=10)
    brain = MDB(body, obs_dim, config, app_engine_config(population=40), seed=1)
    robot = Robot(gym.make(env_id), body, seed=1)
    brain.iterate(robot)
    early_model = brain.world_models.world_model()
    iterations = [brain.iterate(robot) for _ in range(11)]
    assert len(brain.memory) == 10
    assert memory_mse(brain.world_models.world_model(), brain.memory) < memory_mse(early_model, brain.memory)
    assert iterations[-1].simulated_time == pytest.approx(robot.period)
    assert brain.world_models.world_model().n_outputs == len(body.perception)
    result = evaluate(greedy_policy(brain), gym.make(env_id), body, episodes=2, max_steps=3, seed=0)
    assert result.steps <= 3 and result.episodes == 2 and 0.0 <= result.satisfaction <= 1.0
    assert (result.success is None) == (body.success is None)


def mirrored_pair(position: float, unit: float) -> Transition:
    """A period of the line robot with its motor wired the other way round."""
    following = float(np.clip(position - 0.08 * (2 * unit - 1), 0.0, 1.0))
    return Transition(
        np.array([position], np.float32),
        np.array([unit]),
        np.array([following], np.float32),
        float(line_satisfaction(np.array([following]))),
        False,
        False,
    )


@pytest.mark.parametrize(
    "threshold, predict_change", [(10.0, True), (None, True), (10.0, False)], ids=["on", "off", "absolute models"]
)
def test_a_world_that_changed_under_the_memory_is_forgotten(threshold, predict_change):
    brain, robot = line_brain(memory_capacity=60, surprise_threshold=threshold, predict_change=predict_change)
    for _ in range(70):
        brain.iterate(robot)
    assert brain.forgettings == 0 and len(brain.memory) == 60  # a stable world is kept
    rng = np.random.default_rng(0)
    mirrored = [mirrored_pair(rng.uniform(0.3, 0.7), float(rng.integers(0, 2))) for _ in range(6)]
    for pair in mirrored[:5]:  # five surprises of ten are not the median yet
        brain.remember(pair)
    assert brain.forgettings == 0 and len(brain.memory) == 60
    brain.remember(mirrored[5])
    if threshold is None or not predict_change:
        assert brain.forgettings == 0 and len(brain.memory) == 60
        return
    assert brain.forgettings == 1 and brain.surprises == []
    assert len(brain.memory) == brain.config.surprise_window  # the window's pairs only
    assert brain.memory.inputs[-6:, 0].tolist() == pytest.approx([p.perception[0] for p in mirrored])
    state = brain.state_dict()
    assert state["forgettings"] == 1
    for _ in range(3):  # it learns on, and the memory fills again
        brain.iterate(robot)
    assert len(brain.memory) == brain.config.surprise_window + 3 and brain.forgettings == 1


def test_the_surprises_are_saved_with_the_brain():
    brain, robot = line_brain(memory_capacity=60)
    for _ in range(12):
        brain.iterate(robot)
    restored, _ = line_brain(memory_capacity=60)
    restored.load_state_dict(brain.state_dict())
    assert len(restored.surprises) == brain.config.surprise_window
    assert all(torch.equal(a, b) for a, b in zip(restored.surprises, brain.surprises))
    again = Robot(LineRobot(), LINE_BODY, seed=5)
    other = Robot(LineRobot(), LINE_BODY, seed=5)
    for _ in range(3):
        brain.iterate(again)
        restored.iterate(other)
    assert all(torch.equal(a, b) for a, b in zip(restored.surprises, brain.surprises))


def test_exploration_never_falls_below_its_floor():
    brain, robot = line_brain(exploration=0.8, exploration_decay=0.1, exploration_floor=0.25)
    brain.iterate(robot)
    brain.iterate(robot)
    assert brain.exploration == pytest.approx(0.25)


def test_the_arrival_is_foreseen_by_event_models_evolved_on_their_event_memory():
    brain, robot = line_brain(events=True, event_memory=20)
    assert brain.events == [Event.contact, Event.arrival]
    for _ in range(40):  # the line robot arrives within a few episodes of 40 steps
        brain.iterate(robot)
        if brain.event_memories[Event.arrival].ready:
            break
    brain.iterate(robot)
    memory = brain.event_memories[Event.arrival]
    assert brain.event_models[Event.arrival].errors is not None
    assert (memory.positives[:, 0] - 0.5).abs().max() < 0.05 + 0.08  # reached from within a step of the middle
    foresight = brain.foresight()
    # the line robot never collides: no contact model without a contact to learn from
    assert foresight.arrival is not None and foresight.contact is None
    assert foresight.episode_steps == brain.config.evaluation_steps
    restored, _ = line_brain(events=True, event_memory=20)
    restored.load_state_dict(brain.state_dict())
    assert torch.equal(restored.event_memories[Event.arrival].positives, memory.positives)
    assert torch.equal(
        restored.event_models[Event.arrival].population.genes, brain.event_models[Event.arrival].population.genes
    )
    without, _ = line_brain(events=False)
    assert without.events == [] and without.foresight() is None
    with pytest.raises(ValueError, match=r"mdb\.events"):
        without.load_state_dict(brain.state_dict())
