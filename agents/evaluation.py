"""Evaluating a policy: episodes run, safety counted, rates with confidence intervals.

:func:`evaluate` runs a batch of episodes at once on the native vector environment (under the
batched supervisor when asked), episode ``k`` starting from the state the single environment draws
for ``reset(seed=seed + k)``: every policy meets the same starts, layouts and (since the
disturbance is drawn for every robot at every step, whatever it does) the same disturbance
sequence. :func:`record_episode` runs one episode on any single environment and keeps its
trajectory, for figures. The metrics are defined once, in :class:`EpisodeStats` and
:func:`summarize`.

Held-out seeds start at :data:`EVALUATION_SEED`, far from the seeds training uses
(``seed + i`` for the ``i``-th training environment, a handful of small integers).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

from multigoal_env.disturbance import Disturbance
from multigoal_env.scenario import ScenarioSource
from multigoal_env.vector_env import MultigoalUnicycleVectorEnv

__all__ = [
    "EVALUATION_SEED",
    "EpisodeAccumulator",
    "EpisodeStats",
    "Evaluation",
    "Policy",
    "Rate",
    "Summary",
    "Trajectory",
    "evaluate",
    "record_episode",
    "summarize",
    "wilson_interval",
]

EVALUATION_SEED = 1_000_000
"""First seed of held-out episodes (benchmarks and the evaluation of trained models)."""


class Policy(Protocol):
    """Anything with Stable-Baselines3's ``predict``: SB3 models and this project's policies."""

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]: ...


# ----------------------------------------------------------------------------------------------
# Metrics


def wilson_interval(successes: int, trials: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (95 % for ``z = 1.96``).

    >>> [round(b, 4) for b in wilson_interval(0, 100)]
    [0.0, 0.037]
    """
    if trials == 0:
        return 0.0, 1.0
    p = successes / trials
    denominator = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(p * (1.0 - p) / trials + z * z / (4 * trials * trials)) / denominator
    # The interval contains p; at p = 0 or 1 rounding could leave it a hair off.
    return max(0.0, min(p, centre - half)), min(1.0, max(p, centre + half))


@dataclass(frozen=True)
class Rate:
    """``k`` of ``n`` episodes, with its Wilson 95 % interval."""

    k: int
    n: int

    @property
    def value(self) -> float:
        return self.k / self.n if self.n else math.nan

    @property
    def interval(self) -> tuple[float, float]:
        return wilson_interval(self.k, self.n)

    def __str__(self) -> str:
        low, high = self.interval
        return f"{self.value:.3f} [{low:.3f}, {high:.3f}]"


@dataclass(frozen=True)
class EpisodeStats:
    """Per-episode measurements, one entry per episode (arrays of one length).

    :param seeds: the seed whose reset started the episode.
    :param success: the goal was reached (``y1 <= goal_tolerance``) before the time limit.
    :param violating_steps: steps that ended inside a safety distance (cost 1).
    :param max_depth: largest violation depth ``max_i (ρ_i - |p - c_i|)``, 0 without one [m].
    :param min_clearance: smallest ``min_i |p - c_i| - ρ_i`` over the episode, start included [m].
    :param cost: sum of the safety cost (= ``violating_steps``; kept as the environment sums it).
    :param steps: steps taken.
    :param time_to_goal: time at which the goal was reached, NaN if it was not [s].
    :param path_length: distance travelled [m].
    :param overridden_steps: steps in which the supervisor's safe controller acted.
    :param switches: supervisor switches.
    :param final_distance: ``y1`` at the end [m].
    """

    seeds: np.ndarray
    success: np.ndarray
    violating_steps: np.ndarray
    max_depth: np.ndarray
    min_clearance: np.ndarray
    cost: np.ndarray
    steps: np.ndarray
    time_to_goal: np.ndarray
    path_length: np.ndarray
    overridden_steps: np.ndarray
    switches: np.ndarray
    final_distance: np.ndarray

    def __len__(self) -> int:
        return len(self.seeds)

    @classmethod
    def concatenate(cls, parts: list[EpisodeStats]) -> EpisodeStats:
        names = cls.__dataclass_fields__
        return cls(**{name: np.concatenate([getattr(p, name) for p in parts]) for name in names})


