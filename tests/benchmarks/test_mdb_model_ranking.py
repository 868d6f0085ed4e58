"""The ranking of a run's strategy against the hand controller through the run's own
models (benchmarks/mdb_model_ranking.py)."""

from __future__ import annotations

import json

import numpy as np
import torch

from benchmarks import mdb_model_ranking as ranking
from pbga_torch.tasks import mdb
from pbga_torch.tasks.app import compose_config
from pbga_torch.tracking.tensorboard import NullLogger
from tests.tiny_runs import TINY_MDB

#: A run of seconds with the events and three scored world models.
TINY = [
    "mdb=foresight",
    *TINY_MDB,
    "mdb.evaluation_workers=0",
    "mdb.babbling_steps=30",
    "mdb.babbling_episode_steps=10",
]


def test_the_controller_reads_the_perceptions_at_their_observation_indices():
    policy = ranking.controller_policy(lambda observation: np.array([2 * observation[3] - 1]), (3, 5), 6)
    perception = torch.tensor([[0.25, 0.9], [0.75, 0.1]], dtype=torch.float64)
    assert torch.allclose(policy(perception), torch.tensor([[0.25], [0.75]], dtype=torch.float64))


def test_the_arrival_rule_arrives_where_the_predicted_distance_is_within_reach():
    def world(pair):
        return pair[:, :2] * 2  # the next perception: twice the current one

    arrival = ranking.arrival_rule(world, 1, 0.1)
    pair = torch.tensor([[0.9, 0.04, 0.5], [0.0, 0.06, 0.5]], dtype=torch.float64)
    assert arrival(pair).tolist() == [[1.0], [0.0]]


def test_it_scores_both_policies_through_every_scored_world_model(tmp_path, every_file_has_provenance):
    run = tmp_path / "run"
    run.mkdir()
    summary = mdb.run(mdb.settings(compose_config(TINY)), NullLogger(), run)
    (run / "summary.json").write_text(json.dumps(summary))
    out = tmp_path / "out"
    ranking.main(["--run", str(run), "--out", str(out), "--starts", "4", "--", *TINY])
    results = json.loads((out / "mdb_model_ranking.json").read_text())
    (entry,) = results["runs"]
    assert set(entry["rows"]) == {"MDB strategy", "hand controller"}
    for row in entry["rows"].values():
        assert len(row["per_model"]) == 3 and 0.0 <= row["contact"] <= 1.0
        assert row["pessimistic"] == row["mean"] - row["std"]  # mdb.pessimism=1
    assert entry["achieved"]["MDB strategy"] == summary["evaluations"][-1]["success"]
    contact = entry["event_memories"]["contact"]
    assert contact["steps"] == 30 + 3 and contact["rate"] == contact["happened"] / 33
    every_file_has_provenance(out)
