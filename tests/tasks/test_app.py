"""The Hydra application: composition, config checks, the main command and a joblib sweep."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import onnxruntime
import pytest
import torch
from hydra import compose, initialize_config_module
from hydra.errors import ConfigCompositionException
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from pbga_torch.core.config import DType
from pbga_torch.mdb.config import Scorer
from pbga_torch.tasks import mdb
from pbga_torch.tasks.app import compose_config, task_module
from pbga_torch.tasks.settings import ConfigError, run_config
from pbga_torch.tracking.progress import ProgressMode
from tests.tiny_runs import TINY_MDB

#: settings that make a run take seconds
TINY = TINY_MDB  # its first override is mdb.iterations
PBGA = Path(sys.executable).with_name("pbga")
README = Path(__file__).resolve().parents[2] / "README.md"


def readme_main_command() -> list[str]:
    """The README's main command: the first ``pbga`` command of its shell blocks, as words."""
    blocks = re.findall(r"```(?:bash|sh|console)\n(.*?)```", README.read_text(), re.S)
    commands = [
        m.group(1).split() for block in blocks for m in re.finditer(r"(?:^|&&)\s*(pbga\b[^#&\n]*)", block, re.M)
    ]
    assert commands, "README.md shows no `pbga` command"
    return commands[0]


def composed(*overrides: str):
    return compose_config(overrides)


def test_defaults_compose_into_checked_settings():
    cfg = composed()
    settings = mdb.settings(cfg)
    assert cfg.task.name == "mdb" and cfg.task.subject == "hermes"
    assert settings.robot.name == "hermes" and settings.robot.success == "reached"
    assert settings.robot.perception_indices == (0, 1, 8, 9, 10)  # distance, angle, IR left, front, right
    assert settings.robot.body(settings.robot.make_env()).circular == (1,)
    assert settings.mdb.hidden == (8, 8) and settings.mdb.iterations == 200
    assert settings.pbga.population == 400
    assert (settings.run.seed, settings.run.device, settings.run.threads) == (0, "cpu", 1)
    assert settings.robot.satisfaction(np.array([0.0, 0.5] + [1.0] * 9)) == pytest.approx(1.0)
    assert settings.robot.satisfaction(np.array([0.0, 0.5] + [1.0] * 7 + [0.0, 1.0])) == 0.0  # touching


def test_the_papers_hermes_task_has_no_obstacles_and_perceives_distance_and_angle():
    settings = mdb.settings(composed("robot=hermes_paper"))
    env = settings.robot.make_env()
    assert settings.robot.perception_indices == (0, 1) and not env.unwrapped.obstacles
    assert len(env.unwrapped.sim.box_geoms) == 4  # the walls only


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("pbga.mutation_rate=2.0", r"pbga\.mutation_rate must be a probability in \[0, 1\], got 2\.0"),
        ("pbga.population=1", r"pbga\.population must be an integer >= 2"),
        ("mdb.iterations=0", r"mdb\.iterations must be an integer >= 1, got 0"),
        ("+mdb.speed=3", r"mdb\.speed is not a setting"),
        ("+speed=3", r"speed is not read by task mdb"),
        ("robot.perception=pbga_torch.envs.hermes.NOWHERE", r"robot\.perception must be a dotted path"),
        ("robot.env=Nowhere-v0", r"robot\.env must be a registered gymnasium id"),
        ("robot.circular=pbga_torch.envs.hermes.NOWHERE", r"robot\.circular must be a dotted path"),
        ("robot.mirrored_steering=[4,2]", r"robot\.mirrored_steering must be increasing, got \[4, 2\]"),
        ("robot.mirrored_steering=[0]", r"robot\.mirrored_steering\[0\] must be an integer >= 1, got 0"),
    ],
)
def test_a_bad_value_stops_with_an_error_naming_the_key(override, message):
    cfg = composed(override)
    with pytest.raises(ConfigError, match=message):
        task_module(cfg).settings(cfg)


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("mdb.scorer=oracle", r"Invalid value 'oracle', expected one of \[satisfaction, internal_model\]"),
        ("pbga.dtype=float16", r"Invalid value 'float16', expected one of \[float32, float64\]"),
        ("mdb.memory_policy=lru", r"Invalid value 'lru', expected one of \[fifo, diverse\]"),
        ("mdb.iterations=many", r"Value 'many' of type 'str' could not be converted to Integer"),
    ],
)
def test_a_wrong_type_or_choice_stops_the_composition(override, message):
    """Choices are enums and numbers typed in the schemas, so Hydra refuses them while it
    composes, before any task code runs."""
    with pytest.raises(ConfigCompositionException) as caught:
        composed(override)
    assert re.search(message, str(caught.value.__cause__))


