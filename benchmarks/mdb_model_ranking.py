"""How a finished MDB run's own learnt models rank its strategy against the hand controller.

    python -m benchmarks.mdb_model_ranking --run RUN_DIR -- robot=hermes seed=0 mdb=foresight

The brain is rebuilt from the ``pbga`` overrides after ``--`` (those the run was made
with) and restored from ``RUN_DIR/mdb.pt`` (the engines' state the run wrote at its end).
Its final strategy and the robot's hand controller are then scored as the strategies'
fitness scores a candidate (:func:`~pbga_torch.mdb.fitness.strategy_fitness`): from the
same ``--starts`` start perceptions drawn as an iteration draws them
(:func:`~pbga_torch.mdb.starts.start_perceptions`), through each of the
``mdb.scored_world_models`` ranked world models, with the foreseen events where
``mdb.events`` is on; the mean over the models, their spread, and the pessimistic score
the evolution ranks by. The contact and arrival columns are each policy's mean foreseen
probability of the event per rollout step, through the best world model; the event
memories' line says how often each event happened over the run's steps (``rate``) against
the event model's mean probability on the short-term memory's pairs, steps the robot
really lived (``remembered_mean``, and the share of them above 0.5). With the run's
achieved success beside it, the ranking tells a model that is wrong (it ranks the
strategy first although the hand controller achieves more) from a search that did not
find what the models would rank higher (it ranks the hand controller first). Writes
``mdb_model_ranking.{md,json}`` into ``--out``.

``--arrival-rule`` (Hermes) foresees the arrival as the environment decides it, on each
world model's predicted distance (at most ``reach_radius / max_distance``), instead of by
the learnt arrival model: the ranking a correct arrival model would give on the learnt
world models.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch
from matplotlib.figure import Figure

from benchmarks.report import markdown_table, parse_args, publish, results_parser
from pbga_torch.envs.hermes import DISTANCE
from pbga_torch.mdb import MDB
from pbga_torch.mdb.body import action_to_unit
from pbga_torch.mdb.fitness import BatchPolicy, Foresight, Model, expected_score, rollout_satisfaction, step_score
from pbga_torch.mdb.starts import start_perceptions
from pbga_torch.tasks import mdb as task
from pbga_torch.tasks.app import compose_config

NAME = "mdb_model_ranking"


def controller_policy(controller: Any, perception_indices: tuple[int, ...], obs_dim: int) -> BatchPolicy:
    """The hand controller (``observation [obs_dim] -> action [n_a]`` in [-1, 1]) on
    perceptions ``[N, n_p]``, the observation's other entries 0: unit actions ``[N, n_a]``."""

    def policy(perception: torch.Tensor) -> torch.Tensor:
        observation = np.zeros((len(perception), obs_dim))
        observation[:, list(perception_indices)] = perception.cpu().numpy()
        actions = np.stack([controller(row) for row in observation])
        return torch.as_tensor(action_to_unit(actions), dtype=perception.dtype, device=perception.device)

    return policy


def event_rate(policy: BatchPolicy, starts: torch.Tensor, world: Model, event: Model | None, horizon: int) -> float:
    """The mean of ``event``'s probability over ``horizon`` rollout steps of ``policy``
    through ``world`` from ``starts`` ``[N, n_p]`` (NaN without an event model)."""
    if event is None:
        return float("nan")
    perception, total = starts, 0.0
    for _ in range(horizon):
        pair = torch.cat([perception, policy(perception)], 1)
        total += float(event(pair).mean())
        perception = world(pair)
    return total / horizon


def arrival_rule(world: Model, column: int, reached: float) -> Model:
    """The arrival as the environment decides it, on ``world``'s prediction: 1 where the
    predicted distance reading (perception ``column``) of a pair ``[N, n_p + n_a]`` is at
    most ``reached``, else 0; ``[N, 1]``."""

    def arrival(pair: torch.Tensor) -> torch.Tensor:
        return (world(pair)[:, column : column + 1] <= reached).to(pair.dtype)

    return arrival


