"""The world-model task suite (benchmarks/suite): its tasks, its learners, the measurement,
the Hydra job and the report, at tiny budgets. The EvoTorch peers and the Optuna sweep
are skipped where the bench extra is not installed."""

from __future__ import annotations

import dataclasses
import importlib.util
import itertools
import json
import math
import statistics
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

from benchmarks.suite import app, measure, peers, report, tasks, tune_report
from pbga_torch.core.config import PBGAConfig
from pbga_torch.tasks.settings import ConfigError

TASK_NAMES = sorted(p.stem for p in (tasks.CONF / "task").glob("*.yaml"))
LEARNER_NAMES = list(peers.LEARNERS)
EVOTORCH = importlib.util.find_spec("evotorch") is not None
OPTUNA_SWEEPER = importlib.util.find_spec("hydra_plugins.hydra_optuna_sweeper") is not None
ROOT = Path(__file__).resolve().parents[2]


def needs_evotorch(name: str) -> list:
    """Marks an EvoTorch learner's case to skip without evotorch."""
    skip = pytest.mark.skipif(not EVOTORCH, reason='needs evotorch: pip install -e ".[bench]"')
    return [skip] if name in peers.EVOTORCH_LEARNERS else []


LEARNER_CASES = [pytest.param(name, marks=needs_evotorch(name)) for name in LEARNER_NAMES]


def tiny_settings(name: str, population: int = 20) -> peers.LearnerSettings:
    """A learner's settings from its config file, at a small population."""
    with initialize_config_module(version_base="1.3", config_module="benchmarks.suite.conf"):
        cfg = compose("suite", [f"learner={name}", f"population={population}"])
    return peers.learner_settings(cfg.learner)


def tiny_memory(persistence: bool) -> tasks.Memory:
    """A synthetic task of 64 + 64 pairs, or the first 64 of each set of pioneer_hand."""
    if not persistence:
        settings = tasks.SyntheticTask(
            name="tiny", family="disjoint", n_inputs=4, n_outputs=2, hidden=(4,), n_train=64, n_test=64
        )
        return tasks.build(settings)
    task = tasks.build(tasks.load_task_settings("pioneer_hand"))
    cut = {f: getattr(task, f)[:64] for f in tasks.ARRAYS}
    return dataclasses.replace(task, name="tiny_pioneer", arch=dataclasses.replace(task.arch, hidden=(4,)), **cut)


def tiny_stream() -> tasks.Stream:
    """30 pairs of the wall-following log at stride 5, rewired from pair 15, one
    generation per pair."""
    settings = tasks.load_task_settings("wall_switch")
    replay = dataclasses.replace(settings.replay, pairs=30, hidden=(4,), generations_per_pair=1, memory_capacity=10)
    changed = {"replay": replay, "switch_at": 15, "curve_every": 5, "seconds_per_pair": None}
    return tasks.build(dataclasses.replace(settings, **changed))


# Tasks ------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", TASK_NAMES)
def test_every_task_builds_with_its_declared_shapes_in_the_unit_interval(name):
    settings = tasks.load_task_settings(name)
    task = tasks.build(settings)
    arch = task.arch
    assert 2 <= arch.n_inputs <= 16 and 2 <= arch.n_outputs <= 16
    assert arch.hidden == (settings.replay.hidden if isinstance(settings, tasks.StreamTask) else settings.hidden)
    if isinstance(task, tasks.Memory):
        sizes = (
            (settings.n_train, settings.n_valid, settings.n_test)
            if isinstance(settings, tasks.SyntheticTask)
            else (settings.train_pairs, settings.valid_pairs, settings.test_pairs)
        )
        for part, size in zip(("train", "valid", "test"), sizes):
            assert getattr(task, f"{part}_inputs").shape == (size, arch.n_inputs)
            assert getattr(task, f"{part}_targets").shape == (size, arch.n_outputs)
        arrays = [getattr(task, name) for name in tasks.ARRAYS]
        # three sets of their own: no pair of one is a pair of another
        rows = torch.cat([task.train_inputs, task.valid_inputs, task.test_inputs])
        assert len(torch.unique(rows, dim=0)) > 0.99 * len(rows)
    else:
        assert task.inputs.shape == (settings.replay.pairs, arch.n_inputs)
        assert task.targets.shape == (settings.replay.pairs, arch.n_outputs)
        arrays = [task.inputs, task.targets]
    assert all(a.dtype == torch.float32 and a.min() >= 0.0 and a.max() <= 1.0 for a in arrays)
    assert len(task.output_names) == arch.n_outputs
    assert task.persistence == (not isinstance(settings, tasks.SyntheticTask))


