"""Checkpoints of a run: when they are written (:class:`CheckpointConfig`), written
atomically, the last few kept, the newest intact one read; and stop signals deferred to
the end of the step under way (:func:`deferred_interruptions`).

A checkpoint is one ``torch.save`` file, ``<run folder>/checkpoints/iteration_NNNNNNN.pt``.
It is written to a temporary file in the same folder, flushed and fsynced, then renamed
over its final name and the folder fsynced, so a kill at any moment leaves either the
previous checkpoints or the new one, never a half-written file under a checkpoint's name.
"""

from __future__ import annotations

import logging
import os
import pickle
import signal
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

import pbga_torch
from pbga_torch.core.checks import Integer, check_settings, setting

log = logging.getLogger(__name__)

FOLDER = "checkpoints"
PREFIX, SUFFIX = "iteration_", ".pt"
#: The start of a checkpoint's name while it is written.
TEMPORARY = ".writing_"


class CheckpointError(ValueError):
    """No intact checkpoint where one was asked for."""


def checkpoint_paths(run_dir: Path) -> list[Path]:
    """The run's checkpoints, oldest first (temporary files are passed over)."""
    folder = Path(run_dir) / FOLDER
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.iterdir() if p.name.startswith(PREFIX) and p.name.endswith(SUFFIX))


def save_checkpoint(run_dir: Path, iteration: int, state: dict[str, Any], keep: int) -> Path:
    """Write ``state`` as the checkpoint of ``iteration`` (stored with it as ``"step"``, the
    step a resumed run's TensorBoard curves continue after), then delete all but the
    newest ``keep`` checkpoints and what a killed earlier write left; returns its path."""
    keep = Integer(low=1).check("checkpoint.keep", keep)
    folder = Path(run_dir) / FOLDER
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{PREFIX}{iteration:07d}{SUFFIX}"
    descriptor, temporary = tempfile.mkstemp(dir=folder, prefix=TEMPORARY, suffix=SUFFIX)
    umask = os.umask(0)
    os.umask(umask)
    os.fchmod(descriptor, 0o666 & ~umask)  # as open() would make it; mkstemp makes it private
    try:
        with os.fdopen(descriptor, "wb") as file:
            torch.save({**state, "step": iteration}, file)
            file.flush()
            os.fsync(file.fileno())
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    _fsync_folder(folder)
    for old in checkpoint_paths(run_dir)[:-keep]:
        old.unlink(missing_ok=True)
    for leftover in folder.glob(f"{TEMPORARY}*"):  # of a write that was killed
        leftover.unlink(missing_ok=True)
    return path


def load_latest(run_dir: Path) -> dict[str, Any]:
    """The newest checkpoint of ``run_dir`` that reads back whole; a damaged newer one is
    passed over with a warning.

    Raises:
        CheckpointError: when the folder has no checkpoint, or none reads back.
    """
    paths = checkpoint_paths(run_dir)
    if not paths:
        raise CheckpointError(f"resume: {Path(run_dir) / FOLDER} holds no checkpoint (iteration_*.pt)")
    for path in reversed(paths):
        try:
            state = torch.load(path, weights_only=False)
        except (EOFError, RuntimeError, pickle.UnpicklingError, OSError) as error:
            log.warning("checkpoint %s is damaged (%s); trying the one before it", path.name, error)
            continue
        state["path"] = str(path)
        return state
    raise CheckpointError(f"resume: none of the {len(paths)} checkpoints in {Path(run_dir) / FOLDER} reads back")


def _fsync_folder(folder: Path) -> None:
    descriptor = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


@dataclass(frozen=True)
class CheckpointConfig:
    """When the run saves itself (the ``checkpoint`` node).

    Attributes:
        every: write a checkpoint after every this many steps of the task (iterations of
            the MDB, pairs of a replay; >= 1), and always at the end of the run and when it
            is interrupted (Ctrl-C, SIGTERM).
        keep: the newest checkpoints kept (>= 1).
    """

    every: int = setting(20, Integer(low=1))
    keep: int = setting(2, Integer(low=1))

    def __post_init__(self) -> None:
        check_settings(self)


def settings_record(source: dict[str, Any]) -> dict[str, Any]:
    """What a checkpoint says of how it was made: the project's version and ``source``,
    the composed settings it was made with (a resumed run is rebuilt from them)."""
    return {"version": pbga_torch.__version__, "settings": source}


@dataclass
class StopRequest:
    """The signal that asked the run to stop, or 0."""

    requested: int = 0


@contextmanager
def deferred_interruptions() -> Iterator[StopRequest]:
    """Within the block, Ctrl-C (SIGINT) and SIGTERM (a scheduler stopping the job) only
    ask the run to stop: it finishes the step under way, whose state would be half
    changed, saves a checkpoint and raises KeyboardInterrupt. A second signal stops it at
    once, losing the step under way as a kill would."""
    stop = StopRequest()

    def request(signum: int, frame: object) -> None:
        if stop.requested:
            raise KeyboardInterrupt(f"signal {signum}")
        stop.requested = signum

    try:
        previous = {sig: signal.signal(sig, request) for sig in (signal.SIGINT, signal.SIGTERM)}
    except ValueError:  # not the main thread: leave signals alone
        yield stop
        return
    try:
        yield stop
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
