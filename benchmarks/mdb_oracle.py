"""The MDB's strategy scoring with a perfect world model: the simulator itself.

    python -m benchmarks.mdb_oracle                          # Hermes with obstacles, seed 0
    python -m benchmarks.mdb_oracle seed=1 --generations 20  # and the search on it
    python -m benchmarks.mdb_oracle +robot.satisfaction.reached=0.0589   # any `pbga` override

The MDB scores a candidate strategy by rolling it ``mdb.horizon`` steps through its world
model from ``mdb.start_perceptions`` remembered perceptions, and keeps the one with the
highest mean predicted satisfaction. When its strategies do poorly in the world, is it
the world model that misleads the scoring, or the scoring itself? This benchmark trains
the brain as ``pbga`` does (the same settings and seed), keeping the simulator's state
before every step, and then scores strategies from those states *in the simulator*, under
the rules of the evaluation episodes: a collision scores 0 from there on, reaching the
objective holds the satisfaction reached (:mod:`pbga_torch.mdb.evaluation`).

1. **Ranking.** The mean satisfaction over ``--horizons`` simulated steps from every
   remembered state of the MDB's final strategy and of the baselines (and a policy that
   only turns towards the objective, for tasks with an angle), beside what each achieves
   on the run's 50 evaluation episodes. A scoring that serves the task ranks the
   policies as the evaluation does.
2. **Search** (``--generations``): the strategy evolution goes on from the run's
   population with each generation's fitness computed in the simulator, from
   ``mdb.start_perceptions`` remembered states drawn afresh each generation, over
   ``mdb.horizon`` steps, every candidate in its own copy of the environment. If the
   world model were all that held the strategies back, this would raise their success.
   About 20 s a generation for 100 strategies over 16 steps, 35-60 s over 50.

Prints a table and writes ``benchmarks/results/mdb_oracle/<robot>_seed<seed>[_<other
overrides>].json``.
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from benchmarks.mdb_diagnosis import Diagnosis
from pbga_torch.core.express import Phenotype
from pbga_torch.envs import hermes
from pbga_torch.mdb import MDB, greedy_policy
from pbga_torch.mdb.body import action_to_unit, unit_to_action
from pbga_torch.mdb.brain import Strategy, unit_actions
from pbga_torch.mdb.evaluation import Policy
from pbga_torch.tracking.progress import Progress

RESULTS = Path(__file__).parent / "results" / "mdb_oracle"
#: The environment whose observations :func:`goal_only` reads.
HERMES = "pbga_torch/Hermes-v0"


class Simulated:
    """Policies scored in copies of the run's environment from remembered states.

    Args:
        diagnosis: the run's settings and body.
        states: ``Robot.state_dict()`` before each remembered step.
        copies: environments to keep (one per policy rolled side by side).
    """

    def __init__(self, diagnosis: Diagnosis, states: list[dict[str, Any]], copies: int) -> None:
        self.body, self.states = diagnosis.body, states
        self.envs = [diagnosis.settings.robot.make_env().unwrapped for _ in range(copies)]

    def scores(self, act: Any, starts: np.ndarray, horizon: int) -> np.ndarray:
        """``[copies, horizon]`` the satisfaction of each step, averaged over ``starts``
        (indices into the states): ``act(observations [copies, obs_dim]) -> unit actions
        [copies, n_actions]`` drives every copy from the same start."""
        total = np.zeros((len(self.envs), horizon))
        for start in starts:
            state = self.states[start]
            for env in self.envs:
                env.set_state(state["env"])
            observations = np.tile(state["observation"], (len(self.envs), 1))
            held = np.full(len(self.envs), np.nan)  # the score kept once an episode ended
            for step in range(horizon):
                actions = act(observations)
                for i, env in enumerate(self.envs):
                    if not np.isnan(held[i]):
                        total[i, step] += held[i]
                        continue
                    observation, _, _, _, info = env.step(unit_to_action(actions[i]).astype(np.float32))
                    failed = info["collision"] or info.get("fault") is not None
                    score = 0.0 if failed else float(np.asarray(self.body.satisfaction(observation)))
                    total[i, step] += score
                    observations[i] = observation
                    if failed or (info.get(self.body.success or "", False) and self.body.success_share is None):
                        held[i] = score
        return total / len(starts)


def goal_only(observation: np.ndarray) -> np.ndarray:
    """Hermes's hand controller with nothing in IR range: the unit turn towards the
    objective alone, for one observation ``[11]``."""
    clear = np.array(observation, dtype=np.float64)
    clear[hermes.VIRTUAL_IR] = 1.0
    return action_to_unit(hermes.hand_controller(clear))


def ranking(diagnosis: Diagnosis, brain: MDB, simulated: Simulated, horizons: list[int]) -> dict[str, dict]:
    """Item 1: every policy's simulated score from every remembered state, and what it
    achieves on the evaluation episodes."""
    robot = diagnosis.settings.robot
    straight = action_to_unit(np.asarray(robot.straight, dtype=np.float64))
    policies: dict[str, Policy] = {
        "MDB strategy": greedy_policy(brain)(0),
        "hand_controller": lambda o: action_to_unit(robot.hand_controller(o)),
        "straight": lambda o: straight,
    }
    if robot.env == HERMES:
        policies["turn towards the objective"] = goal_only
    starts = np.arange(len(simulated.states))
    rows = {}
    for name, policy in policies.items():
        scores = simulated.scores(lambda obs, p=policy: np.array([p(o) for o in obs]), starts, max(horizons))
        simulated_means = {str(h): float(scores[0, :h].mean()) for h in horizons}
        rows[name] = {"simulated": simulated_means, **diagnosis.achieved(lambda k, p=policy: p)}
    return rows


def search(diagnosis: Diagnosis, brain: MDB, simulated: Simulated, generations: int, every: int) -> list[dict]:
    """Item 2: ``generations`` strategy generations on the simulated fitness; the best
    strategy's simulated score and achievement every ``every`` generations."""
    config, perception = brain.config, list(brain.body.perception)
    rng = np.random.default_rng(diagnosis.seed)
    dtype = brain.memory.inputs.dtype

    def fitness(phenotype: Phenotype, output_patterns: torch.Tensor) -> torch.Tensor:
        def act(observations: np.ndarray) -> np.ndarray:
            x = torch.as_tensor(observations[:, perception], dtype=dtype)[:, None, :]
            return unit_actions(phenotype(x), output_patterns)[:, 0, :].numpy().astype(np.float64)

        starts = rng.integers(0, len(simulated.states), config.start_perceptions)
        mean = simulated.scores(act, starts, config.horizon).mean(1)
        return torch.as_tensor(1.0 - mean, dtype=dtype)[:, None].expand(-1, brain.body.n_actions)

    def best(generation: int) -> dict:
        errors = brain.strategies.errors.min(1).values
        brain.strategy = Strategy(brain.strategies.population, int(errors.argmin()))
        scorer = "simulator" if generation else "world model"  # generation 0: the run's own score
        return {
            "generations": generation,
            "scored by": scorer,
            "score": 1.0 - float(errors.min()),
            **diagnosis.achieved(greedy_policy(brain)),
        }

    rows = [best(0)]
    with Progress(generations, "strategies on the simulated fitness", "log", 1) as progress, torch.no_grad():
        for generation in range(1, generations + 1):
            brain.strategies.step(fitness)
            progress.update(f"best score {1.0 - float(brain.strategies.errors.min()):.3f}")
            if generation % every == 0 or generation == generations:
                rows.append(best(generation))
    return rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("overrides", nargs="*", help="pbga overrides, e.g. robot=pioneer seed=1")
    parser.add_argument("--horizons", type=int, nargs="+", default=[1, 4, 16, 50], help="steps of item 1")
    parser.add_argument("--generations", type=int, default=0, help="strategy generations of item 2")
    parser.add_argument("--every", type=int, default=10, help="evaluate item 2's best every this many")
    parser.add_argument("--out", type=Path, default=RESULTS, help="folder of the JSON result")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    began = time.perf_counter()
    diagnosis = Diagnosis(args.overrides)
    states: list[dict[str, Any]] = []
    brain = diagnosis.train(lambda robot: states.append(robot.state_dict()))
    single = Simulated(diagnosis, states, 1)
    result: dict[str, Any] = {"overrides": args.overrides, "ranking": ranking(diagnosis, brain, single, args.horizons)}
    if args.generations:
        copies = Simulated(diagnosis, states, brain.strategies.config.population)
        result["search"] = search(diagnosis, brain, copies, args.generations, args.every)
    result["seconds"] = time.perf_counter() - began
    report(result)
    args.out.mkdir(parents=True, exist_ok=True)
    diagnosis.result_file(args.out, args.overrides).write_text(json.dumps(result, indent=1) + "\n")