def test_the_suite_has_the_task_kinds_it_promises():
    settings = [tasks.load_task_settings(name) for name in TASK_NAMES]
    synthetic = [s for s in settings if isinstance(s, tasks.SyntheticTask)]
    assert {s.family for s in synthetic} == set(tasks.Family)
    assert any(s.n_outputs == 2 for s in synthetic) and any(s.n_inputs == 16 and s.n_outputs >= 8 for s in synthetic)
    recorded = {(s.robot, s.policy) for s in settings if isinstance(s, tasks.RecordedTask)}
    assert recorded == {(r, p) for r in ("hermes", "pioneer") for p in tasks.Policy}
    streams = {s.name: s for s in settings if isinstance(s, tasks.StreamTask)}
    assert {s.replay.stride for s in streams.values()} == {1, 5}
    assert any(s.switch_at is not None for s in streams.values())


def test_synthetic_outputs_read_only_their_own_inputs():
    task = tasks.build(tasks.load_task_settings("disjoint_6x3"))
    x = task.test_inputs[:8].clone()
    moved = x.clone()
    moved[:, 2:4] = torch.rand(8, 2, generator=torch.Generator().manual_seed(0))  # output 1's inputs
    y, z = (torch.stack([f(v[:, 2 * k : 2 * k + 2]) for k, f in enumerate(tasks.SHAPES[:3])], 1) for v in (x, moved))
    assert torch.equal(y, task.test_targets[:8])
    assert torch.equal(y[:, [0, 2]], z[:, [0, 2]]) and not torch.equal(y[:, 1], z[:, 1])


def test_the_switch_rewires_inputs_and_targets_from_its_pair_on():
    plain = tasks.build(dataclasses.replace(tasks.load_task_settings("wall_stride5"), name="plain"))
    switched = tasks.build(tasks.load_task_settings("wall_switch"))
    at = switched.switch_at
    assert torch.equal(plain.inputs[:at], switched.inputs[:at])
    assert torch.equal(plain.targets[:at], switched.targets[:at])
    assert torch.equal(plain.targets[at:, [3, 2, 1, 0]], switched.targets[at:])
    assert torch.equal(plain.inputs[at:, [3, 2, 1, 0, 4, 5]], switched.inputs[at:])


def test_bad_task_settings_are_refused_naming_the_key(tmp_path):
    with pytest.raises(ConfigError, match=r"tasks: no task 'nope'"):
        tasks.load_task_settings("nope")
    with pytest.raises(ConfigError, match=r"task.kind must be one of"):
        tasks.task_settings({"kind": "video", "name": "x"})
    with pytest.raises(ConfigError, match=r"task.n_inputs is 4, but 3 disjoint outputs"):
        tasks.task_settings({"kind": "synthetic", "name": "x", "family": "disjoint", "n_inputs": 4, "n_outputs": 3})
    with pytest.raises(ConfigError, match=r"task.replay.mlp_rate is not read by a stream task"):
        tasks.task_settings({"kind": "stream", "name": "x", "replay": {"stream": {"path": "a"}, "mlp_rate": 1}})
    settings = dataclasses.replace(tasks.load_task_settings("hermes_hand"), max_steps=7)
    with pytest.raises(ValueError, match=r"python -m benchmarks.suite.record hermes_hand"):
        tasks.build(settings)


# Learners ---------------------------------------------------------------------------------


@pytest.mark.parametrize("name", LEARNER_CASES)
def test_every_learner_runs_on_a_tiny_memory_and_reports_its_budgets(name):
    task = tiny_memory(persistence=name == "persistence")
    peer = peers.make_peer(tiny_settings(name), task, seed=0, population=20)
    budgets = (0.1, 0.2)
    points = []
    times = measure.sample_times(budgets, 0.01, 6)
    # In CPU time, so that a loaded machine, which stretches one call past both budgets in
    # wall time, still gives every learner several calls.
    result = measure.run_memory(task, peer, budgets, times, points.append, measure.TimeKind.cpu)
    assert set(result["at_budget"]) == {"0.1", "0.2"} and result["final"] == result["at_budget"]["0.2"]
    assert result["curve"] == points and all(math.isfinite(p["mean"]) and p["worst"] >= p["mean"] for p in points)
    assert all(len(p["per_output"]) == task.arch.n_outputs for p in points)
    if peer.anytime:
        assert {p["time"] for p in points} >= set(budgets)
        assert points[-1]["cpu_seconds"] >= 0.2 and points[-1]["learns"] > points[0]["learns"]
    else:
        assert len(points) == 1 and points[0]["learns"] == 1
    if name in ("pbga", "adam"):
        assert points[-1]["mean"] < points[0]["mean"]


