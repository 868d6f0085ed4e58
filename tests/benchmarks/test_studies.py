"""Short versions of the studies in benchmarks/, with fixed seeds: what they measure and
what they write."""

from __future__ import annotations

import itertools
import json

import pytest
import torch
from hydra.errors import ConfigCompositionException

import pbga_torch as pb
from benchmarks import dynamic_fitness, replay_study, selection_study, soak
from benchmarks.report import mean_ci
from pbga_torch.core.express import Phenotype
from pbga_torch.core.genome import Population


def test_the_functions_share_inputs_and_outputs_and_differ():
    x = dynamic_fitness.grid()
    values = [f(x) for f in dynamic_fitness.FUNCTIONS.values()]
    assert x.shape == (64, 2) and all(v.shape == (64, 2) for v in values)
    assert all(v.min() >= 0.0 and v.max() <= 1.0 for v in values)
    assert all((a - b).square().mean() > 0.02 for i, a in enumerate(values) for b in values[i + 1 :])


def test_schedules_cycle_back_or_change_at_random_without_repeating():
    assert dynamic_fitness.schedule("cycle", 7, torch.Generator()) == [0, 1, 2, 0, 1, 2, 0]
    order = dynamic_fitness.schedule("random", 50, torch.Generator().manual_seed(3))
    assert all(a != b for a, b in itertools.pairwise(order)) and set(order) == {0, 1, 2}
    assert order == dynamic_fitness.schedule("random", 50, torch.Generator().manual_seed(3))


def test_switch_metrics_measure_the_jump_and_the_recovery():
    errors = torch.tensor(
        [
            4.0,
            3.0,
            2.0,
            1.0,  # phase 0 ends at 1.0
            9.0,
            5.0,
            1.0,
            0.5,  # back to <= 1.0 two generations after the switch
            8.0,
            7.0,
            6.0,
            6.0,
        ]
    )  # never back to 0.5: censored at the period (4)
    metrics = dynamic_fitness.switch_metrics(errors, period=4)
    assert metrics == pytest.approx(
        {"mean_error": errors.mean().item(), "after_switch": 8.5, "recovery_generations": 3.0, "recovered": 0.5}
    )
    assert dynamic_fitness.around_switches(errors, 4).tolist() == pytest.approx([1.5, 0.75, 8.5, 6.0, 3.5, 3.25])


@pytest.fixture(scope="module")
def dynamic_results(tmp_path_factory):
    out = tmp_path_factory.mktemp("dynamic")
    dynamic_fitness.main(["--seeds", "2", "--period", "25", "--phases", "3", "--population", "40", "--out", str(out)])
    return json.loads((out / "dynamic_fitness.json").read_text()), out


@pytest.mark.xdist_group("dynamic_results")
def test_the_dynamic_study_writes_its_table_and_figures(dynamic_results, every_file_has_provenance):
    results, out = dynamic_results
    assert len(every_file_has_provenance(out)) == 4
    for name in ("dynamic_fitness.md", "dynamic_fitness_switches.png", "dynamic_fitness_run.png"):
        assert (out / name).stat().st_size > 0
    table = (out / "dynamic_fitness.md").read_text()
    n = len(dynamic_fitness.VARIANTS)
    assert table.count("| cycle |") == n and table.count("| random |") == n
    runs = results["schedules"]["cycle"]["pbga"]
    assert [r["seed"] for r in runs] == [0, 1] and len(runs[0]["errors"]) == 75


@pytest.mark.xdist_group("dynamic_results")
def test_a_switch_to_a_different_function_raises_every_variants_error(dynamic_results):
    results, _ = dynamic_results
    half = 25 // 2
    for kind, per_variant in results["schedules"].items():
        assert set(per_variant) == set(dynamic_fitness.VARIANTS)
        for name, runs in per_variant.items():
            curve = torch.tensor([r["around_switches"] for r in runs]).mean(0)
            assert curve[half] > 1.5 * curve[half - 1], (kind, name)  # first generation on the new function
            assert curve[-1] < curve[half], (kind, name)  # and it learns the new one