def report(result: dict) -> None:
    """Print ``result`` as two tables."""
    print(f"MDB oracle {' '.join(result['overrides']) or '(defaults)'}: {result['seconds']:.0f} s")
    horizons = list(next(iter(result["ranking"].values()))["simulated"])
    head = "".join(f"{'H=' + h:>8}" for h in horizons)
    print("\nsimulated score from the remembered states")
    print(f"  {'':<28}{head}{'achieved':>10}{'success':>9}{'collisions':>11}")
    for name, row in result["ranking"].items():
        cells = "".join(f"{row['simulated'][h]:>8.3f}" for h in horizons)
        print(f"  {name:<28}{cells}{row['satisfaction']:>10.3f}{row['success']:>9.2f}{row['collisions']:>11d}")
    if "search" in result:
        print(
            f"\nstrategies searched on the simulated fitness\n  {'generations':<14}{'scored by':>12}{'score':>8}"
            f"{'achieved':>10}{'success':>9}{'collisions':>11}"
        )
        for row in result["search"]:
            print(
                f"  {row['generations']:<14}{row['scored by']:>12}{row['score']:>8.3f}{row['satisfaction']:>10.3f}"
                f"{row['success']:>9.2f}{row['collisions']:>11d}"
            )


if __name__ == "__main__":
    main()
