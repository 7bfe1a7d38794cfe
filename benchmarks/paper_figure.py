"""The paper's Fig. 2, redrawn: phase curves of the supervised unicycle about the obstacle.

``python -m benchmarks.paper_figure [--out DIR] [--dt DT] [--starts N] [--trigger T]`` writes

* ``phase_curves.png``: left, the paper's method (go-to-goal controller under the supervisor),
  each segment coloured by the supervisor's mode, with the ρ and R circles; right, the same starts
  without the supervisor;
* ``time_series.png``: ``y1``, ``y2`` and the mode against time for one start behind the obstacle.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agents import GoalStabilizer
from agents.evaluation import Trajectory, record_episode
from multigoal_env import MultigoalUnicycleEnv, Scenario
from wrappers import TRIGGERS, SupervisorWrapper

__all__ = ["main", "plot_phase_curves", "plot_time_series", "ring_starts", "simulate"]

MODE_COLOURS = {1: "#1f5fbf", 2: "#e8701a"}


def ring_starts(
    n: int, *, radius: float = 2.0, centre: float = math.pi / 4, spread: float = 0.9 * math.pi
) -> list[tuple[float, float, float]]:
    """``n`` starts at ``radius`` from the goal (the origin), each facing the goal.

    Their bearings are evenly spread over ``spread`` about ``centre``: by default the 162° of
    the ring behind the paper's obstacle (bearing 45°), where the way to the goal is blocked.
    """
    return [
        (radius * math.cos(phi), radius * math.sin(phi), phi + math.pi)
        for phi in (centre + spread * ((k + 0.5) / n - 0.5) for k in range(n))
    ]


def simulate(
    starts: Sequence[Sequence[float]], *, supervised: bool, dt: float = 0.05,
    trigger: str = "predictive", max_steps: int = 600,
) -> list[Trajectory]:  # fmt: skip
    """The go-to-goal controller from each start on the paper scenario, supervised or not."""
    env: Any = MultigoalUnicycleEnv(scenario="paper", dt=dt)
    if supervised:
        env = SupervisorWrapper(env, trigger=trigger)
    policy = GoalStabilizer(scaling=env.unwrapped.action_scaling)
    return [
        record_episode(env, policy, seed=0, options={"state": tuple(s)}, max_steps=max_steps) for s in starts
    ]


def _draw_scenario(ax: Any, scenario: Scenario) -> None:
    import matplotlib.patches as mpatches

    for (cx, cy), rho, big_r in zip(scenario.centers, scenario.safety_distances, scenario.release_distances):
        ax.add_patch(mpatches.Circle((cx, cy), rho, facecolor="#f3c9c4", edgecolor="#c0392b", lw=1.5))
        ax.add_patch(mpatches.Circle((cx, cy), big_r, fill=False, edgecolor="#e67e22", lw=1, ls="--"))
    ax.plot(*scenario.goal, marker="*", color="#1e8449", ms=14, zorder=5)


def plot_phase_curves(ax: Any, scenario: Scenario, trajectories: Sequence[Trajectory], title: str) -> None:
    """Phase curves on ``ax``, each step's segment coloured by the mode that acted."""
    from matplotlib.collections import LineCollection

    _draw_scenario(ax, scenario)
    for trajectory in trajectories:
        xy = trajectory.states[:, :2]
        segments = np.stack([xy[:-1], xy[1:]], axis=1)
        colours = [MODE_COLOURS[int(m)] for m in trajectory.mode]
        ax.add_collection(LineCollection(segments, colors=colours, linewidths=1.4))
        ax.plot(*xy[0], "o", color="#555555", ms=3)
    ax.set_aspect("equal")
    ax.set_xlim(-1.5, 2.3)
    ax.set_ylim(-1.5, 2.3)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)


def plot_time_series(axes: Sequence[Any], trajectory: Trajectory, scenario: Scenario) -> None:
    """``y1``, ``y2`` (with the thresholds ``1/ρ`` and ``1/R``) and the mode against time."""
    (obstacle,) = scenario.obstacles
    t = trajectory.times
    axes[0].plot(t, trajectory.y1, color="#1f5fbf")
    axes[0].set_ylabel("y1 = |p - g| [m]")
    axes[1].plot(t, trajectory.y2, color="#c0392b")
    axes[1].axhline(1.0 / obstacle.safety_distance, color="#c0392b", ls=":", label="Δ = 1/ρ")
    axes[1].axhline(1.0 / obstacle.release_distance, color="#e67e22", ls="--", label="δ = 1/R")
    axes[1].set_ylabel("y2 = 1/dist_Z [1/m]")
    axes[1].legend(loc="upper right")
    axes[2].step(t[:-1], trajectory.mode, where="post", color="#333333")
    axes[2].set_yticks([1, 2], ["1: go to goal", "2: avoid"])
    axes[2].set_ylim(0.5, 2.5)
    axes[2].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(alpha=0.3)


def main(argv: Sequence[str] | None = None) -> list[Path]:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", type=Path, default=Path("results/paper_figure"), help="output directory")
    parser.add_argument("--dt", type=float, default=0.05, help="control period [s]")
    parser.add_argument("--starts", type=int, default=16, help="number of starts around the goal (>= 12)")
    parser.add_argument("--trigger", choices=TRIGGERS, default="predictive")
    args = parser.parse_args(argv)
    if args.starts < 1:
        parser.error(f"--starts must be positive, got {args.starts}")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from benchmarks.output import write_atomically

    starts = ring_starts(args.starts)
    scenario = MultigoalUnicycleEnv(scenario="paper").scenario
    supervised = simulate(starts, supervised=True, dt=args.dt, trigger=args.trigger)
    bare = simulate(starts, supervised=False, dt=args.dt)

    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 6), constrained_layout=True)
    plot_phase_curves(
        left,
        scenario,
        supervised,
        f"supervised ({args.trigger} trigger): mode 1 blue, mode 2 orange",
    )
    plot_phase_curves(right, scenario, bare, "go-to-goal controller alone")
    paths = [write_atomically(args.out / "phase_curves.png", lambda p: fig.savefig(p, dpi=110))]
    plt.close(fig)

    # One start behind the obstacle (bearing 45°: the straight line runs through it).
    (behind,) = simulate([(2.0 * math.cos(0.8), 2.0 * math.sin(0.8), 0.8 + math.pi)],
                         supervised=True, dt=args.dt, trigger=args.trigger)  # fmt: skip
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True, constrained_layout=True)
    plot_time_series(axes, behind, scenario)
    axes[0].set_title("start (2 cos 0.8, 2 sin 0.8), facing the goal")
    paths.append(write_atomically(args.out / "time_series.png", lambda p: fig.savefig(p, dpi=110)))
    plt.close(fig)

    reached = sum(t.success for t in supervised)
    violated = sum(t.costs.any() for t in bare)
    print(f"supervised: {reached}/{len(supervised)} starts reached the goal, "
          f"min clearance {min(t.clearance.min() for t in supervised):.4f} m")  # fmt: skip
    print(f"alone: {violated}/{len(bare)} starts violated a safety distance, "
          f"min clearance {min(t.clearance.min() for t in bare):.4f} m")  # fmt: skip
    for path in paths:
        print(f"wrote {path}")
    return paths


if __name__ == "__main__":
    main()
