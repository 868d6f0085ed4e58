"""Online world models from the library: a shipped log's stream of perceptions and actions
fed through :class:`~pbga_torch.OnlineWorldModel`, one log row at a time (the log's own
rate), scored prequentially against persistence.

    python -m benchmarks.online_world_model                        # every layout, seed 0
    python -m benchmarks.online_world_model --layouts 4 --seeds 3 --learners online fixed_topology
    python -m benchmarks.online_world_model --layouts 4 --population 50 --generations 6
    python -m benchmarks.online_world_model --layouts 4 --population 62 --generations 1 --engine screening_steps=1

Each row t is first observed (``observe(perception, action)``, which learns the pair that
ends in it), then the next perception is predicted from it (``predict``) and scored against
row t + 1, from the second pair on, as the replay scores it (``task=replay task.stride=1``).
The learners: ``online``, the model at its defaults; ``fixed_topology``, the same with every
promoter on and never changed (:func:`~pbga_torch.baselines.fixed_topology_config`);
``--engine FIELD=VALUE`` changes
:data:`~pbga_torch.core.online.ONLINE_ENGINE`'s fields for both (before the fixed topology
is set). ``library_defaults``, what a user got from the library before it: a :class:`~pbga_torch.PBGA`
at ``PBGAConfig()`` on a :class:`~pbga_torch.ShortTermMemory` of 200 next perceptions, one
generation a pair, predicting with its world model (slow: gradient refinement, 400
individuals). Errors are MSE of the readings scaled to [0, 1], and their ratio to
persistence's on the same pairs; by quarter of the run also the error of the uncalibrated
change and the mean calibration gain.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import torch

import pbga_torch as pb
from benchmarks.report import field_assignment, markdown_table, mean_ci, parse_args, publish, results_parser
from pbga_torch.baselines import fixed_topology_config
from pbga_torch.core.online import ONLINE_ENGINE
from pbga_torch.core.world_model import changed
from pbga_torch.data.streams import StreamConfig, load_stream

SONARS_24 = {"path": "wall-following/sensor_readings_24.data", "header": True, "sensor_range": (0.0, 5.1)}
#: layout name -> how the log is read (its virtual sensors)
LAYOUTS: dict[str, dict[str, Any]] = {
    "4": {"path": "wall-following/sensor_readings_4.data"},
    "24_sectors": {
        **SONARS_24,
        "sensors": {"front": [10, 11, 12, 13, 14], "left": [17, 18, 19], "right": [4, 5, 6, 7, 8], "back": [22, 23]},
    },
    "24_eight": {**SONARS_24, "sensors": {f"s{k}": [3 * k, 3 * k + 1, 3 * k + 2] for k in range(8)}},
    "24_sonars": {**SONARS_24, "sensors": {f"s{k}": [k] for k in range(24)}},
}
LEARNERS = ("online", "fixed_topology", "library_defaults")


def streamed(
    layout: str,
    learner: str,
    seed: int,
    start: int,
    pairs: int,
    population: int,
    generations: int,
    engine: dict[str, Any] | None = None,
    hidden: tuple[int, ...] = (8, 8),
) -> dict[str, Any]:
    """One learner's prequential errors on ``pairs`` pairs of ``layout`` from row ``start``,
    its maximum architecture of ``hidden`` layers; the online learners with ``population``
    individuals, ``generations`` a pair and the fields ``engine`` of :data:`ONLINE_ENGINE`
    changed."""
    stream = load_stream(StreamConfig(**LAYOUTS[layout]))
    rows = slice(start, start + pairs + 1)
    perceptions, actions, lines = stream.perceptions[rows], stream.actions[rows], stream.lines[rows]
    if len(perceptions) < pairs + 1 or not bool((lines.diff() == 1).all()):
        raise ValueError(f"layout {layout}: rows {start}..{start + pairs} are not {pairs + 1} consecutive rows")
    n_p = perceptions.shape[1]
    began = time.perf_counter()
    predicted = torch.empty(pairs - 1, n_p)
    if learner == "library_defaults":
        engine = pb.PBGA(pb.Architecture(n_p + 2, hidden, n_p), pb.PBGAConfig(), seed=seed)
        memory = pb.ShortTermMemory(200, n_p + 2, n_p)
        for t in range(pairs):
            inputs = torch.cat([perceptions[t], actions[t]])[None]
            if t > 0:
                with torch.no_grad():
                    predicted[t - 1] = engine.world_model()(inputs)[0]
            memory.add(inputs, perceptions[t + 1 : t + 2])
            engine.step(memory)
        raw, gains = predicted, torch.ones(pairs - 1, n_p)
    else:
        online = dataclasses.replace(ONLINE_ENGINE, **{**(engine or {}), "population": population})
        config = online if learner == "online" else fixed_topology_config(online)
        model = pb.OnlineWorldModel(n_p, 2, hidden=hidden, config=config, generations_per_pair=generations, seed=seed)
        raw, gains = torch.empty(pairs - 1, n_p), torch.empty(pairs - 1, n_p)
        for t in range(pairs):
            model.observe(perceptions[t], actions[t])
            if t > 0:
                predicted[t - 1] = model.predict(perceptions[t], actions[t])
                inputs = torch.cat([perceptions[t], actions[t]])[None]
                with torch.no_grad():
                    raw[t - 1] = changed(perceptions[t][None], model.model(inputs))[0]
                gains[t - 1] = model.calibration.gain
    seconds = time.perf_counter() - began
    came, current = perceptions[2 : pairs + 1], perceptions[1:pairs]
    error = float((predicted - came).square().mean())
    persistence = float((current - came).square().mean())
    return {
        "error": error,
        "persistence": persistence,
        "ratio": error / persistence,
        "seconds": seconds,
        "quarters": {
            "error": quarters((predicted - came).square().mean(1)),
            "uncalibrated": quarters((raw - came).square().mean(1)),
            "persistence": quarters((current - came).square().mean(1)),
            "gain": quarters(gains.mean(1)),
        },
    }


def quarters(values: torch.Tensor) -> list[float]:
    """The means of ``values [N]`` over the four quarters of the run."""
    return [float(part.mean()) for part in values.tensor_split(4)]


def study(
    layouts: list[str],
    learners: list[str],
    seeds: int,
    start: int,
    pairs: int,
    population: int,
    generations: int,
    engine: dict[str, Any],
    hidden: tuple[int, ...],
) -> dict[str, Any]:
    runs = []
    for layout in layouts:
        for learner in learners:
            for seed in range(seeds):
                errors = streamed(layout, learner, seed, start, pairs, population, generations, engine, hidden)
                run = {"layout": layout, "learner": learner, "seed": seed, **errors}
                print(run, flush=True)
                runs.append(run)
    settings = {
        "start": start,
        "pairs": pairs,
        "seeds": seeds,
        "population": population,
        "generations": generations,
        "engine": engine,
        "hidden": list(hidden),
    }
    return {"settings": settings, "runs": runs}


def report(results: dict[str, Any]) -> tuple[str, dict]:
    rows, runs = [], results["runs"]
    for layout in dict.fromkeys(r["layout"] for r in runs):
        for learner in dict.fromkeys(r["learner"] for r in runs if r["layout"] == layout):
            mine = [r for r in runs if r["layout"] == layout and r["learner"] == learner]
            error, ratio = mean_ci([r["error"] for r in mine]), mean_ci([r["ratio"] for r in mine])
            rows.append(
                [
                    layout,
                    learner,
                    len(mine),
                    f"{mine[0]['persistence']:.5f}",
                    f"{error[0]:.5f}" + (f" ± {error[1]:.1g}" if len(mine) > 1 else ""),
                    f"{ratio[0]:.3f}" + (f" ± {ratio[1]:.1g}" if len(mine) > 1 else ""),
                    ", ".join(f"{r['ratio']:.3f}" for r in mine),
                    f"{sum(r['seconds'] for r in mine) / len(mine):.0f}",
                ]
            )
    quarter_rows = [
        [r["layout"], r["learner"], r["seed"], kind, *(f"{v:.5f}" for v in r["quarters"][kind])]
        for r in runs
        for kind in ("persistence", "error", "uncalibrated", "gain")
    ]
    settings = results["settings"]
    header = ["layout", "learner", "seeds", "persistence", "MSE", "/ persistence", "per seed", "seconds"]
    text = (
        f"Prequential one-step MSE at stride 1, {settings['pairs'] - 1} scored pairs from row {settings['start']}; "
        f"hidden layers {tuple(settings['hidden'])}; "
        f"online learners: population {settings['population']}, {settings['generations']} generations a pair"
        + "".join(f", {field}={value}" for field, value in settings["engine"].items())
        + "\n\n"
        + markdown_table(header, rows)
        + "\n\nBy quarter of the run (MSE; gain: the mean calibration gain)\n\n"
        + markdown_table(["layout", "learner", "seed", "what", "q1", "q2", "q3", "q4"], quarter_rows)
    )
    return text, {}


def main(argv: list[str] | None = None) -> list:
    parser = results_parser(__doc__, "online_world_model")
    parser.add_argument("--layouts", nargs="+", choices=list(LAYOUTS), default=list(LAYOUTS))
    parser.add_argument("--learners", nargs="+", choices=LEARNERS, default=["online"])
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--start", type=int, default=0)
    parser.add_argument("--pairs", type=int, default=1090)
    parser.add_argument("--population", type=int, default=ONLINE_ENGINE.population, help="of the online learners")
    parser.add_argument("--generations", type=int, default=3, help="a pair, of the online learners")
    parser.add_argument("--hidden", type=int, nargs="+", default=[8, 8], help="widths of the hidden layers")
    parser.add_argument(
        "--engine", nargs="+", default=[], metavar="FIELD=VALUE", help="ONLINE_ENGINE's fields, changed"
    )
    args = parse_args(parser, argv, {"seeds": 1, "start": 0, "pairs": 3, "population": 5, "generations": 1})
    try:
        engine = dict(field_assignment(text, "--engine") for text in args.engine)
        dataclasses.replace(ONLINE_ENGINE, **engine)
    except (TypeError, ValueError) as error:
        parser.error(str(error))
    results = study(
        args.layouts,
        args.learners,
        args.seeds,
        args.start,
        args.pairs,
        args.population,
        args.generations,
        engine,
        tuple(args.hidden),
    )
    return publish(args.out, "online_world_model", results, report)


if __name__ == "__main__":
    main()
