"""The replay task: prequential scoring of PBGA and the baselines on the real robot log,
and its checkpoints: a replay stopped anywhere and resumed ends as the uninterrupted one."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import torch
from hydra.errors import ConfigCompositionException
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

import pbga_torch
from pbga_torch.tasks import replay, replay_prequential
from pbga_torch.tasks.app import compose_config, task_module
from pbga_torch.tasks.checkpoints import checkpoint_paths, load_latest
from pbga_torch.tasks.settings import ConfigError
from pbga_torch.tracking.tensorboard import NullLogger, TensorBoardLogger


def replay_settings(*overrides: str) -> replay.ReplaySettings:
    return replay.settings(compose_config(["task=replay", "progress=none", *overrides]))


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """The default replay on the first 400 pairs of the 4-distance log (of 1091)."""
    out = tmp_path_factory.mktemp("replay")
    with TensorBoardLogger(out / "tensorboard") as logger:
        summary = replay.run(replay_settings("task.pairs=400"), logger, out)
    return summary, out


@pytest.mark.slow
@pytest.mark.xdist_group("replay_short_run")
def test_pbga_beats_persistence_and_least_squares_and_ties_the_mlp_and_the_fixed_ga(short_run):
    """Every learner but persistence predicts the change (``task.predict_change``). PBGA
    is below persistence and least squares over the run; against the fixed-topology GA
    and the equal-compute Adam MLP its standing moves with the seed, so the test asks for
    ties within 10% with those two, and within 5% of persistence on the last 100 pairs
    (the spread over seeds: docs/experiments/replay.md)."""
    summary, _ = short_run
    error = summary["error"]
    assert summary["stream"]["scored_pairs"] == 399 and summary["stream"]["last_pairs"] == 100
    assert set(error) == set(replay.LEARNERS)
    for baseline in ("persistence", "least_squares"):
        assert error["pbga"]["mean"] < error[baseline]["mean"], baseline
    for rival in ("fixed_topology_ga", "adam_mlp"):
        assert error["pbga"]["mean"] < 1.10 * error[rival]["mean"], rival
    assert error["pbga"]["last_mean"] < 1.05 * error["persistence"]["last_mean"]
    assert error["pbga"]["mean"] == pytest.approx(sum(error["pbga"]["per_output"].values()) / 4)


@pytest.mark.slow
@pytest.mark.xdist_group("replay_short_run")
def test_pbga_settles_on_modules_smaller_than_the_maximum(short_run):
    summary, _ = short_run
    assert summary["max_architecture"] == "6-8-8-4" and summary["max_hidden_units"] == 16
    assert all(units < 16 for units in summary["pbga_hidden_units"])
    assert all(module.startswith("6-8-8-") for module in summary["fixed_topology_modules"])
    assert summary["pbga_modules"][0].startswith("6-")


@pytest.mark.slow
@pytest.mark.xdist_group("replay_short_run")
def test_the_run_folder_holds_the_figure_the_table_and_tensorboard_events(short_run):
    summary, out = short_run
    assert (out / summary["files"]["figure"]).stat().st_size > 10_000
    table = (out / "replay_table.md").read_text()
    assert "| pbga |" in table and "| persistence |" in table and "PBGA modules: 6-" in table
    events = EventAccumulator(str(out / "tensorboard")).Reload()
    assert "replay/predicted_vs_real" in events.Tags()["images"]
    assert [e.value for e in events.Scalars("reliability/skipped_rows")] == [0.0]
    curve = events.Scalars("replay/prequential_mse/pbga")
    assert len(curve) == 399 and curve[-1].value == pytest.approx(summary["error"]["pbga"]["mean"], rel=1e-4)


@pytest.mark.slow
@pytest.mark.xdist_group("replay_short_run")
def test_the_summary_says_which_mapping_and_compute_it_used(short_run):
    summary, _ = short_run
    assert summary["stream"]["commands"]["Sharp-Right-Turn"] == [0.05, -1.0]
    assert summary["stream"]["rows"] == 5456 and summary["stream"]["skipped_rows"] == 0
    assert summary["compute"]["adam_steps_per_pair"] == 100 and summary["compute"]["equal_compute"]


def test_the_default_mlp_gets_the_pbga_compute():
    learners = replay.make_learners(replay_settings(), 6, 4)
    assert learners["adam_mlp"].steps_per_learn == 100  # 100 individuals x 3 generations / 3
    assert learners["fixed_topology_ga"].engine.population.promoters.all()


def test_the_replays_pbga_is_the_librarys_online_world_model_and_its_defaults_are_the_replays():
    settings = replay_settings("task.memory_capacity=50", "task.generations_per_pair=2", "task.calibrate_change=false")
    pbga = replay.make_learners(settings, 6, 4)["pbga"]
    assert isinstance(pbga, pbga_torch.OnlineWorldModel) and pbga.engine.config == settings.pbga
    assert (pbga.memory.capacity, pbga.generations_per_pair, pbga.calibration) == (50, 2, None)
    default = replay.make_learners(replay_settings(), 6, 4)["pbga"]
    library = pbga_torch.OnlineWorldModel(4, 2)
    assert default.engine.config == library.engine.config and default.engine.arch == library.engine.arch
    assert (default.memory.capacity, default.memory.policy, default.generations_per_pair) == (
        library.memory.capacity,
        library.memory.policy,
        library.generations_per_pair,
    )
    assert default.calibration.decay == library.calibration.decay


def test_replay_pairs_follow_the_stride_and_the_stretch():
    config = replay_settings("task.start=10", "task.pairs=20").replay
    stream = replay.load_stream(config.stream)
    inputs, targets = replay.replay_pairs(stream, config)
    assert inputs.shape == (20, 6) and targets.shape == (20, 4)
    assert torch.equal(inputs[0, :4], stream.perceptions[50]) and torch.equal(targets[0], stream.perceptions[55])


def test_the_replay_reads_the_shared_seed_device_and_pbga_group():
    settings = replay_settings("seed=7", "pbga.population=50")
    assert settings.run.seed == 7 and settings.run.device == "cpu"
    assert settings.pbga.population == 50 and settings.pbga.mutation_scale == 0.1
    assert replay_settings().pbga.population == 100  # the replay's own size, over the MDB's 400


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("task.stride=0", r"^task.stride must be an integer >= 1, got 0"),
        ("task.pairs=1", r"^task.pairs must be an integer >= 2 or null, got 1"),
        ("task.last_fraction=0.0", r"^task.last_fraction must be a number in \(0, 1\]"),
        ("task.memory_policy=lru", r"^task.memory_policy must be one of"),
        ("task.hidden=[]", r"^task.hidden must be a list of at least 1 items"),
        ("pbga.population=1", r"^pbga.population must be an integer >= 2"),
        ("task.stream.reduce=max", r"^task.stream.reduce must be one of"),
        ("+task.generations=3", r"^task.generations is not a setting"),
        ("task.stream.path=nowhere.data", r"^task.stream.path 'nowhere.data': no such file"),
        ("+mdb.iterations=3", r"^mdb is not read by task replay"),
    ],
)
def test_config_errors_name_the_key_and_range(override, message):
    cfg = compose_config(["task=replay", override])
    with pytest.raises(ConfigError, match=message):
        task_module(cfg).settings(cfg)


@pytest.mark.parametrize("override", ["mdb.iterations=3", "robot=pioneer", "pbga.populaton=50"])
def test_an_override_the_replay_does_not_read_is_refused_when_composed(override):
    with pytest.raises(ConfigCompositionException, match="Could not override"):
        compose_config(["task=replay", override])


def test_a_stretch_beyond_the_log_is_an_error_naming_it(tmp_path):
    with pytest.raises(
        ConfigError, match=r"task.start=1000, task.pairs=200: the log .* has only 1091 pairs at task.stride=5"
    ):
        replay.run(replay_settings("task.start=1000", "task.pairs=200"), NullLogger(), tmp_path)


#: A replay of under a second: 30 pairs through a memory of 10 (so FIFO wraps), checkpointed
#: every 7 pairs, so that a stop between checkpoints shows.
SHORT = [
    "task=replay",
    "progress=none",
    "task.pairs=30",
    "task.memory_capacity=10",
    "task.generations_per_pair=2",
    "pbga.population=20",
    "checkpoint.every=7",
    "checkpoint.keep=2",
]
#: The files whose bytes must not depend on interruptions (the figure holds PBGA's predictions).
RESULTS = ("replay_table.md", "replay_predictions.png")


def fingerprint(value: Any) -> str:
    """A hash of nested dicts, lists, dataclasses, tensors and plain values, by content."""
    digest = hashlib.sha256()

    def feed(item: Any) -> None:
        if isinstance(item, torch.Tensor):
            digest.update(f"tensor{item.dtype}{list(item.shape)}".encode())
            digest.update(item.detach().cpu().numpy().tobytes())
        elif isinstance(item, dict):
            for key in sorted(item, key=str):
                digest.update(f"key{key!r}".encode())
                feed(item[key])
        elif isinstance(item, (list, tuple)):
            digest.update(f"seq{len(item)}".encode())
            for element in item:
                feed(element)
        elif hasattr(item, "__dataclass_fields__"):
            feed(vars(item))
        else:
            digest.update(repr(item).encode())

    feed(value)
    return digest.hexdigest()


def digest(folder: Path) -> dict[str, str]:
    """The summary without its timing, the result files, and the final checkpoint's
    learners (every engine's population, errors and generator, the MLP's weights and
    Adam's moments), memory and predictions, timing left out."""
    summary = json.loads((folder / "summary.json").read_text())
    summary.pop("learning_seconds")
    final = load_latest(folder)
    assert Path(final["path"]).name == "iteration_0000029.pt"
    final["run"]["seconds"] = None
    found = {name: hashlib.sha256((folder / name).read_bytes()).hexdigest() for name in RESULTS}
    return {
        **found,
        "summary": json.dumps(summary, sort_keys=True),
        "pbga": fingerprint(final["learners"]["pbga"]),
        "learners": fingerprint(final["learners"]),
        "memory": fingerprint(final["memory"]),
        "run": fingerprint(final["run"]),
    }


def run_in_process(folder: Path, overrides: list[str], checkpoint: dict | None = None) -> None:
    summary = replay.run(replay.settings(compose_config(overrides)), NullLogger(), folder, checkpoint)
    (folder / "summary.json").write_text(json.dumps(summary))


def stopped_at(monkeypatch: pytest.MonkeyPatch, pair: int, sig: signal.Signals) -> None:
    """Send ``sig`` to this process while pair ``pair`` is streamed, before it is stored."""
    real_step = replay_prequential.prequential_step

    def interrupted(learners, memory, inputs, targets, state, *rest):
        if state.pairs == pair:
            os.kill(os.getpid(), sig)
        real_step(learners, memory, inputs, targets, state, *rest)

    monkeypatch.setattr(replay, "prequential_step", interrupted)


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory) -> dict[str, str]:
    folder = tmp_path_factory.mktemp("whole")
    run_in_process(folder, SHORT)
    return digest(folder)


