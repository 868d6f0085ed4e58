"""The README's MDB table from the `summary.json` of `pbga` runs.

    pbga -m robot=hermes,hermes_paper seed=0,1,2,3,4 mdb.predict_change=true,false \\
        logger=none mdb.evaluation_workers=1 hydra.sweep.dir=multirun/mdb_table
    python -m benchmarks.mdb_table multirun/mdb_table --compare mdb.predict_change=false

One row per robot and seed: the last evaluation of each run as success [95% interval] /
satisfaction / collisions, the default's first, then the run with each ``--compare``
override, then the baselines on the same episodes. A run is told apart by the overrides
Hydra saved for it (``.hydra/overrides.yaml``); ``--held-out`` marks seeds in the table.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import yaml

from benchmarks.study_report import markdown_table

BASELINES = ("random", "straight", "hand_controller")
#: overrides that name the run rather than its settings
NAMING = ("robot", "seed", "logger", "mdb.evaluation_workers")


def cell(record: dict, interval: bool = False) -> str:
    """``success [low, high] / satisfaction / collisions`` of one evaluation or baseline."""
    success = f"{record['success']:.2f}"
    if interval:
        low, high = record["success_interval"]
        success += f" [{low:.2f}, {high:.2f}]"
    return f"{success} / {record['satisfaction']:.2f} / {record['collisions']}"


def setting(override: str) -> str:
    """An override with its value as YAML reads it, so that Hydra's ``False`` and a
    command line's ``false`` are one setting: ``"mdb.predict_change=False"``."""
    key, _, value = override.partition("=")
    return f"{key}={yaml.safe_load(value)}"


def runs(directories: list[Path]) -> dict[tuple[str, int, tuple[str, ...]], dict]:
    """The summaries under ``directories`` by (robot, seed, the settings' overrides)."""
    found = {}
    for summary in sorted(p for d in directories for p in d.glob("**/summary.json")):
        overrides = yaml.safe_load((summary.parent / ".hydra" / "overrides.yaml").read_text()) or []
        settings = tuple(sorted(setting(o) for o in overrides if o.split("=")[0] not in NAMING))
        record = json.loads(summary.read_text())
        found[record["run"]["robot"], record["run"]["seed"], settings] = record
    if not found:
        raise SystemExit(f"no summary.json under {', '.join(map(str, directories))}")
    return found


def only(matches: list[dict], what: str) -> dict | None:
    """The one run of a cell (None if not run)."""
    if len(matches) > 1:
        raise SystemExit(f"{what}: {len(matches)} runs; keep one")
    return matches[0] if matches else None


def table(found: dict, compare: list[str], held_out: set[int]) -> str:
    """The markdown table: the default run (none of the ``compare`` overrides) and one
    column per override in ``compare``, for every robot and seed found."""
    header = ["task", "seed", "MDB (default)", *[f"MDB, `{c}`" for c in compare], *BASELINES]
    compare = [setting(c) for c in compare]
    rows, previous = [], None
    for robot, seed in sorted({(r, s) for r, s, _ in found}):
        these = {o: record for (r, s, o), record in found.items() if (r, s) == (robot, seed)}

        where = f"{robot} seed {seed}"
        default = only([rec for o, rec in these.items() if not set(o) & set(compare)], f"{where}: the default")
        variants = [only([rec for o, rec in these.items() if c in o], f"{where}: {c}") for c in compare]
        reference = next(r for r in (default, *variants) if r is not None)
        rows.append(
            [
                robot if robot != previous else "",
                f"{seed} (held out)" if seed in held_out else str(seed),
                cell(default["evaluations"][-1], interval=True) if default else "not run",
                *[cell(v["evaluations"][-1]) if v else "not run" for v in variants],
                *[cell(reference["baselines"][name]) for name in BASELINES],
            ]
        )
        previous = robot
    return markdown_table(header, rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("directories", type=Path, nargs="+", help="multirun (or run) directories")
    parser.add_argument("--compare", nargs="*", default=[], help="overrides whose runs get a column each")
    parser.add_argument("--held-out", type=int, nargs="*", default=[], help="seeds to mark as held out")
    args = parser.parse_args()
    print(table(runs(args.directories), args.compare, set(args.held_out)))


if __name__ == "__main__":
    main()
