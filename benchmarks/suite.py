"""The safety benchmark's cells, how each is run, and how the results are tabled and plotted.

A *cell* is one (policy, supervisor, scenario, disturbance) combination, evaluated over the same
episodes as every other cell: episode ``k`` is the environment's ``reset(seed=base + k)``, with
``base = EVALUATION_SEED + 100_000 · seed``, so that every policy meets the same starts, layouts
and disturbance sequences, on seeds disjoint from training's. ``python -m benchmarks.compare`` is
the command around these functions.
"""

from __future__ import annotations

import csv
import io
import json
import math
import platform
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from agents import AdversarialPolicy, GoalStabilizer, RandomPolicy, load_pretrained
from agents.evaluation import EVALUATION_SEED, Evaluation, Summary, evaluate
from benchmarks.output import write_atomically, write_text_atomically
from multigoal_env import SCENARIO_NAMES, UniformDisturbance, make_scenario
from multigoal_env.validation import non_negative

__all__ = [
    "POLICIES",
    "SUPERVISION",
    "Cell",
    "CellResult",
    "episode_seed",
    "make_policy",
    "markdown_table",
    "plot_clearance",
    "plot_failure_rates",
    "plot_trajectories",
    "run_cell",
    "write_csv",
    "write_json",
]

POLICIES: dict[str, str] = {
    "goal": "the paper's go-to-goal controller (GoalStabilizer)",
    "ppo-bare": "shipped PPO trained on the bare environment",
    "ppo-supervised": "shipped PPO trained under the supervisor",
    "random": "uniform random actions",
    "adversarial": "full speed at the nearest obstacle",
}
SUPERVISION = ("none", "reactive", "predictive")
"""``none``: the policy alone; else the supervisor with that trigger."""
TRAJECTORIES_PER_CELL = 12


def episode_seed(seed: int) -> int:
    """The seed of episode 0 for the benchmark's ``--seed``."""
    return EVALUATION_SEED + 100_000 * seed


@dataclass(frozen=True)
class Cell:
    """One combination of the benchmark."""

    policy: str
    supervision: str
    scenario: str
    disturbance: float

    def __post_init__(self) -> None:
        if self.policy not in POLICIES:
            raise ValueError(f"Unknown policy {self.policy!r}; known policies: {', '.join(POLICIES)}")
        if self.supervision not in SUPERVISION:
            raise ValueError(f"Expected `supervision` in {SUPERVISION}, actually: {self.supervision!r}")
        make_scenario(self.scenario)  # raises on an unknown name
        non_negative("disturbance", self.disturbance)

    @property
    def key(self) -> tuple[int, float, int, int]:
        """The sort order of the tables: scenario, disturbance, policy, supervision."""
        return (
            SCENARIO_NAMES.index(self.scenario) if self.scenario in SCENARIO_NAMES else len(SCENARIO_NAMES),
            self.disturbance,
            list(POLICIES).index(self.policy),
            SUPERVISION.index(self.supervision),
        )


@dataclass(frozen=True)
class CellResult:
    """A cell, its metrics, and a few trajectories for the overlay plot."""

    cell: Cell
    summary: Summary
    min_clearances: np.ndarray
    """Each episode's minimum clearance [m]."""
    paths: list[np.ndarray]
    modes: list[np.ndarray]

    def row(self) -> dict[str, Any]:
        c = self.cell
        return {
            "scenario": c.scenario,
            "disturbance": c.disturbance,
            "policy": c.policy,
            "supervisor": c.supervision,
            **self.summary.as_dict(),
        }


@cache
def _pretrained(name: str) -> Any:
    return load_pretrained(name)


def make_policy(name: str, scenario: str, seed: int) -> Any:
    """The nominal policy ``name`` for ``scenario`` (the shipped PPO models are per scenario)."""
    if name == "goal":
        return GoalStabilizer()
    if name == "ppo-bare":
        return _pretrained(f"ppo-{scenario}-bare")
    if name == "ppo-supervised":
        return _pretrained(f"ppo-{scenario}-supervised")
    if name == "random":
        return RandomPolicy(seed=seed)
    if name == "adversarial":
        return AdversarialPolicy()
    raise ValueError(f"Unknown policy {name!r}; known policies: {', '.join(POLICIES)}")


