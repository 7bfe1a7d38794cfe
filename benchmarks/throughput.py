"""Steps per second: the single environment, the shields, and the native vector environment.

``python -m benchmarks.throughput [--rounds 5] [--quick] [--out results/throughput.json]
[--no-progress]``

prints, from one run, the steps per second of Gymnasium's ``Pendulum-v1`` (the reference: a
classic-control environment), ``MultigoalUnicycle-v0`` alone, under ``SupervisorWrapper`` and
under ``CBFSafetyFilter``, Gymnasium's ``SyncVectorEnv`` of 64 copies, the native vector
environment at N = 64, 1024 and 8192, and at 8192 under ``VectorCBFSafetyFilter`` and
``VectorSupervisorWrapper``; then the ratios the project targets, and the peak memory and the
minor page faults per step of the largest batch.
"""

from __future__ import annotations

import argparse
import platform
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import multigoal_env  # noqa: F401  (registers the ids)
from agents.cli import command_parser, positive_int
from agents.output import exit_on_interrupt, strict_json, write_text_atomically
from benchmarks.cells import CBF_SETTINGS
from benchmarks.reports import output_file
from benchmarks.timing import Case, Measurement, measure, page_faults, peak_memory
from wrappers import CBFSafetyFilter, SupervisorWrapper, VectorCBFSafetyFilter, VectorSupervisorWrapper

__all__ = ["TARGETS", "build_parser", "cases", "main", "ratios"]

ENV_ID = "MultigoalUnicycle-v0"

TARGETS = {
    "single env step time / Pendulum-v1's": ("<=", 1.0),
    "supervised single env step time / Pendulum-v1's": ("<=", 2.0),
    "native N=8192 steps/s / single env's": (">=", 100.0),
    "native N=8192 supervised steps/s / single env's": (">=", 50.0),
    "native N=8192 CBF-filtered steps/s / CBF-filtered single env's": (">=", 30.0),
}


