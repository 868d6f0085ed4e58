"""The online world model study: a shipped log streamed through OnlineWorldModel, one row
at a time, gives the replay's PBGA and fixed-topology GA figures on the same pairs."""

import json

import pytest

from benchmarks import online_world_model
from pbga_torch.tasks import replay
from pbga_torch.tasks.app import compose_config
from pbga_torch.tracking.tensorboard import NullLogger


def test_the_stream_through_the_library_gives_the_replays_figures(tmp_path, every_file_has_provenance):
    online_world_model.main(
        ["--layouts", "4", "--learners", "online", "fixed_topology", "--pairs", "12", "--out", str(tmp_path / "study")]
    )
    runs = json.loads((tmp_path / "study" / "online_world_model.json").read_text())["runs"]
    settings = replay.settings(compose_config(["task=replay", "task.stride=1", "task.pairs=12", "progress=none"]))
    error = replay.run(settings, NullLogger(), tmp_path / "replay")["error"]
    (online, fixed) = runs
    assert online["error"] == pytest.approx(error["pbga"]["mean"], rel=1e-6)
    assert fixed["error"] == pytest.approx(error["fixed_topology_ga"]["mean"], rel=1e-6)
    assert online["persistence"] == pytest.approx(error["persistence"]["mean"], rel=1e-6)
    assert online["ratio"] == pytest.approx(online["error"] / online["persistence"])
    every_file_has_provenance(tmp_path / "study")


def test_engine_fields_and_hidden_layers_reach_both_online_learners(tmp_path):
    # PBGA with every promoter on and never changed is the fixed-topology GA, and the
    # replay with the same engine fields and hidden layers gives both figures.
    fields = ["mutation_scale=0.3", "promoter_probability=1.0", "promoter_mutation_rate=0.0"]
    online_world_model.main(
        ["--layouts", "4", "--learners", "online", "fixed_topology", "--pairs", "12", "--hidden", "4", "3"]
        + ["--engine", *fields, "--out", str(tmp_path / "study")]
    )
    results = json.loads((tmp_path / "study" / "online_world_model.json").read_text())
    online, fixed = results["runs"]
    assert results["settings"]["engine"] == {
        "mutation_scale": 0.3,
        "promoter_probability": 1.0,
        "promoter_mutation_rate": 0.0,
    }
    assert results["settings"]["hidden"] == [4, 3]
    assert online["error"] == fixed["error"]
    overrides = ["task=replay", "task.stride=1", "task.pairs=12", "task.hidden=[4,3]", "progress=none"]
    settings = replay.settings(compose_config(overrides + [f"pbga.{field}" for field in fields]))
    error = replay.run(settings, NullLogger(), tmp_path / "replay")["error"]
    assert online["error"] == pytest.approx(error["pbga"]["mean"], rel=1e-6)
    assert fixed["error"] == pytest.approx(error["fixed_topology_ga"]["mean"], rel=1e-6)


@pytest.mark.parametrize(
    ("field", "message"),
    [
        ("bogus=1", "unexpected keyword argument 'bogus'"),
        ("mutation_scale", "FIELD=VALUE"),
        ("mutation_scale=-1", "PBGAConfig.mutation_scale"),
    ],
)
def test_a_bad_engine_field_is_a_usage_error_naming_it(tmp_path, capsys, field, message):
    with pytest.raises(SystemExit) as exit:
        online_world_model.main(["--pairs", "3", "--engine", field, "--out", str(tmp_path)])
    assert exit.value.code == 2
    assert message in capsys.readouterr().err
