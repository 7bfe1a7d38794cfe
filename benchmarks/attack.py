"""Attack the default shield and count what gets through.

``python -m benchmarks.attack [--episodes N] [--seconds S] [--periods DT ...] [--levels D ...]
[--out DIR]`` runs :func:`benchmarks.attacks.run_attacks`: six nominal policies (four of them
adversaries), three layouts, three control periods, no disturbance and three disturbance models
(uniform, constant bias, a state-aware worst case) at every bound, all under the default
:class:`wrappers.VectorSupervisorWrapper`. It prints one line per combination with a violating
episode or an uncertified step, then the totals, and writes ``attack.json``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from pathlib import Path

from benchmarks.attacks import AttackResult, run_attacks
from benchmarks.output import strict_json, write_text_atomically

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> list[AttackResult]:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.attack",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--episodes", type=int, default=8, help="episodes per cell (default 8)")
    parser.add_argument("--seconds", type=float, default=6.0, help="episode length [s] (default 6)")
    parser.add_argument("--periods", type=float, nargs="+", default=[0.2, 0.05, 0.005])
    parser.add_argument("--levels", type=float, nargs="+", default=[0.0, 0.25, 0.5, 1.0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("results/attack"))
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes must be positive, got {args.episodes}")
    if not args.seconds > 0:
        parser.error(f"--seconds must be positive, got {args.seconds}")
    if not all(dt > 0 for dt in args.periods):
        parser.error(f"--periods must be positive, got {args.periods}")
    if not all(0 <= d < 3 for d in args.levels):
        parser.error(f"--levels must be in [0, 3) (below the speed authority), got {args.levels}")

    started = time.perf_counter()
    results = run_attacks(
        periods=args.periods, levels=args.levels, episodes=args.episodes, seconds=args.seconds, seed=args.seed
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
    payload = {"config": vars(args) | {"out": str(args.out)}, "results": [r.row() for r in results]}
    path = write_text_atomically(args.out / "attack.json", strict_json(payload, indent=1))
    print(f"wrote {path}")
    return results


if __name__ == "__main__":
    main()