def test_a_choice_is_an_enum_member_given_as_its_name():
    settings = mdb.settings(composed("mdb.scorer=internal_model", "pbga.dtype=float64", "progress=log"))
    assert settings.mdb.scorer is Scorer.internal_model and settings.pbga.dtype is DType.float64
    assert settings.run.progress is ProgressMode.log and settings.pbga.torch_dtype == torch.float64


def test_a_refused_env_argument_names_the_key():
    with pytest.raises(ConfigError, match=r"robot\.env_kwargs: period must be a number in \[0\.01, 10\]"):
        mdb.settings(composed("robot.env_kwargs.period=100"))


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("seed=-1", r"^seed must be an integer >= 0"),
        ("threads=0", r"^threads must be an integer >= 1"),
        ("progress=sometimes", r"^progress must be one of \['auto', 'bar', 'log', 'none'\]"),
        ("device=tpu9", r"^device must name"),
    ],
)
def test_shared_settings_are_checked(override, message):
    with pytest.raises(ConfigError, match=message):
        run_config(composed(override))


@pytest.mark.parametrize(
    ("launcher", "target", "setting"),
    [
        ("joblib", "hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher", ("n_jobs", 2)),
        (
            "submitit_slurm",
            "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher",
            ("cpus_per_task", 2),
        ),
        (
            "ray",
            "hydra_plugins.hydra_ray_launcher.ray_launcher.RayLauncher",
            ("ray", {"init": {"address": None, "object_store_memory": None}, "remote": {"num_cpus": 1}}),
        ),
    ],
)
@pytest.mark.filterwarnings("ignore:\\s*'hydra/launcher/\\w+' is validated against ConfigStore schema")
def test_launcher_configs_are_ready(launcher, target, setting):
    with initialize_config_module(version_base="1.3", config_module="pbga_torch.configs"):
        cfg = compose("config", overrides=[f"hydra/launcher={launcher}"], return_hydra_config=True)
    assert cfg.hydra.launcher._target_ == target
    assert cfg.hydra.launcher[setting[0]] == setting[1]


def read_events(folder: Path) -> EventAccumulator:
    events = EventAccumulator(str(folder), size_guidance={"scalars": 0, "images": 0, "tensors": 0})
    events.Reload()
    return events


