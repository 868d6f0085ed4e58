"""A learner's settings tuned on validation pairs, reported on test pairs: each task left
out of the choice in turn, and run again on seeds no trial ran.

    python -m benchmarks.suite -m hparams_search=snes_optuna             # the trials
    python -m benchmarks.suite.tune_report multirun/suite_tune/snes/<time> --seeds 3 4 5 6 7 \\
        [--out benchmarks/results/suite_tune/snes]
    python -m benchmarks.suite.report benchmarks/results/suite_tune/snes <other jobs>   # the tables

``SWEEP`` is the folder of one learner's Optuna sweep (``conf/hparams_search/``: one
``trial_N/result.json`` a trial, every task on the training seeds). For each task, the
settings chosen are those of the trial with the lowest geometric mean over the **other**
tasks of their mean **validation** error (the seeds' mean at the largest budget); they
are run on that task alone, on the ``--seeds`` (which must differ from the training
seeds), with the sweep's population and budgets (or ``--budgets``: settings tuned at a
short budget run at a longer one), in this process, one job after the other. Each job
writes ``<out>/<task>/result.json`` as the suite's jobs do, with the choice in
``"chosen_by"``, so :mod:`benchmarks.suite.report` sets the learner beside the
others as ``"<learner> tuned"`` and reads its **test** errors.

Writes ``tune.md`` and ``tune.json`` into ``--out`` (default
``benchmarks/results/suite_tune/<learner>``), each with its provenance
(:mod:`benchmarks.report`): the trials, best first, with their validation objective, and
per task the trial chosen without it, its settings, its validation objective over the
other tasks and its test error (the median over the held-out seeds).
"""

from __future__ import annotations

import argparse
import math
import re
import statistics
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from benchmarks.report import RESULTS, markdown_table, sweep_results, write_json, write_markdown
from benchmarks.suite import app, tasks
from benchmarks.suite.peers import learner_settings
from pbga_torch.tasks.settings import ConfigError

#: ``{task: error}``: a task's mean validation error, averaged over the seeds that ran it.
Errors = dict[str, float]


def validation_errors(result: dict[str, Any]) -> Errors:
    """The seeds' mean of each task's final mean validation error in one job's
    ``result.json`` contents; skipped runs are left out."""
    by_task: dict[str, list[float]] = defaultdict(list)
    for run in result["runs"]:
        if "skipped" not in run:
            by_task[run["task"]].append(run["final"]["validation"]["mean"])
    return {task: sum(values) / len(values) for task, values in by_task.items()}


def geometric_mean(values: Sequence[float]) -> float:
    return math.exp(sum(math.log(max(v, 1e-12)) for v in values) / len(values))


def trial_number(path: Path) -> int:
    """The trial of a sweep job's folder (``.../trial_12`` -> 12)."""
    found = re.search(r"trial_(\d+)$", str(path))
    if found is None:
        raise ValueError(f"{path} is not a sweep trial's folder (trial_N)")
    return int(found.group(1))


def load_trials(sweep: Path) -> dict[int, dict[str, Any]]:
    """``{trial: result.json contents}`` of a sweep's folder.

    Raises:
        ValueError: when there is none, or the trials tuned more than one learner.
    """
    trials = {trial_number(path.parent): result for path, result in sweep_results([sweep], "result.json")}
    learners = sorted({result["learner"] for result in trials.values()})
    if len(learners) != 1:
        raise ValueError(f"{sweep}: the trials tuned the learners {learners}; a sweep tunes one")
    return trials


def choose(trials: dict[int, dict[str, Any]]) -> dict[str, Any]:
    """The trials ranked on every task's validation error, and each task's choice without it.

    Returns:
        ``tasks`` (those every trial ran), ``training_seeds``, ``trials`` (best first: its
        ``objective`` over every task, its learner ``settings``, its ``validation``
        errors) and ``left_out`` (per task: ``chosen_trial`` and its ``objective`` over
        the other tasks).

    Raises:
        ValueError: when the trials share fewer than two tasks.
    """
    errors = {trial: validation_errors(result) for trial, result in trials.items()}
    names = sorted(set.intersection(*(set(e) for e in errors.values())))
    if len(names) < 2:
        raise ValueError(f"the trials share the tasks {names}; leaving one out needs two or more")

    def score(trial: int, among: Sequence[str]) -> float:
        return geometric_mean([errors[trial][t] for t in among])

    left_out = []
    for task in names:
        others = [t for t in names if t != task]
        chosen = min(errors, key=lambda trial: score(trial, others))
        left_out.append({"task": task, "chosen_trial": chosen, "objective": score(chosen, others)})
    ranked = sorted(errors, key=lambda trial: score(trial, names))
    return {
        "learner": next(iter(trials.values()))["learner"],
        "tasks": names,
        "training_seeds": sorted({run["seed"] for result in trials.values() for run in result["runs"]}),
        "trials": [
            {
                "trial": t,
                "objective": score(t, names),
                "settings": trials[t]["learner_settings"],
                "validation": errors[t],
            }
            for t in ranked
        ],
        "left_out": left_out,
    }