def test_the_single_objective_ranks_everyone_by_the_summed_error():
    inputs, targets = selection_study.task(torch.Generator().manual_seed(0))
    population = Population.random(pb.Architecture(6, (4,), 3), 20, torch.Generator().manual_seed(1))
    phenotype, patterns = Phenotype(population), population.output_patterns()
    per_output = selection_study.Fitness("per_output", inputs, targets)
    single = selection_study.Fitness("single_objective", inputs, targets)
    errors, total = per_output(phenotype, patterns), single(phenotype, patterns)
    assert torch.equal(total[:, 0], total[:, 2]) and torch.equal(total[:, 1], total[:, 2])
    # An output that is not expressed counts as predicting the mean: the target's variance.
    substituted = torch.where(patterns, errors, targets.var(0, unbiased=False))
    assert torch.allclose(total[:, 0], substituted.sum(1))


@pytest.fixture(scope="module")
def selection_results(tmp_path_factory):
    out = tmp_path_factory.mktemp("selection")
    selection_study.main(["--seeds", "2", "--generations", "80", "--population", "80", "--out", str(out)])
    return json.loads((out / "selection_study.json").read_text()), out


def test_per_output_selection_spreads_specialists_and_models_every_output_better(
    selection_results, every_file_has_provenance
):
    results, out = selection_results
    assert len(every_file_has_provenance(out)) == 5
    for name in ("selection_study.md", "selection_patterns.png", "selection_species.png", "selection_errors.png"):
        assert (out / name).stat().st_size > 0
    methods = results["methods"]

    def specialists(runs):
        return mean_ci([r["shares"]["100"] + r["shares"]["010"] + r["shares"]["001"] for r in runs])[0]

    def delivered_sum(runs):
        return mean_ci([sum(r["delivered"]) for r in runs])[0]

    # 6 seeds of this setting: specialists 0.86 (per output) against 0.73 (single objective)
    # with whole-unit crossover, 0.80 against 0.61 with the old independent promoter one.
    assert specialists(methods["per_output"]) > specialists(methods["single_objective"]) + 0.1
    assert delivered_sum(methods["per_output"]) < delivered_sum(methods["single_objective"])


def test_the_replay_study_aggregates_seeds(tmp_path, every_file_has_provenance):
    replay_study.main(
        [
            "--seeds",
            "2",
            "--out",
            str(tmp_path),
            "--set",
            "task.pairs=12",
            "task.mlp_steps_per_pair=2",
            "pbga.population=10",
            "task.memory_capacity=5",
        ]
    )
    results = json.loads((tmp_path / "replay_study.json").read_text())
    assert [r["stream"]["scored_pairs"] for r in results["runs"]] == [11, 11]
    assert [r["run"]["seed"] for r in results["runs"]] == [0, 1]
    assert [r["compute"]["population"] for r in results["runs"]] == [10, 10]
    assert (tmp_path / "seed_1" / "replay_table.md").is_file() and (tmp_path / "replay_predictions.png").is_file()
    assert "| pbga |" in (tmp_path / "replay_study.md").read_text()
    every_file_has_provenance(tmp_path)  # the seeds' tables and figures too
    with pytest.raises(ConfigCompositionException, match="Could not override 'pairs'"):
        replay_study.study(1, ["pairs=12"], tmp_path)


def test_the_soak_reports_time_and_resident_memory_at_both_ends(tmp_path, every_file_has_provenance):
    soak.main(["--generations", "40", "--iterations", "20", "--out", str(tmp_path)])
    results = json.loads((tmp_path / "soak.json").read_text())
    for run in ("engine, denormals kept", "engine, denormals flushed", "mdb, denormals flushed"):
        assert results[run]["resident_mib"]["end"]["mean"] > 0 and results[run]["step_ms"]["start"]["mean"] > 0
    assert "MiB growth" in (tmp_path / "soak.md").read_text() and (tmp_path / "soak_resident.png").stat().st_size
    assert len(every_file_has_provenance(tmp_path)) == 3
