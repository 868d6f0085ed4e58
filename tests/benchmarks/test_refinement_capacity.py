"""The refinement-capacity benchmark (benchmarks/refinement_capacity.py) runs end to end, and
trains Adam at exactly the sizes PBGA's best networks express."""

from __future__ import annotations

import json

import pytest

from benchmarks import refinement_capacity


def test_adam_is_trained_at_the_sizes_of_pbgas_best_networks_and_at_the_maximum(tmp_path, capsys):
    refinement_capacity.main(["--seconds", "0.3", "--per-output", "1", "3", "--out", str(tmp_path)])
    result = json.loads((tmp_path / "same_inputs_2x2.json").read_text())
    pbga_runs = [run for run in result["runs"] if "pbga" in run]
    assert [run["refined_per_output"] for run in pbga_runs] == [1, 3]
    for run in pbga_runs:
        hidden = {tuple(h) for h in run["pbga"]["hidden"]}
        assert len(run["pbga"]["hidden"]) == 2  # one best network per output
        assert all(0 <= units <= 8 for size in hidden for units in size)
        adam_sizes = {tuple(a["hidden"]) for a in run["adam_at_pbga_sizes"]}
        assert {tuple(max(1, u) for u in size) for size in hidden} == adam_sizes
        assert run["pbga"]["generations"] >= 1 and len(run["pbga"]["errors"]) == 2
    (maximum,) = [run["adam_at_maximum"] for run in result["runs"] if "adam_at_maximum" in run]
    assert maximum["hidden"] == [8, 8] and maximum["steps"] >= 100
    assert "Adam, maximum size" in capsys.readouterr().out


def test_bad_arguments_are_refused():
    with pytest.raises(SystemExit):
        refinement_capacity.main(["--seconds", "0"])
