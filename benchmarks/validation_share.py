"""Does holding out validation pairs (``PBGAConfig.validation_share``) choose a world model
that predicts fresh pairs of a noisy robot log better, at the online and offline presets?

    python -m benchmarks.validation_share                 # 5 seeds -> benchmarks/results/validation_share/
    python -m benchmarks.validation_share --seeds 2 --pairs 200 --shares 0 0.2

Both protocols read the shipped wall-following logs at the log's own rate (stride 1) as
the replay does (``configs/task/replay.yaml``; the 24-sonar file in the sectors of
``configs/experiment/replay_24_sonars.yaml``), and learn the change of the readings
(:func:`~pbga_torch.core.world_model.change_targets`); the world model's prediction is
turned back into readings (:class:`~pbga_torch.core.world_model.ChangeModel`), with no
calibration, so what is scored is the returned world model itself.

- ``online``: :meth:`PBGAConfig.online` at the replay's population and mutation scale;
  pairs arrive one at a time into a FIFO memory of 200, each first predicted by
  ``engine.world_model()`` (the prequential score on a pair never fitted nor chosen on),
  then stored and learnt for ``--generations-per-pair`` generations.
- ``offline``: :meth:`PBGAConfig.offline` at the same population; a fixed memory of the
  first ``--memory`` pairs, ``--generations`` generations, then the world model's error on
  the ``--pairs`` pairs that follow them.

Errors are MSE over the readings, and over persistence's on the same pairs (below 1:
better than predicting no change). Every file carries its provenance
(:mod:`benchmarks.report`).
"""

from __future__ import annotations

from typing import Any

import torch
from matplotlib.figure import Figure

from benchmarks.report import ci_cell, markdown_table, parse_args, publish, results_parser
from pbga_torch.core.config import PBGAConfig
from pbga_torch.core.engine import PBGA
from pbga_torch.core.genome import Architecture
from pbga_torch.core.memory import ShortTermMemory
from pbga_torch.core.world_model import ChangeModel, change_targets
from pbga_torch.data.streams import load_stream
from pbga_torch.tasks import replay
from pbga_torch.tasks.app import compose_config

#: The logs: name -> the app's overrides that read it.
LOGS = {"4_sensors": [], "24_sonars": ["experiment=replay_24_sonars"]}


def log_pairs(overrides: list[str]) -> tuple[torch.Tensor, torch.Tensor, dict[str, Any]]:
    """The replay's pairs of a log at stride 1 (inputs ``[N, n + 2]``, targets ``[N, n]``)
    and the replay's PBGA settings."""
    settings = replay.settings(compose_config(["task=replay", "task.stride=1", *overrides]))
    inputs, targets = replay.replay_pairs(load_stream(settings.replay.stream), settings.replay)
    pbga = {"population": settings.pbga.population, "mutation_scale": settings.pbga.mutation_scale}
    return inputs, targets, {"pbga": pbga, "hidden": list(settings.replay.hidden)}


def fresh_error(model: ChangeModel, inputs: torch.Tensor, targets: torch.Tensor) -> float:
    """The MSE of ``model``'s next readings on pairs ``inputs [B, n + 2] -> targets [B, n]``."""
    with torch.no_grad():
        return float((model(inputs) - targets).square().mean())


def change_model(engine: PBGA, n: int) -> ChangeModel:
    return ChangeModel(engine.world_model(), list(range(n)))


def online(inputs: torch.Tensor, targets: torch.Tensor, config: PBGAConfig, hidden: list[int], args: Any, seed: int):
    """The prequential MSE of the online protocol over ``args.pairs`` pairs, and persistence's."""
    n = targets.shape[1]
    engine = PBGA(Architecture(inputs.shape[1], tuple(hidden), n), config, seed=seed)
    memory = ShortTermMemory(200, inputs.shape[1], n)
    squared, persistence = 0.0, 0.0
    for t in range(args.pairs + 1):
        x, y = inputs[t : t + 1], targets[t : t + 1]
        if t > 0:
            squared += fresh_error(change_model(engine, n), x, y)
            persistence += float((x[:, :n] - y).square().mean())
        memory.add(x, change_targets(x[:, :n], y))
        for _ in range(args.generations_per_pair):
            engine.step(memory)
    return squared / args.pairs, persistence / args.pairs


