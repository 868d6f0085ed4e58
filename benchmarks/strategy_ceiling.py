"""What a strategy of the MDB's class reaches when it is searched on the simulator itself.

    python -m benchmarks.strategy_ceiling                         # Hermes with obstacles
    python -m benchmarks.strategy_ceiling --generations 30 -- robot=pioneer

The MDB's strategies are networks of the perception (``mdb.hidden`` sigmoid units, one
output per action, in [0, 1]): reactive policies, like the hand controller. Is the task's
target within reach of that class at all? This benchmark looks for its best member with
far more experience than a run has, and with the evaluation's own score:

1. **Imitation.** A network of the strategies' architecture, every unit expressed, is
   fitted by full-batch Adam to the hand controller's unit actions on the observations
   of ``--imitation-episodes`` of its own episodes.
2. **Search.** EvoTorch's SNES goes on from that network for ``--generations``, each
   candidate played on the same ``--episodes`` training episodes (resets apart from the
   runs' evaluation episodes) and scored by its success rate plus half its mean episode
   score, as :mod:`pbga_torch.mdb.evaluation` plays and scores them; ``--workers``
   processes play the candidates side by side.
3. **Held out.** The imitation, the search's centre and its best candidate on the
   training episodes are played on the 50 evaluation episodes of each run seed of
   ``--seeds`` (those of ``pbga seed=S``), beside the hand controller.

Prints a table and writes ``benchmarks/results/strategy_ceiling/<robot>_seed<seed>[_<other
overrides>]_episodes-<E>_generations-<G>.json`` (the run seed sets the imitation's
initial weights). Needs the bench
extra (``pip install -e ".[bench]"``, EvoTorch). About 30 s a generation at the defaults
on two cores (Hermes with obstacles).
"""

from __future__ import annotations

import argparse
import itertools
import json
import logging
import multiprocessing
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from benchmarks.mdb_diagnosis import Diagnosis
from benchmarks.suite.peers import DenseNetworks, require_evotorch
from pbga_torch.core.genome import Architecture
from pbga_torch.mdb.body import action_to_unit
from pbga_torch.mdb.evaluation import Controller, Episode, Evaluation, play_episodes, run_episode
from pbga_torch.tasks.mdb import evaluation_seed

RESULTS = Path(__file__).parent / "results" / "strategy_ceiling"
#: Resets of the search's training episodes and of the imitation's episodes: apart from
#: the runs' evaluation episodes (1 000 000 + 1 000 seed + k) and their training (seed).
TRAINING_RESETS = 3_000_000
IMITATION_RESETS = 4_000_000


class DenseStrategy:
    """A dense network of the strategies' architecture played as a policy factory:
    ``policy(episode)`` maps an observation ``[obs_dim]`` to the unit action ``[n_actions]``.

    Args:
        networks: the architecture's dense networks.
        parameters: ``[n_parameters]`` of one network.
        perception: the observation indices it perceives.
    """

    def __init__(self, networks: DenseNetworks, parameters: np.ndarray, perception: tuple[int, ...]) -> None:
        self.networks, self.perception = networks, list(perception)
        self.parameters = torch.as_tensor(parameters, dtype=torch.float32)[None]

    def __call__(self, episode: int) -> Any:
        return self.act

    def act(self, observation: np.ndarray) -> np.ndarray:
        x = torch.as_tensor(observation[self.perception], dtype=torch.float32)[None]
        with torch.inference_mode():
            return self.networks.forward(self.parameters, x)[0, :, 0].double().numpy()


