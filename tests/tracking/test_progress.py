"""Progress on a terminal (a bar) and elsewhere (log lines every N steps)."""

from __future__ import annotations

import io
import logging

import pytest

from pbga_torch.tracking.progress import Progress


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_outside_a_terminal_auto_logs_every_n_steps_and_the_last(caplog):
    caplog.set_level(logging.INFO, logger="pbga_torch.progress")
    with Progress(7, "MDB hermes", "auto", every=3, stream=io.StringIO()) as progress:
        for step in range(7):
            progress.update(f"wm={step}")
    assert progress.mode == "log"
    lines = [r.getMessage() for r in caplog.records]
    assert [line.split()[2] for line in lines] == ["3/7", "6/7", "7/7"]
    assert lines[-1].startswith("MDB hermes 7/7") and lines[-1].endswith("wm=6")


def test_on_a_terminal_auto_draws_a_bar_and_logs_nothing(caplog):
    caplog.set_level(logging.INFO, logger="pbga_torch.progress")
    terminal = Terminal()
    with Progress(4, "replay", "auto", every=1, stream=terminal) as progress:
        for _ in range(4):
            progress.update("pbga=1e-3")
    assert progress.mode == "bar" and not caplog.records
    assert "replay" in terminal.getvalue() and "4/4" in terminal.getvalue()


def test_none_shows_nothing(caplog):
    caplog.set_level(logging.INFO, logger="pbga_torch.progress")
    terminal = Terminal()
    with Progress(3, "x", "none", stream=terminal) as progress:
        progress.update("y")
    assert not caplog.records and terminal.getvalue() == ""


@pytest.mark.parametrize(
    ("mode", "every", "message"),
    [("sometimes", 1, r"^progress must be one of"), ("log", 0, r"^progress_every must be an integer >= 1")],
)
def test_bad_settings_are_refused(mode, every, message):
    with pytest.raises(ValueError, match=message):
        Progress(3, "x", mode, every)
