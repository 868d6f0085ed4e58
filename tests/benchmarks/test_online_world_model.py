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