def run_left_out(
    trials: dict[int, dict[str, Any]],
    choice: dict[str, Any],
    seeds: Sequence[int],
    out: Path,
    budgets: Sequence[float] | None = None,
) -> dict[str, Any]:
    """Run each task's chosen settings on the task alone with ``seeds``, for ``budgets``
    (None: the trial's); each job into ``out/<task>/``. Returns ``choice`` with every
    left-out row's ``seeds`` and ``test`` (the median over them of the mean test error at
    the largest budget).

    Raises:
        ValueError: when ``seeds`` share a seed with the trials.
    """
    if overlap := sorted(set(seeds) & set(choice["training_seeds"])):
        raise ValueError(f"the held-out seeds {overlap} are training seeds of the trials")
    rows = []
    for row in choice["left_out"]:
        trial = trials[row["chosen_trial"]]
        suite = {**trial["suite"], "seed": seeds[0], "seeds": list(seeds), "tasks": None}
        if budgets is not None:
            suite["budgets"] = list(budgets)
        settings = app.JobSettings(
            suite=app.checked_suite(suite),
            learner=learner_settings(trial["learner_settings"]),
            tasks=[tasks.load_task_settings(row["task"])],
        )
        chosen_by = {"trial": row["chosen_trial"], "objective_without_task": row["objective"]}
        result = app.run(settings, out / row["task"], chosen_by=chosen_by)
        test = statistics.median(run["final"]["mean"] for run in result["runs"])
        rows.append({**row, "seeds": list(seeds), "test": test})
    return {**choice, "left_out": rows}


def markdown(report: dict[str, Any]) -> str:
    """``tune.md``: the trials, then each task's choice without it and its test error."""

    def tuned(settings: dict[str, Any]) -> str:
        config = settings.get("config")
        values = {k: v for k, v in (config or settings).items() if k not in ("name", "population") and v is not None}
        return ", ".join(f"{k}={fmt(v)}" for k, v in sorted(values.items()))

    settings_of = {t["trial"]: t["settings"] for t in report["trials"]}
    return (
        "\n".join(
            [
                f"# {report['learner']} tuned by Optuna: {len(report['trials'])} trials on training seeds "
                f"{report['training_seeds']}",
                "",
                "Objective: the geometric mean over the tasks of a task's mean validation error (MSE / variance "
                "at the largest budget, the seeds' mean); lower is better.",
                "",
                markdown_table(
                    ["trial", "objective", "settings"],
                    [[t["trial"], f"{t['objective']:.4g}", tuned(t["settings"])] for t in report["trials"]],
                ),
                "",
                "## Each task left out of the choice in turn",
                "",
                "The trial with the lowest validation objective over the other tasks, run on the left-out task's "
                f"test pairs with the held-out seeds {report['left_out'][0]['seeds']} (median):",
                "",
                markdown_table(
                    ["left out", "chosen trial", "objective without it", "test error", "settings"],
                    [
                        [
                            r["task"],
                            r["chosen_trial"],
                            f"{r['objective']:.4g}",
                            f"{r['test']:.4g}",
                            tuned(settings_of[r["chosen_trial"]]),
                        ]
                        for r in report["left_out"]
                    ],
                ),
            ]
        )
        + "\n"
    )


def fmt(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("sweep", type=Path, help="one learner's Optuna sweep folder (trial_N/result.json)")
    parser.add_argument("--seeds", type=int, nargs="+", required=True, help="held-out learner seeds")
    parser.add_argument("--budgets", type=float, nargs="+", help="learning times (s) of the runs; default: the sweep's")
    parser.add_argument("--out", type=Path, help="default: benchmarks/results/suite_tune/<learner>")
    args = parser.parse_args(argv)
    try:
        trials = load_trials(args.sweep)
        choice = choose(trials)
        out = args.out or RESULTS / "suite_tune" / choice["learner"]
        report = run_left_out(trials, choice, args.seeds, out, args.budgets)
    except (ValueError, ConfigError) as error:
        parser.error(str(error))
    write_json(out / "tune.json", report, indent=1)
    write_markdown(out / "tune.md", markdown(report))
    print(markdown(report))


if __name__ == "__main__":
    main()