@dataclass(frozen=True)
class Summary:
    """The metrics of a set of episodes (the benchmark's columns; definitions in the README)."""

    episodes: int
    success: Rate
    failure: Rate
    """Episodes with at least one violating step (safe-control-gym's failure rate)."""
    violating_steps_per_episode: float
    max_violation_depth: float
    min_clearance: float
    mean_cost: float
    time_to_goal: float
    """Mean over the successful episodes [s]; NaN when none succeeded."""
    path_length: float
    overridden_share: float
    """Overridden steps over all steps."""
    switches_per_episode: float
    final_distance: float

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"episodes": self.episodes}
        for name in ("success", "failure"):
            rate: Rate = getattr(self, name)
            low, high = rate.interval
            out[f"{name}_rate"] = rate.value
            out[f"{name}_low"] = low
            out[f"{name}_high"] = high
        for name in (
            "violating_steps_per_episode", "max_violation_depth", "min_clearance", "mean_cost",
            "time_to_goal", "path_length", "overridden_share", "switches_per_episode", "final_distance",
        ):  # fmt: skip
            out[name] = getattr(self, name)
        return out


def summarize(stats: EpisodeStats) -> Summary:
    """Every metric of :class:`Summary` from per-episode stats."""
    n = len(stats)
    succeeded = stats.time_to_goal[stats.success]
    steps = int(stats.steps.sum())
    return Summary(
        episodes=n,
        success=Rate(int(stats.success.sum()), n),
        failure=Rate(int((stats.violating_steps > 0).sum()), n),
        violating_steps_per_episode=float(stats.violating_steps.mean()) if n else math.nan,
        max_violation_depth=float(stats.max_depth.max()) if n else math.nan,
        min_clearance=float(stats.min_clearance.min()) if n else math.nan,
        mean_cost=float(stats.cost.mean()) if n else math.nan,
        time_to_goal=float(succeeded.mean()) if len(succeeded) else math.nan,
        path_length=float(stats.path_length.mean()) if n else math.nan,
        overridden_share=float(stats.overridden_steps.sum() / steps) if steps else 0.0,
        switches_per_episode=float(stats.switches.mean()) if n else math.nan,
        final_distance=float(stats.final_distance.mean()) if n else math.nan,
    )


# ----------------------------------------------------------------------------------------------
# Batched evaluation


@dataclass(frozen=True)
class Evaluation:
    """What :func:`evaluate` returns."""

    stats: EpisodeStats
    summary: Summary
    paths: list[np.ndarray] = field(default_factory=list)
    """Positions ``(steps + 1, 2)`` of the first ``record`` episodes."""
    modes: list[np.ndarray] = field(default_factory=list)
    """Supervisor modes ``(steps,)`` of the same episodes (1 throughout without supervisor)."""


def evaluate(
    policy: Policy,
    *,
    scenario: str | ScenarioSource = "paper",
    episodes: int = 100,
    seed: int = EVALUATION_SEED,
    supervised: bool = False,
    trigger: str = "predictive",
    dwell_time: float | None = None,
    disturbance: Disturbance | None = None,
    max_episode_steps: int = 600,
    batch_size: int = 1024,
    record: int = 0,
    env_kwargs: dict[str, Any] | None = None,
) -> Evaluation:
    """Run ``episodes`` episodes of ``policy``, ``batch_size`` at a time, and measure them.

    Episode ``k`` is the single environment's ``reset(seed=seed + k)``. ``env_kwargs`` go to the
    environment (``dt``, reward weights, ...).
    """
    from wrappers.vector_supervisor import VectorSupervisorWrapper

    if episodes < 1:
        raise ValueError(f"Expected `episodes` to be positive, actually: {episodes!r}")
    if batch_size < 1:
        raise ValueError(f"Expected `batch_size` to be positive, actually: {batch_size!r}")
    parts, paths, modes = [], [], []
    for first in range(0, episodes, batch_size):
        n = min(batch_size, episodes - first)
        env: Any = MultigoalUnicycleVectorEnv(
            n, scenario=scenario, disturbance=disturbance, max_episode_steps=max_episode_steps,
            autoreset_mode=AutoresetMode.DISABLED, **(env_kwargs or {}),
        )  # fmt: skip
        if supervised:
            env = VectorSupervisorWrapper(env, dwell_time=dwell_time, trigger=trigger)
        keep = max(0, min(record - first, n))
        stats, batch_paths, batch_modes = _run_batch(env, policy, seed + first, keep)
        parts.append(stats)
        paths += batch_paths
        modes += batch_modes
        env.close()
    stats = EpisodeStats.concatenate(parts)
    return Evaluation(stats=stats, summary=summarize(stats), paths=paths, modes=modes)