@pytest.mark.parametrize(("stop_at", "sig"), [(0, signal.SIGINT), (9, signal.SIGTERM), (29, signal.SIGINT)])
def test_a_replay_stopped_at_any_pair_and_resumed_ends_as_the_uninterrupted_one(
    tmp_path, monkeypatch, uninterrupted, stop_at, sig
):
    """Ctrl-C or SIGTERM while a pair is streamed: the replay finishes that pair,
    checkpoints it and stops; resumed, it ends byte for byte as the run that never stopped
    (the first pair, one between checkpoints, the last one)."""
    stopped_at(monkeypatch, stop_at, sig)
    with pytest.raises(KeyboardInterrupt, match=f"after pair {stop_at}$"):
        run_in_process(tmp_path, SHORT)
    assert checkpoint_paths(tmp_path)[-1].name == f"iteration_{stop_at:07d}.pt"  # saved at the interruption
    monkeypatch.undo()
    run_in_process(tmp_path, SHORT, load_latest(tmp_path))
    assert digest(tmp_path) == uninterrupted


def test_a_damaged_newest_checkpoint_resumes_from_the_one_before_and_still_ends_the_same(
    tmp_path, monkeypatch, uninterrupted, caplog
):
    stopped_at(monkeypatch, 16, signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt):
        run_in_process(tmp_path, SHORT)
    assert [p.name for p in checkpoint_paths(tmp_path)] == ["iteration_0000013.pt", "iteration_0000016.pt"]
    newest = checkpoint_paths(tmp_path)[-1]
    newest.write_bytes(newest.read_bytes()[:200])  # truncated, as a full disk would leave it
    monkeypatch.undo()
    checkpoint = load_latest(tmp_path)
    assert "iteration_0000016.pt is damaged" in caplog.text
    assert checkpoint["run"]["pairs"] == 14 and checkpoint["step"] == 13
    run_in_process(tmp_path, SHORT, checkpoint)
    assert digest(tmp_path) == uninterrupted