@pytest.mark.parametrize("name", LEARNER_CASES)
def test_every_learner_streams_prequentially(name):
    task = tiny_stream()
    peer = peers.make_peer(tiny_settings(name), task, seed=0, population=20)
    result = measure.run_stream(task, peer, lambda point: None)
    assert [p["pairs"] for p in result["curve"]] == [5, 10, 15, 20, 25, 29]
    for part in ("final", "before_switch", "after_switch"):
        assert math.isfinite(result[part]["mean"]) and len(result[part]["per_output"]) == 4


def test_adam_on_a_stream_gets_the_steps_of_equal_compute():
    on_stream = peers.make_peer(tiny_settings("adam"), tiny_stream(), seed=0, population=30)
    on_memory = peers.make_peer(tiny_settings("adam"), tiny_memory(False), seed=0, population=30)
    assert on_stream.learner.steps_per_learn == 30 * 1 // 3 and on_memory.learner.steps_per_learn == 1


def test_pbga_config_overrides_pass_every_field_generically():
    defaults = {f.name: getattr(PBGAConfig(), f.name) for f in dataclasses.fields(PBGAConfig)}
    settings = peers.EvolvedSettings(name="pbga", config={**defaults, "mutation_rate": 0.3, "init_scale": None})
    assert settings.pbga_config() == dataclasses.replace(PBGAConfig(), mutation_rate=0.3)
    fixed = peers.make_peer(peers.EvolvedSettings(name="fixed_ga", config={"population": 8}), tiny_memory(False), 0, 8)
    assert fixed.learner.engine.config.promoter_probability == 1.0
    assert fixed.learner.engine.config.promoter_mutation_rate == 0.0


def test_bad_learner_settings_are_refused_naming_the_key():
    with pytest.raises(ConfigError, match=r"learner.name must be one of"):
        peers.learner_settings({"name": "xgboost"})
    with pytest.raises(ConfigError, match=r"learner.config.bogus is not a setting"):
        peers.learner_settings({"name": "pbga", "config": {"bogus": 1}})
    with pytest.raises(ConfigError, match=r"learner.config.mutation_rate must be a probability"):
        peers.learner_settings({"name": "pbga", "config": {"mutation_rate": 2}})
    with pytest.raises(ConfigError, match=r"learner.popsize must be even"):
        peers.learner_settings({"name": "ga", "popsize": 7})
    with pytest.raises(peers.NotApplicable, match=r"persistence needs a task"):
        peers.make_peer(peers.PlainSettings(name="persistence"), tiny_memory(False), 0, 20)


def test_the_evotorch_peers_name_the_bench_extra_when_evotorch_is_missing(monkeypatch):
    monkeypatch.setitem(sys.modules, "evotorch", None)
    with pytest.raises(ModuleNotFoundError, match=r'pip install -e "\.\[bench\]"'):
        peers.make_peer(peers.DistributionSettings(name="snes", popsize=8), tiny_memory(False), 0, 8)


def test_dense_networks_are_the_networks_their_parameters_say():
    arch = tiny_memory(False).arch
    networks = peers.DenseNetworks(arch)
    generator = torch.Generator().manual_seed(0)
    parameters = torch.randn(3, networks.n_parameters, generator=generator)
    x = torch.rand(5, arch.n_inputs, generator=generator)
    h, offset = x, 0
    for width, fan_in in networks.layers:  # the second network, layer by layer
        weights = parameters[1, offset : offset + width * fan_in].view(width, fan_in)
        offset += width * fan_in
        h = torch.sigmoid(h @ weights.T + parameters[1, offset : offset + width])
        offset += width
    assert offset == networks.n_parameters
    assert torch.allclose(networks.forward(parameters, x)[1].T, h)


