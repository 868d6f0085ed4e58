"""Why the MDB does not beat the hand controller: is it the strategy search, the amount
of experience, or the world model's ranking of strategies?

    python -m benchmarks.mdb_diagnosis                         # Hermes with obstacles, seed 0
    python -m benchmarks.mdb_diagnosis robot=pioneer seed=1    # any `pbga` override

It trains the MDB as ``pbga`` does (the same settings and seed, no evaluations on the
way), then, each on the same 50 evaluation episodes as the run's (``mdb/evaluation.py``):

1. **Search.** The strategy evolution goes on for ``--generations`` more generations on
   the final world model, with its start perceptions fixed (``--starts``). If the search
   were what held the MDB back, the predicted satisfaction of the best strategy would rise
   and the achieved one with it.
2. **Ranking.** The predicted satisfaction (mean over ``mdb.horizon`` steps, rolled
   through the world model from every perception in the memory and scored as the
   strategies are, ``mdb.scorer``) of the MDB's strategy,
   of ``straight`` and of the hand controller, beside the satisfaction each achieves. The
   hand controller is rolled only when it reads nothing but the perception (Pioneer's
   reads its 4 virtual sensors, Hermes's the angle and the 3 virtual IR sensors).
3. **More experience.** World models evolved for ``--pbga-generations`` on ``--pairs``
   random-action pairs, then 1 and 2 on them; and the mean squared error on those pairs
   (change targets) of a 64-64 MLP trained by Adam, the reference of what a deterministic
   one-step model of this perception can reach.

Prints a table and writes ``benchmarks/results/mdb_diagnosis/<robot>_seed<seed>[_<other
overrides>].json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from pbga_torch.baselines import AdamMLP
from pbga_torch.core.genome import Architecture
from pbga_torch.mdb import MDB, Robot, evaluate, greedy_policy
from pbga_torch.mdb.body import action_to_unit
from pbga_torch.mdb.brain import Strategy
from pbga_torch.tasks import mdb as task
from pbga_torch.tasks.app import compose_config
from pbga_torch.tracking.progress import Progress

RESULTS = Path(__file__).parent / "results" / "mdb_diagnosis"
#: A perception-only policy: ``perceptions [B, n_p] -> unit actions [B, n_a]``.
UnitPolicy = Callable[[torch.Tensor], torch.Tensor]


def predicted_satisfaction(brain: MDB, policy: UnitPolicy) -> float:
    """Mean satisfaction ``policy`` is predicted to reach over ``mdb.horizon`` steps of the
    brain's world model, from every perception in its memory, scored as the brain scores
    its strategies (:meth:`MDB.rollout_satisfaction`)."""
    starts = brain.memory.inputs[:, : brain.body.n_perceptions]
    with torch.no_grad():
        world, internal = brain.world_model().batched(), brain.internal_models.world_model().batched()
        total = brain.rollout_satisfaction(policy, starts, world, internal)
    return float(total.mean()) / brain.config.horizon


def perception_policy(settings: task.MDBSettings, brain: MDB) -> UnitPolicy | None:
    """The hand controller on perceptions alone, or None when it reads other entries."""
    probe = np.full(brain.obs_dim, np.nan)
    probe[list(brain.body.perception)] = 0.5
    if not np.isfinite(settings.robot.hand_controller(probe)).all():
        return None

    def policy(perception: torch.Tensor) -> torch.Tensor:
        observations = np.zeros((len(perception), brain.obs_dim))
        observations[:, list(brain.body.perception)] = perception.cpu().numpy()
        actions = [action_to_unit(settings.robot.hand_controller(o)) for o in observations]
        return torch.as_tensor(np.array(actions), dtype=perception.dtype)

    return policy


class Diagnosis:
    """The settings, the evaluation environment and the episodes of one diagnosis."""

    def __init__(self, overrides: list[str]) -> None:
        self.settings = task.settings(compose_config(["logger=none", *overrides]))
        self.env = self.settings.robot.make_env()
        self.body = self.settings.robot.body(self.env)
        self.seed = self.settings.run.seed

    def brain(self, **mdb: int) -> MDB:
        config = dataclasses.replace(self.settings.mdb, **mdb)
        obs_dim = int(np.prod(self.env.observation_space.shape))
        return MDB(self.body, obs_dim, config, self.settings.pbga, self.seed)

    def train(self, before_step: Callable[[Robot], None] | None = None) -> MDB:
        """A brain trained as ``pbga`` trains it (without the evaluations on the way);
        ``before_step(robot)`` is called before each iteration acts."""
        brain = self.brain()
        robot = Robot(self.env, self.body, self.seed)
        run = self.settings.run
        with Progress(brain.config.iterations, "training the MDB", run.progress, run.progress_every) as progress:
            while brain.iterations < brain.config.iterations:
                if before_step is not None:
                    before_step(robot)
                progress.update(f"satisfaction {brain.iterate(robot).satisfaction:.2f}")
        return brain

    def result_file(self, folder: Path, overrides: list[str]) -> Path:
        """``folder/<robot>_seed<seed>[_<other overrides>].json``, the overrides with
        ``=`` as ``-`` and without a leading ``+``."""
        others = [o.lstrip("+").replace("=", "-") for o in overrides if not o.startswith(("robot=", "seed="))]
        return folder / ("_".join([self.settings.robot.name, f"seed{self.seed}", *others]) + ".json")

    def achieved(self, policy) -> dict[str, float]:
        episodes = self.settings.mdb.evaluation_episodes
        result = evaluate(policy, self.env, self.body, episodes, self.settings.mdb.evaluation_steps, self.start)
        return {"success": result.success, "satisfaction": result.satisfaction, "collisions": result.collisions}

    @property
    def start(self) -> int:
        return task.evaluation_seed(self.seed)

    def search(self, brain: MDB, generations: int) -> list[dict[str, float]]:
        """Item 1: the best strategy's predicted and achieved satisfaction before (when the
        strategies were evolved already) and after ``generations`` more generations on one
        fitness; the best becomes the brain's strategy."""
        rows = []
        with torch.no_grad():
            fitness = brain.strategy_fitness(brain.world_model())
            if brain.strategies.errors is not None:
                brain.strategies.errors = brain.strategies.evaluate(fitness)
                rows.append(self.best(brain, 0))
            for _ in range(generations):
                brain.strategies.step(fitness)
            rows.append(self.best(brain, generations))
        return rows

    def best(self, brain: MDB, generations: int) -> dict[str, float]:
        """The best strategy on the current errors, made the brain's, and how it does."""
        errors = brain.strategies.errors.min(1).values
        best = int(errors.argmin())
        brain.strategy = Strategy(brain.strategies.population, best)
        achieved = self.achieved(greedy_policy(brain))
        return {"generations": generations, "predicted": 1.0 - float(errors[best]), **achieved}

    def ranking(self, brain: MDB) -> dict[str, dict[str, float]]:
        """Item 2: predicted against achieved satisfaction of the strategy and the baselines."""
        straight = torch.as_tensor(action_to_unit(np.asarray(self.settings.robot.straight)), dtype=torch.float32)
        policies: dict[str, tuple[UnitPolicy, object]] = {
            "MDB strategy": (brain.strategy, greedy_policy(brain)),
            "straight": (lambda p: straight.expand(len(p), -1), lambda k: lambda o: straight.numpy()),
        }
        hand = perception_policy(self.settings, brain)
        if hand is not None:

            def hand_unit(observation: np.ndarray) -> np.ndarray:
                return action_to_unit(self.settings.robot.hand_controller(observation))

            policies["hand_controller"] = (hand, lambda k: hand_unit)
        return {
            name: {"predicted": predicted_satisfaction(brain, rolled), **self.achieved(played)}
            for name, (rolled, played) in policies.items()
        }