def offline(inputs: torch.Tensor, targets: torch.Tensor, config: PBGAConfig, hidden: list[int], args: Any, seed: int):
    """The offline protocol's fresh-pair MSE, and persistence's on the same pairs."""
    n, m = targets.shape[1], args.memory
    engine = PBGA(Architecture(inputs.shape[1], tuple(hidden), n), config, seed=seed)
    memory = ShortTermMemory(m, inputs.shape[1], n)
    memory.add(inputs[:m], change_targets(inputs[:m, :n], targets[:m]))
    for _ in range(args.generations):
        engine.step(memory)
    fresh_inputs, fresh_targets = inputs[m : m + args.pairs], targets[m : m + args.pairs]
    persistence = float((fresh_inputs[:, :n] - fresh_targets).square().mean())
    return fresh_error(change_model(engine, n), fresh_inputs, fresh_targets), persistence


def study(args: Any) -> dict[str, Any]:
    """Every (protocol, log, share, seed): the fresh-pair MSE and persistence's."""
    runs = []
    for log, overrides in LOGS.items():
        inputs, targets, replayed = log_pairs(overrides)
        for protocol, preset, measure in (
            ("online", PBGAConfig.online, online),
            ("offline", PBGAConfig.offline, offline),
        ):
            for share in args.shares:
                config = preset(**replayed["pbga"], validation_share=share)
                for seed in range(args.seeds):
                    error, persistence = measure(inputs, targets, config, replayed["hidden"], args, seed)
                    runs.append(
                        {"protocol": protocol, "log": log, "share": share, "seed": seed}
                        | {"error": error, "persistence": persistence, "relative": error / persistence}
                    )
                    print(f"{protocol} {log} share {share} seed {seed}: {error:.5f} ({error / persistence:.3f}x)")
    settings = {k: getattr(args, k) for k in ("seeds", "pairs", "memory", "generations", "generations_per_pair")}
    return {"settings": settings | {"shares": args.shares}, "runs": runs}


def report(results: dict[str, Any]) -> tuple[str, dict[str, Figure]]:
    runs = results["runs"]
    rows = []
    for protocol in ("online", "offline"):
        for log in LOGS:
            for share in results["settings"]["shares"]:
                chosen = [r for r in runs if (r["protocol"], r["log"], r["share"]) == (protocol, log, share)]
                errors, relative = [r["error"] for r in chosen], [r["relative"] for r in chosen]
                rows.append(
                    [protocol, log, f"{share:g}", ci_cell(errors), ci_cell(relative, 3)]
                    + [f"{sorted(relative)[len(relative) // 2]:.3f}"]
                )
    header = ["protocol", "log", "validation share", "fresh-pair MSE", "/ persistence", "median / persistence"]
    text = "# Validation share\n\n" + markdown_table(header, rows) + "\n"
    return text, {}


def main(argv: list[str] | None = None) -> list:
    parser = results_parser(__doc__, "validation_share")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--pairs", type=int, default=300, help="pairs scored (online) or fresh pairs (offline)")
    parser.add_argument("--memory", type=int, default=200, help="offline: the fixed memory's pairs")
    parser.add_argument("--generations", type=int, default=60, help="offline: generations on the memory")
    parser.add_argument("--generations-per-pair", type=int, default=1, help="online: generations per pair")
    parser.add_argument("--shares", type=float, nargs="+", default=[0.0, 0.2])
    args = parse_args(parser, argv, {"seeds": 1, "pairs": 1, "memory": 2, "generations": 1, "generations_per_pair": 1})
    return publish(args.out, "validation_share", study(args), report)


if __name__ == "__main__":
    main()
