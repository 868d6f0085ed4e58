"""The iteration-speed benchmark, on a tiny brain."""

from __future__ import annotations

from benchmarks import iteration_speed


def test_each_variant_gets_a_row_with_its_real_time_factor(capsys):
    iteration_speed.main(
        ["--variants", "mdb.strategy_population=5", "--warmup=1", "--iterations=2", "--rounds=2"]
        + ["--", "pbga.population=20", "mdb.strategy_population=10", "mdb.start_perceptions=2", "mdb.horizon=2"]
    )
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| ")]
    assert [r.split(" | ")[0] for r in rows] == ["| variant", "| ---", "| defaults", "| mdb.strategy_population=5"]
    for row in rows[2:]:
        iteration, evolution, factor = row.strip("| ").split(" | ")[1:]
        assert 0 < float(evolution) <= float(iteration) and float(factor.rstrip("x")) > 0
