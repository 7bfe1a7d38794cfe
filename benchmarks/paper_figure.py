"""The paper's Fig. 2, redrawn: phase curves of the supervised unicycle about the obstacle.

``python -m benchmarks.paper_figure [--out DIR] [--dt DT] [--starts N] [--trigger T]`` writes

* ``phase_curves.png``: left, the paper's method (go-to-goal controller under the supervisor),
  each segment coloured by the supervisor's mode, with the ρ and R circles; right, the same starts
  without the supervisor;
* ``time_series.png``: ``y1``, ``y2`` and the mode against time for one start behind the obstacle.

The runs are :func:`agents.recording.record_go_to_goal`'s; the drawing is
:func:`benchmarks.plots.write_paper_figures`'.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from pathlib import Path

from agents.recording import record_go_to_goal
from benchmarks.plots import write_paper_figures
from multigoal_env import paper_scenario
from wrappers import TRIGGERS

__all__ = ["main", "ring_starts"]

BEHIND = (2.0 * math.cos(0.8), 2.0 * math.sin(0.8), 0.8 + math.pi)
"""The start of the time series: bearing 0.8 rad, where the straight line runs through the obstacle."""


def ring_starts(
    n: int, *, radius: float = 2.0, centre: float = math.pi / 4, spread: float = 0.9 * math.pi
) -> list[tuple[float, float, float]]:
    """``n`` starts at ``radius`` from the goal (the origin), each facing the goal.

    Their bearings are evenly spread over ``spread`` about ``centre``: by default the 162° of
    the ring behind the paper's obstacle (bearing 45°), where the way to the goal is blocked.

    :param n: the number of starts.
    :param radius: their distance from the goal [m].
    :param centre: the bearing of the middle of the arc [rad].
    :param spread: the arc's width [rad].
    """
    return [
        (radius * math.cos(phi), radius * math.sin(phi), phi + math.pi)
        for phi in (centre + spread * ((k + 0.5) / n - 0.5) for k in range(n))
    ]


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

    starts = ring_starts(args.starts)
    supervised = record_go_to_goal(starts, supervised=True, dt=args.dt, trigger=args.trigger)
    bare = record_go_to_goal(starts, supervised=False, dt=args.dt)
    (behind,) = record_go_to_goal([BEHIND], supervised=True, dt=args.dt, trigger=args.trigger)
    paths = write_paper_figures(
        args.out,
        scenario=paper_scenario(),
        supervised=supervised,
        bare=bare,
        behind=behind,
        trigger=args.trigger,
    )

    reached = sum(t.success for t in supervised)
    violated = sum(t.costs.any() for t in bare)
    supervised_clearance = min(t.clearance.min() for t in supervised)
    bare_clearance = min(t.clearance.min() for t in bare)
    print(
        f"supervised: {reached}/{len(supervised)} starts reached the goal, "
        f"min clearance {supervised_clearance:.4f} m"
    )
    print(
        f"alone: {violated}/{len(bare)} starts violated a safety distance, "
        f"min clearance {bare_clearance:.4f} m"
    )
    for path in paths:
        print(f"wrote {path}")
    return paths


if __name__ == "__main__":
    main()
