"""Choosing the CBF filter's parameters fairly: stuck and failure rates over a grid.

``python -m benchmarks.cbf_sweep [--lookahead L ...] [--gamma G ...] [--policies ...]
[--scenarios ...] [--episodes N] [--seed S] [--out DIR] [--no-progress]``

runs a nominal policy (the paper's go-to-goal controller by default, or the benchmark's others)
under :class:`wrappers.VectorCBFSafetyFilter` for every (look-ahead, γ) of the grid, on the
benchmark's episodes (the same starts and layouts as ``python -m benchmarks.compare``), without
disturbance, and prints the stuck rate (the time limit reached, safe, away from the goal: the
CBF's undesired equilibria), the failure rate and the success rate with Wilson intervals, and the
setting :func:`best` picks: the least stuck episodes over the policies and scenarios among the
settings with no violating episode (ties: more successes, then the smaller mean correction).
``benchmarks.cells.CBF_SETTINGS`` is that setting for the go-to-goal controller; a test checks it
against the sweep's committed JSON. Writes ``cbf_sweep.json`` and ``cbf_sweep.png``.
"""

from __future__ import annotations

import argparse
import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agents.metrics import Summary

__all__ = [
    "DEFAULT_GAMMAS",
    "DEFAULT_LOOKAHEADS",
    "OUTPUT_NAMES",
    "SweepPoint",
    "best",
    "build_parser",
    "main",
    "sweep",
]

DEFAULT_LOOKAHEADS = (0.01, 0.02, 0.05, 0.1, 0.2, 0.3)
"""[m] The look-ahead distances swept (the Robotarium uses 0.05 m, for robots 0.1 m across)."""
DEFAULT_GAMMAS = (1.0, 2.0, 5.0, 10.0)
"""[1/s] The class-K rates swept; ``γ dt`` stays at most 0.5 at the default period."""
OUTPUT_NAMES = ("cbf_sweep.json", "cbf_sweep.png")
"""The files the command writes to ``--out`` (besides its ``MANIFEST.json``)."""


@dataclass(frozen=True)
class SweepPoint:
    """One setting on one scenario.

    :param lookahead: :math:`l` [m].
    :param gamma: :math:`γ` [1/s].
    :param policy: the nominal policy (one of ``benchmarks.cells.POLICIES``).
    :param scenario: the scenario's name.
    :param summary: the episodes' metrics.
    """

    lookahead: float
    gamma: float
    policy: str
    scenario: str
    summary: Summary

    def row(self) -> dict[str, Any]:
        return {
            "lookahead": self.lookahead,
            "gamma": self.gamma,
            "policy": self.policy,
            "scenario": self.scenario,
            **self.summary.as_dict(),
        }


def sweep(
    lookaheads: Sequence[float] = DEFAULT_LOOKAHEADS,
    gammas: Sequence[float] = DEFAULT_GAMMAS,
    *,
    policies: Sequence[str] = ("goal",),
    scenarios: Sequence[str] = ("paper", "clutter"),
    episodes: int = 300,
    seed: int = 0,
    progress: bool = False,
) -> list[SweepPoint]:
    """Each policy under the filter, for every setting and scenario.

    :param lookaheads: the look-ahead distances [m].
    :param gammas: the rates γ [1/s].
    :param policies: nominal policies, names of ``benchmarks.cells.POLICIES``.
    :param scenarios: scenario names.
    :param episodes: episodes per point (the benchmark's episodes of ``seed``).
    :param seed: the benchmark's seed.
    :param progress: show a progress bar over the points (tqdm, as SB3's), on stderr.
    """
    from tqdm.auto import tqdm

    from agents.rollout import evaluate
    from benchmarks.cells import episode_seed, make_policy, shield_factory

    points = []
    grid = list(itertools.product(policies, scenarios, lookaheads, gammas))
    with tqdm(grid, unit="point", disable=not progress, desc="cbf_sweep") as bar:
        for policy, scenario, lookahead, gamma in bar:
            settings = {"lookahead": float(lookahead), "gamma": float(gamma)}
            result = evaluate(
                make_policy(policy, scenario, seed),
                scenario=scenario,
                episodes=episodes,
                seed=episode_seed(seed),
                shield=shield_factory("cbf", settings),
            )
            points.append(SweepPoint(float(lookahead), float(gamma), policy, scenario, result.summary))
    return points


def best(points: Sequence[SweepPoint]) -> dict[str, float] | None:
    """The setting with the fewest stuck episodes over the policies and scenarios among those with
    no violating episode (ties: more successes, then the smaller mean correction); None if every
    setting violates somewhere."""
    settings: dict[tuple[float, float], list[SweepPoint]] = {}
    for p in points:
        settings.setdefault((p.lookahead, p.gamma), []).append(p)
    safe = {key: ps for key, ps in settings.items() if all(p.summary.failure.k == 0 for p in ps)}
    if not safe:
        return None

    def score(key: tuple[float, float]) -> tuple[int, int, float]:
        ps = safe[key]
        stuck = sum(p.summary.stuck.k for p in ps)
        success = sum(p.summary.success.k for p in ps)
        correction = sum(p.summary.mean_correction for p in ps)
        return stuck, -success, correction

    lookahead, gamma = min(safe, key=score)
    return {"lookahead": lookahead, "gamma": gamma}