def more_experience(diagnosis: Diagnosis, pairs: int, generations: int, starts: int) -> tuple[MDB, float]:
    """Item 3: a brain whose memories hold ``pairs`` random-action pairs, its world and
    internal models evolved ``generations`` generations on them; and the reference MLP's
    mean squared error on the same pairs."""
    brain = diagnosis.brain(memory_capacity=pairs, start_perceptions=starts)
    robot = Robot(diagnosis.env, diagnosis.body, diagnosis.seed)
    rng = np.random.default_rng(diagnosis.seed)
    while len(brain.memory) < pairs:
        brain.remember(robot.step(rng.uniform(0.0, 1.0, diagnosis.body.n_actions)))
    with torch.no_grad():
        for _ in range(generations):
            brain.world_models.step(brain.memory)
            brain.internal_models.step(brain.satisfaction_memory)
    arch = brain.world_models.arch
    generator = torch.Generator().manual_seed(diagnosis.seed)
    reference = AdamMLP(Architecture(arch.n_inputs, (64, 64), arch.n_outputs), 3000, 3e-3, generator)
    reference.learn(brain.memory)
    error = float((reference.predict(brain.memory.inputs) - brain.memory.targets).square().mean())
    return brain, error


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("overrides", nargs="*", help="pbga overrides, e.g. robot=pioneer seed=1")
    parser.add_argument("--generations", type=int, default=200, help="strategy generations of item 1")
    parser.add_argument("--starts", type=int, default=64, help="start perceptions of item 1")
    parser.add_argument("--pairs", type=int, default=2000, help="random-action pairs of item 3")
    parser.add_argument("--pbga-generations", type=int, default=300, help="world-model generations of item 3")
    parser.add_argument("--out", type=Path, default=RESULTS, help="folder of the JSON result")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    began = time.perf_counter()
    diagnosis = Diagnosis(args.overrides)
    brain = diagnosis.train()
    brain.config = dataclasses.replace(brain.config, start_perceptions=args.starts)
    result = {"overrides": args.overrides, "after the run": {}, "more experience": {}}
    result["after the run"]["world model errors"] = brain.world_models.errors.min(0).values.tolist()
    phase("1-2 after the run: ranking, then the search")
    result["after the run"]["ranking"] = diagnosis.ranking(brain)
    result["after the run"]["search"] = diagnosis.search(brain, args.generations)
    phase(f"3 more experience: {args.pairs} random pairs, {args.pbga_generations} world-model generations")
    wide, reference = more_experience(diagnosis, args.pairs, args.pbga_generations, args.starts)
    result["more experience"]["world model errors"] = wide.world_models.errors.min(0).values.tolist()
    result["more experience"]["reference MLP error"] = reference
    result["more experience"]["search"] = diagnosis.search(wide, args.generations)
    result["more experience"]["ranking"] = diagnosis.ranking(wide)
    result["seconds"] = time.perf_counter() - began
    report(result)
    args.out.mkdir(parents=True, exist_ok=True)
    diagnosis.result_file(args.out, args.overrides).write_text(json.dumps(result, indent=1) + "\n")


