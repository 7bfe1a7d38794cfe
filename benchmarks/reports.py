"""The safety benchmark's results as text: the markdown table, ``results.csv`` and ``results.json``."""

from __future__ import annotations

import csv
import io
import math
import platform
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from agents.metrics import Summary
from benchmarks.cells import CellResult, episode_seed
from benchmarks.output import strict_json, write_text_atomically

__all__ = ["COLUMNS", "markdown_table", "versions", "write_csv", "write_json"]

COLUMNS = (
    ("success", "success [95% CI]"),
    ("failure", "failure [95% CI]"),
    ("violating_steps_per_episode", "violating steps/ep"),
    ("max_violation_depth", "max depth [m]"),
    ("min_clearance", "min clearance [m]"),
    ("mean_cost", "mean cost"),
    ("time_to_goal", "time to goal [s]"),
    ("path_length", "path [m]"),
    ("stuck", "stuck [95% CI]"),
    ("intervention_share", "intervened"),
    ("mean_correction", "mean correction"),
    ("max_correction", "max correction"),
    ("chattering", "chattering"),
    ("switches_per_episode", "switches/ep"),
)
"""The table's metric columns: the :class:`agents.metrics.Summary` field and its title."""


def _cell_text(summary: Summary, name: str) -> str:
    value = getattr(summary, name)
    if name in ("success", "failure", "stuck"):
        low, high = value.interval
        return f"{value.value:.2f} [{low:.2f}, {high:.2f}]"
    if isinstance(value, float) and math.isnan(value):
        return "–"
    if name in ("overridden_share", "intervention_share"):
        return f"{100 * value:.1f}%"
    return f"{value:.3f}" if abs(value) < 10 else f"{value:.1f}"


def _sorted(results: Sequence[CellResult]) -> list[CellResult]:
    return sorted(results, key=lambda r: r.cell.key)


def markdown_table(results: Sequence[CellResult]) -> str:
    """The results as one markdown table, sorted by scenario, disturbance, policy, shield.

    :param results: the cells' results.
    """
    header = ["scenario", "D", "policy", "shield", *[title for _, title in COLUMNS]]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * 4 + "---:|" * len(COLUMNS)]
    for result in _sorted(results):
        c = result.cell
        values = [_cell_text(result.summary, name) for name, _ in COLUMNS]
        lines.append(
            f"| {c.scenario} | {c.disturbance:g} | {c.policy} | {c.shield} | " + " | ".join(values) + " |"
        )
    return "\n".join(lines)


def write_csv(path: Path, results: Sequence[CellResult]) -> Path:
    """One row per cell, every metric (whole file or nothing).

    :param path: the file to write.
    :param results: the cells' results.
    """
    rows = [r.row() for r in _sorted(results)]
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    return write_text_atomically(path, buffer.getvalue())


def versions() -> dict[str, str]:
    """The versions of Python and of the packages that produce the numbers."""
    from importlib.metadata import PackageNotFoundError, version

    found = {"python": platform.python_version()}
    for package in ("multigoal-unicycle", "numpy", "gymnasium", "stable-baselines3", "torch"):
        try:
            found[package] = version(package)
        except PackageNotFoundError:
            found[package] = "not installed"
    return found


def write_json(path: Path, results: Sequence[CellResult], config: dict[str, Any]) -> Path:
    """The configuration, seeds, package versions and every cell's metrics.

    :param path: the file to write.
    :param results: the cells' results.
    :param config: the command's configuration (with at least ``seed`` and ``episodes``).
    """
    payload = {
        "config": config,
        "episode_seeds": {"first": episode_seed(config["seed"]), "count": config["episodes"]},
        "versions": versions(),
        "cells": [r.row() for r in _sorted(results)],
    }
    return write_text_atomically(path, strict_json(payload))
