"""The tables and figures of suite sweeps, from the ``result.json`` of their jobs.

    python -m benchmarks.suite.report multirun/suite/<time> [more folders] [--out benchmarks/results/suite]

Writes into ``--out`` (default ``benchmarks/results/suite``), through
:mod:`benchmarks.report` (each file with its provenance):

- ``suite.json``: every run (task, learner, seed, curve, errors) and the provenance of
  each job's ``result.json`` (``"jobs"``);
- ``suite.md``: on the fixed memories, a table at each budget of the median over seeds
  of the mean error over outputs (MSE / variance; the worst output's in brackets), then
  each learner's ratio to the best evolutionary peer (the lowest median of fixed_ga, snes,
  cmaes and ga) and to Adam, and the generations (or Adam steps) each made; the same for
  the streams' prequential errors, with the learning time and the ``learn`` calls each
  spent;
- ``<task>.png``: each task's error against learning time (fixed memories; median over
  seeds, the band their range) or its windowed prequential error along the stream.
"""

from __future__ import annotations

import argparse
import math
import statistics
from collections import defaultdict
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from benchmarks.report import RESULTS, markdown_table, sweep_results, write_figure, write_json, write_markdown
from benchmarks.suite.peers import EVOLUTIONARY, LEARNERS

#: The order of the tables' columns and the figures' legends.
ORDER = tuple(LEARNERS)
#: The suffix of the columns of :mod:`benchmarks.suite.tune_report`'s jobs.
TUNED = " tuned"
#: A stream's figure averages each window of the curve with the windows before it, this many in all.
SMOOTHING = 5


