"""Could another surprise test tell a changed world from a steady one? Candidate rules for
``mdb.surprise_threshold``, traced on runs that never forget.

    python -m benchmarks.surprise_rules                          # the defaults, seeds 0-4
    python -m benchmarks.surprise_rules -- mdb.horizon=1         # with pbga overrides

The MDB forgets a changed world when the median squared error of its world model on the
last ``mdb.surprise_window`` (10) new pairs exceeds ``mdb.surprise_threshold`` times a
reference, on some perception (:meth:`~pbga_torch.mdb.MDB.remember`). This study runs the
brain as ``pbga`` does but with forgetting off (``mdb.surprise_threshold=null``), and
after every stored pair records the current world model's squared error on it and, over
the memory's other pairs, what each candidate reference needs. Runs: every robot of
``--robots`` in a steady world for ``--iterations``, and ``--mirrored-robot`` with its
steering mirrored after ``--change-at`` (``benchmarks/world_change.py``), traced
``--after`` iterations past the change, all on ``--seeds``.

The rules (each a statistic of the window of the last 10 errors, the largest over the
perceptions; tested, as the brain does, once the memory holds 5 windows of pairs):

- ``memory_mean``: the window's median over the mean error over the memory (the rule
  ``pbga`` ships);
- ``memory_median``: over the median error over the memory;
- ``older_mean`` / ``older_median``: over the mean / median error on the memory's pairs
  older than the window, so that the new pairs do not raise their own reference;
- ``lowest_of_20``: over the lowest ``memory_mean`` reference of the last 20 evolutions
  at which the test ran;
- ``exceedances``: how many of the window's errors exceed the 90th percentile of the
  errors on the older pairs (0-10).

A rule separates the worlds on these runs when the highest value any steady run reaches
(and any mirrored run before its change) is below the lowest of the mirrored runs' highest
values in the ``--after`` iterations after the change: a threshold between the two would
forget every change and no steady world. Writes ``surprise_rules.{md,json}`` into ``--out``
(default ``benchmarks/results/surprise_rules``).
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from matplotlib.figure import Figure

from benchmarks.study_report import markdown_table, parse_study_args, publish, study_parser
from pbga_torch.envs.changes import STEERING, MirroredSteering
from pbga_torch.mdb import MDB, MDBConfig, Robot, Transition
from pbga_torch.mdb.brain import SURPRISE_FLOOR, SURPRISE_MEMORY_WINDOWS
from pbga_torch.tasks import mdb as task
from pbga_torch.tasks.app import compose_config
from pbga_torch.tasks.settings import flush_denormals

#: The window of new pairs every rule looks at (``mdb.surprise_window``'s default).
WINDOW = MDBConfig().surprise_window
#: Pairs the memory holds before the brain tests the surprise.
TESTED_FROM = SURPRISE_MEMORY_WINDOWS * WINDOW
#: Evolutions whose references ``lowest_of_20`` takes the lowest of.
LOWEST_OF = 20
RULES = ("memory_mean", "memory_median", "older_mean", "older_median", "lowest_of_20", "exceedances")


@dataclass(frozen=True)
class Record:
    """What the rules need after one stored pair; every list is ``[n_perceptions]``.

    Attributes:
        iteration: iterations done when the pair came.
        size: pairs in the memory besides the new one.
        error: the current world model's squared error on the new pair.
        mean, median: its mean and median squared error over the memory's other pairs.
        older_mean, older_median, older_q90: the same, and the 90th percentile, over the
            pairs older than the window (the memory's other pairs but the newest 9).
    """

    iteration: int
    size: int
    error: list[float]
    mean: list[float]
    median: list[float]
    older_mean: list[float]
    older_median: list[float]
    older_q90: list[float]


def record(brain: MDB) -> Record:
    """The :class:`Record` of the pair the brain stored last."""
    memory = brain.memory
    with torch.no_grad():
        errors = (brain.world_model().model(memory.inputs) - memory.targets).square()  # [N, n_p]
    order = memory.added_at.argsort(descending=True)  # newest first
    new, others = errors[order[0]], errors[order[1:]]
    older = others[WINDOW - 1 :] if len(others) > WINDOW - 1 else others
    return Record(
        brain.iterations,
        len(others),
        new.tolist(),
        others.mean(0).tolist(),
        others.median(0).values.tolist(),
        older.mean(0).tolist(),
        older.median(0).values.tolist(),
        older.quantile(0.9, dim=0).tolist(),
    )


class TracedMDB(MDB):
    """The brain, keeping a :class:`Record` (as a dict) in :attr:`records` after every
    stored pair once it has a world model."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.records: list[dict[str, Any]] = []

    def remember(self, transition: Transition) -> None:
        super().remember(transition)
        if transition.usable and self.world_models.errors is not None and len(self.memory) > 1:
            self.records.append(record(self).__dict__)


def trace(overrides: list[str], robot: str, seed: int, change_at: int | None, iterations: int) -> dict[str, Any]:
    """One run that never forgets, traced by :class:`TracedMDB`; with ``change_at``, the
    steering is mirrored after that many iterations."""
    torch.set_num_threads(1)
    flush_denormals()
    composed = ["logger=none", f"robot={robot}", f"seed={seed}", *overrides, "mdb.surprise_threshold=null"]
    settings = task.settings(compose_config(composed))
    if not settings.mdb.predict_change:
        raise ValueError("the surprise test is only for world models that predict the change (mdb.predict_change)")
    env = MirroredSteering(settings.robot.make_env(), STEERING)
    body = settings.robot.body(env)
    brain = TracedMDB(body, int(np.prod(env.observation_space.shape)), settings.mdb, settings.pbga, seed)
    played = Robot(env, body, seed)
    while brain.iterations < iterations:
        env.mirrored = change_at is not None and brain.iterations >= change_at
        brain.iterate(played)
    return {"robot": robot, "seed": seed, "change_at": change_at, "records": brain.records}


def ratio(median: np.ndarray, reference: Any) -> float:
    """The largest over the perceptions of ``median [n_p]`` over ``reference [n_p]``
    (floored as the brain floors it)."""
    return float(np.max(median / np.maximum(np.asarray(reference), SURPRISE_FLOOR)))


def rule_values(records: list[dict[str, Any]]) -> tuple[list[int], dict[str, list[float]]]:
    """Each rule's value at every record where the brain would test the surprise: the
    iterations, and per rule the values (the largest over the perceptions)."""
    errors = np.array([r["error"] for r in records])
    values: dict[str, list[float]] = {rule: [] for rule in RULES}
    iterations = []
    for t, r in enumerate(records):
        if t < WINDOW - 1 or r["size"] < TESTED_FROM:  # as the brain tests: 50 pairs before this one
            continue
        window = errors[t - WINDOW + 1 : t + 1]
        median = np.sort(window, 0)[(WINDOW - 1) // 2]  # the lower middle value, as torch's median
        # the references of the last 20 evolutions at which the test ran
        recent = range(max(0, t - LOWEST_OF + 1), t + 1)
        lowest = np.min([records[s]["mean"] for s in recent if records[s]["size"] >= TESTED_FROM], 0)
        for rule, value in (
            ("memory_mean", ratio(median, r["mean"])),
            ("memory_median", ratio(median, r["median"])),
            ("older_mean", ratio(median, r["older_mean"])),
            ("older_median", ratio(median, r["older_median"])),
            ("lowest_of_20", ratio(median, lowest)),
            ("exceedances", float(np.max((window > np.asarray(r["older_q90"])).sum(0)))),
        ):
            values[rule].append(value)
        iterations.append(r["iteration"])
    return iterations, values


def verdicts(runs: list[dict[str, Any]], after: int) -> dict[str, dict[str, Any]]:
    """Per rule: the highest value of a steady world (steady runs, and mirrored runs before
    their change), the lowest of the mirrored runs' highest values in the ``after``
    iterations after the change, and whether the first is below the second."""
    out = {}
    for rule in RULES:
        steady, changed = [], []
        for run in runs:
            iterations, values = rule_values(run["records"])
            its, vals = np.array(iterations), np.array(values[rule])
            if run["change_at"] is None:
                steady.append(float(vals.max()))
            else:
                change = run["change_at"]
                steady.append(float(vals[its < change].max()))
                changed.append(float(vals[(its >= change) & (its < change + after)].max()))
        out[rule] = {
            "steady_max": max(steady),
            "changed_min": min(changed),
            "separates": max(steady) < min(changed),
            "steady": steady,
            "changed": changed,
        }
    return out


def study(
    overrides: list[str], robots: list[str], mirrored: str, seeds: list[int], plan: dict[str, int], jobs: int
) -> dict[str, Any]:
    calls = [(overrides, robot, seed, None, plan["iterations"]) for robot in robots for seed in seeds]
    calls += [(overrides, mirrored, seed, plan["change_at"], plan["change_at"] + plan["after"]) for seed in seeds]
    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(jobs, mp_context=context) as pool:
        runs = list(pool.map(trace, *zip(*calls)))
    # the records take megabytes; what the report needs of them is in the verdicts
    return {
        "overrides": overrides,
        "plan": plan,
        "runs": [{key: value for key, value in run.items() if key != "records"} for run in runs],
        "verdicts": verdicts(runs, plan["after"]),
    }


def report(results: dict[str, Any]) -> tuple[str, dict[str, Figure]]:
    runs, after = results["runs"], results["plan"]["after"]
    names = [
        f"{r['robot']} seed {r['seed']}" + ("" if r["change_at"] is None else f", mirrored after {r['change_at']}")
        for r in runs
    ]
    text = (
        f"# Surprise rules on runs that never forget\n\n`{' '.join(results['overrides']) or '(the app defaults)'}`; "
        f"per run the highest value of each rule in a steady world (for a mirrored run, before its change) and, "
        f"after a slash, in the {after} iterations after the change.\n\n"
    )
    # each mirrored run's place among the mirrored runs, where its peak after the change is
    changed = {k: j for j, k in enumerate(k for k, r in enumerate(runs) if r["change_at"] is not None)}
    rows = []
    for k, name in enumerate(names):
        row = [name]
        for rule in RULES:
            v = results["verdicts"][rule]
            cell = f"{v['steady'][k]:.1f}"
            if k in changed:
                cell += f" / {v['changed'][changed[k]]:.1f}"
            row.append(cell)
        rows.append(row)
    text += markdown_table(["run", *RULES], rows)
    text += "\n" + markdown_table(
        ["rule", "highest in a steady world", "lowest highest after a change", "separates"],
        [
            [rule, f"{v['steady_max']:.1f}", f"{v['changed_min']:.1f}", "yes" if v["separates"] else "no"]
            for rule, v in results["verdicts"].items()
        ],
    )
    return text, {}


def main(argv: list[str] | None = None) -> None:
    parser = study_parser(__doc__, "surprise_rules")
    parser.add_argument("overrides", nargs="*", help="pbga overrides after --, e.g. mdb.horizon=1")
    parser.add_argument("--robots", nargs="+", default=["hermes", "hermes_paper", "pioneer"])
    parser.add_argument("--mirrored-robot", default="hermes_paper")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--iterations", type=int, default=200, help="iterations of a steady run")
    parser.add_argument("--change-at", type=int, default=200)
    parser.add_argument("--after", type=int, default=20, help="iterations traced after the change")
    parser.add_argument("--jobs", type=int, default=2, help="runs at a time")
    args = parse_study_args(parser, argv, {"iterations": 1, "change_at": 1, "after": 1, "jobs": 1})
    if any(o.startswith(("seed=", "robot=")) for o in args.overrides):
        parser.error("give the seeds with --seeds and the robots with --robots, not as overrides")
    plan = {"iterations": args.iterations, "change_at": args.change_at, "after": args.after}
    results = study(list(args.overrides), args.robots, args.mirrored_robot, args.seeds, plan, args.jobs)
    publish(args.out, "surprise_rules", results, report)


if __name__ == "__main__":
    main()
