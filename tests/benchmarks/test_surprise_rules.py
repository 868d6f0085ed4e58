"""The surprise-rule study (benchmarks/surprise_rules.py): the rules on made-up records,
the verdict, and a short study writing its files."""

from __future__ import annotations

import json

import pytest

from benchmarks import surprise_rules


def records(n: int, old: float, new: float, from_record: int) -> list[dict]:
    """``n`` records of 2 perceptions whose memory errors are ``old``; the new pair's error
    is ``new`` from record ``from_record`` on, ``old`` before."""
    out = []
    for t in range(n):
        error = new if t >= from_record else old
        out.append(
            {
                "iteration": t,
                "size": t,
                "error": [error, old],
                **{key: [old, old] for key in ("mean", "median", "older_mean", "older_median")},
                "older_q90": [1.5 * old, 1.5 * old],
            }
        )
    return out


def test_the_rules_are_tested_once_the_memory_holds_five_windows():
    iterations, values = surprise_rules.rule_values(records(80, 1e-4, 1e-2, from_record=70))
    assert iterations[0] == 50  # the pair after the first 50
    at = {rule: dict(zip(iterations, v)) for rule, v in values.items()}
    assert at["memory_mean"][60] == pytest.approx(1.0)  # a steady window
    assert at["memory_mean"][79] == pytest.approx(100.0)  # all 10 of the window surprised
    assert at["memory_mean"][74] == pytest.approx(1.0)  # 5 of 10: the (lower) median is not yet moved
    assert at["memory_mean"][75] == pytest.approx(100.0)  # 6 of 10
    assert at["exceedances"][79] == 10 and at["exceedances"][60] == 0
    assert at["lowest_of_20"][79] == pytest.approx(100.0)


def run(change_at: int | None, changed_value: float) -> dict:
    """A run whose world surprises its model 100x once changed, and ``changed_value``x
    where a steady run would."""
    steady = records(100, 1e-4, changed_value * 1e-4, from_record=80)
    changed = records(100, 1e-4, 1e-2, from_record=80)
    return {"robot": "r", "seed": 0, "change_at": change_at, "records": changed if change_at else steady}


def test_a_rule_separates_only_when_every_steady_value_is_below_every_change():
    separated = surprise_rules.verdicts([run(None, 5.0), run(80, 0.0)], after=20)["memory_mean"]
    assert separated["separates"] and separated["steady_max"] == pytest.approx(5.0)
    assert separated["changed_min"] == pytest.approx(100.0)
    overlapping = surprise_rules.verdicts([run(None, 200.0), run(80, 0.0)], after=20)["memory_mean"]
    assert not overlapping["separates"]


@pytest.mark.slow
def test_the_study_writes_its_tables(tmp_path):
    argv = ["--robots", "hermes_paper", "--seeds", "0", "--iterations=55", "--change-at=52", "--after=3"]
    surprise_rules.main([*argv, f"--out={tmp_path}", "--jobs=1", "--", "pbga.population=20"])
    results = json.loads((tmp_path / "surprise_rules.json").read_text())
    assert [(r["robot"], r["change_at"]) for r in results["runs"]] == [("hermes_paper", None), ("hermes_paper", 52)]
    steady = results["verdicts"]["memory_mean"]["steady"]
    assert len(steady) == 2 and all(value > 0 for value in steady)  # the steady run, the mirrored one before its change
    assert set(results["verdicts"]) == set(surprise_rules.RULES)
    assert "| hermes_paper seed 0, mirrored after 52 |" in (tmp_path / "surprise_rules.md").read_text()


def test_a_robot_override_is_refused():
    with pytest.raises(SystemExit):
        surprise_rules.main(["--", "robot=pioneer"])
