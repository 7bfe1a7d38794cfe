"""The safety benchmark: violations and goal reaching across policies and shields.

``python -m benchmarks.compare [--policies ...] [--shields ...] [--scenarios ...] [--episodes N]
[--disturbance D ...] [--seed S] [--out DIR] [--workers W | --ray [ADDRESS]] [--no-progress]``

evaluates every (policy, shield, scenario, disturbance) cell (the shields: none, the paper's
supervisor as reactive, predictive and robust, and the CBF filter) over the same episodes (same
starts, layouts and disturbance sequences for every policy), prints the table, and writes
``results.csv``, ``results.json`` and the plots to ``--out`` (with the CBF filter among the
shields, also ``cbf_stuck.png``: one episode where the filter gets stuck and the supervisor does
not), as one set with its ``MANIFEST.json`` (an interrupted run leaves the previous set). The
cells run in ``--workers`` local processes, or with ``--ray`` as Ray tasks on a local instance or a
cluster (:mod:`benchmarks.distributed`), with the same results either way. The
metrics are defined in the README; the functions behind the command are in :mod:`benchmarks.cells`
(the cells and how each is run), :mod:`benchmarks.reports` (the table and files) and
:mod:`benchmarks.plots`.
"""

from __future__ import annotations

import argparse
import itertools
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from agents.cli import (
    add_ray_argument,
    check_ray_argument,
    command_parser,
    finite_float,
    non_negative_int,
    positive_int,
)
from agents.output import exit_on_interrupt
from benchmarks.cells import POLICIES, SHIELDS, Cell, CellResult, contrast_episode, run_cell
from benchmarks.distributed import map_jobs
from benchmarks.plots import plot_clearance, plot_contrast, plot_failure_rates, plot_trajectories
from benchmarks.reports import import_uninterrupted, markdown_table, output_set, write_csv, write_json
from multigoal_env import SCENARIO_NAMES
from multigoal_env.scenario_file import load_scenario

__all__ = ["DEFAULT_DISTURBANCES", "OUTPUT_NAMES", "build_parser", "main", "run"]

DEFAULT_DISTURBANCES = (0.0, 0.25, 0.5)
OUTPUT_NAMES = (
    "results.csv",
    "results.json",
    "failure_rates.png",
    "trajectories.png",
    "clearance.png",
    "cbf_stuck.png",
)
"""Every file the command may write to ``--out`` (besides its ``MANIFEST.json``)."""


def _worker_init() -> None:
    import_uninterrupted("torch").set_num_threads(1)


def _run(args: tuple[Cell, int, int]) -> CellResult:
    cell, episodes, seed = args
    return run_cell(cell, episodes=episodes, seed=seed)


def run(
    cells: Sequence[Cell],
    *,
    episodes: int,
    seed: int,
    workers: int,
    progress: bool = True,
    ray_address: str | None = None,
) -> list[CellResult]:
    """Every cell, in ``workers`` processes or on Ray, with a progress bar over the episodes.

    :param cells: the cells.
    :param episodes: episodes per cell.
    :param seed: the benchmark's seed.
    :param workers: processes (1: in this one), when not on Ray.
    :param progress: show the progress bar.
    :param ray_address: None, or where the cells run as Ray tasks
        (:func:`benchmarks.distributed.map_jobs`); the results are the same.
    """
    from tqdm.auto import tqdm

    jobs = [(cell, episodes, seed) for cell in cells]
    with tqdm(total=episodes * len(cells), unit="episode", disable=not progress, desc="benchmark") as bar:
        return map_jobs(
            _run,
            jobs,
            workers=workers,
            ray_address=ray_address,
            initializer=_worker_init,
            on_done=lambda index: bar.update(episodes),
        )