def test_the_multistart_adam_trains_k_networks_per_output_as_if_apart_and_predicts_each_with_its_best():
    task = tiny_memory(False)
    memory = measure.training_memory(task)
    settings = peers.MultiStartSettings(name="multistart_adam", starts=3, learning_rate=0.05)
    peer = peers.make_peer(settings, task, seed=0, population=20).learner
    before = peer.parameters.detach().clone()
    for _ in range(5):
        peer.learn(memory)
    assert peer.parameters.shape == (3 * task.arch.n_outputs, peer.networks.n_parameters)
    # A network (row k n_outputs + j: the k-th of output j), trained alone with its own
    # Adam from the same start, ends where the batched training left it.
    row = 1 * task.arch.n_outputs + 1
    alone = before[row : row + 1].clone().requires_grad_()
    optimizer = torch.optim.Adam([alone], lr=0.05)
    for _ in range(5):
        optimizer.zero_grad()
        predicted = peer.networks.forward(alone, memory.inputs)[:, 0]
        (predicted - memory.targets[:, 1]).square().mean().sum().backward()
        optimizer.step()
    assert torch.allclose(alone[0], peer.parameters[row].detach(), atol=1e-6)
    # Each output is predicted by the one of its networks with the least training error.
    predicted = peer.predict(task.test_inputs)
    with torch.no_grad():
        errors = peer.errors(memory.inputs, memory.targets).view(3, task.arch.n_outputs)
        for j in range(task.arch.n_outputs):
            best = errors[:, j].argmin() * task.arch.n_outputs + j
            expected = peer.networks.forward(peer.parameters[best][None], task.test_inputs)[0, 0]
            assert torch.allclose(predicted[:, j], expected)
            assert not torch.allclose(errors[:, j].min(), errors[:, j].max())  # a real choice


class SlowLearner:
    """A learner whose every ``learn`` waits ``sleep`` s, idle, then works ``seconds`` of
    ``clock`` (wall time, or the thread's CPU time: a learner on a machine loaded by other
    work), predicting zeros."""

    def __init__(self, seconds: float, n_outputs: int, clock=time.perf_counter, sleep: float = 0.0) -> None:
        self.seconds, self.n_outputs, self.clock, self.sleep, self.learns = seconds, n_outputs, clock, sleep, 0

    def learn(self, memory) -> None:
        self.learns += 1
        time.sleep(self.sleep)
        deadline = self.clock() + self.seconds
        while self.clock() < deadline:
            pass

    def predict(self, inputs: torch.Tensor) -> torch.Tensor:
        return torch.zeros(len(inputs), self.n_outputs)


def test_a_stream_budgeted_in_time_gives_every_learner_the_same_learning_time():
    """On the CPU clock, so that other work on the machine changes nothing (the wall clock
    counts the same way: the next test)."""
    task = dataclasses.replace(tiny_stream(), seconds_per_pair=0.004, predict_change=False)
    results = {}
    for seconds in (0.001, 0.01):  # a plain generation, and one ten times as dear
        peer = peers.Peer(SlowLearner(seconds, task.arch.n_outputs, time.thread_time), anytime=True)
        last = measure.run_stream(task, peer, lambda point: None, measure.TimeKind.cpu)["curve"][-1]
        results[seconds] = (last, peer.learner.learns)
    for seconds, (last, learns) in results.items():
        assert last["learns"] == learns
        # The last call may overrun the budget by its own time.
        assert 30 * 0.004 <= last["cpu_seconds"] <= 30 * 0.004 + seconds + 0.01
    assert results[0.001][1] >= 3 * results[0.01][1]  # the dear learner makes fewer calls
    # Budgeted in generations, each learner calls learn once a pair, whatever it costs.
    untimed = dataclasses.replace(task, seconds_per_pair=None)
    peer = peers.Peer(SlowLearner(0.01, task.arch.n_outputs), anytime=True)
    assert measure.run_stream(untimed, peer, lambda point: None)["curve"][-1]["learns"] == 30
    timed = peers.make_peer(tiny_settings("pbga"), task, seed=0, population=20)
    assert timed.learner.generations == 1  # one generation a call, as many calls as the time allows


