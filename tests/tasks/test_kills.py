"""SIGKILLs at random moments, in the final writes too, leave every result file of a run
absent or whole, and the run resumed after them ends as the uninterrupted one
(:mod:`benchmarks.kill_soak`, whose command makes 20)."""

from __future__ import annotations

import pytest

from benchmarks import kill_soak

#: Kills of the test, over as many runs as they take.
KILLS = 4


@pytest.mark.slow
def test_sigkills_in_the_final_writes_leave_every_result_file_absent_or_whole(tmp_path):
    results = kill_soak.soak(KILLS, seed=0, root=tmp_path)
    assert results["kills"] == KILLS and results["files_checked"] > 0
    assert results["torn"] == []
    assert results["in_final_writes"] >= results["kills"] - results["by_clock"] >= 2
    assert results["runs_identical"] == results["runs"]