class Strategies:
    """The run's environment and body, and the dense networks of its strategies."""

    def __init__(self, overrides: list[str]) -> None:
        self.run = Diagnosis(overrides)
        body, hidden = self.run.body, self.run.settings.mdb.hidden
        self.networks = DenseNetworks(Architecture(body.n_perceptions, hidden, body.n_actions))

    def play(self, parameters: np.ndarray, resets: list[int], steps: int) -> list[Episode]:
        """The network ``parameters`` played on the episodes from ``reset(seed=r)``, r in ``resets``."""
        policy = DenseStrategy(self.networks, parameters, tuple(self.run.body.perception))
        return [e for r in resets for e in play_episodes(policy, self.run.env, self.run.body, range(1), steps, r)]

    def imitation(self, episodes: int, steps: int, adam_steps: int) -> tuple[np.ndarray, dict[str, float]]:
        """Item 1: the network fitted to the hand controller's unit actions, and the fit's
        ``{"pairs", "mse", "variance"}``."""
        run = self.run
        hand = run.settings.robot.hand_controller
        perception = list(run.body.perception)
        inputs, targets = [], []

        def recording(observation: np.ndarray) -> np.ndarray:
            unit = action_to_unit(hand(observation))
            inputs.append(observation[perception].astype(np.float32))
            targets.append(np.asarray(unit, dtype=np.float32))
            return unit

        for k in range(episodes):
            run_episode(recording, run.env, run.body, IMITATION_RESETS + k, steps)
        x, y = torch.as_tensor(np.array(inputs)), torch.as_tensor(np.array(targets))
        generator = torch.Generator().manual_seed(run.seed)
        parameters = (0.5 * torch.randn(1, self.networks.n_parameters, generator=generator)).requires_grad_()
        adam = torch.optim.Adam([parameters], lr=1e-2)
        for _ in range(adam_steps):
            adam.zero_grad()
            loss = self.networks.errors(parameters, x, y).mean()
            loss.backward()
            adam.step()
        with torch.no_grad():
            mse = float(self.networks.errors(parameters, x, y).mean())
        fit = {"pairs": len(x), "mse": mse, "variance": float(y.var(0).mean())}
        return parameters.detach()[0].numpy(), fit


_worker: Strategies | None = None


def _start_worker(overrides: list[str]) -> None:
    global _worker
    torch.set_num_threads(1)
    _worker = Strategies(overrides)


def _play(job: tuple[np.ndarray, list[int], int]) -> list[Episode]:
    assert _worker is not None, "_play runs in a worker started by _start_worker"
    return _worker.play(*job)


def training_score(episodes: list[Episode]) -> float:
    """The search's fitness: the success rate plus half the mean episode score."""
    return float(np.mean([e.success for e in episodes]) + 0.5 * np.mean([e.satisfaction for e in episodes]))