def test_the_cpu_clock_counts_the_learning_threads_cpu_time_not_the_time_it_waits():
    memory, stream = tiny_memory(False), tiny_stream()
    cut = {"inputs": stream.inputs[:5], "targets": stream.targets[:5], "switch_at": None}
    stream = dataclasses.replace(stream, seconds_per_pair=0.01, predict_change=False, **cut)
    budget, learns = 0.05, {}
    for clock in measure.TimeKind:
        peer = peers.Peer(SlowLearner(0.002, memory.arch.n_outputs, time.thread_time, sleep=0.02), anytime=True)
        last = measure.run_memory(memory, peer, (budget,), [budget], lambda point: None, clock)["final"]
        learns[clock] = last["learns"]
        counted = last["cpu_seconds"] if clock == "cpu" else last["seconds"]
        assert budget <= counted <= budget + 0.02 + 0.05  # one call's overrun, and a busy machine's
        assert last["seconds"] > last["cpu_seconds"]  # both are kept, whichever counts
        peer = peers.Peer(SlowLearner(0.002, stream.arch.n_outputs, time.thread_time, sleep=0.02), anytime=True)
        last = measure.run_stream(stream, peer, lambda point: None, clock)["curve"][-1]
        counted = last["cpu_seconds"] if clock == "cpu" else last["seconds"]
        assert 5 * 0.01 <= counted <= 5 * 0.01 + 0.02 + 0.05
    # Each call waits 0.02 s and works 0.002 s: the wall clock spends 0.05 s in three calls
    # at most, the CPU clock in about 25.
    assert learns["wall"] <= 3 and learns["cpu"] >= 10
    one_thread = r"^clock cpu counts the learning thread's CPU time alone, so it needs threads 1"
    with (
        initialize_config_module(version_base="1.3", config_module="benchmarks.suite.conf"),
        pytest.raises(ConfigError, match=one_thread),
    ):
        app.job_settings(compose("suite", ["clock=cpu", "threads=2"]))
    with (
        initialize_config_module(version_base="1.3", config_module="benchmarks.suite.conf"),
        pytest.raises(ConfigError, match=r"^clock must be one of \['wall', 'cpu'\]"),
    ):
        app.job_settings(compose("suite", ["clock=process"]))


def test_a_memory_run_scores_validation_and_test_apart_and_the_objective_reads_validation():
    task = tiny_memory(False)

    # A learner that predicts the validation targets exactly and the mean elsewhere.
    class Oracle:
        def learn(self, memory) -> None:
            pass

        def predict(self, inputs: torch.Tensor) -> torch.Tensor:
            if torch.equal(inputs, task.valid_inputs):
                return task.valid_targets.clone()
            return task.test_targets.mean(0).expand(len(inputs), -1)

    result = measure.run_memory(task, peers.Peer(Oracle(), anytime=False), (0.1,), [0.1], lambda point: None)
    assert result["final"]["validation"]["mean"] == 0.0 and result["final"]["mean"] == pytest.approx(1.0)
    run = {"task": task.name, "kind": "memory", "final": result["final"]}
    assert app.objective([run]) == pytest.approx(1e-12)  # the validation error, floored


def test_the_validation_inputs_are_drawn_after_the_others_and_leave_them_as_they_were():
    settings = tasks.load_task_settings("shared_4x4")
    small, large = (tasks.build(dataclasses.replace(settings, n_valid=n)) for n in (8, 64))
    for name in ("train_inputs", "train_targets", "test_inputs", "test_targets"):
        assert torch.equal(getattr(small, name), getattr(large, name))
    assert torch.equal(small.valid_inputs, large.valid_inputs[:8])
    with pytest.raises(ConfigError, match=r"train_seed, valid_seed and test_seed must differ"):
        tasks.task_settings({**OmegaConf.load(tasks.CONF / "task" / "hermes_hand.yaml"), "valid_seed": 1})


# The job and the report --------------------------------------------------------------------


def job(tmp_path: Path, task: str, learner: str, seed: int, overrides: tuple[str, ...] = ()) -> dict:
    with initialize_config_module(version_base="1.3", config_module="benchmarks.suite.conf"):
        cfg = compose(
            "suite",
            [f"task={task}", f"learner={learner}", f"seed={seed}", "population=20", "budgets=[0.05,0.1]", *overrides],
        )
    return app.run(app.job_settings(cfg), tmp_path / f"{task}_{learner}_{seed}")


