"""The generation-speed benchmark, at a tiny population (its numbers are for people)."""

from __future__ import annotations

import json
import time

import pytest

from benchmarks import generation_speed


@pytest.mark.slow
def test_each_population_size_gets_a_row_from_its_own_process(tmp_path, every_file_has_provenance):
    paths = generation_speed.main(["--sizes", "20", "40", "--repeats", "1", "--out", str(tmp_path)])
    rows = json.loads(paths[1].read_text())["rows"]
    assert [r["P"] for r in rows] == [20, 40] and all(r["generation_ms"] > 0 and r["naive_ms"] for r in rows)
    assert "| 40 | " in paths[0].read_text() and len(every_file_has_provenance(tmp_path)) == 2


def test_the_thread_clock_does_not_count_waiting():
    """A call that only waits takes its time on the wall clock and none on the thread's."""
    waits = {"wait": lambda: time.sleep(0.02)}
    wall = generation_speed.median_times(waits, 3, generation_speed.CLOCKS["wall"])["wait"]
    thread = generation_speed.median_times(waits, 3, generation_speed.CLOCKS["thread"])["wait"]
    assert wall >= 20 and thread < 5
