"""The results of a replay run: its summary (``summary.json``, :func:`summarize`), the
table of every learner's errors (``replay_table.md``), the predicted-vs-real figure, the
headline numbers for the HParams tab (:func:`metrics`) and the lines at its end
(:func:`report`)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch
from matplotlib.figure import Figure

from pbga_torch import baselines
from pbga_torch.core.genome import Architecture
from pbga_torch.data.streams import ActionPerceptionStream
from pbga_torch.tasks.replay_prequential import Learners
from pbga_torch.tasks.summary import results_lines
from pbga_torch.tracking import figures

if TYPE_CHECKING:  # the settings' module runs the replay, which writes these results
    from pbga_torch.tasks.replay import ReplayConfig, ReplaySettings


def summarize(
    stream: ActionPerceptionStream,
    settings: ReplaySettings,
    learners: Learners,
    predictions: dict[str, torch.Tensor],
    targets: torch.Tensor,
    seconds: dict[str, float],
) -> dict[str, Any]:
    """The run's numbers as plain Python values (see :func:`~pbga_torch.tasks.replay.run`).

    Args:
        predictions: ``{name: [N - 1, n_outputs]}``; targets: ``[N - 1, n_outputs]``.
    """
    config = settings.replay
    names = stream.sensor_names
    last = max(1, round(config.last_fraction * len(targets)))
    pbga, fixed = learners["pbga"], learners["fixed_topology_ga"]
    return {
        "run": {"task": "replay", "seed": settings.run.seed, "threads": settings.run.threads},
        "stream": stream_record(stream, config, len(targets), last),
        "compute": compute_record(settings, learners["adam_mlp"].steps_per_learn),
        "error": {name: errors(predicted, targets, names, last) for name, predicted in predictions.items()},
        "error_unit": "mean squared error of readings scaled to [0, 1] by stream.sensor_range",
        "max_architecture": str(Architecture(n_inputs=len(names) + 2, hidden=config.hidden, n_outputs=len(names))),
        "pbga_modules": pbga.model.describe(),
        "pbga_hidden_units": [sum(m.expressed[:-1]) for m in pbga.model.networks],
        "fixed_topology_modules": fixed.model.describe(),
        "max_hidden_units": sum(config.hidden),
        "learning_seconds": seconds,
    }


def errors(predicted: torch.Tensor, targets: torch.Tensor, names: list[str], last: int) -> dict[str, Any]:
    """The prequential MSE per output ``names`` and its mean, over the whole run and its
    ``last`` pairs; ``predicted``, ``targets``: ``[N - 1, n_outputs]``."""
    squared = (predicted - targets).square()
    whole, final = squared.mean(0), squared[-last:].mean(0)
    return {
        "per_output": dict(zip(names, whole.tolist())),
        "mean": float(whole.mean()),
        "last_per_output": dict(zip(names, final.tolist())),
        "last_mean": float(final.mean()),
    }


def stream_record(stream: ActionPerceptionStream, config: ReplayConfig, scored: int, last: int) -> dict[str, Any]:
    """The log and how it was read: its mapping, scaling and the stretch of ``scored``
    pairs, ``last`` of them the final part."""
    return {
        "path": str(stream.path),
        "rows": len(stream),
        "skipped_rows": len(stream.skipped),
        "sensors": {k: list(v) for k, v in config.stream.sensors.items()},
        "reduce": config.stream.reduce,
        "commands": {k: list(v) for k, v in config.stream.commands.items()},
        "scaling": {
            "sensor_range": list(config.stream.sensor_range),
            "linear_range": list(config.stream.linear_range),
            "angular_range": list(config.stream.angular_range),
        },
        "stride": config.stride,
        "start": config.start,
        "pairs": scored + 1,
        "scored_pairs": scored,
        "last_pairs": last,
    }


def compute_record(settings: ReplaySettings, mlp_steps: int) -> dict[str, Any]:
    """The compute per pair of PBGA and of the MLP's ``mlp_steps`` Adam steps."""
    config, population = settings.replay, settings.pbga.population
    return {
        "rule": "forward-pass sample-evaluations per pair: PBGA P*G*|memory|, "
        f"one Adam step {baselines.ADAM_STEP_COST}*|memory|",
        "population": population,
        "generations_per_pair": config.generations_per_pair,
        "adam_steps_per_pair": mlp_steps,
        "equal_compute": mlp_steps == baselines.equal_compute_steps(population, config.generations_per_pair),
        "memory_capacity": config.memory_capacity,
    }


