"""Memory estimates of a run, checked before anything is allocated."""

from __future__ import annotations

import contextlib
import os
import re
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import torch

import pbga_torch as pb
from pbga_torch.core.memory import ShortTermMemory
from pbga_torch.tasks import capacity
from pbga_torch.tasks.app import check_settings_of, compose_config, task_module
from pbga_torch.tasks.settings import ConfigError
from tests.test_experiment_configs import EXPERIMENTS, sweep_jobs

pytestmark = pytest.mark.filterwarnings(r"ignore:\s*'hydra/launcher/\w+' is validated against ConfigStore schema")

#: Sizes that no machine holds, each with the setting its refusal names first.
TOO_LARGE = [
    (["pbga.population=1000000000"], "world-model population (1 000 000 000 x", "pbga.population"),
    (["mdb.hidden=[100000,100000]"], "world-model population (400 x 10 001 500 010 genes", "pbga.population"),
    (
        ["mdb.strategy_population=100000000"],
        "strategies' rollouts (100 000 000 candidates x 16",
        "mdb.strategy_population",
    ),
    (["task=replay", "pbga.population=1000000000"], "PBGA population (1 000 000 000 x", "pbga.population"),
    (["task=replay", "task.hidden=[100000,100000]"], "PBGA population (100 x 10 001 400 008 genes", "pbga.population"),
]


@contextlib.contextmanager
def address_space_capped(spare: int = 2**31) -> Iterator[None]:
    """This process may map only ``spare`` bytes more than it has mapped now (Linux), so
    that an attempt to allocate a large population fails at once instead of taking the
    machine's memory; elsewhere, nothing is capped."""
    try:
        import resource

        mapped = int(Path("/proc/self/statm").read_text().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    except (ImportError, OSError, ValueError):
        yield
        return
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    cap = mapped + spare
    if hard != resource.RLIM_INFINITY and hard < cap:
        yield
        return
    resource.setrlimit(resource.RLIMIT_AS, (cap, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


@pytest.mark.parametrize(("overrides", "largest", "setting"), TOO_LARGE)
def test_a_run_too_large_for_any_machine_is_refused_at_once_without_allocating(overrides, largest, setting):
    cfg = compose_config(overrides)
    task = task_module(cfg)
    with address_space_capped(), pytest.raises(ConfigError) as refused:
        start = time.perf_counter()
        task.settings(cfg)
    assert time.perf_counter() - start < 1.0
    message = str(refused.value)
    assert re.fullmatch(
        rf"the run needs about [\d.]+ [TP]iB of memory, the largest part for the {re.escape(largest)}.*\); "
        rf"[\d.]+ [KMGTP]?i?B are available on cpu; lower {re.escape(setting)} or \S+",
        message,
    ), message


def test_the_refusal_gives_the_estimate_what_is_available_and_the_settings_to_lower(monkeypatch):
    monkeypatch.setattr(capacity, "available_bytes", lambda device: 21 * 2**30)
    cfg = compose_config(["pbga.population=1000000000"])
    with pytest.raises(ConfigError) as refused:
        task_module(cfg).settings(cfg)
    assert str(refused.value) == (
        "the run needs about 3.4 TiB of memory, the largest part for the world-model population "
        "(1 000 000 000 x 194 genes, float32); 21 GiB are available on cpu; lower pbga.population or mdb.hidden"
    )


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_the_defaults_and_every_experiment_fit_in_a_gibibyte(monkeypatch, name):
    monkeypatch.setattr(capacity, "available_bytes", lambda device: 2**30)
    check_settings_of([])
    check_settings_of(["task=replay"])
    for job in sweep_jobs(name):
        check_settings_of([f"experiment={name}", *job])


def test_nothing_is_checked_where_the_available_memory_is_unknown(monkeypatch):
    monkeypatch.setattr(capacity, "available_bytes", lambda device: None)
    cfg = compose_config(["pbga.population=1000000000"])
    assert task_module(cfg).settings(cfg).pbga.population == 1_000_000_000


def test_the_available_memory_is_known_on_the_cpu_of_linux_and_unknown_on_other_devices():
    if sys.platform == "linux":
        assert 0 < capacity.available_bytes(torch.device("cpu")) < 2**60
    assert capacity.available_bytes(torch.device("meta")) is None
    if torch.cuda.is_available():
        total = torch.cuda.mem_get_info()[1]
        assert 0 < capacity.available_bytes(torch.device("cuda")) <= total


@pytest.mark.parametrize("hidden", [(8, 8), (3,), (16, 4, 2)])
def test_the_gene_count_is_the_layouts(hidden):
    arch = pb.Architecture(7, hidden, 5)
    assert capacity.gene_count(arch.widths) == arch.layout.n_genes


@pytest.mark.parametrize(
    "config",
    [
        pb.PBGAConfig.online(population=300),
        pb.PBGAConfig.offline(population=300),
        pb.PBGAConfig.offline(population=300, refined="population", inheritance="baldwinian", dtype="float64"),
    ],
)
def test_an_engine_holds_no_more_than_its_estimate(config):
    """A lower bound of the estimate: the tensors an engine keeps after its generations."""
    arch = pb.Architecture(7, (8, 8), 5)
    memory = ShortTermMemory(50, 7, 5)
    memory.add(torch.rand(50, 7), torch.rand(50, 5))
    engine = pb.PBGA(arch, config, seed=0)
    for _ in range(3):
        engine.step(memory)

    def nbytes(value: object) -> int:
        if isinstance(value, torch.Tensor):
            return value.nbytes
        return sum(nbytes(v) for v in value.values()) if isinstance(value, dict) else 0

    state = engine.state_dict()
    del state["memory"]  # the memory is a part of its own
    held, working = capacity.engine_bytes(arch.widths, config, 50)
    assert nbytes(state) <= held
    assert held < held + working <= 20 * nbytes(state)


def test_the_estimate_grows_with_every_size_it_names():
    cfg = compose_config([])
    settings = task_module(cfg).settings(cfg)

    def total(**changes: object) -> int:
        mdb = settings.mdb.__class__(**{**settings.mdb.__dict__, **changes})
        return capacity.run_bytes(capacity.mdb_parts(mdb, settings.pbga, 5, 1, 11))

    base = total()
    for changes in (
        {"hidden": (64, 64)},
        {"strategy_population": 10_000},
        {"start_perceptions": 1_000},
        {"memory_capacity": 100_000},
        {"world_model_steps": 4},
    ):
        assert total(**changes) > base, changes


@pytest.mark.parametrize(
    ("n_bytes", "text"),
    [(512, "512 B"), (1536, "1.5 KiB"), (21 * 2**30, "21 GiB"), (412.4 * 2**30, "412 GiB"), (3 * 2**50, "3.0 PiB")],
)
def test_sizes_read_in_binary_units(n_bytes, text):
    assert capacity.size_text(n_bytes) == text
