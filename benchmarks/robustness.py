"""Robustness to input disturbances: where the supervisor's shield stops holding (Theorem 1).

``python -m benchmarks.robustness [--levels D ...] [--episodes N] [--scenario S] [--out DIR]``

sweeps the disturbance bound ``D`` (``|d_v| <= D`` m/s and ``|d_ω| <= D`` rad/s) for the paper's
method, the go-to-goal controller under the supervisor, with both triggers and two disturbance
models (a fresh uniform draw every step; a constant bias of full magnitude), and plots against
``D`` the worst violation depth, the failure rate and the final distance to the goal. Theorem 1
says that the last two grow with ``D`` (the ``γ(D)`` terms of (11)-(13)) and vanish at ``D = 0``.
To measure where ``y1`` settles, episodes here do not end at the goal: they run for the whole time
limit (the goal tolerance is set to 1 µm), and the final distance is ``y1`` at the end. The
sweep is :func:`benchmarks.disturbance_sweep.sweep`; the plot, :func:`benchmarks.plots.plot_sweep`.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from benchmarks.disturbance_sweep import DEFAULT_LEVELS, SweepPoint, sweep, where_the_shield_breaks
from benchmarks.output import strict_json, write_text_atomically
from benchmarks.plots import plot_sweep

__all__ = ["main"]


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
            p.model,
            p.trigger,
            f"{p.level:g}",
            f"{s.failure.value:.3f} [{low:.3f}, {high:.3f}]",
            f"{s.max_violation_depth:.4f}",
            f"{s.violating_steps_per_episode:.2f}",
            f"{s.final_distance:.4f}",
        )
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
        write_text_atomically(args.out / "robustness.json", strict_json(record)),
    ]
    print("wrote " + ", ".join(str(p) for p in written))
    return points


if __name__ == "__main__":
    main()