def plot_predictions(stream: ActionPerceptionStream, predicted: torch.Tensor, real: torch.Tensor, last: int) -> Figure:
    """Predicted vs real readings, one panel per output, over the last ``last`` pairs.

    Args:
        predicted, real: ``[N - 1, n_outputs]`` scaled to [0, 1]; drawn in metres.
    """
    last = min(last, len(real))
    steps = torch.arange(len(real) - last, len(real)) + 1
    return figures.predictions(
        steps.numpy(),
        stream.to_metres(real[-last:].cpu()).numpy(),
        stream.to_metres(predicted[-last:].cpu()).numpy(),
        [f"{name} (m)" for name in stream.sensor_names],
        "Prequential one-step predictions on the replayed log",
        xlabel="pair (MDB time step)",
        labels=("real", "PBGA world model"),
        unit_range=False,
    )


def metrics(summary: dict[str, Any]) -> dict[str, float]:
    """The run's headline numbers for the HParams tab: every learner's mean error."""
    return {
        f"error/{name}/{part}": errors[part]
        for name, errors in summary["error"].items()
        for part in ("mean", "last_mean")
    }


def table(summary: dict[str, Any]) -> str:
    """The errors of every learner as a markdown table (whole run, then its last part)."""
    names = list(summary["error"]["pbga"]["per_output"])
    header = "| learner | " + " | ".join(names) + " | mean | last part: " + " | ".join(names) + " | mean |"
    rule = "|" + " --- |" * (2 * len(names) + 3)
    rows = [header, rule]
    for learner, errors in summary["error"].items():
        cells = [f"{errors['per_output'][n]:.5f}" for n in names] + [f"**{errors['mean']:.5f}**"]
        cells += [f"{errors['last_per_output'][n]:.5f}" for n in names] + [f"**{errors['last_mean']:.5f}**"]
        rows.append(f"| {learner} | " + " | ".join(cells) + " |")
    stream = summary["stream"]
    notes = [
        "",
        f"Prequential one-step MSE (readings scaled to [0, 1]) over {stream['scored_pairs']} pairs "
        f"(stride {stream['stride']} rows) and over the last {stream['last_pairs']}.",
        f"PBGA modules: {', '.join(summary['pbga_modules'])} (maximum {summary['max_architecture']}).",
        f"Fixed-topology GA modules: {', '.join(summary['fixed_topology_modules'])}.",
        f"Adam MLP: {summary['compute']['adam_steps_per_pair']} steps per pair "
        f"({'equal' if summary['compute']['equal_compute'] else 'not equal'} compute; {summary['compute']['rule']}).",
    ]
    return "\n".join(rows + notes) + "\n"


def report(summary: dict[str, Any], output_dir: Path) -> list[str]:
    """The lines at the end of a run: every learner's prequential MSE over the run and
    its last part, PBGA first and persistence next, then where its files are."""
    stream, error = summary["stream"], summary["error"]
    order = ["pbga", "persistence", *(name for name in error if name not in ("pbga", "persistence"))]
    width = max(map(len, order))
    last = f"last {stream['last_pairs']}"
    lines = [
        f"Replay of {Path(stream['path']).name}: prequential one-step MSE (readings scaled to [0, 1]) "
        f"of every learner on the same {stream['scored_pairs']} pairs",
        f"  {'':<{width}}  {'whole run':>10}  {last:>10}",
    ]
    lines += [f"  {name:<{width}}  {error[name]['mean']:>10.5f}  {error[name]['last_mean']:>10.5f}" for name in order]
    return lines + results_lines(output_dir, summary["files"])
