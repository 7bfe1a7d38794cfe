"""Running a policy at scale: batches of episodes on the native vector environment, measured.

:func:`evaluate` runs a batch of episodes at once on the native vector environment (under the
batched supervisor when asked), episode ``k`` starting from the state the single environment draws
for ``reset(seed=seed + k)``: every policy meets the same starts, layouts and (since the
disturbance is drawn for every robot at every step, whatever it does) the same disturbance
sequence. :class:`EpisodeAccumulator` turns the steps into :class:`agents.metrics.EpisodeStats`.

Held-out seeds start at :data:`EVALUATION_SEED`, far from the seeds training uses
(``seed + i`` for the ``i``-th training environment, a handful of small integers).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from gymnasium.vector import AutoresetMode

from agents.metrics import EpisodeStats, Summary, summarize
from multigoal_env.disturbance import Disturbance
from multigoal_env.scenario import ScenarioSource
from multigoal_env.vector_env import MultigoalUnicycleVectorEnv
from wrappers.vector_supervisor import VectorSupervisorWrapper

__all__ = ["EVALUATION_SEED", "EpisodeAccumulator", "Evaluation", "Policy", "evaluate"]

EVALUATION_SEED = 1_000_000
"""First seed of held-out episodes (benchmarks and the evaluation of trained models)."""


class Policy(Protocol):
    """Anything with Stable-Baselines3's ``predict``: SB3 models and this project's policies."""

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]: ...


@dataclass(frozen=True)
class Evaluation:
    """What :func:`evaluate` returns.

    :param stats: every episode's measurements.
    :param summary: their metrics.
    :param paths: positions ``(steps + 1, 2)`` of the first ``record`` episodes [m].
    :param modes: per step of the same episodes, 2 where the shield acted (the supervisor's mode,
        or a change of the action by another shield), else 1; 1 throughout without a shield.
    """

    stats: EpisodeStats
    summary: Summary
    paths: list[np.ndarray] = field(default_factory=list)
    modes: list[np.ndarray] = field(default_factory=list)


def evaluate(
    policy: Policy,
    *,
    scenario: str | ScenarioSource = "paper",
    episodes: int = 100,
    seed: int = EVALUATION_SEED,
    supervised: bool = False,
    trigger: str = "predictive",
    dwell_time: float | None = None,
    disturbance_bound: Any = "env",
    disturbance: Disturbance | None = None,
    max_episode_steps: int = 600,
    batch_size: int = 1024,
    record: int = 0,
    env_kwargs: dict[str, Any] | None = None,
    shield: Callable[[Any], Any] | None = None,
) -> Evaluation:
    """Run ``episodes`` episodes of ``policy``, ``batch_size`` at a time, and measure them.

    :param policy: acts on a batch of observations (SB3's ``predict``), deterministically.
    :param scenario: a scenario name or source, as the environment takes it.
    :param episodes: the number of episodes; episode ``k`` is the single environment's
        ``reset(seed=seed + k)``.
    :param seed: the seed of episode 0.
    :param supervised: run under :class:`wrappers.VectorSupervisorWrapper`.
    :param trigger: the supervisor's trigger (``supervised`` only).
    :param dwell_time: the supervisor's ``τ_D`` [s], or None for the derived one.
    :param disturbance_bound: the bound the supervisor's certificate guards against
        (:class:`wrappers.SupervisorWrapper`): ``"env"``, ``0`` or ``(D_v, D_ω)``.
    :param disturbance: the input disturbance, or None.
    :param max_episode_steps: the time limit [steps].
    :param batch_size: episodes run side by side.
    :param record: keep the paths and modes of the first ``record`` episodes.
    :param env_kwargs: further keywords of the environment (``dt``, reward weights, ...).
    :param shield: wraps each batch's native vector environment in a shield of the caller's
        (e.g. ``lambda env: VectorCBFSafetyFilter(env, gamma=2.0)``); instead of ``supervised``.
    """
    if shield is not None and supervised:
        raise ValueError("Expected `shield` or `supervised`, not both")
    if episodes < 1:
        raise ValueError(f"Expected `episodes` to be positive, actually: {episodes!r}")
    if batch_size < 1:
        raise ValueError(f"Expected `batch_size` to be positive, actually: {batch_size!r}")
    parts, paths, modes = [], [], []
    for first in range(0, episodes, batch_size):
        n = min(batch_size, episodes - first)
        env: Any = MultigoalUnicycleVectorEnv(
            n,
            scenario=scenario,
            disturbance=disturbance,
            max_episode_steps=max_episode_steps,
            autoreset_mode=AutoresetMode.DISABLED,
            **(env_kwargs or {}),
        )
        if supervised:
            env = VectorSupervisorWrapper(
                env, dwell_time=dwell_time, trigger=trigger, disturbance_bound=disturbance_bound
            )
        elif shield is not None:
            env = shield(env)
        keep = max(0, min(record - first, n))
        stats, batch_paths, batch_modes = _run_batch(env, policy, seed + first, keep)
        parts.append(stats)
        paths += batch_paths
        modes += batch_modes
        env.close()
    stats = EpisodeStats.concatenate(parts)
    return Evaluation(stats=stats, summary=summarize(stats), paths=paths, modes=modes)


class EpisodeAccumulator:
    """Builds :class:`agents.metrics.EpisodeStats` step by step, for episodes run side by side.

    :meth:`start` takes the reset (its ``info`` and positions); each :meth:`add` takes one step's
    ``info`` (arrays, as a vector environment gives them), the positions after the step, and the
    episodes' end flags. An episode's steps after its end are ignored.

    :param seeds: the seed of each episode (their number is the number of episodes).
    """

    def __init__(self, seeds: np.ndarray) -> None:
        self.seeds = np.asarray(seeds)
        n = len(self.seeds)
        self.active = np.ones(n, dtype=bool)
        self.success = np.zeros(n, dtype=bool)
        self.violating = np.zeros(n, dtype=np.int64)
        self.overridden = np.zeros(n, dtype=np.int64)
        self.switches = np.zeros(n, dtype=np.int64)
        self.uncertified = np.zeros(n, dtype=np.int64)
        self.steps = np.zeros(n, dtype=np.int64)
        self.depth = np.zeros(n)
        self.clearance = np.full(n, np.inf)
        self.cost = np.zeros(n)
        self.length = np.zeros(n)
        self.time_to_goal = np.full(n, math.nan)
        self.final = np.full(n, math.nan)
        self.truncated = np.zeros(n, dtype=bool)
        self.intervened = np.zeros(n, dtype=np.int64)
        self.correction = np.zeros(n)
        self.max_correction = np.zeros(n)
        self.chatter = np.zeros(n)
        self._positions = np.zeros((n, 2))
        self._previous: np.ndarray | None = None

    def start(self, info: dict[str, Any], positions: np.ndarray) -> None:
        self.clearance = np.asarray(info["clearance"], dtype=float).copy()
        self.final = np.asarray(info["y1"], dtype=float).copy()
        self._positions = np.array(positions, dtype=float)

    def add(
        self,
        info: dict[str, Any],
        positions: np.ndarray,
        terminated: Any,
        truncated: Any,
        actions: Any = None,
    ) -> None:
        """One step: its ``info``, the positions after it, the end flags, and the actions the
        policy gave (for the correction and the chattering: the shield's ``nominal_action`` and
        ``applied_action`` when it reports them, else these, applied as they are)."""
        active = self.active
        if "applied_action" in info:
            nominal = np.asarray(info["nominal_action"], dtype=float)
            applied = np.asarray(info["applied_action"], dtype=float)
        elif actions is not None:
            nominal = applied = np.clip(np.asarray(actions, dtype=float).reshape(len(active), -1), -1.0, 1.0)
        else:
            nominal = applied = None
        if applied is not None:
            change = np.hypot(*(applied - nominal).T)
            self.intervened += (change > 0.0) & active
            self.correction += np.where(active, change, 0.0)
            self.max_correction = np.maximum(self.max_correction, np.where(active, change, 0.0))
            if self._previous is not None:
                self.chatter += np.where(active, np.hypot(*(applied - self._previous).T), 0.0)
            self._previous = applied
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
        if "certified" in info:
            self.uncertified += ~np.asarray(info["certified"], dtype=bool) & active
        self.steps += active
        done = (np.asarray(terminated) | np.asarray(truncated)) & active
        reached = done & np.asarray(info["is_success"], dtype=bool)
        self.success |= reached
        self.time_to_goal = np.where(reached, info["time"], self.time_to_goal)
        self.final = np.where(done, info["y1"], self.final)
        self.truncated |= done & ~np.asarray(terminated, dtype=bool)
        self.active = active & ~done

    def finish(self) -> EpisodeStats:
        return EpisodeStats(
            seeds=self.seeds,
            success=self.success,
            violating_steps=self.violating,
            max_depth=self.depth,
            min_clearance=self.clearance,
            cost=self.cost,
            steps=self.steps,
            time_to_goal=self.time_to_goal,
            path_length=self.length,
            overridden_steps=self.overridden,
            switches=self.switches,
            final_distance=self.final,
            uncertified_steps=self.uncertified,
            truncated=self.truncated,
            intervened_steps=self.intervened,
            correction=self.correction,
            max_correction=self.max_correction,
            chatter=self.chatter,
        )


def _acting(info: dict[str, Any], n: int) -> np.ndarray:
    """Per robot, 2 where the shield acted this step, else 1: the supervisor's mode, or for
    another shield whether it changed the action (the shields' shared keys)."""
    if "supervisor_mode" in info:
        return np.asarray(info["supervisor_mode"])
    if "applied_action" in info:
        changed = np.any(np.asarray(info["applied_action"]) != np.asarray(info["nominal_action"]), axis=-1)
        return 1 + changed.astype(int)
    return np.ones(n, dtype=int)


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
        tally.add(info, base.states[:, :2], terminated, truncated, actions)
        if keep:
            trail.append(base.states[:keep, :2].copy())
            trail_modes.append(_acting(info, n)[:keep].copy())
    stats = tally.finish()
    paths = [np.array([p[i] for p in trail[: stats.steps[i] + 1]]) for i in range(keep)]
    modes = [np.array([m[i] for m in trail_modes[: stats.steps[i]]], dtype=np.int8) for i in range(keep)]
    return stats, paths, modes
