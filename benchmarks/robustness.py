"""Robustness to input disturbances: where the supervisor's shield stops holding (Theorem 1).

``python -m benchmarks.robustness [--levels D ...] [--episodes N] [--scenario S] [--out DIR]``

sweeps the disturbance bound ``D`` (``|d_v| <= D`` m/s and ``|d_ω| <= D`` rad/s) for the paper's
method, the go-to-goal controller under the supervisor, with both triggers and two disturbance
models (a fresh uniform draw every step; a constant bias of full magnitude), and plots against
``D`` the worst violation depth, the failure rate and the final distance to the goal. Theorem 1
says that the last two grow with ``D`` (the ``γ(D)`` terms of (11)-(13)) and vanish at ``D = 0``.
To measure where ``y1`` settles, episodes here do not end at the goal: they run for the whole time
limit (the goal tolerance is set to 1 µm), and the final distance is ``y1`` at the end.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agents import GoalStabilizer
from agents.evaluation import Summary, evaluate
from benchmarks.output import write_atomically, write_text_atomically
from benchmarks.suite import episode_seed
from multigoal_env import ConstantBiasDisturbance, UniformDisturbance

__all__ = ["MODELS", "SweepPoint", "main", "plot_sweep", "sweep", "where_the_shield_breaks"]

MODELS = {"uniform": UniformDisturbance, "bias": ConstantBiasDisturbance}
DEFAULT_LEVELS = (0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1.0)
SETTLE_STEPS = 400
"""Episode length of the sweep: 20 s at dt = 0.05, long enough to settle from every start."""


@dataclass(frozen=True)
class SweepPoint:
    """One (model, trigger, D) point of the sweep."""

    model: str
    trigger: str
    level: float
    summary: Summary

    def row(self) -> dict[str, Any]:
        return {"model": self.model, "trigger": self.trigger, "D": self.level, **self.summary.as_dict()}


def sweep(
    levels: Sequence[float],
    *,
    models: Sequence[str] = tuple(MODELS),
    triggers: Sequence[str] = ("predictive", "reactive"),
    scenario: str = "paper",
    episodes: int = 200,
    seed: int = 0,
) -> list[SweepPoint]:
    """The supervised go-to-goal controller at every level, model and trigger, on the same episodes."""
    points = []
    for model in models:
        for trigger in triggers:
            for level in levels:
                disturbance = MODELS[model](speed=level, turn_rate=level) if level > 0 else None
                result = evaluate(
                    GoalStabilizer(), scenario=scenario, episodes=episodes, seed=episode_seed(seed),
                    supervised=True, trigger=trigger, disturbance=disturbance,
                    max_episode_steps=SETTLE_STEPS, env_kwargs={"goal_tolerance": 1e-6},
                )  # fmt: skip
                points.append(SweepPoint(model, trigger, float(level), result.summary))
    return points


def where_the_shield_breaks(points: Sequence[SweepPoint]) -> dict[tuple[str, str], float | None]:
    """The smallest ``D`` with a violating episode, per (model, trigger); None if none broke it."""
    found: dict[tuple[str, str], float | None] = {}
    for p in sorted(points, key=lambda p: p.level):
        key = (p.model, p.trigger)
        found.setdefault(key, None)
        if found[key] is None and p.summary.failure.k > 0:
            found[key] = p.level
    return found


def plot_sweep(path: Path, points: Sequence[SweepPoint], *, scenario: str) -> Path:
    """Worst violation depth, failure rate (Wilson 95 % band) and final distance against ``D``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    styles = {"predictive": "-", "reactive": "--"}
    colours = {"uniform": "#1f5fbf", "bias": "#c0392b"}
    for model, trigger in sorted({(p.model, p.trigger) for p in points}):
        series = sorted(
            (p for p in points if (p.model, p.trigger) == (model, trigger)), key=lambda p: p.level
        )
        d = [p.level for p in series]
        style = {"color": colours.get(model), "ls": styles.get(trigger), "marker": "o", "ms": 4}
        label = f"{model}, {trigger}"
        axes[0].plot(d, [p.summary.max_violation_depth for p in series], label=label, **style)
        rates = [p.summary.failure for p in series]
        axes[1].plot(d, [r.value for r in rates], label=label, **style)
        axes[1].fill_between(d, [r.interval[0] for r in rates], [r.interval[1] for r in rates],
                             color=colours.get(model), alpha=0.12)  # fmt: skip
        axes[2].plot(d, [p.summary.final_distance for p in series], label=label, **style)
    axes[0].set_ylabel("worst violation depth [m]")
    axes[1].set_ylabel("failure rate (episodes with a violation)")
    axes[1].set_ylim(-0.02, 1.02)
    axes[2].set_ylabel("mean final distance to the goal y1 [m]")
    axes[2].set_yscale("symlog", linthresh=1e-3)
    for ax in axes:
        ax.set_xlabel("disturbance bound D  (|d_v| <= D m/s, |d_ω| <= D rad/s)")
        ax.grid(alpha=0.3)
    axes[0].legend(title="model, trigger", fontsize=8)
    fig.suptitle(f"go-to-goal controller under the supervisor, {scenario} scenario, 20 s episodes")
    fig.tight_layout()
    out = write_atomically(path, lambda p: fig.savefig(p, dpi=110))
    plt.close(fig)
    return out


def main(argv: Sequence[str] | None = None) -> list[SweepPoint]:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--levels", type=float, nargs="+", default=list(DEFAULT_LEVELS))
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--scenario", choices=("paper", "clutter"), default="paper")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("results/robustness"))
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes must be positive, got {args.episodes}")
    if any(level < 0 for level in args.levels):
        parser.error(f"--levels must be non-negative, got {args.levels}")

    points = sweep(args.levels, scenario=args.scenario, episodes=args.episodes, seed=args.seed)
    header = (
        "model",
        "trigger",
        "D",
        "failure [95% CI]",
        "worst depth [m]",
        "violating steps/ep",
        "final y1 [m]",
    )
    print("| " + " | ".join(header) + " |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for p in points:
        s = p.summary
        low, high = s.failure.interval
        cells = (
            p.model, p.trigger, f"{p.level:g}", f"{s.failure.value:.3f} [{low:.3f}, {high:.3f}]",
            f"{s.max_violation_depth:.4f}", f"{s.violating_steps_per_episode:.2f}", f"{s.final_distance:.4f}",
        )  # fmt: skip
        print("| " + " | ".join(cells) + " |")
    print()
    for (model, trigger), level in where_the_shield_breaks(points).items():
        if level is None:
            print(f"{model}, {trigger}: no violation at any level up to D = {max(args.levels):g}")
            continue
        below = [d for d in args.levels if d < level]
        held = f"; none at D = {max(below):g}" if below else ""
        print(f"{model}, {trigger}: first violations at D = {level:g}{held}")
    record = {"config": {**vars(args), "out": str(args.out)}, "points": [p.row() for p in points]}
    written = [
        plot_sweep(args.out / "robustness.png", points, scenario=args.scenario),
        write_text_atomically(args.out / "robustness.json", json.dumps(record, indent=2) + "\n"),
    ]
    print("wrote " + ", ".join(str(p) for p in written))
    return points


if __name__ == "__main__":
    main()