@pytest.mark.slow
def test_the_readme_main_command_writes_models_summary_figures_and_events(tmp_path):
    program, *arguments = readme_main_command()
    assert program == "pbga"
    result = subprocess.run(
        [str(PBGA), *arguments, *TINY, f"hydra.run.dir={tmp_path}"], capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, result.stderr[-3000:]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["run"] == {
        "task": "mdb",
        "robot": "hermes",
        "seed": 0,
        "iterations": 3,
        "memory_size": 3,
        "threads": 1,
        "mirrored_steering": [],
    }
    assert [e["iteration"] for e in summary["evaluations"]] == [1, 3]
    assert_the_end_of_the_output_says_what_happened(result, summary, tmp_path)
    assert summary["reliability"] == {"simulator_faults": 0, "bad_readings": 0}
    assert summary["task"]["memory_forgettings"] == 0  # 3 iterations: too few pairs to test the surprise
    timing = summary["timing"]
    assert timing["real_time_factor"] > 0
    # the whole task, evaluations included, is slower than its iterations alone
    assert 3 * timing["iteration_wall_s_mean"] < timing["task_wall_s"]
    assert timing["task_real_time_factor"] == pytest.approx(3 * 0.5 / timing["task_wall_s"])
    assert all(m.startswith("6-") for m in summary["world_model"]["modules"])  # 5 perceptions and the turn
    assert set(summary["baselines"]) == {"random", "straight", "hand_controller"}
    for entry in [*summary["evaluations"], *summary["baselines"].values()]:
        assert {"episodes", "success", "satisfaction", "collisions", "steps"} <= set(entry)
    for name in (
        "predictions",
        "evaluations",
        "paths",
        "world_model_errors",
        "species_world_model",
        "species_internal_model",
        "species_strategy",
    ):
        assert (tmp_path / f"{name}.png").read_bytes()[:4] == b"\x89PNG"
    state = torch.load(tmp_path / "world_model.pt")
    assert all(k.startswith("model.networks.") for k in state)  # a ChangeModel (mdb.predict_change)
    session = onnxruntime.InferenceSession(str(tmp_path / "world_model.onnx"))
    prediction = session.run(None, {"perception": np.full((5, 6), 0.5, dtype=np.float32)})[0]
    assert prediction.shape == (5, 5)
    assert len(list((tmp_path / "tensorboard").iterdir())) == 1  # one writer per run
    events = read_events(tmp_path / "tensorboard")
    scalars = events.Tags()["scalars"]
    assert [e.step for e in events.Scalars("world_model/best_error/1")] == [1, 2, 3]
    assert {
        "world_model/species/11111",
        "strategy/species/1",
        "internal_model/expressed/hidden",
        "mdb/satisfaction",
        "reliability/simulator_faults",
        "task/success",
        "task/collisions",
        "task/satisfaction_gap",
        "baseline/hand_controller/success",
        "mdb/collisions",
        "mdb/forgettings",
        "time/real_time_factor",
        "time/strategies_wall_s",
        "time/world_models_wall_s",
        "summary/task/success_last",
    } <= set(scalars)
    assert not {"summary/run/seed", "summary/timing/threads", "summary/seed"} & set(scalars)
    assert {"figures/predictions", "figures/species_world_model", "figures/paths"} <= set(events.Tags()["images"])
    assert "world_model/modules/text_summary" in events.Tags()["tensors"]
    layout = layout_charts(events)
    assert layout["world_model"]["species (individuals per output pattern)"] == ["^world_model/species/"]
    assert layout["strategy"]["best error per output"] == ["^strategy/best_error/"]
    parts = re.compile(layout["task"]["evolution time by part"][0])
    assert {tag for tag in scalars if parts.match(tag)} == {
        f"time/{part}_wall_s" for part in ("world_models", "internal_models", "assembly", "strategies")
    }


def assert_the_end_of_the_output_says_what_happened(result: subprocess.CompletedProcess, summary: dict, folder: Path):
    """The run's last lines: the last evaluation's success with its interval beside the
    three baselines, and where the results are; the metrics only in the log file."""
    lines = result.stdout.strip().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("MDB on hermes, 3 iterations, seed 0: 2 "))
    report = lines[start:]
    assert len(report) <= 10
    last = summary["evaluations"][-1]
    low, high = last["success_interval"]
    assert report[2].startswith("  MDB after iteration 3 ")
    assert f"{last['success']:.2f} [{low:.2f}, {high:.2f}]" in report[2]
    for k, name in enumerate(("random", "straight", "hand_controller")):
        baseline = summary["baselines"][name]
        assert report[3 + k].split()[:3] == [
            name,
            f"{baseline['success']:.2f}",
            f"[{baseline['success_interval'][0]:.2f},",
        ]
    assert report[6] == f"Results in {folder}/"
    assert "summary.json" in report[7] and "world_model.onnx" in report[7]
    assert report[8].startswith("  figures: ") and "evaluations.png" in report[8]
    assert report[9] == f"  tensorboard --logdir {folder}"
    assert "task/success_last" not in result.stdout + result.stderr
    assert "task/success_last = " in (folder / "pbga.log").read_text()


def layout_charts(events: EventAccumulator) -> dict[str, dict[str, list[str]]]:
    """The custom-scalars layout of a run: category -> chart title -> tag regexes."""
    from tensorboard.plugins.custom_scalar import layout_pb2

    layout = layout_pb2.Layout()
    layout.ParseFromString(events.Tensors("custom_scalars__config__")[0].tensor_proto.string_val[0])
    return {c.title: {chart.title: list(chart.multiline.tag) for chart in c.chart} for c in layout.category}