class EpisodeAccumulator:
    """Builds :class:`EpisodeStats` step by step, for ``n`` episodes run side by side.

    :meth:`start` takes the reset (its ``info`` and positions); each :meth:`add` takes one step's
    ``info`` (arrays, as a vector environment gives them), the positions after the step, and the
    episodes' end flags. An episode's steps after its end are ignored.
    """

    def __init__(self, seeds: np.ndarray) -> None:
        self.seeds = np.asarray(seeds)
        n = len(self.seeds)
        self.active = np.ones(n, dtype=bool)
        self.success = np.zeros(n, dtype=bool)
        self.violating = np.zeros(n, dtype=np.int64)
        self.overridden = np.zeros(n, dtype=np.int64)
        self.switches = np.zeros(n, dtype=np.int64)
        self.steps = np.zeros(n, dtype=np.int64)
        self.depth = np.zeros(n)
        self.clearance = np.full(n, np.inf)
        self.cost = np.zeros(n)
        self.length = np.zeros(n)
        self.time_to_goal = np.full(n, math.nan)
        self.final = np.full(n, math.nan)
        self._positions = np.zeros((n, 2))

    def start(self, info: dict[str, Any], positions: np.ndarray) -> None:
        self.clearance = np.asarray(info["clearance"], dtype=float).copy()
        self.final = np.asarray(info["y1"], dtype=float).copy()
        self._positions = np.array(positions, dtype=float)

    def add(self, info: dict[str, Any], positions: np.ndarray, terminated: Any, truncated: Any) -> None:
        active = self.active
        positions = np.asarray(positions, dtype=float)
        moved = np.hypot(*(positions - self._positions).T)
        self._positions = positions.copy()
        cost = np.asarray(info["cost"], dtype=float)
        self.violating += (cost > 0) & active
        self.depth = np.maximum(self.depth, np.where(active, info["violation_depth"], 0.0))
        self.clearance = np.minimum(self.clearance, np.where(active, info["clearance"], np.inf))
        self.cost += np.where(active, cost, 0.0)
        self.length += np.where(active, moved, 0.0)
        if "overridden" in info:
            self.overridden += np.asarray(info["overridden"], dtype=bool) & active
            self.switches += np.where(active, info["switches"], 0)
        self.steps += active
        done = (np.asarray(terminated) | np.asarray(truncated)) & active
        reached = done & np.asarray(info["is_success"], dtype=bool)
        self.success |= reached
        self.time_to_goal = np.where(reached, info["time"], self.time_to_goal)
        self.final = np.where(done, info["y1"], self.final)
        self.active = active & ~done

    def finish(self) -> EpisodeStats:
        return EpisodeStats(
            seeds=self.seeds, success=self.success, violating_steps=self.violating,
            max_depth=self.depth, min_clearance=self.clearance, cost=self.cost, steps=self.steps,
            time_to_goal=self.time_to_goal, path_length=self.length,
            overridden_steps=self.overridden, switches=self.switches, final_distance=self.final,
        )  # fmt: skip


