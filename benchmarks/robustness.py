"""Robustness to input disturbances: where the supervisor's shield stops holding (Theorem 1).

``python -m benchmarks.robustness [--levels D ...] [--episodes N] [--scenario S] [--seed SEED]
[--out DIR] [--ray [ADDRESS]] [--no-progress]``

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
import time
from collections.abc import Sequence
from pathlib import Path

from agents.cli import (
    add_ray_argument,
    check_ray_argument,
    command_parser,
    non_negative_float,
    non_negative_int,
    positive_int,
)
from agents.output import exit_on_interrupt, strict_json, write_text_atomically
from benchmarks.disturbance_sweep import DEFAULT_LEVELS, SweepPoint, sweep, where_the_shield_breaks
from benchmarks.plots import plot_sweep
from benchmarks.reports import output_set

__all__ = ["OUTPUT_NAMES", "build_parser", "main"]

OUTPUT_NAMES = ("robustness.png", "robustness.json")
"""The files the command writes to ``--out`` (besides its ``MANIFEST.json``)."""


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m benchmarks.robustness``."""
    parser = command_parser("benchmarks.robustness", __doc__)
    parser.add_argument(
        "--levels",
        type=non_negative_float,
        nargs="+",
        default=list(DEFAULT_LEVELS),
        metavar="D",
        help="disturbance bounds D swept: |d_v| <= D m/s, |d_ω| <= D rad/s",
    )
    parser.add_argument(
        "--episodes",
        type=positive_int,
        default=200,
        metavar="N",
        help="episodes per point (model, shield, D)",
    )
    parser.add_argument("--scenario", choices=("paper", "clutter"), default="paper", help="the scenario")
    parser.add_argument(
        "--seed",
        type=non_negative_int,
        default=0,
        metavar="SEED",
        help="the benchmark's seed of the episodes",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("results/robustness"),
        metavar="DIR",
        help="directory of robustness.png and robustness.json",
    )
    add_ray_argument(parser, what="the points")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def main(argv: Sequence[str] | None = None) -> list[SweepPoint]:
    start = time.perf_counter()
    parser = build_parser()
    args = parser.parse_args(argv)
    check_ray_argument(parser, args.ray)
    # The output set first: a bad or busy --out fails now, before the sweep.
    with output_set(parser, args.out, argv, known_names=OUTPUT_NAMES) as staging:
        points = _run(args, staging)
    print("wrote " + ", ".join(str(args.out / name) for name in OUTPUT_NAMES))
    print(f"(wall time {time.perf_counter() - start:.0f} s)")
    return points


def _run(args: argparse.Namespace, staging: Path) -> list[SweepPoint]:
    """The sweep, its table and conclusions printed, and its files written into ``staging``."""
    points = sweep(
        args.levels,
        scenario=args.scenario,
        episodes=args.episodes,
        seed=args.seed,
        progress=not args.no_progress,
        ray_address=args.ray,
    )
    header = (
        "disturbance",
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
    # The run's, not its display nor where it ran (the same file either way).
    config = {k: v for k, v in vars(args).items() if k not in ("no_progress", "ray")}
    record = {"config": {**config, "out": str(args.out)}, "points": [p.row() for p in points]}
    plot_sweep(staging / "robustness.png", points, scenario=args.scenario)
    write_text_atomically(staging / "robustness.json", strict_json(record))
    return points


if __name__ == "__main__":
    exit_on_interrupt(main)