def summary(episodes: list[Episode]) -> dict[str, float | int]:
    evaluation = Evaluation.of(episodes, None, True)
    return {"success": evaluation.success, "satisfaction": evaluation.satisfaction, "collisions": evaluation.collisions}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("overrides", nargs="*", help="pbga overrides, e.g. robot=pioneer")
    parser.add_argument("--generations", type=int, default=30, help="SNES generations of item 2")
    parser.add_argument("--popsize", type=int, default=24, help="SNES candidates a generation")
    parser.add_argument("--stdev", type=float, default=0.3, help="SNES's initial step size")
    parser.add_argument("--episodes", type=int, default=32, help="training episodes of every candidate")
    parser.add_argument("--imitation-episodes", type=int, default=60, help="hand-controller episodes of item 1")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4], help="run seeds held out")
    parser.add_argument("--workers", type=int, default=2, help="processes that play the episodes")
    parser.add_argument("--out", type=Path, default=RESULTS, help="folder of the JSON result")
    args = parser.parse_args(argv)
    for name in ("generations", "popsize", "episodes", "imitation_episodes", "workers"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    evotorch = require_evotorch()
    from evotorch.algorithms import SNES

    logging.basicConfig(level=logging.WARNING)
    logging.getLogger("evotorch").setLevel(logging.WARNING)
    torch.set_num_threads(1)
    began = time.perf_counter()
    local = Strategies(args.overrides)
    steps = local.run.settings.mdb.evaluation_steps
    pool = multiprocessing.get_context("spawn").Pool(args.workers, _start_worker, (args.overrides,))

    def play(parameters: list[np.ndarray], resets: list[int]) -> list[list[Episode]]:
        """Every network on every reset, the resets split among the workers."""
        chunks = [resets[w :: args.workers] for w in range(args.workers) if resets[w :: args.workers]]
        played = pool.map(_play, [(p, chunk, steps) for p in parameters for chunk in chunks])
        return [list(itertools.chain(*played[i * len(chunks) : (i + 1) * len(chunks)])) for i in range(len(parameters))]

    start, fit = local.imitation(args.imitation_episodes, steps, adam_steps=3000)
    training = [TRAINING_RESETS + k for k in range(args.episodes)]
    best: dict[str, Any] = {"score": -np.inf, "parameters": start}
    curve: list[dict[str, float]] = []

    class Simulated(evotorch.Problem):
        """Every candidate played on the training episodes."""

        def _evaluate_batch(self, batch: Any) -> None:
            candidates = batch.values.detach().clone().numpy()
            scores = [training_score(played) for played in play(list(candidates), training)]
            batch.set_evals(torch.tensor(scores, dtype=torch.float32))
            top = int(np.argmax(scores))
            if scores[top] > best["score"]:
                best.update(score=scores[top], parameters=candidates[top])
            curve.append({"best": float(max(scores)), "mean": float(np.mean(scores))})
            print(f"generation {len(curve)}: best {max(scores):.3f}, mean {np.mean(scores):.3f}", flush=True)

    problem = Simulated("max", solution_length=local.networks.n_parameters, initial_bounds=(-1.0, 1.0), seed=0)
    searcher = SNES(problem, popsize=args.popsize, stdev_init=args.stdev, center_init=torch.as_tensor(start))
    for _ in range(args.generations):
        searcher.step()
    centre = searcher.status["center"].detach().clone().numpy()

    held_out: dict[str, dict[str, Any]] = {}
    networks = {"imitation": start, "search centre": centre, "search best on training": best["parameters"]}
    for seed in args.seeds:
        resets = [evaluation_seed(seed) + k for k in range(local.run.settings.mdb.evaluation_episodes)]
        row = {name: summary(played) for name, played in zip(networks, play(list(networks.values()), resets))}
        hand = Controller(local.run.settings.robot.hand_controller)
        row["hand_controller"] = summary(
            play_episodes(hand, local.run.env, local.run.body, range(len(resets)), steps, resets[0])
        )
        held_out[str(seed)] = row
    pool.close()
    result = {
        "overrides": args.overrides,
        "settings": {k: v for k, v in vars(args).items() if k not in ("overrides", "out")},
        "imitation_fit": fit,
        "training_curve": curve,
        "held_out": held_out,
        "seconds": time.perf_counter() - began,
    }
    report(result)
    args.out.mkdir(parents=True, exist_ok=True)
    searched = [f"episodes={args.episodes}", f"generations={args.generations}"]
    local.run.result_file(args.out, [*args.overrides, *searched]).write_text(
        json.dumps(result, indent=1, default=str) + "\n"
    )


def report(result: dict) -> None:
    """Print the held-out table: success / satisfaction / collisions of each network per seed."""
    fit = result["imitation_fit"]
    print(
        f"strategy ceiling {' '.join(result['overrides']) or '(defaults)'}: {result['seconds']:.0f} s; imitation "
        f"MSE {fit['mse']:.4f} (variance {fit['variance']:.4f}, {fit['pairs']} pairs); training score "
        f"{result['training_curve'][0]['best']:.3f} -> {result['training_curve'][-1]['best']:.3f} "
        "(the best of a generation)"
    )
    names = list(next(iter(result["held_out"].values())))
    print("| seed | " + " | ".join(names) + " |")
    print("| --- " * (len(names) + 1) + "|")
    for seed, row in result["held_out"].items():
        cells = [f"{row[n]['success']:.2f} / {row[n]['satisfaction']:.2f} / {row[n]['collisions']}" for n in names]
        print(f"| {seed} | " + " | ".join(cells) + " |")
    means = [np.mean([row[n]["success"] for row in result["held_out"].values()]) for n in names]
    print("| mean success | " + " | ".join(f"{m:.3f}" for m in means) + " |")


if __name__ == "__main__":
    main()