def test_a_replay_checkpoint_records_the_version_the_settings_and_the_position(tmp_path):
    run_in_process(tmp_path, [*SHORT, "task.pairs=9"])
    assert [p.name for p in checkpoint_paths(tmp_path)] == ["iteration_0000006.pt", "iteration_0000008.pt"]
    state = load_latest(tmp_path)
    assert state["version"] == pbga_torch.__version__
    assert state["settings"]["task"]["pairs"] == 9 and state["settings"]["checkpoint"]["every"] == 7
    assert "resume" not in state["settings"]
    assert state["run"]["pairs"] == 9 and not state["run"]["predictions"]["pbga"].isnan().any()
    assert set(state["learners"]) == set(replay.LEARNERS) and len(state["memory"]["inputs"]) == 10


PBGA = Path(sys.executable).with_name("pbga")


@pytest.mark.slow
def test_the_app_resumes_a_replay_stopped_by_sigint_and_its_curves_hold_every_step_once(tmp_path, uninterrupted):
    """``pbga resume=<folder>`` after Ctrl-C: the same results, and TensorBoard curves with
    every step once (the writer purges from the step after the checkpoint's last pair)."""
    folder = tmp_path / "run"
    first = [*SHORT[:1], *SHORT[2:], "progress=log", "progress_every=1", f"hydra.run.dir={folder}"]
    process = subprocess.Popen([str(PBGA), *first], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    for line in process.stdout:
        if "replay 12/30" in line:
            process.send_signal(signal.SIGINT)
            break
    output = process.communicate(timeout=120)[0]
    assert process.returncode == 128 + signal.SIGINT and "Traceback" not in output, output[-3000:]
    assert output.strip().splitlines()[-1].startswith("pbga: stopped by SIGINT after pair "), output[-3000:]
    assert not (folder / "summary.json").exists()
    resumed = subprocess.run(
        [str(PBGA), f"resume={folder}", "progress=none"], capture_output=True, text=True, timeout=120
    )
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert digest(folder) == uninterrupted
    events = EventAccumulator(str(folder / "tensorboard")).Reload()
    assert [e.step for e in events.Scalars("replay/prequential_mse/pbga")] == list(range(1, 30))
    assert [e.step for e in events.Scalars("replay/pbga_modules")] == list(range(30))
    assert [e.step for e in events.Scalars("reliability/skipped_rows")] == [0]
