"""A run's summary: written as ``summary.json``, and its numbers for the HParams tab."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any


def write_summary(output_dir: Path, summary: Mapping[str, Any]) -> Path:
    """``summary`` as indented JSON in ``output_dir/summary.json``; returns the path."""
    path = output_dir / "summary.json"
    path.write_text(json.dumps(summary, indent=2) + "\n")
    return path


def numbers(summary: Mapping[str, Any], prefix: str = "") -> dict[str, float]:
    """The finite numbers of a (nested) summary, keys joined by '/' after ``prefix``;
    lists and booleans are passed over."""
    found: dict[str, float] = {}
    for key, value in summary.items():
        if isinstance(value, Mapping):
            found.update(numbers(value, f"{prefix}{key}/"))
        elif isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
            found[f"{prefix}{key}"] = float(value)
    return found
