"""The hand controller's constants, tuned on training episodes and reported on the
evaluation episodes of several seeds.

    python -m benchmarks.hand_controller_tuning                        # Hermes with obstacles
    python -m benchmarks.hand_controller_tuning -- robot=pioneer
    python -m benchmarks.hand_controller_tuning --training-episodes 20 --seeds 0 -- robot=hermes

Every combination of the robot's grid (:data:`GRIDS`, the keyword constants of its
``robot.hand_controller``) plays ``--training-episodes`` episodes, episode k from
``reset(seed=TRAINING_SEED + k)``, apart from every evaluation's resets
(:func:`~pbga_torch.tasks.mdb_evaluations.evaluation_seed`), scored as an MDB evaluation
scores them (:mod:`pbga_torch.mdb.episodes`, ``mdb.evaluation_steps`` steps). The best
is the one with the most successes, then the fewest collisions, then the highest
satisfaction. The controller as configured (``configured``) and the best (``tuned``) then
play the 50 evaluation episodes (``mdb.evaluation_episodes``) of each of ``--seeds``, the
episodes the MDB and its baselines play in ``pbga seed=<seed>``. Any ``pbga`` override
goes after ``--`` (default: ``robot=hermes``). Writes ``hand_controller_tuning.{md,json}``
into ``--out`` (default ``benchmarks/results/hand_controller_tuning``).
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from benchmarks.report import markdown_table, parse_args, publish, results_parser
from pbga_torch.mdb import Body, evaluate
from pbga_torch.mdb.policies import Controller
from pbga_torch.tasks import mdb as task
from pbga_torch.tasks.app import compose_config
from pbga_torch.tasks.mdb_evaluations import evaluation_seed

#: The reset seed of the first training episode, below every evaluation's.
TRAINING_SEED = 500_000
#: robot name -> the hand controller's keyword constants and the values tried of each.
GRIDS: dict[str, dict[str, tuple[float, ...]]] = {
    "hermes": {
        "full_turn": (math.pi / 6, math.pi / 4, math.pi / 3, math.pi / 2),
        "alert": (0.6, 0.8, 1.0),
        "side_guard": (0.5, 1.0),
    },
    "pioneer": {
        "gain": (1.0, 2.0, 4.0),
        "search": (2.0, 3.0),
        "brake": (2.0, 3.0),
    },
}
#: How many of the grid's best rows the table shows.
SHOWN = 10


def with_constants(controller: Callable[..., np.ndarray], constants: dict[str, float]) -> Callable[..., np.ndarray]:
    """``controller`` (a callable or a ``functools.partial``) with ``constants`` as
    keyword arguments, over those it already has."""
    if isinstance(controller, functools.partial):
        return functools.partial(controller.func, *controller.args, **{**controller.keywords, **constants})
    return functools.partial(controller, **constants)


def grid(ranges: dict[str, Sequence[float]]) -> list[dict[str, float]]:
    """Every combination of ``ranges``, in order."""
    return [dict(zip(ranges, values)) for values in itertools.product(*ranges.values())]


def played(
    controller: Callable[..., np.ndarray], env: Any, body: Body, episodes: int, steps: int, seed: int
) -> dict[str, Any]:
    """Success, satisfaction and collisions of ``controller`` on ``episodes`` episodes from
    ``reset(seed=seed + k)``."""
    result = evaluate(Controller(controller), env, body, episodes, steps, seed)
    return {"success": result.success, "satisfaction": result.satisfaction, "collisions": result.collisions}


def rank(result: dict[str, Any]) -> tuple[float, int, float]:
    """The order of the grid: most successes, then fewest collisions, then satisfaction."""
    return (result["success"] or 0.0, -result["collisions"], result["satisfaction"])


def tune(
    overrides: Sequence[str], ranges: dict[str, Sequence[float]] | None, training_episodes: int, seeds: Sequence[int]
) -> dict[str, Any]:
    """The grid on the training episodes, then the configured and the tuned controller on
    the evaluation episodes of ``seeds``; ``ranges`` None: the robot's :data:`GRIDS`."""
    settings = task.settings(compose_config(["logger=none", *overrides]))
    robot, config = settings.robot, settings.mdb
    if ranges is None:
        if robot.name not in GRIDS:
            raise SystemExit(f"no grid for robot {robot.name!r}: one of {', '.join(GRIDS)}")
        ranges = GRIDS[robot.name]
    env = robot.make_env()
    body = robot.body(env)
    steps = config.evaluation_steps
    rows = []
    for constants in grid(ranges):
        controller = with_constants(robot.hand_controller, constants)
        rows.append({"constants": constants, **played(controller, env, body, training_episodes, steps, TRAINING_SEED)})
    rows.sort(key=rank, reverse=True)
    best = rows[0]["constants"]
    configured = played(robot.hand_controller, env, body, training_episodes, steps, TRAINING_SEED)
    evaluations = {}
    for name, controller in (
        ("configured", robot.hand_controller),
        ("tuned", with_constants(robot.hand_controller, best)),
    ):
        evaluations[name] = {
            str(seed): played(controller, env, body, config.evaluation_episodes, steps, evaluation_seed(seed))
            for seed in seeds
        }
    return {
        "robot": robot.name,
        "overrides": list(overrides),
        "training_seed": TRAINING_SEED,
        "training_episodes": training_episodes,
        "evaluation_episodes": config.evaluation_episodes,
        "steps": steps,
        "grid": {name: list(values) for name, values in ranges.items()},
        "training": rows,
        "configured_training": configured,
        "tuned": best,
        "evaluations": evaluations,
    }