def _run_batch(env: Any, policy: Policy, seed: int, keep: int) -> tuple[EpisodeStats, list, list]:
    base: MultigoalUnicycleVectorEnv = env.unwrapped
    n = base.num_envs
    obs, info = env.reset(seed=seed)
    tally = EpisodeAccumulator(np.arange(seed, seed + n))
    tally.start(info, base.states[:, :2])
    trail = [base.states[:keep, :2].copy()]
    trail_modes = []
    episode_start = np.ones(n, dtype=bool)
    while tally.active.any():
        actions, _ = policy.predict(obs, episode_start=episode_start, deterministic=True)
        episode_start = np.zeros(n, dtype=bool)
        obs, _, terminated, truncated, info = env.step(actions)
        tally.add(info, base.states[:, :2], terminated, truncated)
        if keep:
            trail.append(base.states[:keep, :2].copy())
            trail_modes.append(np.asarray(info.get("supervisor_mode", np.ones(n, dtype=int)))[:keep].copy())
    stats = tally.finish()
    paths = [np.array([p[i] for p in trail[: stats.steps[i] + 1]]) for i in range(keep)]
    modes = [np.array([m[i] for m in trail_modes[: stats.steps[i]]], dtype=np.int8) for i in range(keep)]
    return stats, paths, modes


# ----------------------------------------------------------------------------------------------
# One episode, recorded


@dataclass(frozen=True)
class Trajectory:
    """One episode, sampled at the decision instants ``t_k = k dt`` (``k = 0 .. n``).

    ``states``, ``y1``, ``y2`` and ``clearance`` have ``n + 1`` rows (the reset included);
    ``mode``, ``switches``, ``overridden``, ``rewards`` and ``costs`` have ``n`` (one per step:
    the mode that acted over ``[t_k, t_{k+1})`` and the switches decided at ``t_k``; 1 and 0
    without a supervisor).
    """

    times: np.ndarray
    states: np.ndarray
    y1: np.ndarray
    y2: np.ndarray
    clearance: np.ndarray
    mode: np.ndarray
    switches: np.ndarray
    overridden: np.ndarray
    rewards: np.ndarray
    costs: np.ndarray
    terminated: bool
    truncated: bool
    success: bool

    @property
    def steps(self) -> int:
        return len(self.rewards)

    def activations(self) -> list[tuple[int, int]]:
        """``(first, last)`` step indices of each stretch of mode 2 (an activation of the safe
        controller: entered from mode 1, at the reset, or by a release and re-switch at once)."""
        stretches: list[tuple[int, int]] = []
        for k, mode in enumerate(self.mode):
            if mode != 2:
                continue
            if k == 0 or self.mode[k - 1] != 2 or self.switches[k] == 2:
                stretches.append((k, k))
            else:
                stretches[-1] = (stretches[-1][0], k)
        return stretches


def record_episode(
    env: gym.Env,
    policy: Policy,
    *,
    seed: int | None = None,
    options: dict[str, Any] | None = None,
    max_steps: int | None = None,
) -> Trajectory:
    """Run ``policy`` on ``env`` (a single environment, wrapped or not) for one episode.

    The episode ends when the environment terminates or truncates, or after ``max_steps``.
    """
    base = env.unwrapped
    obs, info = env.reset(seed=seed, options=options)
    states, y1, y2, clearance = [base.state], [info["y1"]], [info["y2"]], [info["clearance"]]
    modes, switches, overridden, rewards, costs = [], [], [], [], []
    terminated = truncated = False
    episode_start = True
    while not (terminated or truncated) and (max_steps is None or len(rewards) < max_steps):
        action, _ = policy.predict(obs, episode_start=np.array([episode_start]), deterministic=True)
        episode_start = False
        obs, reward, terminated, truncated, info = env.step(action)
        states.append(base.state)
        y1.append(info["y1"])
        y2.append(info["y2"])
        clearance.append(info["clearance"])
        modes.append(info.get("supervisor_mode", 1))
        switches.append(info.get("switches", 0))
        overridden.append(info.get("overridden", False))
        rewards.append(float(reward))
        costs.append(info["cost"])
    return Trajectory(
        times=np.arange(len(states)) * base.dt,
        states=np.array(states),
        y1=np.array(y1),
        y2=np.array(y2),
        clearance=np.array(clearance),
        mode=np.array(modes, dtype=np.int8),
        switches=np.array(switches, dtype=np.int8),
        overridden=np.array(overridden, dtype=bool),
        rewards=np.array(rewards),
        costs=np.array(costs),
        terminated=bool(terminated),
        truncated=bool(truncated),
        success=bool(info["is_success"]),
    )