def cases(*, scale: float = 1.0, sizes: Sequence[int] = (64, 1024, 8192)) -> list[Case]:
    """The cases of the table.

    :param scale: shrinks the step counts (tests use a small one).
    :param sizes: the batch sizes of the native vector environment.
    """

    def steps(n: int) -> int:
        return max(2, round(n * scale))

    largest = max(sizes)
    rows = [
        Case("Pendulum-v1", lambda: gym.make("Pendulum-v1"), steps(20_000)),
        Case(ENV_ID, lambda: gym.make(ENV_ID), steps(20_000)),
        Case(f"{ENV_ID} + SupervisorWrapper", lambda: SupervisorWrapper(gym.make(ENV_ID)), steps(10_000)),
        Case(
            f"{ENV_ID} + CBFSafetyFilter",
            lambda: CBFSafetyFilter(gym.make(ENV_ID), **CBF_SETTINGS),
            steps(10_000),
        ),
        Case(
            "SyncVectorEnv, N=64",
            lambda: gym.make_vec(ENV_ID, num_envs=64, vectorization_mode="sync"),
            steps(300),
        ),
    ]
    for n in sizes:
        rows.append(
            Case(f"native, N={n}", lambda n=n: gym.make_vec(ENV_ID, num_envs=n), steps(2_000_000 // n))
        )
    rows.append(
        Case(
            f"native + VectorCBFSafetyFilter, N={largest}",
            lambda: VectorCBFSafetyFilter(gym.make_vec(ENV_ID, num_envs=largest), **CBF_SETTINGS),
            steps(1_000_000 // largest),
        )
    )
    rows.append(
        Case(
            f"native + VectorSupervisorWrapper, N={largest}",
            lambda: VectorSupervisorWrapper(gym.make_vec(ENV_ID, num_envs=largest)),
            steps(1_000_000 // largest),
        )
    )
    return rows


def ratios(by_name: dict[str, Measurement], largest: int = 8192) -> dict[str, float]:
    """The ratios of :data:`TARGETS`, from the best rounds.

    :param by_name: the measurements, by case name.
    :param largest: the largest batch measured.
    """
    pendulum = by_name["Pendulum-v1"].best
    single = by_name[ENV_ID]
    return {
        "single env step time / Pendulum-v1's": single.best / pendulum,
        "supervised single env step time / Pendulum-v1's": by_name[f"{ENV_ID} + SupervisorWrapper"].best
        / pendulum,
        f"native N={largest} steps/s / single env's": by_name[f"native, N={largest}"].steps_per_second
        / single.steps_per_second,
        f"native N={largest} supervised steps/s / single env's": by_name[
            f"native + VectorSupervisorWrapper, N={largest}"
        ].steps_per_second
        / single.steps_per_second,
        f"native N={largest} CBF-filtered steps/s / CBF-filtered single env's": by_name[
            f"native + VectorCBFSafetyFilter, N={largest}"
        ].steps_per_second
        / by_name[f"{ENV_ID} + CBFSafetyFilter"].steps_per_second,
    }


def like_for_like(by_name: dict[str, Measurement], largest: int = 8192) -> float:
    """The batched supervisor's steps per second over the single supervised env's (no target:
    the target above compares with the bare single env, the stricter reading).

    :param by_name: the measurements, by case name.
    :param largest: the largest batch measured.
    """
    return (
        by_name[f"native + VectorSupervisorWrapper, N={largest}"].steps_per_second
        / by_name[f"{ENV_ID} + SupervisorWrapper"].steps_per_second
    )


def _format_table(measurements: list[Measurement]) -> str:
    single = next(m for m in measurements if m.name == ENV_ID).steps_per_second
    lines = [
        "| environment | robots | µs per step() | steps/s | × single env |",
        "|---|---:|---:|---:|---:|",
    ]
    for m in measurements:
        lines.append(
            f"| {m.name} | {m.batch} | {m.best * 1e6:,.1f} | {m.steps_per_second:,.0f} | "
            f"{m.steps_per_second / single:,.2f} |"
        )
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m benchmarks.throughput``."""
    parser = command_parser("benchmarks.throughput", __doc__)
    parser.add_argument(
        "--rounds",
        type=positive_int,
        default=5,
        metavar="N",
        help="interleaved rounds; each case scores its best",
    )
    parser.add_argument("--quick", action="store_true", help="a tenth of the steps (a smoke run)")
    parser.add_argument(
        "--out", type=Path, default=None, metavar="FILE", help="also write the results as JSON here"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    start = time.perf_counter()
    parser = build_parser()
    args = parser.parse_args(argv)
    # --out checked and locked first: a bad or busy one fails now, before the measurements.
    with output_file(parser, args.out):
        result = _measure(args)
        if args.out is not None:
            write_text_atomically(args.out, strict_json(result))
    if args.out is not None:
        print(f"wrote {args.out}")
    print(f"(wall time {time.perf_counter() - start:.0f} s)")
    return result


def _measure(args: argparse.Namespace) -> dict[str, Any]:
    """The measurements, their tables printed."""
    table = cases(scale=0.1 if args.quick else 1.0)
    measurements = measure(table, rounds=args.rounds, progress=not args.no_progress)
    by_name = {m.name: m for m in measurements}
    found = ratios(by_name)
    largest = table[-1]
    peak = peak_memory(Case(largest.name, largest.make, 20))
    faults = page_faults(Case(largest.name, largest.make, 100))

    print(_format_table(measurements))
    print()
    print("| ratio | measured | target | |")
    print("|---|---:|---:|---|")
    for (name, value), (op, bound) in zip(found.items(), TARGETS.values()):
        met = value <= bound if op == "<=" else value >= bound
        print(f"| {name} | {value:.2f} | {op} {bound:g} | {'met' if met else 'MISSED'} |")
    print(
        f"| native N=8192 supervised steps/s / supervised single env's | {like_for_like(by_name):.2f} | | |"
    )
    print()
    print(f"peak memory, {largest.name} (tracemalloc, build + 20 steps): {peak / 2**20:.1f} MiB")
    if faults is not None:
        print(f"minor page faults per step, {largest.name} (getrusage, 100 steps): {faults:.1f}")
    print(
        f"best of {args.rounds} interleaved rounds; {platform.processor() or platform.machine()}, "
        f"Python {platform.python_version()}, NumPy {np.__version__}"
    )

    result = {
        "measurements": [
            {
                "name": m.name,
                "batch": m.batch,
                "seconds_per_call": list(m.seconds_per_call),
                "steps_per_second": m.steps_per_second,
            }
            for m in measurements
        ],
        "ratios": found,
        "targets": {k: list(v) for k, v in TARGETS.items()},
        "peak_memory_bytes": peak,
        "page_faults_per_step": faults,
        "rounds": args.rounds,
    }
    return result


if __name__ == "__main__":
    exit_on_interrupt(main)