def run_cell(cell: Cell, *, episodes: int, seed: int) -> CellResult:
    """Evaluate one cell over ``episodes`` episodes."""
    disturbance = (
        UniformDisturbance(speed=cell.disturbance, turn_rate=cell.disturbance) if cell.disturbance else None
    )
    policy = make_policy(cell.policy, cell.scenario, seed)
    result: Evaluation = evaluate(
        policy,
        scenario=cell.scenario,
        episodes=episodes,
        seed=episode_seed(seed),
        supervised=cell.supervision != "none",
        trigger="reactive" if cell.supervision == "reactive" else "predictive",
        disturbance=disturbance,
        record=TRAJECTORIES_PER_CELL if cell.scenario == "paper" else 0,
    )
    return CellResult(
        cell=cell,
        summary=result.summary,
        min_clearances=result.stats.min_clearance,
        paths=result.paths,
        modes=result.modes,
    )


# ----------------------------------------------------------------------------------------------
# Tables and files

COLUMNS = (
    ("success", "success [95% CI]"),
    ("failure", "failure [95% CI]"),
    ("violating_steps_per_episode", "violating steps/ep"),
    ("max_violation_depth", "max depth [m]"),
    ("min_clearance", "min clearance [m]"),
    ("mean_cost", "mean cost"),
    ("time_to_goal", "time to goal [s]"),
    ("path_length", "path [m]"),
    ("overridden_share", "overridden"),
    ("switches_per_episode", "switches/ep"),
)


def _cell_text(summary: Summary, name: str) -> str:
    value = getattr(summary, name)
    if name in ("success", "failure"):
        low, high = value.interval
        return f"{value.value:.2f} [{low:.2f}, {high:.2f}]"
    if isinstance(value, float) and math.isnan(value):
        return "–"
    if name == "overridden_share":
        return f"{100 * value:.1f}%"
    return f"{value:.3f}" if abs(value) < 10 else f"{value:.1f}"


def markdown_table(results: Sequence[CellResult]) -> str:
    """The results as one markdown table, sorted by scenario, disturbance, policy, supervisor."""
    header = ["scenario", "D", "policy", "supervisor", *[title for _, title in COLUMNS]]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * 4 + "---:|" * len(COLUMNS)]
    for result in sorted(results, key=lambda r: r.cell.key):
        c = result.cell
        values = [_cell_text(result.summary, name) for name, _ in COLUMNS]
        lines.append(
            f"| {c.scenario} | {c.disturbance:g} | {c.policy} | {c.supervision} | "
            + " | ".join(values)
            + " |"
        )
    return "\n".join(lines)


def write_csv(path: Path, results: Sequence[CellResult]) -> Path:
    """One row per cell, every metric (whole file or nothing)."""
    rows = [r.row() for r in sorted(results, key=lambda r: r.cell.key)]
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
    """The configuration, seeds, package versions and every cell's metrics."""
    payload = {
        "config": config,
        "episode_seeds": {"first": episode_seed(config["seed"]), "count": config["episodes"]},
        "versions": versions(),
        "cells": [r.row() for r in sorted(results, key=lambda r: r.cell.key)],
    }
    return write_text_atomically(path, json.dumps(payload, indent=2, allow_nan=True) + "\n")


# ----------------------------------------------------------------------------------------------
# Plots

SUPERVISION_COLOURS = {"none": "#7f7f7f", "reactive": "#e8701a", "predictive": "#1f5fbf"}


def _save(fig: Any, path: Path) -> Path:
    import matplotlib.pyplot as plt

    out = write_atomically(path, lambda p: fig.savefig(p, dpi=110))
    plt.close(fig)
    return out