def ranking(run: Path, overrides: list[str], n_starts: int, rule: bool = False) -> dict[str, Any]:
    """The scores of the run's strategy and of the hand controller through its models
    (with ``rule``, the arrival foreseen by :func:`arrival_rule` on each world model)."""
    settings = task.settings(compose_config(overrides))
    env = settings.robot.make_env()
    body = settings.robot.body(env)
    obs_dim = int(np.prod(env.observation_space.shape))
    config = dataclasses.replace(settings.mdb, start_perceptions=n_starts)
    brain = MDB(body, obs_dim, config, settings.pbga, settings.run.seed)
    brain.load_state_dict(torch.load(run / "mdb.pt", weights_only=True))
    worlds = brain.scored_worlds(brain.world_model())
    internal = brain.internal_models.world_model().batched() if config.scorer == "internal_model" else None
    score = step_score(config.scorer, body, obs_dim, internal)
    foresight = brain.foresight()
    foresights = [foresight] * len(worlds)
    if rule:
        if foresight is None:
            raise ValueError("--arrival-rule replaces a foreseen arrival: the run needs mdb.events=true")
        reached = env.unwrapped.reach_radius / env.unwrapped.max_distance
        column = body.perception.index(DISTANCE)
        foresights = [dataclasses.replace(foresight, arrival=arrival_rule(w, column, reached)) for w in worlds]
    starts = start_perceptions(brain.memory.inputs[:, : body.n_perceptions], body, config, brain.generator)
    if brain.strategy is None:
        raise ValueError(f"{run / 'mdb.pt'} holds no strategy")
    policies: dict[str, BatchPolicy] = {
        "MDB strategy": brain.strategy,
        "hand controller": controller_policy(settings.robot.hand_controller, body.perception, obs_dim),
    }
    rows = {}
    with torch.inference_mode():
        for name, policy in policies.items():
            per_model = [
                float(
                    (
                        expected_score(policy, starts, world, score, config.horizon, events)
                        if events is not None
                        else rollout_satisfaction(policy, starts, world, score, config.horizon) / config.horizon
                    ).mean()
                )
                for world, events in zip(worlds, foresights, strict=True)
            ]
            events = foresights[0] or Foresight(config.evaluation_steps)
            rows[name] = {
                "per_model": per_model,
                "mean": float(np.mean(per_model)),
                "std": float(np.std(per_model)),
                "pessimistic": float(np.mean(per_model) - config.pessimism * np.std(per_model)),
                "contact": event_rate(policy, starts, worlds[0], events.contact, config.horizon),
                "arrival": event_rate(policy, starts, worlds[0], events.arrival, config.horizon),
            }
    summary = json.loads((run / "summary.json").read_text()) if (run / "summary.json").exists() else {}
    achieved = {
        "MDB strategy": summary.get("evaluations", [{}])[-1].get("success"),
        "hand controller": summary.get("baselines", {}).get("hand_controller", {}).get("success"),
    }
    memories = {}
    for event, memory in brain.event_memories.items():
        entry = {"happened": memory.happened, "steps": memory.steps, "rate": memory.happened / max(memory.steps, 1)}
        model = None if foresight is None else getattr(foresight, str(event))
        if model is not None:
            with torch.inference_mode():
                remembered = model(brain.memory.inputs)[:, 0]  # [len(memory)]
            entry |= {
                "remembered_mean": float(remembered.mean()),
                "remembered_above_half": float((remembered > 0.5).double().mean()),
            }
        memories[str(event)] = entry
    return {"run": str(run), "overrides": overrides, "rows": rows, "achieved": achieved, "event_memories": memories}


def report(results: dict[str, Any]) -> tuple[str, dict[str, Figure]]:
    """The table: per policy, its scores through the run's models and its achieved success."""
    lines = []
    for entry in results["runs"]:
        rows = [
            [
                name,
                " / ".join(f"{s:.3f}" for s in row["per_model"]),
                f"{row['pessimistic']:.3f}",
                f"{row['contact']:.4f}",
                f"{row['arrival']:.4f}",
                entry["achieved"][name],
            ]
            for name, row in entry["rows"].items()
        ]
        header = ["policy", "score per world model", "pessimistic score", "contact", "arrival", "achieved success"]
        lines += [f"`{' '.join(entry['overrides'])}`", "", markdown_table(header, rows), ""]
        events = [
            [
                event,
                f"{m['happened']} of {m['steps']}",
                f"{m['rate']:.4f}",
                f"{m.get('remembered_mean', float('nan')):.4f}",
                f"{m.get('remembered_above_half', float('nan')):.3f}",
            ]
            for event, m in entry["event_memories"].items()
        ]
        header = ["event", "happened", "rate", "mean probability on the memory", "share above 0.5"]
        lines += [markdown_table(header, events), ""]
    return "\n".join(lines), {}


def main(argv: list[str] | None = None) -> None:
    parser = results_parser(__doc__, NAME)
    parser.add_argument("--run", type=Path, action="append", required=True, help="a run folder (repeatable)")
    parser.add_argument("--starts", type=int, default=64, help="start perceptions (default 64)")
    parser.add_argument(
        "--arrival-rule",
        action="store_true",
        help="foresee the arrival by Hermes's rule on the predicted distance, not by the learnt arrival model",
    )
    parser.add_argument("overrides", nargs="*", help="the pbga overrides of the runs, after --")
    args = parse_args(parser, argv, {"starts": 1})
    runs = []
    for run in args.run:
        seed = json.loads((run / "summary.json").read_text())["run"]["seed"] if (run / "summary.json").exists() else 0
        overrides = [o for o in args.overrides if not o.startswith("seed=")] + [f"seed={seed}"]
        runs.append(ranking(run, overrides, args.starts, args.arrival_rule))
    publish(args.out, NAME, {"runs": runs}, report)


if __name__ == "__main__":
    main()