def markdown(points: Sequence[SweepPoint]) -> str:
    """The points as a markdown table."""
    lines = [
        "| policy | scenario | lookahead [m] | γ [1/s] | stuck [95% CI] | failure [95% CI] "
        "| success [95% CI] | time to goal [s] | mean correction |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for p in points:
        s = p.summary
        time = "–" if math.isnan(s.time_to_goal) else f"{s.time_to_goal:.2f}"
        lines.append(
            f"| {p.policy} | {p.scenario} | {p.lookahead:g} | {p.gamma:g} | {s.stuck} | {s.failure} "
            f"| {s.success} | {time} | {s.mean_correction:.3f} |"
        )
    return "\n".join(lines)


def plot(path: Path, points: Sequence[SweepPoint]) -> Path:
    """Stuck and failure rates over the grid, one pair of panels per scenario."""
    import numpy as np

    from benchmarks.plots import pyplot, save

    plt = pyplot()
    panels = list(dict.fromkeys((p.policy, p.scenario) for p in points))
    lookaheads = sorted({p.lookahead for p in points})
    gammas = sorted({p.gamma for p in points})
    fig, axes = plt.subplots(len(panels), 2, figsize=(8.5, 3.6 * len(panels)), squeeze=False)
    for i, (policy, scenario) in enumerate(panels):
        for j, (name, title) in enumerate((("stuck", "stuck rate"), ("failure", "failure rate"))):
            grid = np.full((len(lookaheads), len(gammas)), np.nan)
            for p in points:
                if (p.policy, p.scenario) == (policy, scenario):
                    grid[lookaheads.index(p.lookahead), gammas.index(p.gamma)] = getattr(
                        p.summary, name
                    ).value
            ax = axes[i, j]
            image = ax.imshow(grid, vmin=0.0, vmax=max(0.05, float(np.nanmax(grid))), cmap="viridis")
            for (r, c), value in np.ndenumerate(grid):
                ax.text(c, r, f"{value:.2f}", ha="center", va="center", color="white", fontsize=8)
            ax.set_xticks(range(len(gammas)), [f"{g:g}" for g in gammas])
            ax.set_yticks(range(len(lookaheads)), [f"{d:g}" for d in lookaheads])
            ax.set_xlabel("γ [1/s]")
            ax.set_ylabel("look-ahead [m]")
            ax.set_title(f"{policy}, {scenario}: {title}")
            fig.colorbar(image, ax=ax, shrink=0.8)
    fig.suptitle("under the CBF filter, D = 0")
    return save(fig, path)


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m benchmarks.cbf_sweep``."""
    from agents.cli import command_parser, finite_float, non_negative_int, positive_int
    from benchmarks.cells import POLICIES
    from multigoal_env import SCENARIO_NAMES

    parser = command_parser("benchmarks.cbf_sweep", __doc__)
    # Positivity of --lookahead and --gamma is checked in main (finite_float rejects nan and inf).
    parser.add_argument(
        "--lookahead",
        type=finite_float,
        nargs="+",
        default=list(DEFAULT_LOOKAHEADS),
        metavar="L",
        help="the filter's look-ahead distances l [m], positive",
    )
    parser.add_argument(
        "--gamma",
        type=finite_float,
        nargs="+",
        default=list(DEFAULT_GAMMAS),
        metavar="G",
        help="the filter's class-K rates γ [1/s], positive",
    )
    parser.add_argument(
        "--policies",
        nargs="+",
        choices=list(POLICIES),
        default=["goal"],
        metavar="POLICY",
        help=f"nominal policies under the filter; any of {', '.join(POLICIES)}",
    )
    parser.add_argument(
        "--scenarios",
        nargs="+",
        choices=list(SCENARIO_NAMES),
        default=["paper", "clutter"],
        metavar="SCENARIO",
        help=f"scenarios of the benchmark's episodes; any of {', '.join(SCENARIO_NAMES)}",
    )
    parser.add_argument("--episodes", type=positive_int, default=300, metavar="N", help="episodes per point")
    parser.add_argument(
        "--seed", type=non_negative_int, default=0, metavar="S", help="the benchmark's seed of the episodes"
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("results/cbf_sweep"),
        metavar="DIR",
        help="directory of cbf_sweep.json and cbf_sweep.png",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def main(argv: Sequence[str] | None = None) -> list[SweepPoint]:
    from agents.output import strict_json, write_text_atomically
    from benchmarks.reports import output_set

    start = time.perf_counter()
    parser = build_parser()
    args = parser.parse_args(argv)
    for name in ("lookahead", "gamma"):
        for value in getattr(args, name):
            if not (math.isfinite(value) and value > 0.0):
                parser.error(f"--{name} must be positive and finite, got {value}")
    # The output set first: a bad or busy --out fails now, before the sweep.
    with output_set(parser, args.out, argv, known_names=OUTPUT_NAMES) as staging:
        points = sweep(
            args.lookahead,
            args.gamma,
            policies=args.policies,
            scenarios=args.scenarios,
            episodes=args.episodes,
            seed=args.seed,
            progress=not args.no_progress,
        )
        print(markdown(points))
        chosen = best(points)
        print(f"best: {chosen}" if chosen else "best: none (every setting violates somewhere)")
        payload = {
            "config": {
                "lookahead": args.lookahead,
                "gamma": args.gamma,
                "policies": args.policies,
                "scenarios": args.scenarios,
                "episodes": args.episodes,
                "seed": args.seed,
            },
            "best": chosen,
            "points": [p.row() for p in points],
        }
        write_text_atomically(staging / "cbf_sweep.json", strict_json(payload))
        plot(staging / "cbf_sweep.png", points)
    print("wrote " + ", ".join(str(args.out / name) for name in OUTPUT_NAMES))
    print(f"(wall time {time.perf_counter() - start:.0f} s)")
    return points


if __name__ == "__main__":
    from agents.output import exit_on_interrupt

    exit_on_interrupt(main)
