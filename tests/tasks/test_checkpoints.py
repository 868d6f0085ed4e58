"""The checkpoint writer: a SIGKILL in the middle of a write leaves the checkpoints before
it intact, and the leftover of the interrupted write is cleared by the next one."""

from __future__ import annotations

import hashlib
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from pbga_torch.tasks.checkpoints import FOLDER, TEMPORARY, checkpoint_paths, load_latest, save_checkpoint

#: Writes checkpoints 1, 2, ... of about 16 MB each (tens of ms to write and fsync), one
#: after the other, each holding a checksum of its payload, and prints each number once the
#: write has returned.
WRITER = """
import hashlib
import sys
import torch
from pbga_torch.tasks.checkpoints import save_checkpoint
run_dir, start = sys.argv[1], int(sys.argv[2])
payload = torch.randn(4_000_000, generator=torch.Generator().manual_seed(start))
digest = hashlib.sha256(payload.numpy().tobytes()).hexdigest()
for iteration in range(start, start + 10_000):
    save_checkpoint(run_dir, iteration, {"payload": payload, "sha256": digest}, keep=2)
    print(iteration, flush=True)
"""


def sha256(tensor: torch.Tensor) -> str:
    return hashlib.sha256(tensor.numpy().tobytes()).hexdigest()


def intact(path: Path) -> bool:
    state = torch.load(path, weights_only=True)
    return sha256(state["payload"]) == state["sha256"] and path.name.endswith(f"{state['step']:07d}.pt")


@pytest.mark.slow
def test_sigkill_during_checkpoint_writes_leaves_the_finished_checkpoints_intact(tmp_path):
    """20 SIGKILLs of a process that does nothing but write checkpoints, so most of them
    land inside a write (seen from its temporary file left behind). After each: every file
    under a checkpoint's name reads back whole, the newest is the last write that returned
    (or the one under way, if its rename had happened), and the next writer clears the
    leftover."""
    rng = random.Random(0)
    folder = tmp_path / FOLDER
    last_done, mid_write = 0, 0
    for _ in range(20):
        writer = subprocess.Popen(
            [sys.executable, "-c", WRITER, str(tmp_path), str(last_done + 1)], stdout=subprocess.PIPE, text=True
        )
        last_done = int(writer.stdout.readline())  # wait for one finished write
        time.sleep(rng.uniform(0.0, 0.15))
        writer.send_signal(signal.SIGKILL)
        finished, _ = writer.communicate()
        last_done = max([last_done, *map(int, finished.split())])
        leftovers = [p for p in folder.iterdir() if p.name.startswith(TEMPORARY)]
        mid_write += bool(leftovers)
        paths = checkpoint_paths(tmp_path)
        assert 1 <= len(paths) <= 3 and all(intact(p) for p in paths)
        assert load_latest(tmp_path)["step"] in (last_done, last_done + 1)
        last_done = load_latest(tmp_path)["step"]
    assert mid_write >= 10, f"only {mid_write} of 20 kills landed inside a write"
    save_checkpoint(tmp_path, last_done + 1, {"payload": torch.zeros(1), "sha256": sha256(torch.zeros(1))}, keep=2)
    assert not [p for p in folder.iterdir() if p.name.startswith(TEMPORARY)]


def test_a_checkpoint_gets_the_permissions_of_a_file_opened_normally(tmp_path):
    path = save_checkpoint(tmp_path, 1, {"x": 1}, keep=1)
    plain = tmp_path / "plain"
    plain.write_bytes(b"")
    assert path.stat().st_mode & 0o777 == plain.stat().st_mode & 0o777
