"""Why does PBGA trail the per-output multi-start Adam on the suite's synthetic tasks?
Each arm is a learner variant that one hypothesis predicts to close or open the gap,
measured on the suite's fixed memories (:mod:`benchmarks.suite`) as the suite measures
them: learning time on the learning thread's CPU clock, the test pairs' error (mean over
outputs of MSE / variance) at the budget.

    python -m benchmarks.multistart_gap --arm pbga --set refinement_steps=54 --tasks shared_4x4 --seeds 1 2 3
    python -m benchmarks.multistart_gap --arm multistart --reset-every 54 --budget 5

- ``pbga``: :class:`pbga_torch.PBGA` with ``--set`` :class:`~pbga_torch.PBGAConfig`
  fields, instrumented: the learning time of each part of a generation (breeding,
  evaluation, refinement, keeping the best), and for each output's best at the end its
  expressed hidden units, the outputs it expresses, the Adam steps since its state was
  last fresh (its contiguous descent) and those of its lineage, and how often an offspring
  took the place of the refined elite as its output's best after a refinement;
  ``--adam-from-parents`` gives every offspring its first parent's Adam state instead of
  a fresh one.
- ``refine``: the multi-start in PBGA's genome and refinement (:class:`RefinedStarts`).
- ``multistart``: the suite's :class:`~benchmarks.suite.peers.MultiStartAdam` (K
  networks an output), optionally with Adam's state cleared every ``--reset-every`` steps
  (as PBGA's refined set starts over), PBGA's initial weights (``--init-scale``: uniform
  in that range instead of 1/sqrt(fan-in)) or smaller hidden layers (``--hidden``).

Writes ``benchmarks/results/multistart_gap/<name>.{json,md}`` (provenance included).
See docs/experiments/honest_suite.md, "Why PBGA trails the multi-start".
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import torch

import pbga_torch.core.engine as engine_module
from benchmarks.report import field_assignment, markdown_table, parse_args, publish, results_parser
from benchmarks.suite import measure, tasks
from benchmarks.suite.peers import MultiStartAdam, Peer
from pbga_torch import baselines
from pbga_torch.core.config import PBGAConfig
from pbga_torch.core.engine import PBGA
from pbga_torch.core.genome import Architecture, Population
from pbga_torch.core.refinement import AdamState, refine
from pbga_torch.core.world_model import WorldModel
from pbga_torch.tasks.settings import flush_denormals

SYNTHETIC = ("disjoint_6x3", "overlapping_6x4", "shared_4x4", "same_inputs_2x2", "disjoint_16x8")
#: The engine's methods whose learning time is counted apart.
PARTS = ("_breed", "evaluate", "refine", "_kept_best")
#: Adam steps per ``learn`` of the ``refine`` arm.
REFINE_STEPS = 10


class TimedEngine:
    """Counts the CPU time of each of an engine's :data:`PARTS` and what its refinements do.

    Attributes:
        seconds: CPU seconds per part.
        refined: rows refined per generation; ``fresh``: of them, those with a fresh Adam state.
        overtaken: per output, generations in which an offspring (not the elite's copy)
            was its best after refinement; ``generations``: refinements counted.
    """

    def __init__(self, engine: PBGA, adam_from_parents: bool = False) -> None:
        self.engine, self.kept, self.adam_from_parents = engine, 0, adam_from_parents
        self.rows: torch.Tensor | None = None
        self.seconds = dict.fromkeys(PARTS, 0.0)
        self.refined, self.fresh, self.generations = [], [], 0
        self.overtaken = [0] * engine.arch.n_outputs
        #: ``[P]`` the refinement steps of each individual's lineage: its own, its first
        #: parent's before it, and so on back to the first generation
        self.lineage = torch.zeros(engine.config.population)
        for name in PARTS:
            setattr(engine, name, self._timed(name, getattr(engine, name)))
        self._reproduce = engine_module.reproduce
        engine_module.reproduce = self._reproduced

    def _reproduced(self, population: Any, parents: torch.Tensor, *args: Any) -> Any:
        kept = args[-1]
        self.rows = torch.cat([kept, parents[:, 0]])
        self.lineage = self.lineage[self.rows]
        return self._reproduce(population, parents, *args)

    def close(self) -> None:
        """Give the engine module its own ``reproduce`` back."""
        engine_module.reproduce = self._reproduce

    def _timed(self, name: str, method: Callable[..., Any]) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            start = time.thread_time()
            result = method(*args, **kwargs)
            self.seconds[name] += time.thread_time() - start
            if name == "_breed":
                self.kept = len(result[1])
                adam = self.engine.adam
                if self.adam_from_parents and adam is not None:
                    self.engine.adam = ParentsAdam(adam.first, adam.second, adam.steps, self.rows)
            elif name == "refine":
                self._count(args[3] if len(args) > 3 else kwargs.get("adam"), result)
            return result

        return timed

    def _count(self, adam: Any, result: tuple[Any, torch.Tensor, Any]) -> None:
        population, errors, ended = result
        if ended is not None and adam is not None:
            moved = ended.steps != adam.steps
            self.lineage += ended.steps - adam.steps
            self.refined.append(int(moved.sum()))
            self.fresh.append(int((moved & (adam.steps == 0)).sum()))
        patterns = population.output_patterns()
        ranked = torch.where(patterns, errors.nan_to_num(posinf=float("inf")), float("inf"))
        best = ranked.argmin(0)
        self.generations += 1
        if self.kept:
            for k, row in enumerate(best.tolist()):
                self.overtaken[k] += int(row >= self.kept and torch.isfinite(ranked[row, k]).item())

    def final(self) -> dict[str, Any]:
        """What the engine's best of each output is at the end, and the counts."""
        engine = self.engine
        best, hidden = engine.best, engine.arch.n_layers - 1
        units = best.expressed_units()[:, :hidden].tolist()
        expressed = best.output_patterns().sum(1).tolist()
        steps, lineage = [], []
        for k in range(engine.arch.n_outputs):
            same = (engine.learned.genes == best.genes[k]).all(1).nonzero().squeeze(1)
            found = engine.adam is not None and len(same) > 0
            steps.append(float(engine.adam.steps[same[0]]) if found else None)
            lineage.append(float(self.lineage[same[0]]) if found else None)
        return {
            "seconds": self.seconds,
            "refined_mean": statistics.fmean(self.refined) if self.refined else None,
            "fresh_mean": statistics.fmean(self.fresh) if self.fresh else None,
            "generations": self.generations,
            "overtaken": self.overtaken,
            "best_hidden_units": units,
            "best_outputs_expressed": expressed,
            "best_contiguous_steps": steps,
            "best_lineage_steps": lineage,
        }


@dataclass(frozen=True)
class ParentsAdam(AdamState):
    """Adam's state whose next generation's rows (:meth:`carried`) are those of each
    row's elite or first parent, ``rows [P]``, instead of fresh states for the offspring."""

    rows: torch.Tensor | None = None

    def carried(self, kept: torch.Tensor, size: int) -> AdamState:
        return AdamState(self.first[self.rows], self.second[self.rows], self.steps[self.rows])


class ResetMultiStart(MultiStartAdam):
    """:class:`MultiStartAdam` whose Adam state is cleared every ``reset_every`` steps."""

    def __init__(self, *args: Any, reset_every: int, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.reset_every, self.taken = reset_every, 0

    def learn(self, memory: Any) -> None:
        if self.reset_every and self.taken and self.taken % self.reset_every == 0:
            self.optimizer.state.clear()
        super().learn(memory)
        self.taken += self.steps_per_learn


class RefinedStarts:
    """The multi-start in PBGA's genome: K individuals per output, each expressing that
    output alone and the first ``hidden`` units of each hidden layer (all of them by
    default), descending by PBGA's own refinement (:func:`~pbga_torch.core.refinement.refine`)
    with their Adam state carried; each output predicted by the best of its K on the
    training pairs. The genes start as PBGA's do (weights and biases uniform in
    ``init_scale``, gains 1).
    """

    def __init__(
        self, arch: Architecture, starts: int, rate: float, init_scale: float, hidden: Any, generator: torch.Generator
    ) -> None:
        n, layout = arch.n_outputs, arch.layout
        self.population = Population.random(arch, starts * n, generator, 1.0, init_scale)
        promoters = self.population.promoters
        promoters[:, layout.unit_slices[-1]] = torch.arange(starts * n)[:, None] % n == torch.arange(n)
        for layer, width in enumerate(hidden or ()):
            promoters[:, layout.unit_slices[layer]][:, width:] = False
        self.rate, self.state, self.errors = rate, None, None

    def learn(self, memory: Any) -> None:
        genes, self.errors, self.state = refine(
            self.population, memory.inputs, memory.targets, REFINE_STEPS, self.rate, 2**28, self.state
        )
        self.population = self.population.with_genes(genes)

    def predict(self, inputs: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            return WorldModel.assemble(self.population, self.errors)(inputs)


def multistart(args: Any, arch: Architecture, seed: int) -> Peer:
    """The multi-start of the arm's options on ``arch``."""
    hidden = tuple(args.hidden) if args.hidden else arch.hidden
    arch = Architecture(n_inputs=arch.n_inputs, hidden=hidden, n_outputs=arch.n_outputs)
    generator = torch.Generator().manual_seed(seed)
    learner = ResetMultiStart(arch, args.starts, 1, args.rate, generator, reset_every=args.reset_every)
    if args.init_scale is not None:
        with torch.no_grad():
            learner.parameters.uniform_(-args.init_scale, args.init_scale, generator=generator)
    return Peer(learner, anytime=True)


def run(args: Any) -> dict[str, Any]:
    """Every task and seed of the arm."""
    torch.set_flush_denormal(True)
    flush_denormals()
    changes = args.changes
    runs = []
    for name in args.tasks:
        task = tasks.build(tasks.load_task_settings(name))
        for seed in args.seeds:
            timer = None
            if args.arm == "pbga":
                engine = PBGA(task.arch, PBGAConfig(population=args.population, **changes), seed=seed)
                timer = TimedEngine(engine, args.adam_from_parents)
                peer = Peer(baselines.EvolvedLearner(engine, 1), anytime=True)
            elif args.arm == "refine":
                generator = torch.Generator().manual_seed(seed)
                init = 2.0 if args.init_scale is None else args.init_scale
                peer = Peer(RefinedStarts(task.arch, args.starts, args.rate, init, args.hidden, generator), True)
            else:
                peer = multistart(args, task.arch, seed)
            measured = measure.run_memory(task, peer, [args.budget], [args.budget], lambda _: None, "cpu")
            final = measured["final"]
            record = {"task": name, "seed": seed, "mean": final["mean"], "learns": final["learns"]}
            record["cpu_seconds"] = final["cpu_seconds"]
            if timer is not None:
                timer.close()
                record.update(timer.final(), refinement_steps=engine.config.refinement_steps)
            runs.append(record)
            print(f"{name} seed {seed}: {final['mean']:.3g} after {final['learns']} learns", flush=True)
    return {"arm": args.arm, "settings": vars(args) | {"out": str(args.out)}, "changes": changes, "runs": runs}


def report(results: dict[str, Any]) -> tuple[str, dict]:
    """Per task: the median test error over the seeds, its range, the learns, and for
    PBGA the parts' shares and the best's description."""
    rows = []
    for name in dict.fromkeys(r["task"] for r in results["runs"]):
        runs = [r for r in results["runs"] if r["task"] == name]
        errors = [r["mean"] for r in runs]
        row = [name, f"{statistics.median(errors):.3g} ({min(errors):.3g}-{max(errors):.3g})"]
        row.append(statistics.median(r["learns"] for r in runs))
        if results["arm"] == "pbga":
            total = {p: sum(r["seconds"][p] for r in runs) for p in PARTS}
            spent = sum(total.values()) or 1.0
            row.append(" / ".join(f"{total[p] / spent:.0%}" for p in PARTS))
            units = [u for r in runs for u in r["best_hidden_units"]]
            row.append("x".join(f"{statistics.median(u[layer] for u in units):g}" for layer in range(len(units[0]))))
            row.append(f"{statistics.median(e for r in runs for e in r['best_outputs_expressed']):g}")
            steps = [s for r in runs for s in r["best_contiguous_steps"] if s is not None]
            row.append(f"{statistics.median(steps):g}" if steps else "-")
            lineage = [s for r in runs for s in r["best_lineage_steps"] if s is not None]
            row.append(f"{statistics.median(lineage):g}" if lineage else "-")
            row.append(f"{statistics.median(r['learns'] * r['refinement_steps'] for r in runs):g}")
            share = [o / max(r["generations"], 1) for r in runs for o in r["overtaken"]]
            row.append(f"{statistics.median(share):.0%}")
            row.append(f"{statistics.median(r['refined_mean'] for r in runs):.1f}")
            row.append(f"{statistics.median(r['fresh_mean'] / max(r['refined_mean'], 1) for r in runs):.0%}")
        rows.append(row)
    header = ["task", "test error, median (range)", "learns"]
    if results["arm"] == "pbga":
        header += [
            "CPU breed / evaluate / refine / keep best",
            "best's hidden units",
            "outputs it expresses",
            "best's contiguous Adam steps",
            "best's lineage's steps",
            "refinement steps in all",
            "generations an offspring overtook",
            "refined a generation",
            "of them fresh",
        ]
    title = f"# multistart_gap: {results['arm']} {results['changes'] or ''}\n\n"
    return title + markdown_table(header, rows) + "\n", {}


def main(argv: list[str] | None = None) -> None:
    parser = results_parser(__doc__, "multistart_gap")
    parser.add_argument("--arm", choices=("pbga", "multistart", "refine"), required=True)
    parser.add_argument("--name", default=None, help="the results' file name (default: the arm)")
    parser.add_argument("--tasks", nargs="+", default=list(SYNTHETIC))
    parser.add_argument("--seeds", nargs="+", type=int, default=[1, 2, 3])
    parser.add_argument("--budget", type=float, default=5.0, help="CPU seconds of learning a run")
    parser.add_argument("--population", type=int, default=200)
    parser.add_argument(
        "--set", nargs="*", default=[], help="pbga: PBGAConfig fields, FIELD=VALUE (a Python literal or a name)"
    )
    parser.add_argument(
        "--adam-from-parents", action="store_true", help="pbga: offspring take their first parent's Adam state"
    )
    parser.add_argument("--starts", type=int, default=8, help="multistart, refine: K")
    parser.add_argument("--rate", type=float, default=0.12612548678037216, help="multistart, refine: Adam's step size")
    parser.add_argument("--reset-every", type=int, default=0, help="multistart: clear Adam's state every N steps")
    parser.add_argument("--init-scale", type=float, default=None, help="multistart, refine: uniform initial weights")
    parser.add_argument("--hidden", type=int, nargs="+", default=None, help="multistart, refine: hidden widths")
    args = parse_args(parser, argv)
    try:
        args.changes = dict(field_assignment(item, "--set") for item in args.set)
    except ValueError as error:
        parser.error(str(error))
    publish(args.out, args.name or args.arm, run(args), report)


if __name__ == "__main__":
    main()