def phase(text: str) -> None:
    """Say on stderr which part of the diagnosis runs now."""
    print(f"[mdb_diagnosis] {text}", file=sys.stderr, flush=True)


def report(result: dict) -> None:
    """Print ``result`` as a table, one block per memory."""
    print(f"MDB diagnosis {' '.join(result['overrides']) or '(defaults)'}: {result['seconds']:.0f} s")
    for memory in ("after the run", "more experience"):
        part = result[memory]
        errors = ", ".join(f"{e:.1e}" for e in part["world model errors"])
        extra = f"; reference MLP {part['reference MLP error']:.1e}" if "reference MLP error" in part else ""
        print(f"\n{memory}: world-model errors {errors}{extra}")
        print(f"  {'':<34}{'predicted':>10}{'achieved':>10}{'success':>9}{'collisions':>11}")
        for row in part["search"]:
            label = f"best strategy, +{row['generations']} generations"
            print(
                f"  {label:<34}{row['predicted']:>10.3f}{row['satisfaction']:>10.3f}"
                f"{row['success']:>9.2f}{row['collisions']:>11d}"
            )
        for name, row in part["ranking"].items():
            print(
                f"  {name:<34}{row['predicted']:>10.3f}{row['satisfaction']:>10.3f}"
                f"{row['success']:>9.2f}{row['collisions']:>11d}"
            )


if __name__ == "__main__":
    main()
