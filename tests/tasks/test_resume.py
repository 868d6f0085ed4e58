"""Checkpoints and resuming: a run stopped anywhere, even by SIGKILL, ends as the
uninterrupted run does."""

from __future__ import annotations

import hashlib
import json
import os
import random
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

import pbga_torch
from pbga_torch.mdb.brain import MDB
from pbga_torch.mdb.episode_workers import PendingEvaluation
from pbga_torch.tasks import mdb
from pbga_torch.tasks.app import compose_config
from pbga_torch.tasks.checkpoints import (
    CheckpointError,
    check_plain,
    checkpoint_paths,
    load_latest,
    read_checkpoint,
    save_checkpoint,
)
from pbga_torch.tracking.tensorboard import NullLogger

#: A run of seconds, evaluated twice and checkpointed after every iteration.
SHORT = [
    "mdb.iterations=8",
    "pbga.population=30",
    "mdb.evaluation_episodes=2",
    "mdb.evaluation_steps=3",
    "mdb.evaluation_every=4",
    "mdb.trace_steps=5",
    "mdb.start_perceptions=4",
    "mdb.horizon=2",
    "checkpoint.every=1",
    "checkpoint.keep=2",
    "progress=none",
]
#: The same run checkpointed every third iteration, so that a stop between them shows.
EVERY_THIRD = [o for o in SHORT if not o.startswith("checkpoint.every")] + ["checkpoint.every=3"]
#: The files whose bytes must not depend on interruptions.
RESULTS = ("mdb.pt", "world_model.pt")


def digest(folder: Path) -> dict[str, str]:
    """Hashes of the engines' state and the world model, and the summary without timing."""
    summary = json.loads((folder / "summary.json").read_text())
    summary.pop("timing")
    found = {name: hashlib.sha256((folder / name).read_bytes()).hexdigest() for name in RESULTS}
    return {**found, "summary": json.dumps(summary, sort_keys=True)}


def run_in_process(folder: Path, overrides: list[str], checkpoint: dict | None = None) -> None:
    settings = mdb.settings(compose_config(overrides))
    summary = mdb.run(settings, NullLogger(), folder, checkpoint)
    (folder / "summary.json").write_text(json.dumps(summary))


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory) -> dict[str, str]:
    folder = tmp_path_factory.mktemp("whole")
    run_in_process(folder, SHORT)
    return digest(folder)


@pytest.mark.parametrize(("stop_at", "sig"), [(1, signal.SIGINT), (4, signal.SIGTERM), (7, signal.SIGINT)])
def test_a_run_stopped_at_any_iteration_and_resumed_ends_as_the_uninterrupted_run(
    tmp_path, monkeypatch, uninterrupted, stop_at, sig
):
    """Ctrl-C or SIGTERM in the middle of an iteration (after its pair is stored, while
    it evolves): the run finishes that iteration, checkpoints it and stops."""
    real_evolve = MDB.evolve

    def interrupted(brain, current):
        if brain.iterations == stop_at - 1:
            os.kill(os.getpid(), sig)
        return real_evolve(brain, current)

    monkeypatch.setattr(MDB, "evolve", interrupted)
    with pytest.raises(KeyboardInterrupt, match=f"after iteration {stop_at}"):
        run_in_process(tmp_path, EVERY_THIRD)
    assert checkpoint_paths(tmp_path)[-1].name == f"iteration_{stop_at:07d}.pt"  # saved at the interruption
    monkeypatch.setattr(MDB, "evolve", real_evolve)
    run_in_process(tmp_path, EVERY_THIRD, load_latest(tmp_path))
    assert digest(tmp_path) == uninterrupted


@pytest.mark.xdist_group("resume_uninterrupted")
def test_evaluations_under_way_at_a_checkpoint_are_played_again_on_resume(tmp_path, monkeypatch, uninterrupted):
    """No evaluation counts as finished before the run waits for it (at its end), so the
    checkpoint at the stop holds the evaluation of iteration 4, still under way."""
    monkeypatch.setattr(PendingEvaluation, "done", lambda self: False)
    real_evolve = MDB.evolve

    def interrupted(brain, current):
        if brain.iterations == 4:
            os.kill(os.getpid(), signal.SIGINT)
        return real_evolve(brain, current)

    monkeypatch.setattr(MDB, "evolve", interrupted)
    with pytest.raises(KeyboardInterrupt, match="after iteration 5"):
        run_in_process(tmp_path, EVERY_THIRD)
    state = load_latest(tmp_path)["run"]
    assert [(u["baseline"], u["iteration"]) for u in state["unfinished"]] == [
        ("random", None),
        ("straight", None),
        ("hand_controller", None),
        (None, 1),
        (None, 4),
    ]
    monkeypatch.setattr(MDB, "evolve", real_evolve)
    run_in_process(tmp_path, EVERY_THIRD, load_latest(tmp_path))
    assert digest(tmp_path) == uninterrupted


