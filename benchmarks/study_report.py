"""What the studies share: their command line, checks of their sizes, means with 95%
confidence intervals, markdown tables, and writing a study's table (markdown + JSON) and
figures into its output folder."""

from __future__ import annotations

import argparse
import json
import math
import platform
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import torch
from matplotlib.figure import Figure

from pbga_torch.core.checks import Integer

#: Student's t quantile t_{0.975, df} for df = 1..30; beyond, the normal 1.96 is within 2%.
T_975 = (
    12.706,
    4.303,
    3.182,
    2.776,
    2.571,
    2.447,
    2.365,
    2.306,
    2.262,
    2.228,
    2.201,
    2.179,
    2.160,
    2.145,
    2.131,
    2.120,
    2.110,
    2.101,
    2.093,
    2.086,
    2.080,
    2.074,
    2.069,
    2.064,
    2.060,
    2.056,
    2.052,
    2.048,
    2.045,
    2.042,
)

RESULTS = Path(__file__).resolve().parent / "results"


def study_parser(doc: str, name: str) -> argparse.ArgumentParser:
    """A study's command line: ``--out`` (default ``benchmarks/results/<name>``) and
    ``--threads`` (torch intra-op threads, default 1); the study adds its own options."""
    parser = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=RESULTS / name)
    parser.add_argument("--threads", type=int, default=1)
    return parser


def parse_study_args(
    parser: argparse.ArgumentParser, argv: list[str] | None, minimums: dict[str, int] | None = None
) -> argparse.Namespace:
    """Parse the command line, check ``--threads`` and the ``minimums`` of the study's own
    integer options (a usage error naming the option), and set torch's intra-op threads."""
    args = parser.parse_args(argv)
    try:
        check_minimums(args, {"threads": 1, **(minimums or {})})
    except ValueError as error:
        parser.error(str(error))
    torch.set_num_threads(args.threads)
    return args


def check_minimums(settings: object, minimums: dict[str, int]) -> None:
    """Raise ValueError naming the option when a setting is not an integer >= its minimum."""
    for name, low in minimums.items():
        Integer(low=low).check(f"--{name}", getattr(settings, name))


def publish(
    out: Path, name: str, results: dict[str, Any], report: Callable[[dict[str, Any]], tuple[str, dict[str, Figure]]]
) -> list[Path]:
    """Write the study's report (see :func:`write_results`), print its table, and return
    the paths written."""
    text, figures = report(results)
    paths = write_results(out, name, text, results, figures)
    print(text)
    return paths


def mean_ci(values: Sequence[float]) -> tuple[float, float]:
    """Mean and half-width of its 95% confidence interval (Student's t over the values,
    e.g. one per seed); the half-width is NaN for a single value."""
    n = len(values)
    mean = sum(values) / n
    if n < 2:
        return mean, math.nan
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))
    quantile = T_975[n - 2] if n - 1 <= len(T_975) else 1.96
    return mean, quantile * sd / math.sqrt(n)


def ci_cell(values: Sequence[float], digits: int = 4) -> str:
    """``"mean ± half-width"`` of :func:`mean_ci`."""
    mean, half = mean_ci(values)
    return f"{mean:.{digits}g} ± {half:.2g}"


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def write_results(out: Path, name: str, markdown: str, data: dict[str, Any], figures: dict[str, Figure]) -> list[Path]:
    """Write ``name.md``, ``name.json`` (with the machine it ran on) and one PNG per
    figure into ``out``; returns the paths written."""
    out.mkdir(parents=True, exist_ok=True)
    data = {**data, "machine": machine()}
    paths = [out / f"{name}.md", out / f"{name}.json"]
    paths[0].write_text(markdown)
    paths[1].write_text(json.dumps(data, indent=2) + "\n")
    for figure_name, figure in figures.items():
        path = out / f"{figure_name}.png"
        figure.savefig(path, dpi=120)
        paths.append(path)
    return paths


def machine() -> dict[str, Any]:
    return {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "threads": torch.get_num_threads(),
    }