def test_the_report_builds_a_table_at_each_budget_and_a_figure_per_task(tmp_path, every_file_has_provenance):
    memory_overrides = ("task.n_train=64", "task.n_test=64")
    stream_overrides = ("task.replay.pairs=20", "task.seconds_per_pair=0.002", "task.switch_at=10")
    for seed in (0, 1):
        for learner in ("pbga", "fixed_ga", "adam", "least_squares"):
            job(tmp_path, "shared_4x4", learner, seed, memory_overrides)
        for learner in ("pbga", "least_squares", "persistence"):
            job(tmp_path, "wall_switch", learner, seed, stream_overrides)
    result = json.loads((tmp_path / "shared_4x4_pbga_0" / "result.json").read_text())
    assert result["objective"] == pytest.approx(result["runs"][0]["final"]["validation"]["mean"])
    assert (tmp_path / "shared_4x4_pbga_0" / "tensorboard").is_dir()
    out = tmp_path / "report"
    report.write([tmp_path], out)
    text = (out / "suite.md").read_text()
    assert "## Fixed memories, 0.05 s of learning" in text and "## Fixed memories, 0.1 s of learning" in text
    assert "## Streams (prequential; per pair: 0.002 s of learning, equal compute)" in text
    assert "Learn calls over the whole stream" in text
    assert "wall_switch, after switch" in text
    table = text.split("## Fixed memories, 0.1 s")[1]
    assert "| task | pbga | fixed_ga | adam | least_squares |" in table
    assert "| task | best evolutionary peer | pbga | fixed_ga | adam | least_squares |" in table
    assert "| shared_4x4 | fixed_ga | " in table and "geometric mean" in table
    assert (out / "shared_4x4.png").stat().st_size > 0 and (out / "wall_switch.png").stat().st_size > 0
    suite = json.loads((out / "suite.json").read_text())
    assert len(suite["runs"]) == 14 and len(suite["jobs"]) == 14
    assert suite["jobs"][0]["commit"] == result["provenance"]["commit"]  # each job's own record
    assert len(every_file_has_provenance(out)) == 4


def test_the_report_sets_a_learner_with_other_engine_settings_beside_it(tmp_path):
    overrides = ("task.n_train=64", "task.n_test=64", "tensorboard=false")
    job(tmp_path / "plain", "shared_4x4", "pbga", 0, overrides)
    job(tmp_path / "refined", "shared_4x4", "pbga", 0, (*overrides, "+learner.config.refinement_steps=2"))
    out = tmp_path / "report"
    report.write([tmp_path / "plain", tmp_path / "refined"], out)
    assert "| task | pbga | pbga refinement_steps=2 |" in (out / "suite.md").read_text()


def test_the_report_tags_a_folder_to_set_the_same_settings_beside_themselves(tmp_path):
    overrides = ("task.n_train=64", "task.n_test=64", "tensorboard=false")
    job(tmp_path / "new", "shared_4x4", "pbga", 0, overrides)
    job(tmp_path / "old", "shared_4x4", "pbga", 0, overrides)
    out = tmp_path / "report"
    with pytest.raises(ValueError, match="shared_4x4, learner pbga, seed 0 is in both"):
        report.write([tmp_path / "new", tmp_path / "old"], out)
    new, old = str(tmp_path / "new"), str(tmp_path / "old")
    report.main([new, old, "--tag", old, "old", "--out", str(out)])
    assert "| task | pbga | pbga (old) |" in (out / "suite.md").read_text()
    with pytest.raises(SystemExit):
        report.main([new, "--tag", old, "old"])


def test_a_job_over_a_list_of_tasks_returns_their_geometric_mean(tmp_path):
    listed = ("tasks=[shared_4x4,same_inputs_2x2]", "tensorboard=false")
    result = job(tmp_path, "shared_4x4", "least_squares", 0, listed)
    finals = [r["final"]["validation"]["mean"] for r in result["runs"]]
    assert [r["task"] for r in result["runs"]] == ["shared_4x4", "same_inputs_2x2"]
    assert result["objective"] == pytest.approx(math.sqrt(finals[0] * finals[1]))


def test_a_job_over_seeds_averages_each_task_over_them_before_the_geometric_mean(tmp_path):
    listed = ("tasks=[shared_4x4,same_inputs_2x2]", "seeds=[0,3]", "tensorboard=false")
    result = job(tmp_path, "shared_4x4", "pbga", 0, listed)
    runs = {(r["task"], r["seed"]): r["final"]["validation"]["mean"] for r in result["runs"]}
    assert sorted(runs) == [("same_inputs_2x2", 0), ("same_inputs_2x2", 3), ("shared_4x4", 0), ("shared_4x4", 3)]
    assert runs[("shared_4x4", 0)] != runs[("shared_4x4", 3)]  # the seeds reached the learner
    means = [(runs[(t, 0)] + runs[(t, 3)]) / 2 for t in ("shared_4x4", "same_inputs_2x2")]
    assert result["seed"] == [0, 3] and result["objective"] == pytest.approx(math.sqrt(means[0] * means[1]))
    with (
        initialize_config_module(version_base="1.3", config_module="benchmarks.suite.conf"),
        pytest.raises(ConfigError, match=r"seeds must be distinct"),
    ):
        app.job_settings(compose("suite", ["seeds=[1,1]"]))