def load_runs(
    folders: Sequence[Path], tags: Mapping[Path, str] | None = None
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Every run of the ``result.json`` files under ``folders``, and each file's
    provenance (with the file's path).

    Args:
        tags: a folder's tag is added to the names of its learners (``"pbga
            refinement_steps=30 (fresh)"``), so that runs of the same settings made by
            another version of the code sit beside them.

    Raises:
        ValueError: when no file is found, or two runs share a task, learner and seed.
    """
    runs, jobs, seen = [], [], {}
    for folder in folders:
        tag = (tags or {}).get(Path(folder))
        for path, result in sweep_results([folder], "result.json"):
            jobs.append({"file": str(path), **result["provenance"]})
            for run in result["runs"]:
                name = variant_name(run["learner"], result["learner_settings"], "chosen_by" in result)
                run = {**run, "learner": name if tag is None else f"{name} ({tag})"}
                key = (run["task"], run["learner"], run["seed"])
                if key in seen:
                    raise ValueError(
                        f"task {key[0]}, learner {key[1]}, seed {key[2]} is in both {seen[key]} and {path}"
                    )
                seen[key] = path
                runs.append(run)
    return runs, jobs


def variant_name(learner: str, settings: dict[str, Any], tuned: bool = False) -> str:
    """The learner's column: its name, followed by the engine settings it was given beyond
    the defaults (``"pbga refinement_steps=30"``), so that variants of one learner, run as
    separate sweeps, sit side by side; ``"<learner> tuned"`` for the jobs of
    :mod:`benchmarks.suite.tune_report`, whose settings differ from task to task."""
    if tuned:
        return learner + TUNED
    given = {k: v for k, v in (settings.get("config") or {}).items() if v is not None and k != "population"}
    return " ".join([learner, *(f"{k}={v}" for k, v in sorted(given.items()))])


def order_key(name: str) -> tuple[int, str]:
    """Columns in :data:`ORDER`, each learner's variants after it."""
    return ORDER.index(name.split(" ")[0]), name


def columns(rows: dict[str, dict[str, Any]]) -> list[str]:
    """The learners of ``rows`` (``{row: {learner: ...}}``) in :func:`order_key` order."""
    return sorted({name for row in rows.values() for name in row}, key=order_key)


def grouped(runs: list[dict[str, Any]]) -> dict[str, dict[str, list[dict[str, Any]]]]:
    """``{task: {learner: [runs over seeds]}}`` of the runs that were not skipped, learners
    in :data:`ORDER`."""
    table: dict[str, dict[str, list[dict[str, Any]]]] = defaultdict(dict)
    for run in sorted(runs, key=lambda r: (r["task"], order_key(r["learner"]), r["seed"])):
        if "skipped" not in run:
            table[run["task"]].setdefault(run["learner"], []).append(run)
    return dict(table)


def median_of(runs: list[dict[str, Any]], part: str, budget: str | None = None) -> tuple[float, float]:
    """Median over seeds of the mean and of the worst output's error of ``part``
    (``final``, ``after_switch``, ...; at ``budget``, a key of ``at_budget``, on a memory)."""
    values = [r["at_budget"][budget] if budget is not None else r[part] for r in runs]
    return statistics.median(v["mean"] for v in values), statistics.median(v["worst"] for v in values)


def error_table(rows: dict[str, dict[str, tuple[float, float]]]) -> str:
    """``rows``: ``{row: {learner: (mean, worst)}}``, the best mean of a row in bold."""
    learners = columns(rows)
    lines = []
    for label, row in rows.items():
        best = min(mean for mean, _ in row.values())
        cells = []
        for name in learners:
            if name not in row:
                cells.append("")
                continue
            mean, worst = row[name]
            cell = f"{mean:.3g} ({worst:.3g})"
            cells.append(f"**{cell}**" if mean == best else cell)
        lines.append([label, *cells])
    return markdown_table(["task", *learners], lines)


def count_table(rows: dict[str, dict[str, float]], spec: str) -> str:
    """``rows``: ``{row: {learner: value}}``, one number per cell, formatted by ``spec``."""
    learners = columns(rows)
    lines = [[label, *(format(row[n], spec) if n in row else "" for n in learners)] for label, row in rows.items()]
    return markdown_table(["task", *learners], lines)


def ratio_table(rows: dict[str, dict[str, tuple[float, float]]]) -> str:
    """Each learner's median mean error over the best evolutionary peer's and over Adam's
    (each as given or tuned, the lower), ``"r_evolutionary / r_adam"``, with the geometric
    mean over the rows last."""
    learners = columns(rows)
    lines, logs = [], defaultdict(list)
    for label, row in rows.items():
        peers = {name: row[name][0] for name in row if name.removesuffix(TUNED) in EVOLUTIONARY}
        best = min(peers, key=peers.get) if peers else None
        adams = [row[name][0] for name in row if name.removesuffix(TUNED) == "adam"]
        adam = min(adams) if adams else None
        cells = []
        for name in learners:
            if name not in row:
                cells.append("")
                continue
            mean = row[name][0]
            ratios = [mean / best_value if best_value else math.nan for best_value in (peers.get(best), adam)]
            for which, ratio in zip(("evo", "adam"), ratios):
                if math.isfinite(ratio) and ratio > 0:
                    logs[(name, which)].append(math.log(ratio))
            cells.append(" / ".join(f"{r:.3g}" for r in ratios))
        lines.append([label, best or "", *cells])
    means = [
        " / ".join(
            f"{math.exp(statistics.fmean(logs[(name, which)])):.3g}" if logs[(name, which)] else "nan"
            for which in ("evo", "adam")
        )
        for name in learners
    ]
    lines.append(["geometric mean", "", *means])
    return markdown_table(["task", "best evolutionary peer", *learners], lines)


def markdown(runs: list[dict[str, Any]], jobs: list[dict[str, Any]]) -> str:
    """The tables of :func:`load_runs`' runs (see the module's docstring)."""
    by_task = grouped(runs)
    memory = {t: v for t, v in by_task.items() if next(iter(v.values()))[0]["kind"] == "memory"}
    streams = {t: v for t, v in by_task.items() if t not in memory}
    seeds = sorted({r["seed"] for r in runs})
    skipped = sorted({(r["task"], r["learner"]) for r in runs if "skipped" in r})
    parts = [
        "# World-model task suite\n",
        f"{len(runs)} runs, seeds {seeds}; every error is MSE / variance of the test targets, "
        "the mean over outputs (the worst output's in brackets), median over seeds. "
        "Ratios: a learner's median over the best evolutionary peer's (the lowest of "
        f"{', '.join(EVOLUTIONARY)}) / over Adam's; below 1 is better.\n",
    ]
    if memory:
        budgets = next(iter(next(iter(memory.values())).values()))[0]["budgets"]
        for budget in budgets:
            rows = {t: {n: median_of(r, "", str(budget)) for n, r in v.items()} for t, v in memory.items()}
            parts += [
                f"## Fixed memories, {budget:g} s of learning\n",
                error_table(rows),
                "\nRatios (to the best evolutionary peer / to Adam):\n",
                ratio_table(rows),
            ]
        last = str(budgets[-1])
        learns = {
            t: {n: statistics.median(x["at_budget"][last]["learns"] for x in r) for n, r in v.items()}
            for t, v in memory.items()
        }
        parts += [f"\nGenerations (Adam: steps) by {budgets[-1]:g} s, median over seeds:\n", count_table(learns, ".0f")]
    if streams:
        rows = {}
        for task, learners in streams.items():
            rows[task] = {n: median_of(r, "final") for n, r in learners.items()}
            if "after_switch" in next(iter(learners.values()))[0]:
                for part in ("before_switch", "after_switch"):
                    rows[f"{task}, {part.replace('_', ' ')}"] = {n: median_of(r, part) for n, r in learners.items()}
        budgets = sorted({stream_budget(r) for v in streams.values() for rs in v.values() for r in rs})
        pairs = {t: next(iter(v.values()))[0]["curve"][-1]["pairs"] + 1 for t, v in streams.items()}
        parts += [
            f"## Streams (prequential; per pair: {', '.join(budgets)}, equal compute)\n",
            "Pairs streamed: " + ", ".join(f"{t} {n}" for t, n in pairs.items()) + ".\n",
            error_table(rows),
            "\nRatios (to the best evolutionary peer / to Adam):\n",
            ratio_table(rows),
        ]
        seconds = {
            t: {n: statistics.median(x["curve"][-1]["seconds"] for x in r) for n, r in v.items()}
            for t, v in streams.items()
        }
        parts += ["\nLearning time over the whole stream (s), median over seeds:\n", count_table(seconds, ".3g")]
        learns = {
            t: {n: statistics.median(x["curve"][-1]["learns"] for x in r) for n, r in v.items()}
            for t, v in streams.items()
        }
        parts += ["\nLearn calls over the whole stream, median over seeds:\n", count_table(learns, ".0f")]
    if skipped:
        parts.append("\nNot applicable: " + ", ".join(f"{learner} on {task}" for task, learner in skipped) + ".\n")
    processors = sorted(
        {f"{m['processor']}, torch {m['torch']}, {m['threads']} thread" for m in (j["machine"] for j in jobs)}
    )
    parts.append(f"\nMachines: {'; '.join(processors)}.\n")
    return "\n".join(parts)


def stream_budget(run: dict[str, Any]) -> str:
    """A stream run's budget per pair: its learning time, or its generations."""
    if run["seconds_per_pair"] is not None:
        return f"{run['seconds_per_pair']:g} s of learning"
    return f"{run['generations_per_pair']} generations"


def memory_figure(task: str, learners: dict[str, list[dict[str, Any]]]) -> Figure:
    """Mean error against learning time, the median over seeds and its range."""
    figure, axes = _axes()
    budgets = next(iter(learners.values()))[0]["budgets"]
    for name, runs in learners.items():
        times = sorted({p["time"] for r in runs for p in r["curve"]})
        # each seed's last sample at or before the time
        values = [[_at(r["curve"], t) for r in runs] for t in times]
        kept = [(t, [v for v in vs if v is not None]) for t, vs in zip(times, values)]
        kept = [(t, vs) for t, vs in kept if vs]
        if len(kept) == 1:  # fitted once: a level line over the run
            kept = [(times[0], kept[0][1]), (budgets[-1], kept[0][1])]
        xs = [t for t, _ in kept]
        line = axes.plot(xs, [statistics.median(vs) for _, vs in kept], label=name)[0]
        low, high = [min(vs) for _, vs in kept], [max(vs) for _, vs in kept]
        axes.fill_between(xs, low, high, color=line.get_color(), alpha=0.15)
    for budget in budgets:
        axes.axvline(budget, color="0.6", linestyle=":", linewidth=1)
    axes.set_xscale("log")
    axes.set_xlabel("learning time (s)")
    axes.set_ylabel("test error")
    return _finish(figure, axes, task)


def stream_figure(task: str, learners: dict[str, list[dict[str, Any]]]) -> Figure:
    """The prequential mean error along the stream over windows of :data:`SMOOTHING`
    curve points, the median over seeds and its range."""
    figure, axes = _axes()
    for name, runs in learners.items():
        pairs = [p["pairs"] for p in runs[0]["curve"]]
        windows = list(zip(*[_smoothed([p["window_mean"] for p in r["curve"]]) for r in runs]))
        line = axes.plot(pairs, [statistics.median(w) for w in windows], label=name)[0]
        low, high = [min(w) for w in windows], [max(w) for w in windows]
        axes.fill_between(pairs, low, high, color=line.get_color(), alpha=0.15)
    switch = next(iter(learners.values()))[0]["task_settings"].get("switch_at")
    if switch is not None:
        axes.axvline(switch, color="0.4", linestyle="--", linewidth=1, label="switch")
    every = next(iter(learners.values()))[0]["task_settings"]["curve_every"]
    axes.set_xlabel("pair")
    axes.set_ylabel(f"prequential error, last {SMOOTHING * every} pairs")
    return _finish(figure, axes, task)


def _smoothed(values: list[float]) -> list[float]:
    """The mean of each value and the ``SMOOTHING - 1`` before it (fewer at the start)."""
    return [statistics.fmean(values[max(0, k + 1 - SMOOTHING) : k + 1]) for k in range(len(values))]


def _at(curve: list[dict[str, Any]], time: float) -> float | None:
    before = [p["mean"] for p in curve if p["time"] <= time]
    return before[-1] if before else None


def _axes() -> tuple[Figure, Any]:
    figure = Figure(figsize=(7.5, 4.5))
    FigureCanvasAgg(figure)
    return figure, figure.subplots()


def _finish(figure: Figure, axes: Any, task: str) -> Figure:
    axes.set_yscale("log")
    axes.set_title(f"{task}: MSE / variance, mean over outputs")
    axes.grid(True, which="both", alpha=0.3)
    axes.legend(fontsize="small", loc="center left", bbox_to_anchor=(1.0, 0.5))
    figure.tight_layout()
    return figure


def write(folders: Sequence[Path], out: Path, tags: Mapping[Path, str] | None = None) -> list[Path]:
    """Write ``suite.json``, ``suite.md`` and a figure per task into ``out``; returns the
    paths. ``tags``: as :func:`load_runs`."""
    runs, jobs = load_runs(folders, tags)
    paths = [write_json(out / "suite.json", {"runs": runs, "jobs": jobs}, indent=None)]
    paths.append(write_markdown(out / "suite.md", markdown(runs, jobs)))
    for task, learners in grouped(runs).items():
        kind = next(iter(learners.values()))[0]["kind"]
        figure = memory_figure(task, learners) if kind == "memory" else stream_figure(task, learners)
        paths.append(write_figure(out / f"{task}.png", figure, dpi=110))
    return paths


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folders", type=Path, nargs="+", help="sweep folders holding result.json files")
    parser.add_argument("--out", type=Path, default=RESULTS / "suite", help="default: benchmarks/results/suite")
    parser.add_argument(
        "--tag",
        nargs=2,
        action="append",
        default=[],
        metavar=("FOLDER", "TAG"),
        help="add TAG to the names of FOLDER's learners (e.g. runs of another commit)",
    )
    args = parser.parse_args(argv)
    tags = {Path(folder): tag for folder, tag in args.tag}
    unknown = set(tags) - set(args.folders)
    if unknown:
        parser.error(f"--tag names folders that are not given: {', '.join(sorted(map(str, unknown)))}")
    try:
        paths = write(args.folders, args.out, tags)
    except ValueError as error:
        parser.error(str(error))
    print((paths[1]).read_text())


if __name__ == "__main__":
    main()
