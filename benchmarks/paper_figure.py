"""The paper's Fig. 2, redrawn: phase curves of the supervised unicycle about the obstacle.

``python -m benchmarks.paper_figure [--out DIR] [--dt DT] [--starts N] [--trigger T] [--no-progress]``
writes

* ``phase_curves.png``: left, the paper's method (go-to-goal controller under the supervisor),
  each segment coloured by the supervisor's mode, with the ρ and R circles; right, the same starts
  without the supervisor;
* ``time_series.png``: ``y1``, ``y2`` and the mode against time for one start behind the obstacle;

with their ``MANIFEST.json``, as one set (an interrupted run leaves the previous set).

The runs are :func:`agents.recording.record_go_to_goal`'s (by :func:`record_runs`); the drawing,
:func:`benchmarks.plots.write_paper_figures`.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from agents.cli import at_least, command_parser, positive_float
from agents.output import exit_on_interrupt
from agents.recording import record_go_to_goal
from benchmarks.plots import write_paper_figures
from benchmarks.reports import output_set
from multigoal_env import paper_scenario
from wrappers import TRIGGERS

__all__ = ["OUTPUT_NAMES", "build_parser", "main", "record_runs", "ring_starts"]

OUTPUT_NAMES = ("phase_curves.png", "time_series.png")
"""The files the command writes to ``--out`` (besides its ``MANIFEST.json``)."""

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


def _ticking(starts: Sequence[Any], bar: Any) -> Iterator[Any]:
    """``starts``, one by one, the bar advanced once each is done (when the next one is asked for):
    :func:`agents.recording.record_go_to_goal` takes them in one pass, in order."""
    for start in starts:
        yield start
        bar.update()


def record_runs(
    starts: Sequence[Sequence[float]], *, dt: float, trigger: str, progress: bool = False
) -> tuple[list[Any], list[Any], Any]:
    """The figure's runs: from each start supervised, then alone, then from :data:`BEHIND`
    supervised (:func:`agents.recording.record_go_to_goal`'s trajectories).

    :param starts: the starts of the phase curves.
    :param dt: the control period [s].
    :param trigger: the supervisor's trigger.
    :param progress: show a progress bar over the runs (tqdm, as SB3's), on stderr.
    """
    from tqdm.auto import tqdm

    with tqdm(total=2 * len(starts) + 1, unit="run", disable=not progress, desc="paper_figure") as bar:
        supervised = record_go_to_goal(_ticking(starts, bar), supervised=True, dt=dt, trigger=trigger)
        bare = record_go_to_goal(_ticking(starts, bar), supervised=False, dt=dt)
        (behind,) = record_go_to_goal(_ticking([BEHIND], bar), supervised=True, dt=dt, trigger=trigger)
    return supervised, bare, behind


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m benchmarks.paper_figure``."""
    parser = command_parser("benchmarks.paper_figure", __doc__)
    parser.add_argument(
        "--out", type=Path, default=Path("results/paper_figure"), metavar="DIR", help="output directory"
    )
    parser.add_argument("--dt", type=positive_float, default=0.05, metavar="DT", help="control period [s]")
    # The figure's documented limit, enforced (ring_starts itself takes any n >= 1).
    parser.add_argument(
        "--starts",
        type=at_least(12),
        default=16,
        metavar="N",
        help="number of starts on the arc behind the obstacle, each facing the goal (>= 12)",
    )
    parser.add_argument(
        "--trigger",
        choices=TRIGGERS,
        default="predictive",
        help="the supervisor's trigger: predictive (also switch when the nominal action would leave X2 "
        "within the step) or reactive (the paper's trigger, on the current state only)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def main(argv: Sequence[str] | None = None) -> list[Path]:
    start = time.perf_counter()
    parser = build_parser()
    args = parser.parse_args(argv)

    # The output set first: a bad or busy --out fails now, before the runs.
    with output_set(parser, args.out, argv, known_names=OUTPUT_NAMES) as staging:
        supervised, bare, behind = record_runs(
            ring_starts(args.starts), dt=args.dt, trigger=args.trigger, progress=not args.no_progress
        )
        staged = write_paper_figures(
            staging,
            scenario=paper_scenario(),
            supervised=supervised,
            bare=bare,
            behind=behind,
            trigger=args.trigger,
        )
    paths = [args.out / p.name for p in staged]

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
    print(f"(wall time {time.perf_counter() - start:.0f} s)")
    return paths


if __name__ == "__main__":
    exit_on_interrupt(main)