def test_a_robot_whose_steering_is_mirrored_mid_run_resumes_in_the_world_of_its_iteration(tmp_path, monkeypatch):
    """The steering is mirrored after iteration 3 and restored after 6; a run stopped at 5
    resumes mirrored, and ends as the uninterrupted one. The baselines play both worlds."""
    overrides = [*EVERY_THIRD, "robot=hermes_paper", "robot.mirrored_steering=[3,6]"]
    whole = tmp_path / "whole"
    whole.mkdir()
    run_in_process(whole, overrides)
    summary = json.loads((whole / "summary.json").read_text())
    assert summary["run"]["mirrored_steering"] == [3, 6]
    assert set(summary["baselines"]) == {
        *("random", "straight", "hand_controller"),
        *("random_mirrored", "straight_mirrored", "hand_controller_mirrored"),
    }
    intact = tmp_path / "intact"
    intact.mkdir()
    run_in_process(intact, [*EVERY_THIRD, "robot=hermes_paper"])
    assert digest(intact)["mdb.pt"] != digest(whole)["mdb.pt"]  # the mirrored iterations learnt another world
    real_evolve = MDB.evolve

    def interrupted(brain, current):
        if brain.iterations == 4:
            os.kill(os.getpid(), signal.SIGINT)
        return real_evolve(brain, current)

    resumed = tmp_path / "resumed"
    resumed.mkdir()
    monkeypatch.setattr(MDB, "evolve", interrupted)
    with pytest.raises(KeyboardInterrupt, match="after iteration 5"):
        run_in_process(resumed, overrides)
    monkeypatch.setattr(MDB, "evolve", real_evolve)
    run_in_process(resumed, overrides, load_latest(resumed))
    assert digest(resumed) == digest(whole)


@pytest.mark.xdist_group("resume_uninterrupted")
def test_evaluations_played_in_this_process_give_the_run_played_by_worker_processes(tmp_path, uninterrupted):
    """The default run plays its evaluations in two worker processes while it learns."""
    run_in_process(tmp_path, [*SHORT, "mdb.evaluation_workers=0"])
    assert digest(tmp_path) == uninterrupted


def test_a_damaged_newest_checkpoint_falls_back_to_the_one_before_with_a_warning(tmp_path, caplog):
    save_checkpoint(tmp_path, 1, {"x": torch.zeros(3)}, keep=3)
    newest = save_checkpoint(tmp_path, 2, {"x": torch.ones(3)}, keep=3)
    newest.write_bytes(newest.read_bytes()[:40])  # truncated, as a full disk would leave it
    state = load_latest(tmp_path)
    assert torch.equal(state["x"], torch.zeros(3)) and state["path"].endswith("iteration_0000001.pt")
    assert "iteration_0000002.pt is damaged" in caplog.text


def test_only_the_newest_checkpoints_are_kept_and_none_is_a_clear_error(tmp_path):
    with pytest.raises(CheckpointError, match="holds no checkpoint"):
        load_latest(tmp_path)
    for iteration in range(1, 6):
        save_checkpoint(tmp_path, iteration, {"i": iteration}, keep=2)
    assert [p.name for p in checkpoint_paths(tmp_path)] == ["iteration_0000004.pt", "iteration_0000005.pt"]
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == [
        "iteration_0000004.pt",
        "iteration_0000005.pt",
    ]


def test_a_checkpoint_records_the_version_and_the_settings(tmp_path):
    run_in_process(tmp_path, [*SHORT, "mdb.iterations=2"])
    state = load_latest(tmp_path)
    assert state["version"] == pbga_torch.__version__
    assert state["settings"]["mdb"]["iterations"] == 2 and state["settings"]["pbga"]["population"] == 30
    assert state["brain"]["iterations"] == 2 and len(state["run"]["records"]) == 2


