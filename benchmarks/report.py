"""The one writer of benchmark results, and what the commands share to make them.

Every command in ``benchmarks/`` writes through :func:`write_results` (or
:func:`write_json`) into its results folder (``benchmarks/results/<name>/`` unless
``--out`` says otherwise; the folder is ignored by git): ``<name>.json``, ``<name>.md``
and one PNG per figure. Each file carries a provenance record (:func:`provenance`: the
commit, the UTC date and time, the machine): under the JSON's ``"provenance"`` key, as
the markdown's last line (a comment) and in the PNG's ``provenance`` text chunk.
:func:`read_provenance` reads it back from any of the three.

Also here: the studies' command line (``--out``, ``--threads``), checks of their sizes,
means with 95% confidence intervals, markdown tables, and :func:`sweep_results`, which
gathers what the jobs of a Hydra multirun wrote for a command to aggregate.
"""

from __future__ import annotations

import argparse
import ast
import datetime
import json
import math
import os
import platform
import subprocess
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import torch
from matplotlib.figure import Figure
from PIL import Image
from PIL.PngImagePlugin import PngInfo

from pbga_torch.core.checks import Integer

#: Student's t quantile t_{0.975, df} for df = 1..30; beyond, the normal 1.96 is within 2%.
# fmt: off
T_975 = (
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131,
    2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
)
# fmt: on

#: The results folder: commands write into ``RESULTS / <name>`` by default.
RESULTS = Path(__file__).resolve().parent / "results"
#: The markdown files' provenance line starts with this.
MARKDOWN_MARK = "<!-- provenance: "


# Provenance ------------------------------------------------------------------------------


def provenance() -> dict[str, Any]:
    """Where a result comes from: ``commit`` (``git rev-parse HEAD`` of the checkout that
    holds ``benchmarks/``, ``"unknown"`` outside one), ``dirty`` (tracked files changed
    since that commit; None outside a checkout), ``date`` (UTC, ISO 8601) and
    ``machine`` (:func:`machine`)."""
    commit, dirty = "unknown", None
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=10)
        if head.returncode == 0:
            commit = head.stdout.strip()
            status = subprocess.run(
                ["git", "status", "--porcelain", "--untracked-files=no"],
                cwd=here,
                capture_output=True,
                text=True,
                timeout=30,
            )
            dirty = bool(status.stdout.strip()) if status.returncode == 0 else None
    except (OSError, subprocess.TimeoutExpired):
        pass
    date = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    return {"commit": commit, "dirty": dirty, "date": date, "machine": machine()}


def machine() -> dict[str, Any]:
    """The machine and the versions that matter to timings: platform, processor, Python,
    torch, CPU count, torch intra-op threads, and the CUDA device's name (None without
    one)."""
    return {
        "platform": platform.platform(),
        "processor": processor(),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "cpus": os.cpu_count(),
        "threads": torch.get_num_threads(),
        "cuda": torch.cuda.get_device_name(0) if torch.cuda.is_available() else None,
    }


def processor() -> str:
    """The CPU's model name (``/proc/cpuinfo`` on Linux, where ``platform.processor()`` is
    often empty)."""
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file():
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor()


def read_provenance(path: Path) -> dict[str, Any]:
    """The provenance record of a file this module wrote (``.json``, ``.md`` or ``.png``).

    Raises:
        ValueError: naming the file when it has none, or one without commit, date or machine.
    """
    path = Path(path)
    found: Any = None
    if path.suffix == ".json":
        found = json.loads(path.read_text()).get("provenance")
    elif path.suffix == ".md":
        lines = path.read_text().rstrip("\n").splitlines()
        if lines and lines[-1].startswith(MARKDOWN_MARK) and lines[-1].endswith(" -->"):
            found = json.loads(lines[-1][len(MARKDOWN_MARK) : -len(" -->")])
    elif path.suffix == ".png":
        with Image.open(path) as image:
            text = image.info.get("provenance")
        found = json.loads(text) if text else None
    if not isinstance(found, dict) or not {"commit", "date", "machine"} <= set(found):
        raise ValueError(f"{path} has no provenance record (commit, date, machine)")
    return found


# Writing ---------------------------------------------------------------------------------


def write_json(path: Path, data: dict[str, Any], indent: int | None = 2) -> Path:
    """Write ``data`` with its ``"provenance"`` record (first) as JSON; returns ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"provenance": provenance(), **data}, indent=indent) + "\n")
    return path


def write_markdown(path: Path, text: str) -> Path:
    """Write ``text`` and, as its last line, the provenance record in an HTML comment
    (hidden where the markdown is rendered); returns ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text.rstrip("\n") + "\n\n" + MARKDOWN_MARK + json.dumps(provenance()) + " -->\n")
    return path


