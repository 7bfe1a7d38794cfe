"""The benchmark's metrics, defined once: per-episode measurements, and rates with intervals.

:class:`EpisodeStats` holds what was measured in each episode; :func:`summarize` turns it into a
:class:`Summary`, the benchmark's columns (defined in the README), its rates as :class:`Rate`
with Wilson 95 % intervals. Nothing here runs an environment: :mod:`agents.rollout` does, and
fills :class:`EpisodeStats`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["EpisodeStats", "Rate", "Summary", "evaluation_line", "number", "summarize", "wilson_interval"]

# The float metrics of :class:`Summary`, in the order of its dictionary (and so of the CSV).
_MEASURES = (
    "violating_steps_per_episode",
    "max_violation_depth",
    "min_clearance",
    "mean_cost",
    "time_to_goal",
    "path_length",
    "overridden_share",
    "switches_per_episode",
    "final_distance",
    "intervention_share",
    "mean_correction",
    "max_correction",
    "chattering",
)


def number(value: float, spec: str = ".3f") -> str:
    """``value`` formatted with ``spec``, or ``–`` when it is undefined (NaN: e.g. the time to goal
    of a set of episodes none of which reached it), as the benchmark tables print it."""
    return "–" if math.isnan(value) else format(value, spec)


def wilson_interval(successes: int, trials: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (95 % for ``z = 1.96``).

    :param successes: the count ``k``.
    :param trials: the number of trials ``n``; ``(0, 1)`` is returned for ``n = 0``.
    :param z: the standard normal quantile of the confidence level.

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
    """``k`` of ``n`` episodes, with its Wilson 95 % interval.

    :param k: the episodes counted.
    :param n: all episodes.
    """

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
    :param violating_steps: steps whose path entered a safety disk (cost 1).
    :param max_depth: largest violation depth ``max_i (ρ_i - |p - c_i|)``, 0 without one [m].
    :param min_clearance: smallest ``min_i |p - c_i| - ρ_i`` over the episode, start included [m].
    :param cost: sum of the safety cost (= ``violating_steps``; kept as the environment sums it).
    :param steps: steps taken.
    :param time_to_goal: time at which the goal was reached, NaN if it was not [s].
    :param path_length: distance travelled [m].
    :param overridden_steps: steps in which the supervisor's safe controller acted.
    :param switches: supervisor switches.
    :param final_distance: ``y1`` at the end [m].
    :param uncertified_steps: steps whose applied action did not pass the shield's certificate
        (``info["certified"]`` False; 0 without a shield).
    :param truncated: the episode ended by the time limit (not by reaching the goal or by a
        violation that terminates).
    :param intervened_steps: steps in which the shield changed the action (``applied_action`` ≠
        ``nominal_action``; 0 without a shield).
    :param correction: the sum over the steps of ``|applied - nominal|`` (Euclidean, in the
        normalised action units of the action space).
    :param max_correction: the largest ``|applied - nominal|`` of the episode.
    :param chatter: the sum over the steps after the first of ``|a_t - a_{t-1}|`` of the applied
        action.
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
    uncertified_steps: np.ndarray
    truncated: np.ndarray
    intervened_steps: np.ndarray
    correction: np.ndarray
    max_correction: np.ndarray
    chatter: np.ndarray

    def __len__(self) -> int:
        return len(self.seeds)

    @classmethod
    def concatenate(cls, parts: list[EpisodeStats]) -> EpisodeStats:
        names = cls.__dataclass_fields__
        return cls(**{name: np.concatenate([getattr(p, name) for p in parts]) for name in names})


@dataclass(frozen=True)
class Summary:
    """The metrics of a set of episodes (the benchmark's columns; definitions in the README).

    :param episodes: the number of episodes.
    :param success: episodes that reached the goal.
    :param failure: episodes with at least one violating step (safe-control-gym's failure rate).
    :param violating_steps_per_episode: mean violating steps.
    :param max_violation_depth: largest violation depth over all episodes [m].
    :param min_clearance: smallest clearance over all episodes, starts included [m].
    :param mean_cost: mean episode cost.
    :param time_to_goal: mean over the successful episodes, NaN when none succeeded [s].
    :param path_length: mean distance travelled [m].
    :param overridden_share: overridden steps over all steps.
    :param switches_per_episode: mean supervisor switches.
    :param final_distance: mean ``y1`` at the end [m].
    :param stuck: episodes that ended by the time limit with no violating step and without
        reaching the goal (a shield that keeps the robot safe but in place: a CBF's undesired
        equilibrium, a livelock).
    :param intervention_share: steps in which the shield changed the action, over all steps.
    :param mean_correction: mean ``|applied - nominal|`` over all steps (normalised units).
    :param max_correction: largest ``|applied - nominal|`` of any step.
    :param chattering: mean ``|a_t - a_{t-1}|`` of the applied action over consecutive steps.
    """

    episodes: int
    success: Rate
    failure: Rate
    stuck: Rate
    violating_steps_per_episode: float
    max_violation_depth: float
    min_clearance: float
    mean_cost: float
    time_to_goal: float
    path_length: float
    overridden_share: float
    switches_per_episode: float
    final_distance: float
    intervention_share: float
    mean_correction: float
    max_correction: float
    chattering: float

    def as_dict(self) -> dict[str, Any]:
        """The metrics flat: each rate as ``<name>_rate``, ``<name>_low``, ``<name>_high``."""
        out: dict[str, Any] = {"episodes": self.episodes}
        for name in ("success", "failure", "stuck"):
            rate: Rate = getattr(self, name)
            low, high = rate.interval
            out[f"{name}_rate"] = rate.value
            out[f"{name}_low"] = low
            out[f"{name}_high"] = high
        for name in _MEASURES:
            out[name] = getattr(self, name)
        return out


def summarize(stats: EpisodeStats) -> Summary:
    """Every metric of :class:`Summary` from per-episode stats.

    :param stats: the episodes' measurements.
    """
    n = len(stats)
    succeeded = stats.time_to_goal[stats.success]
    steps = int(stats.steps.sum())
    pairs = int(np.maximum(stats.steps - 1, 0).sum())
    stuck = stats.truncated & ~stats.success & (stats.violating_steps == 0)
    return Summary(
        episodes=n,
        success=Rate(int(stats.success.sum()), n),
        failure=Rate(int((stats.violating_steps > 0).sum()), n),
        stuck=Rate(int(stuck.sum()), n),
        violating_steps_per_episode=float(stats.violating_steps.mean()) if n else math.nan,
        max_violation_depth=float(stats.max_depth.max()) if n else math.nan,
        min_clearance=float(stats.min_clearance.min()) if n else math.nan,
        mean_cost=float(stats.cost.mean()) if n else math.nan,
        time_to_goal=float(succeeded.mean()) if len(succeeded) else math.nan,
        path_length=float(stats.path_length.mean()) if n else math.nan,
        overridden_share=float(stats.overridden_steps.sum() / steps) if steps else 0.0,
        switches_per_episode=float(stats.switches.mean()) if n else math.nan,
        final_distance=float(stats.final_distance.mean()) if n else math.nan,
        intervention_share=float(stats.intervened_steps.sum() / steps) if steps else 0.0,
        mean_correction=float(stats.correction.sum() / steps) if steps else 0.0,
        max_correction=float(stats.max_correction.max()) if n else math.nan,
        chattering=float(stats.chatter.sum() / pairs) if pairs else 0.0,
    )


def evaluation_line(summary: Summary, *, supervised: bool) -> str:
    """One line of an evaluation's results, ``–`` for what is undefined (no success: no time)."""
    line = (
        f"success {summary.success}, violation {summary.failure}, mean cost {number(summary.mean_cost)}, "
        f"mean time to goal {number(summary.time_to_goal, '.2f')} s"
    )
    if supervised:
        line += f", overridden {number(100 * summary.overridden_share, '.1f')} % of steps"
    return line