def report(results: dict[str, Any]) -> tuple[str, dict]:
    names = list(results["grid"])
    shown = results["training"][:SHOWN]
    training = markdown_table(
        [*names, "success", "collisions", "satisfaction"],
        [
            [*(f"{row['constants'][n]:.4g}" for n in names), f"{row['success']:.2f}", row["collisions"]]
            + [f"{row['satisfaction']:.3f}"]
            for row in shown
        ],
    )
    configured = results["configured_training"]
    seeds = list(results["evaluations"]["tuned"])
    header = ["seed", *(f"{name} success / collisions / satisfaction" for name in results["evaluations"])]
    rows = []
    for seed in seeds:
        rows.append(
            [seed]
            + [
                f"{e[seed]['success']:.2f} / {e[seed]['collisions']} / {e[seed]['satisfaction']:.3f}"
                for e in results["evaluations"].values()
            ]
        )
    means = []
    for e in results["evaluations"].values():
        success = np.mean([e[s]["success"] for s in seeds])
        collisions = np.mean([e[s]["collisions"] for s in seeds])
        satisfaction = np.mean([e[s]["satisfaction"] for s in seeds])
        means.append(f"{success:.3f} / {collisions:.1f} / {satisfaction:.3f}")
    rows.append(["mean", *means])
    tuned = ", ".join(f"{n}={results['tuned'][n]:.4g}" for n in names)
    text = (
        f"# Hand controller tuning: {results['robot']}\n\n"
        f"Training: {results['training_episodes']} episodes from reset seed {results['training_seed']}, "
        f"{results['steps']} steps each; the best {len(shown)} of {len(results['training'])}:\n\n{training}\n\n"
        f"As configured on the training episodes: {configured['success']:.2f} success, "
        f"{configured['collisions']} collisions, satisfaction {configured['satisfaction']:.3f}. Tuned: {tuned}.\n\n"
        f"Evaluation episodes ({results['evaluation_episodes']} per seed):\n\n"
        f"{markdown_table(header, rows)}\n"
    )
    return text, {}


def main(argv: list[str] | None = None) -> None:
    parser = results_parser(__doc__, "hand_controller_tuning")
    parser.add_argument("--training-episodes", type=int, default=100)
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(10)))
    parser.add_argument("overrides", nargs="*", help="pbga overrides after --, e.g. robot=pioneer")
    args = parse_args(parser, argv, {"training_episodes": 1})
    overrides = list(args.overrides)
    if not any(o.startswith("robot=") for o in overrides):
        overrides.insert(0, "robot=hermes")
    results = tune(overrides, None, args.training_episodes, args.seeds)
    publish(args.out, "hand_controller_tuning", results, report)


if __name__ == "__main__":
    main()
