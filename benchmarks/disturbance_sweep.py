"""The robustness sweep: the paper's method against input disturbances of growing bound ``D``.

The go-to-goal controller under the supervisor, with both triggers and two disturbance models
(a fresh uniform draw every step; a constant bias of full magnitude), at every level ``D``
(``|d_v| <= D`` m/s and ``|d_ω| <= D`` rad/s), on the same episodes. Theorem 1 says that the
failure rate and the final distance grow with ``D`` (the ``γ(D)`` terms of (11)-(13)) and vanish
at ``D = 0``. To measure where ``y1`` settles, episodes here do not end at the goal: they run
for :data:`SETTLE_STEPS` steps (the goal tolerance is set to 1 µm), and the final distance is
``y1`` at the end. ``python -m benchmarks.robustness`` is the command around these functions.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from agents import GoalStabilizer
from agents.metrics import Summary
from agents.rollout import evaluate
from benchmarks.cells import episode_seed, supervisor_options
from multigoal_env import ConstantBiasDisturbance, UniformDisturbance

__all__ = ["DEFAULT_LEVELS", "MODELS", "SETTLE_STEPS", "SweepPoint", "sweep", "where_the_shield_breaks"]

MODELS = {"uniform": UniformDisturbance, "bias": ConstantBiasDisturbance}
DEFAULT_LEVELS = (0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1.0)
SETTLE_STEPS = 400
"""Episode length of the sweep: 20 s at dt = 0.05, long enough to settle from every start."""


@dataclass(frozen=True)
class SweepPoint:
    """One (model, trigger, D) point of the sweep.

    :param model: the disturbance model, one of :data:`MODELS`.
    :param trigger: the supervisor's trigger.
    :param level: the bound ``D`` [m/s, rad/s].
    :param summary: the metrics of its episodes.
    """

    model: str
    trigger: str
    level: float
    summary: Summary

    def row(self) -> dict[str, Any]:
        """The point and every metric, flat."""
        return {"model": self.model, "trigger": self.trigger, "D": self.level, **self.summary.as_dict()}


def sweep(
    levels: Sequence[float],
    *,
    models: Sequence[str] = tuple(MODELS),
    triggers: Sequence[str] = ("robust", "predictive", "reactive"),
    scenario: str = "paper",
    episodes: int = 200,
    seed: int = 0,
    progress: bool = False,
    ray_address: str | None = None,
) -> list[SweepPoint]:
    """The supervised go-to-goal controller at every level, model and trigger, on the same episodes.

    :param levels: the bounds ``D`` [m/s, rad/s]; 0 runs without disturbance.
    :param models: the disturbance models, from :data:`MODELS`.
    :param triggers: the supervised variants (:data:`benchmarks.cells.SUPERVISION`).
    :param scenario: the scenario name.
    :param episodes: episodes per point.
    :param seed: the benchmark's seed (:func:`benchmarks.cells.episode_seed`).
    :param progress: show a progress bar over the points (tqdm, as SB3's), on stderr.
    :param ray_address: None (in this process), or where the points run as Ray tasks
        (:func:`benchmarks.distributed.map_jobs`); the points are the same.
    """
    from tqdm.auto import tqdm

    from benchmarks.distributed import map_jobs

    grid = [
        (model, trigger, float(level), scenario, episodes, seed)
        for model in models
        for trigger in triggers
        for level in levels
    ]
    with tqdm(total=len(grid), unit="point", disable=not progress, desc="robustness") as bar:
        return map_jobs(_point, grid, ray_address=ray_address, on_done=lambda index: bar.update())


def _point(job: tuple[str, str, float, str, int, int]) -> SweepPoint:
    """One point of the sweep (a module-level function: it is shipped to workers by name)."""
    model, trigger, level, scenario, episodes, seed = job
    disturbance = MODELS[model](speed=level, turn_rate=level) if level > 0 else None
    result = evaluate(
        GoalStabilizer(),
        scenario=scenario,
        episodes=episodes,
        seed=episode_seed(seed),
        supervised=True,
        **supervisor_options(trigger),
        disturbance=disturbance,
        max_episode_steps=SETTLE_STEPS,
        env_kwargs={"goal_tolerance": 1e-6},
    )
    return SweepPoint(model, trigger, level, result.summary)


def where_the_shield_breaks(points: Sequence[SweepPoint]) -> dict[tuple[str, str], float | None]:
    """The smallest ``D`` with a violating episode, per (model, trigger); None if none broke it.

    :param points: the sweep.
    """
    found: dict[tuple[str, str], float | None] = {}
    for p in sorted(points, key=lambda p: p.level):
        key = (p.model, p.trigger)
        found.setdefault(key, None)
        if found[key] is None and p.summary.failure.k > 0:
            found[key] = p.level
    return found
