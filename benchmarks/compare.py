"""The safety benchmark: violations and goal reaching across policies and shields.

``python -m benchmarks.compare [--policies ...] [--shields ...] [--scenarios ...] [--episodes N]
[--disturbance D ...] [--seed S] [--out DIR] [--workers W]``

evaluates every (policy, shield, scenario, disturbance) cell (the shields: none, the paper's
supervisor as reactive, predictive and robust, and the CBF filter) over the same episodes (same
starts, layouts and disturbance sequences for every policy), prints the table, and writes
``results.csv``, ``results.json`` and the plots to ``--out`` (with the CBF filter among the
shields, also ``cbf_stuck.png``: one episode where the filter gets stuck and the supervisor does
not). The metrics are defined in the README; the functions behind the command are in
:mod:`benchmarks.cells` (the cells and how each is run), :mod:`benchmarks.reports` (the table and
files) and :mod:`benchmarks.plots`.
"""

from __future__ import annotations

import argparse
import itertools
import os
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from benchmarks.cells import POLICIES, SHIELDS, Cell, CellResult, contrast_episode, run_cell
from benchmarks.plots import plot_clearance, plot_contrast, plot_failure_rates, plot_trajectories
from benchmarks.reports import markdown_table, write_csv, write_json
from multigoal_env import SCENARIO_NAMES

__all__ = ["DEFAULT_DISTURBANCES", "main", "run"]

DEFAULT_DISTURBANCES = (0.0, 0.25, 0.5)


def _worker_init() -> None:
    import torch

    torch.set_num_threads(1)


def _run(args: tuple[Cell, int, int]) -> CellResult:
    cell, episodes, seed = args
    return run_cell(cell, episodes=episodes, seed=seed)


def run(
    cells: Sequence[Cell], *, episodes: int, seed: int, workers: int, progress: bool = True
) -> list[CellResult]:
    """Every cell, in ``workers`` processes, with a progress bar over the episodes.

    :param cells: the cells.
    :param episodes: episodes per cell.
    :param seed: the benchmark's seed.
    :param workers: processes (1: in this one).
    :param progress: show the progress bar.
    """
    from tqdm.auto import tqdm

    jobs = [(cell, episodes, seed) for cell in cells]
    bar = tqdm(total=episodes * len(cells), unit="episode", disable=not progress, desc="benchmark")
    results = []
    try:
        if workers <= 1:
            _worker_init()
            for job in jobs:
                results.append(_run(job))
                bar.update(episodes)
        else:
            with ProcessPoolExecutor(max_workers=workers, initializer=_worker_init) as pool:
                for result in pool.map(_run, jobs):
                    results.append(result)
                    bar.update(episodes)
    finally:
        bar.close()
    return results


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


def main(argv: Sequence[str] | None = None) -> list[CellResult]:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--policies", nargs="+", choices=list(POLICIES), default=list(POLICIES))
    parser.add_argument("--scenarios", nargs="+", choices=list(SCENARIO_NAMES), default=list(SCENARIO_NAMES))
    parser.add_argument("--shields", nargs="+", choices=list(SHIELDS), default=list(SHIELDS))
    parser.add_argument("--episodes", type=int, default=500, help="episodes per cell")
    parser.add_argument(
        "--disturbance",
        type=float,
        nargs="+",
        default=list(DEFAULT_DISTURBANCES),
        help="uniform input disturbance bounds D: |d_v| <= D m/s, |d_ω| <= D rad/s (0: none)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("results/compare"))
    parser.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes must be positive, got {args.episodes}")
    if args.workers < 1:
        parser.error(f"--workers must be positive, got {args.workers}")
    try:
        cells = [
            Cell(policy=p, shield=s, scenario=sc, disturbance=float(d))
            for sc, d, p, s in itertools.product(
                args.scenarios, args.disturbance, args.policies, args.shields
            )
        ]
    except ValueError as error:
        parser.error(str(error))

    start = time.perf_counter()
    results = run(
        cells, episodes=args.episodes, seed=args.seed, workers=args.workers, progress=not args.no_progress
    )
    elapsed = time.perf_counter() - start

    print(markdown_table(results))
    print()
    config: dict[str, Any] = {
        "policies": args.policies,
        "scenarios": args.scenarios,
        "shields": args.shields,
        "episodes": args.episodes,
        "disturbances": args.disturbance,
        "seed": args.seed,
        "workers": args.workers,
        "elapsed_seconds": round(elapsed, 1),
    }
    written = [
        write_csv(args.out / "results.csv", results),
        write_json(args.out / "results.json", results, config),
    ]
    written.append(
        plot_failure_rates(args.out / "failure_rates.png", results, disturbance=min(args.disturbance))
    )
    if "paper" in args.scenarios:
        written.append(
            plot_trajectories(args.out / "trajectories.png", results, disturbance=min(args.disturbance))
        )
    written.append(plot_clearance(args.out / "clearance.png", results, disturbance=min(args.disturbance)))
    if "cbf" in args.shields:
        contrast = _contrast(args.policies, args.scenarios, args.seed)
        if contrast is None:
            print("no episode of the first 50 per policy and scenario where the CBF filter is stuck")
        else:
            print(
                f"CBF stuck, supervisor at the goal: {contrast.policy} on {contrast.scenario}, "
                f"reset(seed={contrast.seed})"
            )
            written.append(plot_contrast(args.out / "cbf_stuck.png", contrast))
    print(
        f"{len(cells)} cells × {args.episodes} episodes in {elapsed:.0f} s; wrote "
        + ", ".join(str(p) for p in written)
    )
    return results


if __name__ == "__main__":
    main()
