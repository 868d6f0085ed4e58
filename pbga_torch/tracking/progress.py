"""Progress of a long run: a tqdm bar on a terminal, log lines elsewhere.

Under a pipe, Slurm or a Ray worker a bar is invisible or a mess of carriage returns, so
there the run writes a line through :mod:`logging` every ``every`` steps (and at the
last), with the same text the bar shows.
"""

from __future__ import annotations

import enum
import logging
import sys
import time
from typing import TextIO

from tqdm import tqdm

from pbga_torch.core.checks import Integer, OneOf


class ProgressMode(enum.StrEnum):
    """How a run shows its progress."""

    auto = "auto"  #: a bar on a terminal, log lines otherwise
    bar = "bar"
    log = "log"
    none = "none"


log = logging.getLogger("pbga_torch.progress")


class Progress:
    """Counts the steps of a run and shows them.

    Args:
        total: steps of the run.
        description: what is counted, e.g. ``"MDB hermes"``.
        mode: a :class:`ProgressMode` or its name.
        every: with log lines, one every this many steps (>= 1).
        stream: the terminal that ``auto`` looks at.
    """

    def __init__(
        self,
        total: int,
        description: str,
        mode: ProgressMode | str = ProgressMode.auto,
        every: int = 10,
        stream: TextIO | None = None,
    ) -> None:
        mode = OneOf(ProgressMode).check("progress", mode)
        self.every = Integer(low=1).check("progress_every", every)
        stream = sys.stderr if stream is None else stream
        if mode == "auto":
            mode = "bar" if stream.isatty() else "log"
        self.mode, self.total, self.description = mode, total, description
        self.done = 0
        self._start = time.perf_counter()
        self._bar = tqdm(total=total, desc=description, dynamic_ncols=True, file=stream) if mode == "bar" else None

    def resume_at(self, done: int) -> None:
        """Count ``done`` steps as already done (a resumed run)."""
        self.done = done
        if self._bar is not None:
            self._bar.update(done)

    def update(self, text: str) -> None:
        """One step done; ``text`` says where the run stands (errors, rates)."""
        self.done += 1
        if self._bar is not None:
            self._bar.set_postfix_str(text, refresh=False)
            self._bar.update()
        elif self.mode == "log" and (self.done % self.every == 0 or self.done == self.total):
            elapsed = time.perf_counter() - self._start
            log.info("%s %d/%d (%.0f s) %s", self.description, self.done, self.total, elapsed, text)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