def fake_trial(path: Path, learning_rate: float, validation: dict[str, float], test: dict[str, float]) -> None:
    """The ``result.json`` of an Adam sweep's trial with these errors per task on seeds 0 and 1."""
    runs = [
        {"task": t, "seed": seed, "final": {"mean": test[t], "validation": {"mean": validation[t]}}}
        for t in validation
        for seed in (0, 1)
    ]
    suite = {**dataclasses.asdict(app.SuiteConfig()), "budgets": [0.05], "population": 20, "tensorboard": False}
    result = {
        "learner": "adam",
        "learner_settings": {"name": "adam", "learning_rate": learning_rate},
        "suite": {**suite, "seeds": [0, 1], "tasks": list(validation)},
        "runs": runs,
    }
    path.mkdir(parents=True)
    (path / "result.json").write_text(json.dumps(result))


def test_the_tune_report_chooses_on_validation_without_each_task_and_reports_its_test(
    tmp_path, every_file_has_provenance
):
    # On validation trial 0 is best over the three tasks only thanks to c, where trial 1 is
    # poor: left out, c goes to trial 1. On the test pairs the order is the other way
    # round, so a choice that read them would give c to trial 0.
    a, b, c = "same_inputs_2x2", "shared_4x4", "disjoint_6x3"
    sweep = tmp_path / "sweep"
    fake_trial(sweep / "trial_0", 0.01, {a: 0.5, b: 0.5, c: 0.01}, {a: 0.1, b: 0.1, c: 3.0})
    fake_trial(sweep / "trial_1", 0.05, {a: 0.4, b: 0.4, c: 2.0}, {a: 0.9, b: 0.9, c: 0.01})
    out = tmp_path / "tuned"
    tune_report.main([str(sweep), "--seeds", "5", "6", "--out", str(out)])
    result = json.loads((out / "tune.json").read_text())
    assert [t["trial"] for t in result["trials"]] == [0, 1] and result["training_seeds"] == [0, 1]
    assert {row["task"]: row["chosen_trial"] for row in result["left_out"]} == {a: 0, b: 0, c: 1}
    job = json.loads((out / c / "result.json").read_text())
    assert job["learner_settings"]["learning_rate"] == 0.05 and job["chosen_by"]["trial"] == 1
    assert [(r["task"], r["seed"]) for r in job["runs"]] == [(c, 5), (c, 6)]
    assert job["suite"]["budgets"] == [0.05] and job["suite"]["population"] == 20
    row = next(r for r in result["left_out"] if r["task"] == c)
    assert row["test"] == pytest.approx(statistics.median(r["final"]["mean"] for r in job["runs"]))
    assert "| disjoint_6x3 | 1 |" in (out / "tune.md").read_text()
    assert len(every_file_has_provenance(out)) == 5  # tune.json, tune.md and the three jobs' result.json
    report.write([out], tmp_path / "report")
    text = (tmp_path / "report" / "suite.md").read_text()
    assert "| task | adam tuned |" in text and "| nan / 1 |" in text  # tuned Adam is the Adam of the ratios
    with pytest.raises(SystemExit):  # held-out seeds must not be training seeds
        tune_report.main([str(sweep), "--seeds", "1", "7", "--out", str(tmp_path / "refused")])
    assert not (tmp_path / "refused").exists()
    longer = tmp_path / "longer"  # tuned at the sweep's budget, run at another
    tune_report.main([str(sweep), "--seeds", "5", "--budgets", "0.02", "0.06", "--out", str(longer)])
    job = json.loads((longer / c / "result.json").read_text())
    assert job["suite"]["budgets"] == [0.02, 0.06] and job["runs"][0]["budgets"] == [0.02, 0.06]
    with pytest.raises(SystemExit):  # budgets are checked as the suite's
        tune_report.main([str(sweep), "--seeds", "5", "--budgets", "0.06", "0.02", "--out", str(tmp_path / "bad")])


