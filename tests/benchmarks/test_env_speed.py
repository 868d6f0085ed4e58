"""The environment speed benchmark runs end to end (a smoke test; its numbers are for people)."""

from __future__ import annotations

from benchmarks import env_speed


def test_the_env_speed_benchmark_prints_every_section(capsys):
    env_speed.main(["--repeats", "1", "--thread-steps", "2", "--episodes", "1"])
    out = capsys.readouterr().out
    for section in ("Hermes", "Pioneer", "Options (Hermes)", "timestep 2 ms", "success"):
        assert section in out, section
