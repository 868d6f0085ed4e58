import json

import torch

from benchmarks import multistart_gap
from benchmarks.suite import tasks
from pbga_torch.core.genome import Architecture
from pbga_torch.core.memory import ShortTermMemory

TINY = ["--tasks", "same_inputs_2x2", "--seeds", "1", "--budget", "0.05", "--population", "8"]


def test_the_pbga_arm_counts_the_parts_and_the_lineage_of_every_refinement_step(tmp_path, every_file_has_provenance):
    argv = [*TINY, "--arm", "pbga", "--set", "refined=population", "refinement_steps=3", "--out", str(tmp_path)]
    multistart_gap.main(argv)
    (run,) = json.loads((tmp_path / "pbga.json").read_text())["runs"]
    assert run["generations"] == run["learns"] and all(run["seconds"][part] > 0 for part in multistart_gap.PARTS)
    assert sum(run["seconds"].values()) <= run["cpu_seconds"]
    # everyone is refined every generation, so every lineage holds every step taken (None:
    # an output's best is a best so far from an earlier generation, not in the last one)
    assert all(steps in (None, 3.0 * run["learns"]) for steps in run["best_lineage_steps"])
    assert "| same_inputs_2x2 |" in (tmp_path / "pbga.md").read_text()
    every_file_has_provenance(tmp_path)


def test_the_timed_engine_gives_the_engine_module_its_reproduce_back(tmp_path):
    reproduce = multistart_gap.engine_module.reproduce
    multistart_gap.main([*TINY, "--arm", "pbga", "--out", str(tmp_path)])
    assert multistart_gap.engine_module.reproduce is reproduce


def test_the_reset_multistart_starts_adam_over_every_reset_every_steps():
    arch = Architecture(n_inputs=2, hidden=(3,), n_outputs=2)
    learner = multistart_gap.ResetMultiStart(arch, 2, 1, 0.01, torch.Generator().manual_seed(0), reset_every=3)
    memory = ShortTermMemory(8, 2, 2)
    memory.add(torch.rand(8, 2), torch.rand(8, 2))
    for _ in range(4):
        learner.learn(memory)
    assert int(learner.optimizer.state[learner.parameters]["step"]) == 1


def test_the_refined_starts_express_one_output_each_and_the_hidden_units_asked_for():
    task = tasks.build(tasks.load_task_settings("same_inputs_2x2"))
    learner = multistart_gap.RefinedStarts(task.arch, 3, 0.01, 2.0, [5, 4], torch.Generator().manual_seed(0))
    population = learner.population
    assert population.output_patterns().sum(1).tolist() == [1] * 6
    assert population.output_patterns().sum(0).tolist() == [3, 3]
    assert population.expressed_units()[:, :2].tolist() == [[5, 4]] * 6
    memory = ShortTermMemory(len(task.train_inputs), 2, 2)
    memory.add(task.train_inputs, task.train_targets)
    learner.learn(memory)
    assert int(learner.state.steps.max()) == multistart_gap.REFINE_STEPS
    assert learner.predict(task.test_inputs).shape == task.test_targets.shape


def test_offspring_that_take_their_parents_adam_state_descend_as_long_as_their_lineage(tmp_path):
    argv = [*TINY, "--arm", "pbga", "--set", "refined=population", "refinement_steps=3", "--adam-from-parents"]
    multistart_gap.main([*argv, "--out", str(tmp_path), "--budget", "0.3"])
    (run,) = json.loads((tmp_path / "pbga.json").read_text())["runs"]
    # fresh states in the first generation only: its 8 individuals
    assert run["learns"] > 2 and round(run["fresh_mean"] * run["generations"]) == 8
    # an output's best is None where it is a best so far from an earlier generation, not
    # in the last population; every one in it descended unbroken since the first
    assert run["best_contiguous_steps"] == run["best_lineage_steps"]
    assert all(steps in (None, 3.0 * run["learns"]) for steps in run["best_lineage_steps"])
