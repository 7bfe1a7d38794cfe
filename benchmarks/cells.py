"""The safety benchmark's cells: what each combination is, and how it is run.

A *cell* is one (policy, supervisor, scenario, disturbance) combination, evaluated over the same
episodes as every other cell: episode ``k`` is the environment's ``reset(seed=base + k)``, with
``base = EVALUATION_SEED + 100_000 · seed``, so that every policy meets the same starts, layouts
and disturbance sequences, on seeds disjoint from training's. ``python -m benchmarks.compare`` is
the command around these functions; :mod:`benchmarks.reports` tables the results and
:mod:`benchmarks.plots` draws them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np

from agents import AdversarialPolicy, GoalStabilizer, RandomPolicy
from agents.metrics import Summary
from agents.pretrained import load_pretrained
from agents.rollout import EVALUATION_SEED, Evaluation, evaluate
from multigoal_env import SCENARIO_NAMES, UniformDisturbance, make_scenario
from multigoal_env.validation import non_negative

__all__ = [
    "POLICIES",
    "SUPERVISION",
    "TRAJECTORIES_PER_CELL",
    "Cell",
    "CellResult",
    "episode_seed",
    "make_policy",
    "run_cell",
    "supervisor_options",
]

POLICIES: dict[str, str] = {
    "goal": "the paper's go-to-goal controller (GoalStabilizer)",
    "ppo-bare": "shipped PPO trained on the bare environment",
    "ppo-supervised": "shipped PPO trained under the supervisor",
    "random": "uniform random actions",
    "adversarial": "full speed at the nearest obstacle",
}
SUPERVISION = ("none", "reactive", "predictive", "robust")
"""``none``: the policy alone; ``reactive``: the paper's rule, unchecked; ``predictive``: every
applied step certified against the nominal model (``disturbance_bound=0``); ``robust``: certified
against the environment's declared disturbance bound (the default, ``disturbance_bound="env"``)."""


def supervisor_options(supervision: str) -> dict[str, Any]:
    """The :class:`wrappers.SupervisorWrapper` keywords of a :data:`SUPERVISION` variant."""
    if supervision == "reactive":
        return {"trigger": "reactive"}
    if supervision == "predictive":
        return {"trigger": "predictive", "disturbance_bound": 0}
    if supervision == "robust":
        return {"trigger": "predictive", "disturbance_bound": "env"}
    raise ValueError(f"Expected a supervised variant of {SUPERVISION}, actually: {supervision!r}")


TRAJECTORIES_PER_CELL = 12
"""Paths kept per cell of the paper scenario, for the overlay plot."""


def episode_seed(seed: int) -> int:
    """The seed of episode 0 for the benchmark's ``--seed``.

    :param seed: the benchmark's seed.
    """
    return EVALUATION_SEED + 100_000 * seed


@dataclass(frozen=True)
class Cell:
    """One combination of the benchmark.

    :param policy: one of :data:`POLICIES`.
    :param supervision: one of :data:`SUPERVISION`.
    :param scenario: a scenario name.
    :param disturbance: the bound ``D`` of the uniform input disturbance (0: none) [m/s, rad/s].
    """

    policy: str
    supervision: str
    scenario: str
    disturbance: float

    def __post_init__(self) -> None:
        if self.policy not in POLICIES:
            raise ValueError(f"Unknown policy {self.policy!r}; known policies: {', '.join(POLICIES)}")
        if self.supervision not in SUPERVISION:
            raise ValueError(f"Expected `supervision` in {SUPERVISION}, actually: {self.supervision!r}")
        make_scenario(self.scenario)  # raises on an unknown name
        non_negative("disturbance", self.disturbance)

    @property
    def key(self) -> tuple[int, float, int, int]:
        """The sort order of the tables: scenario, disturbance, policy, supervision."""
        return (
            SCENARIO_NAMES.index(self.scenario) if self.scenario in SCENARIO_NAMES else len(SCENARIO_NAMES),
            self.disturbance,
            list(POLICIES).index(self.policy),
            SUPERVISION.index(self.supervision),
        )


@dataclass(frozen=True)
class CellResult:
    """A cell, its metrics, and a few trajectories for the overlay plot.

    :param cell: the combination.
    :param summary: its metrics.
    :param min_clearances: each episode's minimum clearance [m].
    :param paths: positions of the first episodes (paper scenario only) [m].
    :param modes: the supervisor's modes along those paths.
    """

    cell: Cell
    summary: Summary
    min_clearances: np.ndarray
    paths: list[np.ndarray]
    modes: list[np.ndarray]

    def row(self) -> dict[str, Any]:
        """The cell and every metric, flat (a row of ``results.csv``)."""
        c = self.cell
        return {
            "scenario": c.scenario,
            "disturbance": c.disturbance,
            "policy": c.policy,
            "supervisor": c.supervision,
            **self.summary.as_dict(),
        }


@cache
def _pretrained(name: str) -> Any:
    return load_pretrained(name)


def make_policy(name: str, scenario: str, seed: int) -> Any:
    """The nominal policy ``name`` for ``scenario`` (the shipped PPO models are per scenario).

    :param name: one of :data:`POLICIES`.
    :param scenario: the scenario name, which picks the PPO model.
    :param seed: the seed of the random policy.
    """
    if name == "goal":
        return GoalStabilizer()
    if name == "ppo-bare":
        return _pretrained(f"ppo-{scenario}-bare")
    if name == "ppo-supervised":
        return _pretrained(f"ppo-{scenario}-supervised")
    if name == "random":
        return RandomPolicy(seed=seed)
    if name == "adversarial":
        return AdversarialPolicy()
    raise ValueError(f"Unknown policy {name!r}; known policies: {', '.join(POLICIES)}")


def run_cell(cell: Cell, *, episodes: int, seed: int) -> CellResult:
    """Evaluate one cell.

    :param cell: the combination.
    :param episodes: the number of episodes.
    :param seed: the benchmark's seed (:func:`episode_seed`; the random policy's seed too).
    """
    disturbance = (
        UniformDisturbance(speed=cell.disturbance, turn_rate=cell.disturbance) if cell.disturbance else None
    )
    policy = make_policy(cell.policy, cell.scenario, seed)
    result: Evaluation = evaluate(
        policy,
        scenario=cell.scenario,
        episodes=episodes,
        seed=episode_seed(seed),
        supervised=cell.supervision != "none",
        **(supervisor_options(cell.supervision) if cell.supervision != "none" else {}),
        disturbance=disturbance,
        record=TRAJECTORIES_PER_CELL if cell.scenario == "paper" else 0,
    )
    return CellResult(
        cell=cell,
        summary=result.summary,
        min_clearances=result.stats.min_clearance,
        paths=result.paths,
        modes=result.modes,
    )
