"""Checkpoints of a run: written atomically, the last few kept, the newest intact one read.

A checkpoint is one ``torch.save`` file, ``<run folder>/checkpoints/iteration_NNNNNNN.pt``.
It is written to a temporary file in the same folder, flushed and fsynced, then renamed
over its final name and the folder fsynced, so a kill at any moment leaves either the
previous checkpoints or the new one, never a half-written file under a checkpoint's name.
"""

from __future__ import annotations

import logging
import os
import pickle
import tempfile
from pathlib import Path
from typing import Any

import torch

from pbga_torch.core.checks import Integer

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
