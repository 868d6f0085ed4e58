"""The replay task: prequential scoring of PBGA and the baselines on the real robot log."""

from __future__ import annotations

import pytest
import torch
from hydra.errors import ConfigCompositionException
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from pbga_torch.tasks import replay
from pbga_torch.tasks.app import compose_config, task_module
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
def test_pbga_beats_persistence_least_squares_and_the_equal_compute_mlp_and_ties_the_fixed_ga(short_run):
    """At the neutral engine PBGA and the fixed-topology GA tie on this log (the 5-seed
    replay study: 0.00826 ± 0.00027 against 0.00832 ± 0.0001); on this 400-pair run of
    seed 0 PBGA is 1.6% behind the GA, so the test asks for a tie within 5%."""
    summary, _ = short_run
    error = summary["error"]
    assert summary["stream"]["scored_pairs"] == 399 and summary["stream"]["last_pairs"] == 100
    assert set(error) == set(replay.LEARNERS)
    for baseline in ("persistence", "least_squares", "adam_mlp"):
        assert error["pbga"]["mean"] < error[baseline]["mean"], baseline
    assert error["pbga"]["mean"] < 1.05 * error["fixed_topology_ga"]["mean"]
    assert error["pbga"]["last_mean"] < error["persistence"]["last_mean"]
    assert error["pbga"]["mean"] == pytest.approx(sum(error["pbga"]["per_output"].values()) / 4)


@pytest.mark.slow
def test_pbga_settles_on_modules_smaller_than_the_maximum(short_run):
    summary, _ = short_run
    assert summary["max_architecture"] == "6-8-8-4" and summary["max_hidden_units"] == 16
    assert all(units < 16 for units in summary["pbga_hidden_units"])
    assert all(module.startswith("6-8-8-") for module in summary["fixed_topology_modules"])
    assert summary["pbga_modules"][0].startswith("6-")


@pytest.mark.slow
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
def test_the_summary_says_which_mapping_and_compute_it_used(short_run):
    summary, _ = short_run
    assert summary["stream"]["commands"]["Sharp-Right-Turn"] == [0.05, -1.0]
    assert summary["stream"]["rows"] == 5456 and summary["stream"]["skipped_rows"] == 0
    assert summary["compute"]["adam_steps_per_pair"] == 100 and summary["compute"]["equal_compute"]


def test_the_default_mlp_gets_the_pbga_compute():
    learners = replay.make_learners(replay_settings(), 6, 4)
    assert learners["adam_mlp"].steps_per_learn == 100  # 100 individuals x 3 generations / 3
    assert learners["fixed_topology_ga"].engine.population.promoters.all()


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
