"""Every experiment config (configs/experiment/*.yaml) composes with the app's config and
its settings pass the app's checks, in each job of the sweep it names."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from hydra import compose, initialize_config_module
from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra.core.override_parser.overrides_parser import OverridesParser

from benchmarks import mdb_table
from pbga_torch.tasks.app import check_settings_of, compose_config
from tests.tiny_runs import TINY_MDB

ROOT = Path(__file__).resolve().parents[1]
# configs/hydra/launcher/*.yaml carry the plugins' names on purpose (pbga_torch.tasks.app).
pytestmark = pytest.mark.filterwarnings(r"ignore:\s*'hydra/launcher/\w+' is validated against ConfigStore schema")
EXPERIMENTS = sorted(p.stem for p in (ROOT / "configs" / "experiment").glob("*.yaml"))


def sweep_jobs(name: str) -> list[list[str]]:
    """The overrides of each job of the sweep the experiment's ``hydra.sweeper.params``
    names (one job without overrides when it names none)."""
    with initialize_config_module(version_base="1.3", config_module="pbga_torch.configs"):
        cfg = compose("config", [f"experiment={name}"], return_hydra_config=True)
    params = cfg.hydra.sweeper.get("params") or {}
    parsed = OverridesParser.create().parse_overrides([f"{key}={value}" for key, value in params.items()])
    return [job for batch in BasicSweeper.split_arguments(parsed, None) for job in batch]


def test_the_experiments_are_there_and_packaged():
    assert {"hermes_paper", "hermes_obstacles", "pioneer_wall_following", "mdb_table"} <= set(EXPERIMENTS)
    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert "pbga_torch.configs.experiment" in setuptools["packages"]
    assert "*/*.yaml" in setuptools["package-data"]["pbga_torch.configs"]
    for name in EXPERIMENTS:
        first = (ROOT / "configs" / "experiment" / f"{name}.yaml").read_text().splitlines()[0]
        assert first == "# @package _global_", name


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_every_experiment_composes_and_passes_the_apps_checks(name):
    for job in sweep_jobs(name):
        check_settings_of([f"experiment={name}", *job])


def test_an_experiment_sets_the_task_and_the_command_line_still_wins():
    assert compose_config(["experiment=hermes_paper"]).robot.name == "hermes_paper"
    assert compose_config(["experiment=hermes_paper", "robot=pioneer"]).robot.name == "pioneer"
    replay = compose_config(["experiment=replay_stride1"])
    assert replay.task.name == "replay" and replay.task.stride == 1
    assert len(sweep_jobs("mdb_table")) == 30


@pytest.mark.slow
def test_the_mdb_table_sweep_runs_and_makes_its_table(tmp_path):
    """The experiment's sweep, cut to one robot and seed at tiny settings (the command line
    wins over the experiment's sweeper params), and the table made from it."""
    command = [str(Path(sys.executable).with_name("pbga")), "-m", "experiment=mdb_table", "robot=hermes_paper"]
    command += ["seed=0", *TINY_MDB, f"hydra.sweep.dir={tmp_path / 'sweep'}"]
    subprocess.run(command, cwd=tmp_path, check=True, capture_output=True, text=True, timeout=300)
    assert len(list((tmp_path / "sweep").glob("*/summary.json"))) == 2  # predict_change true and false
    paths = mdb_table.main([str(tmp_path / "sweep"), "--compare", "mdb.predict_change=false", "--out", str(tmp_path)])
    assert "| hermes_paper | 0 | 0." in paths[0].read_text() and "not run" not in paths[0].read_text()