def plot_failure_rates(path: Path, results: Sequence[CellResult], *, disturbance: float = 0.0) -> Path:
    """Failure rate by policy, without and with the supervisor (Wilson 95 % bars), per scenario."""
    import matplotlib.pyplot as plt

    chosen = [r for r in results if r.cell.disturbance == disturbance]
    scenarios = [s for s in SCENARIO_NAMES if any(r.cell.scenario == s for r in chosen)]
    policies = [p for p in POLICIES if any(r.cell.policy == p for r in chosen)]
    fig, axes = plt.subplots(1, len(scenarios), figsize=(6 * len(scenarios), 4.2), squeeze=False)
    width = 0.8 / len(SUPERVISION)
    for ax, scenario in zip(axes[0], scenarios):
        for j, supervision in enumerate(SUPERVISION):
            xs, values, errors = [], [], [[], []]
            for i, policy in enumerate(policies):
                match = [
                    r
                    for r in chosen
                    if (r.cell.scenario, r.cell.policy, r.cell.supervision) == (scenario, policy, supervision)
                ]
                if not match:
                    continue
                rate = match[0].summary.failure
                low, high = rate.interval
                xs.append(i + (j - 1) * width)
                values.append(rate.value)
                errors[0].append(rate.value - low)
                errors[1].append(high - rate.value)
            ax.bar(
                xs,
                values,
                width,
                yerr=errors,
                capsize=3,
                label=supervision,
                color=SUPERVISION_COLOURS[supervision],
            )
        ax.set_xticks(range(len(policies)), policies, rotation=15)
        ax.set_ylim(0, 1.05)
        ax.set_ylabel("failure rate (episodes with a violation)")
        ax.set_title(f"{scenario}, D = {disturbance:g}")
        ax.legend(title="supervisor")
        ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def plot_trajectories(path: Path, results: Sequence[CellResult], *, disturbance: float = 0.0) -> Path:
    """Overlaid paths on the paper scenario: one panel per policy and supervisor setting."""
    import matplotlib.patches as mpatches
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    from multigoal_env import paper_scenario

    chosen = [
        r for r in results if r.cell.scenario == "paper" and r.cell.disturbance == disturbance and r.paths
    ]
    policies = [p for p in POLICIES if any(r.cell.policy == p for r in chosen)]
    fig, axes = plt.subplots(
        len(policies), len(SUPERVISION), figsize=(3.2 * len(SUPERVISION), 3.2 * len(policies)), squeeze=False
    )
    scenario = paper_scenario()
    (obstacle,) = scenario.obstacles
    for i, policy in enumerate(policies):
        for j, supervision in enumerate(SUPERVISION):
            ax = axes[i][j]
            ax.add_patch(
                mpatches.Circle(
                    obstacle.center, obstacle.safety_distance, facecolor="#f3c9c4", edgecolor="#c0392b"
                )
            )
            ax.add_patch(
                mpatches.Circle(
                    obstacle.center, obstacle.release_distance, fill=False, edgecolor="#e67e22", ls="--"
                )
            )
            ax.plot(0.0, 0.0, "*", color="#1e8449", ms=10)
            match = [r for r in chosen if (r.cell.policy, r.cell.supervision) == (policy, supervision)]
            for result in match:
                for xy, modes in zip(result.paths, result.modes):
                    segments = np.stack([xy[:-1], xy[1:]], axis=1)
                    colours = ["#1f5fbf" if m == 1 else "#e8701a" for m in modes]
                    ax.add_collection(LineCollection(segments, colors=colours, linewidths=0.9))
            ax.set_xlim(-1.5, 3.0)
            ax.set_ylim(-1.5, 3.0)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
            if i == 0:
                ax.set_title(f"supervisor: {supervision}")
            if j == 0:
                ax.set_ylabel(policy)
    fig.suptitle("paper scenario: first episodes of each cell (orange: supervisor overriding)")
    fig.tight_layout()
    return _save(fig, path)


def plot_clearance(path: Path, results: Sequence[CellResult], *, disturbance: float = 0.0) -> Path:
    """The distribution of the episodes' minimum clearance, by supervisor setting, per scenario.

    Empirical CDFs over every policy's episodes: the curve's height at 0 (the safety distance)
    is the share of episodes with a violation.
    """
    import matplotlib.pyplot as plt

    chosen = [r for r in results if r.cell.disturbance == disturbance]
    scenarios = [s for s in SCENARIO_NAMES if any(r.cell.scenario == s for r in chosen)]
    fig, axes = plt.subplots(1, len(scenarios), figsize=(6 * len(scenarios), 4), squeeze=False)
    for ax, scenario in zip(axes[0], scenarios):
        lowest = 0.0
        for supervision in SUPERVISION:
            parts = [
                r.min_clearances
                for r in chosen
                if (r.cell.scenario, r.cell.supervision) == (scenario, supervision)
            ]
            if not parts:
                continue
            values = np.sort(np.concatenate(parts))
            lowest = min(lowest, float(values[0]))
            share = np.arange(1, len(values) + 1) / len(values)
            ax.step(values, share, where="post", lw=1.6, color=SUPERVISION_COLOURS[supervision],
                    label=f"{supervision} ({len(values)} episodes)")  # fmt: skip
        ax.axvline(0.0, color="#c0392b", ls=":", label="safety distance ρ")
        ax.set_xlim(lowest - 0.02, 0.6)
        ax.set_ylim(0.0, 1.0)
        ax.set_xlabel("episode's minimum clearance min |p - c| - ρ [m]")
        ax.set_ylabel("share of episodes at or below")
        ax.set_title(f"{scenario}, D = {disturbance:g}, all policies")
        ax.legend(fontsize=8, loc="lower right")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)
