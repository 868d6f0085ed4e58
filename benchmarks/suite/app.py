"""The suite's Hydra application: one learner, one seed, one task (or a list of tasks).

    python -m benchmarks.suite task=shared_4x4 learner=snes seed=1
    python -m benchmarks.suite -m task=disjoint_6x3,wall_stride5 learner=pbga,adam seed=0,1,2 \\
        hydra/launcher=joblib hydra.launcher.n_jobs=1
    python -m benchmarks.suite.report multirun/suite/<time>     # -> benchmarks/results/suite/

Each job writes ``result.json`` (the curves, the settings, and the provenance of
:mod:`benchmarks.report`: commit, date, machine) and TensorBoard scalars into its folder,
and returns its error (see :func:`objective`) for a sweeper to minimise.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from benchmarks.report import write_json
from benchmarks.suite import measure, tasks
from benchmarks.suite.peers import (
    EVOTORCH_LEARNERS,
    EvolvedSettings,
    LearnerSettings,
    NotApplicable,
    learner_settings,
    make_peer,
    require_evotorch,
)
from pbga_torch.core.checks import POSITIVE, Each, Flag, Integer, Maybe, OneOf, Text, check_settings, setting
from pbga_torch.tasks.settings import ConfigError, checked, flush_denormals
from pbga_torch.tracking.tensorboard import TensorBoardLogger


@dataclass(frozen=True)
class SuiteConfig:
    """The top-level settings of a job.

    Attributes:
        seed: seeds the learner (not the tasks' data, which their files fix), >= 0.
        population: PBGA's population, and the population of every evolutionary peer
            (through the learner configs' ``${population}``); on a stream it sets the Adam
            steps of equal compute.
        budgets: learning times (s) reported on a fixed memory, increasing, each > 0.
        first_sample: the first sample time (s) of the curve, > 0.
        samples_per_decade: sample times per decade of the curve (>= 1).
        threads: torch intra-op threads (>= 1); 1, so learners compare on one core.
        clock: :class:`~benchmarks.suite.measure.TimeKind`, what the budgets (and a
            stream's ``seconds_per_pair``) count: ``"wall"`` (elapsed learning time) or
            ``"cpu"`` (the learning thread's CPU time, which other work on a loaded
            machine does not stretch; it counts one thread, so it needs ``threads`` 1).
        tensorboard: write TensorBoard scalars into the job's folder.
        tasks: names of task files to run one after the other in this job (the Optuna
            sweeps' objective), or null for the ``task`` group's one.
        seeds: learner seeds to run one after the other on every task of the job (the
            Optuna sweep's training seeds, whose errors :func:`objective` averages per
            task), or null for ``seed`` alone.
    """

    seed: int = setting(0, Integer(low=0))
    population: int = setting(200, Integer(low=2))
    budgets: tuple[float, ...] = setting((5.0, 20.0, 60.0), Each(POSITIVE))
    first_sample: float = setting(0.01, POSITIVE)
    samples_per_decade: int = setting(6, Integer(low=1))
    threads: int = setting(1, Integer(low=1))
    clock: measure.TimeKind = setting(measure.TimeKind.wall, OneOf(measure.TimeKind))
    tensorboard: bool = setting(True, Flag())
    tasks: tuple[str, ...] | None = setting(None, Maybe(Each(Text())))
    seeds: tuple[int, ...] | None = setting(None, Maybe(Each(Integer(low=0))))

    def __post_init__(self) -> None:
        check_settings(self)
        if list(self.budgets) != sorted(set(self.budgets)):
            raise ValueError(f"SuiteConfig.budgets must increase, got {list(self.budgets)}")
        if self.seeds is not None and (not self.seeds or len(set(self.seeds)) != len(self.seeds)):
            raise ValueError(f"SuiteConfig.seeds must be distinct seeds, at least one, got {list(self.seeds)}")
        if self.clock is measure.TimeKind.cpu and self.threads != 1:
            raise ValueError(
                f"SuiteConfig.clock cpu counts the learning thread's CPU time alone, so it needs threads 1, "
                f"got threads {self.threads}"
            )

    @property
    def learner_seeds(self) -> tuple[int, ...]:
        """The seeds every task of the job is run with."""
        return (self.seed,) if self.seeds is None else self.seeds


@dataclass(frozen=True)
class JobSettings:
    """The checked settings of a job."""

    suite: SuiteConfig
    learner: LearnerSettings
    tasks: list[tasks.TaskSettings]


def job_settings(cfg: DictConfig) -> JobSettings:
    """Check the job's settings.

    Raises:
        ConfigError: naming the key.
        ModuleNotFoundError: an EvoTorch learner without evotorch (naming the bench extra).
    """
    suite = checked_suite({f.name: cfg[f.name] for f in dataclasses.fields(SuiteConfig)})
    learner = learner_settings(cfg.learner)
    if learner.name in EVOTORCH_LEARNERS:
        require_evotorch()
    if suite.tasks is not None:
        chosen = [tasks.load_task_settings(name) for name in suite.tasks]
    elif cfg.get("task") is None:
        raise ConfigError("task: choose a task (task=NAME) or list them (tasks=[NAME,...])")
    else:
        chosen = [tasks.task_settings(cfg.task)]
    return JobSettings(suite, learner, chosen)


def checked_suite(values: dict[str, Any]) -> SuiteConfig:
    """The top-level settings from their values (a job's config, or a ``result.json``'s ``suite``).

    Raises:
        ConfigError: naming the key.
    """
    return checked(SuiteConfig, values, "")


def run(settings: JobSettings, out: Path, chosen_by: dict[str, Any] | None = None) -> dict[str, Any]:
    """Measure the learner on every task of the job; writes ``out/result.json`` and, with
    ``tensorboard``, ``out/tensorboard/``. Returns what ``result.json`` holds, its provenance aside.

    Args:
        chosen_by: how the learner's settings were tuned (:mod:`benchmarks.suite.tune_report`),
            kept in ``result.json`` as ``"chosen_by"``.
    """
    suite = settings.suite
    torch.set_num_threads(suite.threads)
    flush_denormals()
    out.mkdir(parents=True, exist_ok=True)
    logger = TensorBoardLogger(out / "tensorboard") if suite.tensorboard else None
    runs = []
    for task_settings in settings.tasks:
        for seed in suite.learner_seeds:
            runs.append(run_task(task_settings, settings, seed, logger))
            print(headline(runs[-1]), flush=True)
    result = {
        "suite": dataclasses.asdict(suite),
        "learner": settings.learner.name,
        "learner_settings": dataclasses.asdict(settings.learner),
        "seed": suite.seed if suite.seeds is None else list(suite.seeds),
        "runs": runs,
        "objective": objective(runs),
        "evotorch": evotorch_version(),
    }
    if chosen_by is not None:
        result["chosen_by"] = chosen_by
    if logger is not None:
        logger.hparams(hparams(settings), {"suite/objective": result["objective"]})
        logger.close()
    write_json(out / "result.json", result, indent=1)
    return result


def run_task(
    task_settings: tasks.TaskSettings, settings: JobSettings, seed: int, logger: TensorBoardLogger | None
) -> dict:
    """One task's run with the learner seeded by ``seed``: its settings, and the curve and
    errors of :mod:`measure` (or why the learner was skipped)."""
    suite, name = settings.suite, task_settings.name
    task = tasks.build(task_settings)
    record = {
        "task": name,
        "kind": "memory" if isinstance(task, tasks.Memory) else "stream",
        "learner": settings.learner.name,
        "seed": seed,
        "arch": str(task.arch),
        "output_names": list(task.output_names),
        "task_settings": dataclasses.asdict(task_settings),
    }
    try:
        peer = make_peer(settings.learner, task, seed, suite.population)
    except NotApplicable as error:
        return {**record, "skipped": str(error)}

    tag = name if suite.seeds is None else f"{name}/seed{seed}"

    def listen(point: dict[str, Any]) -> None:
        if logger is None:
            return
        if isinstance(task, tasks.Memory):
            step = round(1000 * point["seconds"])  # learning milliseconds
            logger.scalar(f"{tag}/mean_error", point["mean"], step)
            logger.scalar(f"{tag}/worst_error", point["worst"], step)
        else:
            logger.scalar(f"{tag}/prequential_mean_error", point["mean"], point["pairs"])
            logger.scalar(f"{tag}/window_mean_error", point["window_mean"], point["pairs"])

    if isinstance(task, tasks.Memory):
        times = measure.sample_times(suite.budgets, suite.first_sample, suite.samples_per_decade)
        measured = measure.run_memory(task, peer, suite.budgets, times, listen, suite.clock)
        record["budgets"] = list(suite.budgets)
    else:
        measured = measure.run_stream(task, peer, listen, suite.clock)
        record["generations_per_pair"] = task.generations_per_pair
        record["seconds_per_pair"] = task.seconds_per_pair
    return {**record, **measured}


def objective(runs: list[dict[str, Any]]) -> float:
    """The job's error, what a sweeper tunes on: the geometric mean over its tasks of the
    mean error (MSE / variance) on the **validation** pairs at the largest budget (a
    stream's, which has none: its prequential error), averaged over the seeds of each
    task; NaN when every task was skipped. It never reads the test pairs."""
    by_task: dict[str, list[float]] = {}
    for r in runs:
        if "skipped" not in r:
            final = r["final"]["validation"] if r["kind"] == "memory" else r["final"]
            by_task.setdefault(r["task"], []).append(final["mean"])
    if not by_task:
        return math.nan
    means = [sum(values) / len(values) for values in by_task.values()]
    return math.exp(sum(math.log(max(value, 1e-12)) for value in means) / len(means))


def headline(run: dict[str, Any]) -> str:
    """A line for the log: the task, the learner, the seed and its final errors."""
    who = f"{run['task']} {run['learner']} seed {run['seed']}"
    if "skipped" in run:
        return f"{who}: skipped ({run['skipped']})"
    final = run["final"]
    if run["kind"] == "stream":
        return f"{who}: mean error {final['mean']:.4g}, worst {final['worst']:.4g} prequential"
    return (
        f"{who}: test mean error {final['mean']:.4g}, worst {final['worst']:.4g}; "
        f"validation mean {final['validation']['mean']:.4g} at {run['budgets'][-1]:g} s"
    )


def hparams(settings: JobSettings) -> dict[str, Any]:
    """The job's settings for TensorBoard's HParams tab (scalars only)."""
    learner = dataclasses.asdict(settings.learner)
    values = learner.pop("config", {}) if isinstance(settings.learner, EvolvedSettings) else {}
    flat = {
        "learner": settings.learner.name,
        "seed": settings.suite.seed,
        "tasks": ",".join(t.name for t in settings.tasks),
        **{f"learner.{k}": v for k, v in learner.items() if k != "name"},
        **{f"learner.config.{k}": v for k, v in values.items()},
    }
    return {k: v for k, v in flat.items() if isinstance(v, (bool, int, float, str))}


def evotorch_version() -> str | None:
    """The installed EvoTorch's version, which the peers' timings depend on (None without it)."""
    try:
        return version("evotorch")
    except PackageNotFoundError:
        return None


@hydra.main(version_base="1.3", config_path="conf", config_name="suite")
def main(cfg: DictConfig) -> float:
    """Run the job; returns :func:`objective` for a sweeper to minimise."""
    try:
        settings = job_settings(cfg)
    except (ConfigError, ModuleNotFoundError) as error:
        raise SystemExit(f"benchmarks.suite: error: {error}") from None
    return run(settings, Path(HydraConfig.get().runtime.output_dir))["objective"]