def test_every_learner_is_tuned_with_the_same_optuna_budget():
    searches = {p.stem: OmegaConf.load(p) for p in sorted((tasks.CONF / "hparams_search").glob("*.yaml"))}
    tuned = {search.defaults[1]["override /learner"] for search in searches.values()}
    assert tuned == {"pbga", "snes", "cmaes", "adam", "multistart_adam"}

    def budget(search):
        sweeper = OmegaConf.to_container(search.hydra.sweeper)
        sweeper.pop("params"), sweeper.pop("study_name")
        return search.budgets, search.seeds, search.tasks, sweeper

    first = budget(searches["pbga_optuna"])
    assert all(budget(search) == first for search in searches.values())
    assert set(searches["snes_optuna"].hydra.sweeper.params) == {"learner.stdev_init", "learner.popsize"}
    assert set(searches["multistart_adam_optuna"].hydra.sweeper.params) == {"learner.starts", "learner.learning_rate"}


@pytest.mark.skipif(not OPTUNA_SWEEPER, reason='needs the Optuna sweeper: pip install -e ".[bench]"')
def test_the_optuna_search_is_a_config_group_over_the_listed_tasks():
    with initialize_config_module(version_base="1.3", config_module="benchmarks.suite.conf"):
        cfg = compose("suite", ["hparams_search=pbga_optuna"], return_hydra_config=True)
    settings = app.job_settings(cfg)
    assert len(settings.tasks) == 9 and settings.suite.seeds == (0, 1) and settings.learner.name == "pbga"
    assert "OptunaSweeper" in cfg.hydra.sweeper._target_ and cfg.hydra.sweeper.direction == "minimize"
    assert "learner.config.mutation_rate" in cfg.hydra.sweeper.params


def test_every_task_and_learner_config_composes_and_checks():
    with initialize_config_module(version_base="1.3", config_module="benchmarks.suite.conf"):
        # Without evotorch, an EvoTorch learner is refused when its settings are checked
        # (test_the_evotorch_peers_name_the_bench_extra_when_evotorch_is_missing).
        learners = [name for name in LEARNER_NAMES if EVOTORCH or name not in peers.EVOTORCH_LEARNERS]
        for task, learner in itertools.zip_longest(TASK_NAMES, learners, fillvalue="pbga"):
            settings = app.job_settings(compose("suite", [f"task={task}", f"learner={learner}"]))
            assert settings.tasks[0].name == task and settings.learner.name == learner
        with pytest.raises(ConfigError, match=r"budgets must increase"):
            app.job_settings(compose("suite", ["budgets=[2,1]"]))


@pytest.mark.slow
def test_the_command_line_sweep_and_report(tmp_path):
    sweep = tmp_path / "multirun"
    command = [sys.executable, "-m", "benchmarks.suite", "-m", "task=same_inputs_2x2", "learner=pbga,least_squares"]
    command += ["seed=0", "budgets=[0.05]", "population=20", f"hydra.sweep.dir={sweep}"]
    subprocess.run(command, cwd=ROOT, check=True, capture_output=True, text=True, timeout=120)
    assert len(list(sweep.rglob("result.json"))) == 2
    report.main([str(sweep), "--out", str(tmp_path / "report")])
    assert "| same_inputs_2x2 |" in (tmp_path / "report" / "suite.md").read_text()


@pytest.mark.slow
@pytest.mark.skipif(not OPTUNA_SWEEPER, reason='needs the Optuna sweeper: pip install -e ".[bench]"')
def test_the_optuna_sweep_tunes_pbga_over_the_tasks(tmp_path):
    sweep = tmp_path / "tune"
    command = [sys.executable, "-m", "benchmarks.suite", "-m", "hparams_search=pbga_optuna", "budgets=[0.05]"]
    command += ["tasks=[same_inputs_2x2,pioneer_hand]", "population=20", "hydra.sweeper.n_trials=2"]
    command += ["hydra.sweeper.sampler.n_startup_trials=2", f"hydra.sweep.dir={sweep}"]
    subprocess.run(command, cwd=ROOT, check=True, capture_output=True, text=True, timeout=120)
    results = [json.loads(p.read_text()) for p in sorted(sweep.rglob("result.json"))]
    # 2 tasks x the 2 training seeds of conf/hparams_search/pbga_optuna.yaml
    assert len(results) == 2 and all(len(r["runs"]) == 4 and r["seed"] == [0, 1] for r in results)
    assert results[0]["learner_settings"]["config"] != results[1]["learner_settings"]["config"]
    assert "best_value" in (sweep / "optimization_results.yaml").read_text()
