"""A long supervised run on the vector environment: values stay finite, memory stays flat.

``python -m benchmarks.soak [--robots 1024] [--steps 1000] [--scenario clutter]``

steps ``robots`` robots under the batched supervisor for ``steps`` steps (10^6 robot-steps by
default) with the adversarial nominal policy (the one that keeps the supervisor busiest), autoreset
on, and reports the memory Python and NumPy hold (tracemalloc) at intervals, and whether any
observation or reward was not finite.
"""

from __future__ import annotations

import argparse
import gc
import time
import tracemalloc
from collections.abc import Sequence

import numpy as np

from agents import AdversarialPolicy
from agents.cli import command_parser, positive_int
from agents.output import exit_on_interrupt
from multigoal_env import MultigoalUnicycleVectorEnv
from wrappers import VectorSupervisorWrapper

__all__ = ["build_parser", "main", "soak"]


def soak(robots: int, steps: int, *, scenario: str = "clutter", marks: int = 10) -> dict[str, object]:
    """Run and measure; returns the memory marks [bytes], episode count and finiteness.

    :param robots: robots stepped side by side.
    :param steps: steps of the batch.
    :param scenario: the scenario name.
    :param marks: memory readings over the run.
    """
    env = VectorSupervisorWrapper(
        MultigoalUnicycleVectorEnv(robots, scenario=scenario, max_episode_steps=600)
    )
    obs, _ = env.reset(seed=0)
    policy = AdversarialPolicy()
    finite = True
    episodes = 0
    memory: list[int] = []
    every = max(1, steps // marks)
    tracemalloc.start()
    start = time.perf_counter()
    try:
        for k in range(steps):
            obs, rewards, terminated, truncated, _ = env.step(policy.predict(obs)[0])
            finite &= bool(np.all(np.isfinite(obs)) and np.all(np.isfinite(rewards)))
            episodes += int(np.count_nonzero(terminated | truncated))
            if (k + 1) % every == 0:
                # After a full collection, which also empties the interpreter's free lists (a
                # list of up to 2,000 freed tuples of each size is kept for reuse, and counts as
                # traced memory until then): what stays is what the run holds.
                gc.collect()
                memory.append(tracemalloc.get_traced_memory()[0])
    finally:
        tracemalloc.stop()
    return {
        "robot_steps": robots * steps,
        "episodes": episodes,
        "finite": finite,
        "memory": memory,
        "seconds": time.perf_counter() - start,
    }


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m benchmarks.soak``."""
    parser = command_parser("benchmarks.soak", __doc__)
    parser.add_argument(
        "--robots", type=positive_int, default=1024, metavar="N", help="robots stepped side by side"
    )
    parser.add_argument("--steps", type=positive_int, default=1000, metavar="K", help="steps of the batch")
    parser.add_argument("--scenario", choices=("paper", "clutter"), default="clutter", help="the scenario")
    return parser


def main(argv: Sequence[str] | None = None) -> dict[str, object]:
    args = build_parser().parse_args(argv)
    result = soak(args.robots, args.steps, scenario=args.scenario)
    memory = [m / 2**20 for m in result["memory"]]  # type: ignore[union-attr]
    print(
        f"{result['robot_steps']:,} supervised robot-steps ({result['episodes']:,} episodes) "
        f"in {result['seconds']:.1f} s; all finite: {result['finite']}"
    )
    print("traced memory [MiB] at each tenth: " + ", ".join(f"{m:.2f}" for m in memory))
    print(f"growth from the first mark to the last: {memory[-1] - memory[0]:+.3f} MiB")
    return result


if __name__ == "__main__":
    exit_on_interrupt(main)
