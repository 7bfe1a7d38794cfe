"""Timing environments side by side: what ``python -m benchmarks.throughput`` prints.

Every case runs the same loop: random actions (drawn once, before timing), autoreset on episode
end. Cases are interleaved round by round, so that the machine's load falls on all of them alike,
and each is scored by its best round (as ``timeit`` does: the least disturbed measurement).
"""

from __future__ import annotations

import gc
import time
import tracemalloc
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym

__all__ = ["Case", "Measurement", "measure", "page_faults", "peak_memory"]


@dataclass(frozen=True)
class Case:
    """One environment to time.

    :param name: the row label.
    :param make: builds the environment (single ``gym.Env`` or ``gym.vector.VectorEnv``).
    :param steps: ``step`` calls per round.
    """

    name: str
    make: Callable[[], Any]
    steps: int


@dataclass(frozen=True)
class Measurement:
    """The rounds of one case: seconds per ``step`` call, and robots per call.

    :param name: the case's name.
    :param batch: robots per ``step`` call.
    :param seconds_per_call: each round's mean time of a call [s].
    """

    name: str
    batch: int
    seconds_per_call: tuple[float, ...]

    @property
    def best(self) -> float:
        return min(self.seconds_per_call)

    @property
    def steps_per_second(self) -> float:
        """Environment steps (robots × calls) per second, in the best round."""
        return self.batch / self.best


class _Runner:
    def __init__(self, case: Case, seed: int) -> None:
        self.case = case
        self.env = case.make()
        self.vector = isinstance(self.env, gym.vector.VectorEnv)
        self.batch = self.env.num_envs if self.vector else 1
        space = self.env.action_space
        space.seed(seed)
        self.actions = [space.sample() for _ in range(min(case.steps, 256))]
        self.env.reset(seed=seed)

    def run(self, steps: int) -> float:
        env, actions, vector = self.env, self.actions, self.vector
        n = len(actions)
        start = time.perf_counter()
        for k in range(steps):
            _, _, terminated, truncated, _ = env.step(actions[k % n])
            if not vector and (terminated or truncated):
                env.reset()
        return (time.perf_counter() - start) / steps


def measure(
    cases: list[Case], *, rounds: int = 5, seed: int = 0, warmup: int = 20, progress: bool = False
) -> list[Measurement]:
    """Time every case over ``rounds`` interleaved rounds.

    :param cases: the environments to time.
    :param rounds: the rounds; each case is scored by its best.
    :param seed: the seed of the resets and of the random actions.
    :param warmup: untimed steps of every case before the first round.
    :param progress: show a progress bar over the rounds' runs (tqdm, as SB3's), on stderr; it is
        updated between the timed runs, never within one.
    """
    from tqdm.auto import tqdm

    runners = [_Runner(case, seed) for case in cases]
    for runner in runners:
        runner.run(warmup)
    times: list[list[float]] = [[] for _ in runners]
    with tqdm(total=rounds * len(runners), unit="run", disable=not progress, desc="timing") as bar:
        for _ in range(rounds):
            for runner, record in zip(runners, times):
                gc.collect()
                record.append(runner.run(runner.case.steps))
                bar.update()
    for runner in runners:
        runner.env.close()
    return [
        Measurement(runner.case.name, runner.batch, tuple(record)) for runner, record in zip(runners, times)
    ]


def peak_memory(case: Case, *, seed: int = 0) -> int:
    """Peak bytes allocated (Python and NumPy, by ``tracemalloc``) while building and stepping
    ``case``'s environment for ``case.steps`` calls.

    :param case: the environment.
    :param seed: the seed of the reset and of the random actions.
    """
    gc.collect()
    tracemalloc.start()
    try:
        runner = _Runner(case, seed)
        runner.run(case.steps)
        runner.env.close()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return peak


def page_faults(case: Case, *, seed: int = 0, warmup: int = 20) -> float | None:
    """Minor page faults per ``step`` call while stepping ``case``'s environment for
    ``case.steps`` calls, after ``warmup`` untimed ones (``resource.getrusage``; None where the
    platform has no ``resource`` module).

    A fault is the kernel mapping in a page of memory the process touches for the first time: a
    large array allocated afresh on every step and given back to the system on every free costs
    one per page (4 kB, or 2 MiB where the kernel hands out huge pages; :mod:`multigoal_env.buffers`).

    :param case: the environment.
    :param seed: the seed of the reset and of the random actions.
    :param warmup: untimed steps first.
    """
    try:
        import resource
    except ImportError:  # not POSIX
        return None
    runner = _Runner(case, seed)
    runner.run(warmup)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    runner.run(case.steps)
    after = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    runner.env.close()
    return (after - before) / case.steps