@pytest.mark.slow
def test_the_main_command_refuses_a_bad_value_naming_it(tmp_path):
    result = subprocess.run(
        [str(PBGA), "mdb.iterations=0", f"hydra.run.dir={tmp_path / 'run'}"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2
    assert result.stderr.strip().splitlines()[-1] == "pbga: error: mdb.iterations must be an integer >= 1, got 0"
    assert "Traceback" not in result.stderr
    assert not (tmp_path / "run").exists()  # the empty run folder Hydra made is gone


@pytest.mark.slow
def test_a_run_outside_a_terminal_logs_its_progress(tmp_path):
    result = subprocess.run(
        [str(PBGA), *TINY, "progress=auto", "progress_every=2", f"hydra.run.dir={tmp_path}"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    lines = [line for line in (tmp_path / "pbga.log").read_text().splitlines() if "MDB hermes" in line]
    assert [re.search(r"MDB hermes (\d+)/3", line).group(1) for line in lines] == ["2", "3"]
    assert all("wm=" in line and "rtf=" in line for line in lines)


@pytest.mark.slow
def test_the_replay_runs_from_the_command_line_into_its_own_folder(tmp_path):
    result = subprocess.run(
        [str(PBGA), "task=replay", "task.pairs=30", "pbga.population=20", "logger=none", "progress=none"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    (run,) = (tmp_path / "outputs" / "replay" / "wall-following").iterdir()
    summary = json.loads((run / "summary.json").read_text())
    assert summary["compute"]["population"] == 20 and summary["stream"]["scored_pairs"] == 29
    report = result.stdout.strip().splitlines()[-10:]
    assert report[0].startswith("Replay of sensor_readings_4.data:") and report[0].endswith("on the same 29 pairs")
    assert [line.split()[0] for line in report[2:4]] == ["pbga", "persistence"]
    assert report[2].split()[1] == f"{summary['error']['pbga']['mean']:.5f}"
    assert report[7] == f"Results in outputs/replay/wall-following/{run.name}/"  # from the working directory
    assert not (run / "tensorboard").exists()  # logger=none writes no events


@pytest.mark.slow
def test_a_sweep_with_one_bad_choice_fails_at_composition_before_any_job_runs(tmp_path):
    command = [str(PBGA), "-m", "mdb.scorer=satisfaction,oracle", *TINY[1:], f"hydra.sweep.dir={tmp_path / 'sweep'}"]
    result = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith("pbga: error: in the sweep job mdb.scorer=oracle pbga.population=30 ")
    assert last.endswith(
        ": Error merging override mdb.scorer=oracle: Invalid value 'oracle', expected one of "
        "[satisfaction, internal_model]; no job was run"
    )
    assert not (tmp_path / "sweep").exists()


@pytest.mark.slow
def test_a_sweep_with_one_bad_value_fails_before_any_job_runs(tmp_path):
    command = [str(PBGA), "-m", "seed=0,1", "mdb.iterations=3,0", *TINY[1:], f"hydra.sweep.dir={tmp_path / 'sweep'}"]
    result = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith("pbga: error: in the sweep job seed=0 mdb.iterations=0 pbga.population=30")
    assert last.endswith(": mdb.iterations must be an integer >= 1, got 0; no job was run")
    assert not (tmp_path / "sweep").exists()


@pytest.mark.slow
@pytest.mark.parametrize("launcher", ["joblib", "submitit_local"])
def test_a_two_job_sweep(tmp_path, launcher):
    command = [
        sys.executable,
        "-m",
        "pbga_torch",
        "-m",
        "robot=hermes,pioneer",
        f"hydra/launcher={launcher}",
        *TINY,
        "logger=tensorboard",
        f"hydra.sweep.dir={tmp_path}",
    ]
    result = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "ConfigStore schema" not in result.stderr
    jobs = sorted(p.name for p in tmp_path.iterdir() if p.is_dir() and not p.name.startswith("."))
    assert jobs == ["0_hermes_seed0", "1_pioneer_seed0"]
    for job, robot in zip(jobs, ("hermes", "pioneer")):
        summary = json.loads((tmp_path / job / "summary.json").read_text())
        assert summary["run"]["robot"] == robot
        hparams = read_events(tmp_path / job / "tensorboard").PluginTagToContent("hparams")
        assert "_hparams_/session_start_info" in hparams
    assert {"joblib": "Joblib", "submitit_local": "LocalLauncher"}[launcher] in (tmp_path / "multirun.yaml").read_text()