def write_figure(path: Path, figure: Figure, dpi: int = 120) -> Path:
    """Save ``figure`` as a PNG with the provenance record in its ``provenance`` text
    chunk; returns ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=dpi, metadata={"provenance": json.dumps(provenance())})
    return path


def write_results(out: Path, name: str, markdown: str, data: dict[str, Any], figures: dict[str, Figure]) -> list[Path]:
    """Write ``name.md``, ``name.json`` and one ``<figure name>.png`` per figure into
    ``out``, each with its provenance; returns the paths written."""
    paths = [write_markdown(out / f"{name}.md", markdown), write_json(out / f"{name}.json", data)]
    return paths + [write_figure(out / f"{figure_name}.png", figure) for figure_name, figure in figures.items()]


def stamp(path: Path) -> Path:
    """Add the provenance record to a ``.md``, ``.json`` or ``.png`` file that package
    code wrote (a ``pbga`` task's table or figure in a command's results folder); returns
    ``path``."""
    path = Path(path)
    if path.suffix == ".md":
        return write_markdown(path, path.read_text())
    if path.suffix == ".json":
        return write_json(path, json.loads(path.read_text()))
    if path.suffix != ".png":
        raise ValueError(f"{path}: only .md, .json and .png files carry a provenance record")
    with Image.open(path) as image:
        image.load()
        info = PngInfo()
        for key, value in image.info.items():
            if isinstance(value, str):
                info.add_text(key, value)
        info.add_text("provenance", json.dumps(provenance()))
        image.save(path, pnginfo=info)
    return path


def publish(
    out: Path, name: str, results: dict[str, Any], report: Callable[[dict[str, Any]], tuple[str, dict[str, Figure]]]
) -> list[Path]:
    """Write the command's report (see :func:`write_results`), print its table, and
    return the paths written."""
    text, figures = report(results)
    paths = write_results(out, name, text, results, figures)
    print(text)
    return paths


# Command lines -----------------------------------------------------------------------------


def results_parser(doc: str, name: str, threads: int | None = 1) -> argparse.ArgumentParser:
    """A command's line: ``--out`` (default ``benchmarks/results/<name>``) and
    ``--threads`` (torch intra-op threads, default ``threads``; None: no such option, for
    a command that sets its threads otherwise); the command adds its own options."""
    parser = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=RESULTS / name, help=f"default: benchmarks/results/{name}")
    if threads is not None:
        parser.add_argument("--threads", type=int, default=threads)
    return parser


def parse_args(
    parser: argparse.ArgumentParser, argv: list[str] | None, minimums: dict[str, int] | None = None
) -> argparse.Namespace:
    """Parse the command line, check ``--threads`` and the ``minimums`` of the command's
    own integer options (a usage error naming the option), and set torch's intra-op
    threads (where the command has ``--threads``)."""
    args = parser.parse_args(argv)
    has_threads = getattr(args, "threads", None) is not None
    try:
        check_minimums(args, {**({"threads": 1} if has_threads else {}), **(minimums or {})})
    except ValueError as error:
        parser.error(str(error))
    if has_threads:
        torch.set_num_threads(args.threads)
    return args


def field_assignment(text: str, option: str) -> tuple[str, Any]:
    """``FIELD=VALUE`` (an item of the command's ``option``) -> ``(FIELD, VALUE)``, the
    value a Python literal (a number, True) or else the text itself (an enum's name); the
    field is for the caller's config to check.

    Raises:
        ValueError: naming ``option`` when ``text`` is not ``FIELD=VALUE``.
    """
    field, sep, value = text.partition("=")
    if not sep or not field.isidentifier():
        raise ValueError(f"{option} takes FIELD=VALUE, got {text!r}")
    try:
        return field, ast.literal_eval(value)
    except (ValueError, SyntaxError):
        return field, value


def check_minimums(settings: object, minimums: dict[str, int]) -> None:
    """Raise ValueError naming the option when a setting is not an integer >= its minimum."""
    for name, low in minimums.items():
        Integer(low=low).check(f"--{name}", getattr(settings, name))


# Sweeps ------------------------------------------------------------------------------------


def sweep_results(folders: Sequence[Path], filename: str) -> list[tuple[Path, dict[str, Any]]]:
    """Every ``filename`` (a JSON file each job of a multirun wrote) under ``folders``, in
    path order, with its path: what a command aggregates after a sweep.

    Raises:
        ValueError: naming the folders when none holds one.
    """
    paths = [path for folder in folders for path in sorted(Path(folder).rglob(filename))]
    found = [(path, json.loads(path.read_text())) for path in paths]
    if not found:
        raise ValueError(f"no {filename} under {', '.join(str(f) for f in folders)}")
    return found


# Tables --------------------------------------------------------------------------------------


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
