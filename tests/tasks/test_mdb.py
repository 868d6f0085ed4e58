"""The mdb task's loop: what it does before the first iteration."""

from __future__ import annotations

import logging

from pbga_torch.tasks import mdb
from pbga_torch.tasks.app import compose_config
from pbga_torch.tracking.tensorboard import NullLogger
from tests.tiny_runs import TINY_MDB

#: A run of seconds.
TINY = [*TINY_MDB, "mdb.evaluation_workers=0"]


def test_motor_babbling_is_remembered_before_the_first_iteration(tmp_path, caplog):
    settings = mdb.settings(compose_config([*TINY, "mdb.babbling_steps=12", "mdb.babbling_episode_steps=5"]))
    with caplog.at_level(logging.INFO, logger="pbga_torch.tasks.mdb"):
        summary = mdb.run(settings, NullLogger(), tmp_path)
    assert summary["run"]["memory_size"] == 12 + 3
    assert summary["run"]["iterations"] == 3
    assert any(m.startswith("motor babbling: 12 random steps in ") for m in caplog.messages)


def test_without_babbling_the_memory_holds_the_loop_s_steps_only(tmp_path):
    summary = mdb.run(mdb.settings(compose_config(TINY)), NullLogger(), tmp_path)
    assert summary["run"]["memory_size"] == 3