def test_a_checkpoint_and_the_saved_states_are_plain_data_that_load_with_weights_only(tmp_path):
    """Every entry of the checkpoint (history, evaluations under way, simulator state,
    engines) is plain; the result files and an engine's state load with weights_only."""
    run_in_process(tmp_path, [*SHORT, "mdb.iterations=4"])
    state = load_latest(tmp_path)
    state.pop("path")
    check_plain(state)
    assert state["run"]["first_genes"]["genes"].dim() == 2
    brain = torch.load(tmp_path / "mdb.pt", weights_only=True)
    torch.load(tmp_path / "world_model.pt", weights_only=True)
    engine = tmp_path / "engine.pt"
    torch.save(brain["world_models"], engine)
    check_plain(torch.load(engine, weights_only=True))


def test_sigterm_checkpoints_and_says_so_in_one_line(tmp_path):
    """The app's line at a stop: the signal, the iteration, the checkpoint, how to resume."""
    folder = tmp_path / "run"
    process = start(folder, resume=False)
    for line in process.stdout:
        if re.search(r"MDB hermes 2/8", line):
            process.send_signal(signal.SIGTERM)
            break
    output = process.communicate(timeout=120)[0]
    assert process.returncode == 128 + signal.SIGTERM and "Traceback" not in output, output[-3000:]
    last = output.strip().splitlines()[-1]
    assert re.fullmatch(
        rf"pbga: stopped by SIGTERM after iteration (\d); checkpoint {folder}/checkpoints/iteration_000000\1\.pt; "
        rf"resume with: pbga resume={folder}",
        last,
    ), last


PBGA = Path(sys.executable).with_name("pbga")


def start(folder: Path, resume: bool) -> subprocess.Popen:
    arguments = (
        [f"resume={folder}", "progress=log", "progress_every=1"]
        if resume
        else [*SHORT[:-1], "progress=log", "progress_every=1", f"hydra.run.dir={folder}", "overwrite=true"]
    )
    return subprocess.Popen([str(PBGA), *arguments], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def killed_until_done(folder: Path, rng: random.Random, kill_budget: int) -> int:
    """Run into ``folder``, SIGKILL it and resume it until it finishes; returns the kills.

    A run killed before its first checkpoint is started again over what it left
    (``overwrite=true``). A kill lands either at a random moment of the first 2.5 s (start-up, first
    iterations) or right after the run logs 1 or 2 more iterations, plus up to 15 ms (a
    checkpoint takes a few ms to write, so some kills land while one is being written).
    Each resume must start from the newest checkpoint, never older than the last
    iteration the killed process logged (it logs an iteration after checkpointing it).
    """
    kills = last_logged = 0
    while True:
        process = start(folder, resume=bool(checkpoint_paths(folder)))
        by_clock = kills < kill_budget and rng.random() < 0.3
        more = rng.randint(1, 2) if kills < kill_budget and not by_clock else None
        if by_clock:
            time.sleep(rng.uniform(0.3, 2.5))
            process.send_signal(signal.SIGKILL)
        new = 0
        for line in process.stdout:
            resumed = re.search(r"resuming .* from iteration_(\d+)\.pt", line)
            if resumed:
                assert int(resumed.group(1)) >= last_logged, line
            done = re.search(r"MDB hermes (\d+)/8", line)
            if done:
                last_logged, new = int(done.group(1)), new + 1
                if more is not None and new >= more:
                    time.sleep(rng.uniform(0.0, 0.015))
                    process.send_signal(signal.SIGKILL)
                    break
        process.wait(timeout=120)
        if process.returncode == 0:
            return kills
        assert process.returncode == -signal.SIGKILL, process.returncode
        kills += 1
        for path in checkpoint_paths(folder):
            read_checkpoint(path)  # every file under a checkpoint's name reads back whole


#: SIGKILLs of the random-moment test, over as many runs as they take.
KILLS = 6


@pytest.mark.slow
@pytest.mark.xdist_group("resume_uninterrupted")
def test_sigkill_at_random_moments_never_loses_a_finished_iteration(tmp_path, uninterrupted):
    """6 SIGKILLs over a few runs; every run, however often it was killed and resumed,
    ends equal to the uninterrupted one byte for byte, and its TensorBoard curve holds
    every step once (kills inside checkpoint writes are tested 20 times over in
    tests/tasks/test_checkpoints.py)."""
    rng = random.Random(0)
    kills = runs = 0
    while kills < KILLS:
        folder = tmp_path / f"run{runs}"
        kills += killed_until_done(folder, rng, KILLS - kills)
        runs += 1
        assert digest(folder) == uninterrupted, folder
        events = EventAccumulator(str(folder / "tensorboard"))
        events.Reload()
        assert [e.step for e in events.Scalars("world_model/best_error/0")] == list(range(1, 9)), folder
    assert kills == KILLS