def _contrast(policies: Sequence[str], scenarios: Sequence[str], seed: int) -> Any:
    """The first episode, over the shipped PPO policies first, where the CBF gets stuck and the
    supervisor does not (:func:`benchmarks.cells.contrast_episode`)."""
    order = sorted(policies, key=lambda p: (not p.startswith("ppo"), list(POLICIES).index(p)))
    for scenario in scenarios:
        for policy in order:
            if policy in ("random", "adversarial"):
                continue  # they do not seek the goal: "stuck" says nothing of the shield
            found = contrast_episode(policy, scenario, seed=seed, tries=50)
            if found is not None:
                return found
    return None


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m benchmarks.compare``."""
    parser = command_parser("benchmarks.compare", __doc__)
    parser.add_argument(
        "--policies",
        nargs="+",
        choices=list(POLICIES),
        default=list(POLICIES),
        metavar="POLICY",
        help=f"nominal policies; any of {', '.join(POLICIES)}",
    )
    parser.add_argument(
        "--scenarios",
        nargs="+",
        choices=list(SCENARIO_NAMES),
        default=list(SCENARIO_NAMES),
        metavar="SCENARIO",
        help=f"scenarios; any of {', '.join(SCENARIO_NAMES)}",
    )
    parser.add_argument(
        "--scenario-file",
        action="append",
        default=[],
        metavar="SPEC",
        help="also run on your own layout: a JSON file (format: multigoal_env.scenario_file) or "
        "module:attribute; may be given more than once",
    )
    parser.add_argument(
        "--shields",
        nargs="+",
        choices=list(SHIELDS),
        default=list(SHIELDS),
        metavar="SHIELD",
        help=f"shields over the policies; any of {', '.join(SHIELDS)}",
    )
    # A positive integer, checked in main.
    parser.add_argument("--episodes", type=int, default=500, metavar="N", help="episodes per cell, positive")
    # Non-negative, checked by Cell (finite_float rejects nan and inf).
    parser.add_argument(
        "--disturbance",
        type=finite_float,
        nargs="+",
        default=list(DEFAULT_DISTURBANCES),
        metavar="D",
        help="uniform input disturbance bounds D >= 0: |d_v| <= D m/s, |d_ω| <= D rad/s (0: none)",
    )
    parser.add_argument("--seed", type=non_negative_int, default=0, metavar="S", help="the benchmark's seed")
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("results/compare"),
        metavar="DIR",
        help="directory of the table files and plots",
    )
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=min(2, os.cpu_count() or 1),
        metavar="W",
        help="worker processes (1: run in this one); with --ray, Ray's workers instead",
    )
    add_ray_argument(parser, what="the cells")
    parser.add_argument(
        "--plot-disturbance",
        type=finite_float,
        default=None,
        metavar="D",
        help="the level whose episodes trajectories.png draws (one of --disturbance); default the smallest",
    )
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    return parser


def main(argv: Sequence[str] | None = None) -> list[CellResult]:
    parser = build_parser()
    args = parser.parse_args(argv)
    check_ray_argument(parser, args.ray)
    if args.episodes < 1:
        parser.error(f"--episodes must be positive, got {args.episodes}")
    if args.plot_disturbance is not None and args.plot_disturbance not in args.disturbance:
        parser.error(
            f"argument --plot-disturbance: expected one of --disturbance {args.disturbance}, "
            f"got {args.plot_disturbance:g}"
        )
    sources: dict[str, Any] = {name: None for name in args.scenarios}
    for spec in args.scenario_file:
        try:
            name, source = load_scenario(spec)
        except ValueError as error:
            parser.error(f"argument --scenario-file: {error}")
        if name in sources:
            parser.error(
                f"argument --scenario-file: the scenario name {name!r} is taken; give the file another name"
            )
        sources[name] = source
    try:
        cells = [
            Cell(policy=p, shield=s, scenario=sc, disturbance=float(d), source=sources[sc])
            for sc, d, p, s in itertools.product(sources, args.disturbance, args.policies, args.shields)
        ]
    except ValueError as error:  # argparse has checked the choices: only a negative --disturbance is left
        parser.error(f"argument --disturbance: {error}")

    # The output set first: a bad or busy --out fails now, before the run.
    with output_set(parser, args.out, argv, known_names=OUTPUT_NAMES) as staging:
        start = time.perf_counter()
        results = run(
            cells,
            episodes=args.episodes,
            seed=args.seed,
            workers=args.workers,
            progress=not args.no_progress,
            ray_address=args.ray,
        )
        elapsed = time.perf_counter() - start

        print(markdown_table(results))
        print()
        config: dict[str, Any] = {
            "policies": args.policies,
            "scenarios": args.scenarios,
            "scenario_files": args.scenario_file,
            "shields": args.shields,
            "episodes": args.episodes,
            "disturbances": args.disturbance,
            "seed": args.seed,
            "workers": args.workers,
            "ray": args.ray,
            "elapsed_seconds": round(elapsed, 1),
        }
        written = [
            write_csv(staging / "results.csv", results),
            write_json(staging / "results.json", results, config),
        ]
        written.append(plot_failure_rates(staging / "failure_rates.png", results))  # every level
        disturbance = min(args.disturbance) if args.plot_disturbance is None else args.plot_disturbance
        if "paper" in args.scenarios:
            written.append(plot_trajectories(staging / "trajectories.png", results, disturbance=disturbance))
        written.append(plot_clearance(staging / "clearance.png", results))
        if "cbf" in args.shields:
            contrast = _contrast(args.policies, args.scenarios, args.seed)
            if contrast is None:
                print("no episode of the first 50 per policy and scenario where the CBF filter is stuck")
            else:
                print(
                    f"CBF stuck, supervisor at the goal: {contrast.policy} on {contrast.scenario}, "
                    f"reset(seed={contrast.seed})"
                )
                written.append(plot_contrast(staging / "cbf_stuck.png", contrast))
    print(
        f"{len(cells)} cells × {args.episodes} episodes in {elapsed:.0f} s; wrote "
        + ", ".join(str(args.out / p.name) for p in written)
    )
    return results


if __name__ == "__main__":
    exit_on_interrupt(main)
