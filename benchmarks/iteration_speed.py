"""How fast an MDB iteration runs against the simulated time it covers, alone on the
machine (no evaluation episodes beside it), for settings compared side by side.

    python -m benchmarks.iteration_speed                                 # the defaults
    python -m benchmarks.iteration_speed --variants mdb.strategy_population=400 -- robot=pioneer

Each variant (the defaults, then each ``--variants`` override, on top of the shared
overrides after ``--``) gets its own brain and robot; after ``--warmup`` iterations the
variants take turns, ``--iterations`` at a time for ``--rounds`` rounds, so that a slow
spell of the machine hits them alike. Printed per variant: the median iteration (acting
and evolving) and evolution times in ms, and the real-time factor (simulated time over
the median iteration). Torch runs on the app's ``threads`` (1 by default).
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np
import torch

from pbga_torch.mdb import MDB, Robot
from pbga_torch.tasks import mdb as task
from pbga_torch.tasks.app import compose_config
from pbga_torch.tasks.settings import flush_denormals


def brain_and_robot(overrides: list[str]) -> tuple[MDB, Robot]:
    """The brain and robot of a ``pbga`` run with ``overrides``, on its ``threads``."""
    settings = task.settings(compose_config(["logger=none", *overrides]))
    torch.set_num_threads(settings.run.threads)
    env = settings.robot.make_env()
    body = settings.robot.body(env)
    brain = MDB(body, int(np.prod(env.observation_space.shape)), settings.mdb, settings.pbga, settings.run.seed)
    return brain, Robot(env, body, settings.run.seed)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--variants", nargs="*", default=[], help="one override (or comma-joined overrides) each")
    parser.add_argument("--warmup", type=int, default=30)
    parser.add_argument("--iterations", type=int, default=20)
    parser.add_argument("--rounds", type=int, default=4)
    parser.add_argument("overrides", nargs="*", help="shared overrides, after --")
    args = parser.parse_args(argv)
    flush_denormals()
    variants = {"defaults": [], **{v: v.split(",") for v in args.variants}}
    runs = {name: brain_and_robot([*args.overrides, *extra]) for name, extra in variants.items()}
    times: dict[str, list[tuple[float, float, float]]] = {name: [] for name in runs}
    for brain, robot in runs.values():
        for _ in range(args.warmup):
            brain.iterate(robot)
    for _ in range(args.rounds):
        for name, (brain, robot) in runs.items():
            for _ in range(args.iterations):
                it = brain.iterate(robot)
                times[name].append((it.wall_time, it.evolution_time, it.simulated_time))
    print(
        f"# {torch.get_num_threads()} torch threads, {args.rounds} rounds of {args.iterations} iterations "
        f"after {args.warmup}, shared overrides {args.overrides or 'none'}"
    )
    print("| variant | iteration ms | evolution ms | real-time factor |")
    print("| --- | --- | --- | --- |")
    for name, rows in times.items():
        wall = statistics.median(r[0] for r in rows)
        evolution = statistics.median(r[1] for r in rows)
        factor = statistics.median(r[2] for r in rows) / wall
        print(f"| {name} | {1e3 * wall:.1f} | {1e3 * evolution:.1f} | {factor:.1f}x |")


if __name__ == "__main__":
    main()
