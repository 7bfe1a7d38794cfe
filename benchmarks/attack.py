"""Attack the default shield and count what gets through.

``python -m benchmarks.attack [--episodes N] [--seconds S] [--periods DT ...] [--levels D ...]
[--seed SEED] [--out DIR] [--no-progress]`` runs :func:`benchmarks.attacks.run_attacks`: six
nominal policies (four of them adversaries), four layouts, three control periods, no disturbance
and three disturbance models (uniform, constant bias, a state-aware worst case) at every bound, all
under the default :class:`wrappers.VectorSupervisorWrapper`. It prints one line per combination
with a violating episode or an uncertified step, then the totals, and writes ``attack.json``; then
the wall time.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from pathlib import Path

from agents.cli import command_parser, non_negative_float, non_negative_int, positive_float, positive_int
from agents.output import exit_on_interrupt, strict_json, write_text_atomically
from benchmarks.attacks import AttackResult, run_attacks
from benchmarks.reports import output_set

__all__ = ["OUTPUT_NAMES", "build_parser", "main"]

OUTPUT_NAMES = ("attack.json",)
"""The files the command writes to ``--out`` (besides its ``MANIFEST.json``)."""


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m benchmarks.attack``."""
    parser = command_parser("benchmarks.attack", __doc__)
    parser.add_argument("--episodes", type=positive_int, default=8, metavar="N", help="episodes per cell")
    parser.add_argument("--seconds", type=positive_float, default=6.0, metavar="S", help="episode length [s]")
    parser.add_argument(
        "--periods",
        type=positive_float,
        nargs="+",
        default=[0.2, 0.05, 0.005],
        metavar="DT",
        help="control periods dt [s]",
    )
    parser.add_argument(
        "--levels",
        type=non_negative_float,
        nargs="+",
        default=[0.0, 0.25, 0.5, 1.0],
        metavar="D",
        help="disturbance bounds D, in [0, 3) (below the speed authority): |d_v| <= D m/s, |d_ω| <= D rad/s",
    )
    parser.add_argument(
        "--seed", type=non_negative_int, default=0, metavar="SEED", help="seed of every cell's first episode"
    )
    parser.add_argument(
        "--out", type=Path, default=Path("results/attack"), metavar="DIR", help="directory of attack.json"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def main(argv: Sequence[str] | None = None) -> list[AttackResult]:
    start = time.perf_counter()
    parser = build_parser()
    args = parser.parse_args(argv)
    if not all(d < 3 for d in args.levels):
        parser.error(f"--levels must be in [0, 3) (below the speed authority), got {args.levels}")

    # The output set first: a bad or busy --out fails now, before the attacks.
    with output_set(parser, args.out, argv, known_names=OUTPUT_NAMES) as staging:
        started = time.perf_counter()
        results = run_attacks(
            periods=args.periods,
            levels=args.levels,
            episodes=args.episodes,
            seconds=args.seconds,
            seed=args.seed,
            progress=not args.no_progress,
        )
        for r in results:
            if r.violating or r.uncertified:
                print(
                    f"{r.policy} on {r.layout}, dt = {r.dt:g}, {r.model} D = {r.level:g}: "
                    f"{r.violating} of {r.episodes} episodes violating, {r.uncertified} uncertified steps"
                )
        episodes = sum(r.episodes for r in results)
        steps = sum(r.steps for r in results)
        print(
            f"{len(results)} cells, {episodes} episodes, {steps} steps: "
            f"{sum(r.violating for r in results)} violating episodes, "
            f"{sum(r.uncertified for r in results)} uncertified steps, "
            f"smallest path clearance {min(r.min_clearance for r in results):.4f} m, "
            f"in {time.perf_counter() - started:.0f} s"
        )
        config = {k: v for k, v in vars(args).items() if k != "no_progress"}  # the run's, not its display
        payload = {"config": config | {"out": str(args.out)}, "results": [r.row() for r in results]}
        write_text_atomically(staging / "attack.json", strict_json(payload, indent=1))
    print(f"wrote {args.out / 'attack.json'}")
    print(f"(wall time {time.perf_counter() - start:.0f} s)")
    return results


if __name__ == "__main__":
    exit_on_interrupt(main)
