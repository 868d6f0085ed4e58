"""MDBConfig checks its settings once, naming the one that is wrong."""

from __future__ import annotations

import pytest

from pbga_torch.mdb import MDBConfig


@pytest.mark.parametrize(
    ("setting", "value", "message"),
    [
        ("iterations", 0, "MDBConfig.iterations must be an integer >= 1"),
        ("exploration", 1.5, "MDBConfig.exploration must be a probability in [0, 1]"),
        ("scorer", "oracle", "MDBConfig.scorer must be one of"),
        ("memory_policy", "lifo", "MDBConfig.memory_policy must be one of"),
        ("hidden", (8, 0), "MDBConfig.hidden[1] must be an integer >= 1, got 0"),
        ("surprise_threshold", 0.5, "MDBConfig.surprise_threshold must be a number > 1 or null, got 0.5"),
        ("surprise_window", 1, "MDBConfig.surprise_window must be an integer >= 2"),
        ("strategy_population", 2, "MDBConfig.strategy_population must be an integer >= 3"),
        ("exploration_floor", -0.1, "MDBConfig.exploration_floor must be a probability in [0, 1]"),
        ("event_memory", 0, "MDBConfig.event_memory must be an integer >= 1"),
        ("scored_world_models", 0, "MDBConfig.scored_world_models must be an integer >= 1"),
        ("pessimism", -1.0, "MDBConfig.pessimism must be a number >= 0"),
        ("training_episode_steps", 0, "MDBConfig.training_episode_steps must be an integer >= 1 or null"),
        ("near_starts", 2.0, "MDBConfig.near_starts must be a probability in [0, 1]"),
        ("near_reading", 0.0, "MDBConfig.near_reading must be a number in \\(0, 1]"),
        ("babbling_steps", -1, "MDBConfig.babbling_steps must be an integer >= 0"),
        ("babbling_episode_steps", 0, "MDBConfig.babbling_episode_steps must be an integer >= 1"),
    ],
)
def test_config_errors_name_the_setting(setting, value, message):
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        MDBConfig(**{setting: value})
