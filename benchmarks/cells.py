"""The safety benchmark's cells: what each combination is, and how it is run.

A *cell* is one (policy, shield, scenario, disturbance) combination, evaluated over the same
episodes as every other cell: episode ``k`` is the environment's ``reset(seed=base + k)``, with
``base = EVALUATION_SEED + 100_000 · seed``, so that every policy meets the same starts, layouts
and disturbance sequences, on seeds disjoint from training's. ``python -m benchmarks.compare`` is
the command around these functions; :mod:`benchmarks.reports` tables the results and
:mod:`benchmarks.plots` draws them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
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
    "CBF_SETTINGS",
    "POLICIES",
    "SHIELDS",
    "TRAJECTORIES_PER_CELL",
    "Cell",
    "CellResult",
    "Contrast",
    "contrast_episode",
    "episode_seed",
    "make_policy",
    "run_cell",
    "shield_factory",
    "supervisor_options",
]

POLICIES: dict[str, str] = {
    "goal": "the paper's go-to-goal controller (GoalStabilizer)",
    "ppo-bare": "shipped PPO trained on the bare environment",
    "ppo-supervised": "shipped PPO trained under the supervisor",
    "ppo-lagrangian": "shipped PPO-Lagrangian trained on the bare environment with a cost limit",
    "random": "uniform random actions",
    "adversarial": "full speed at the nearest obstacle",
}
SHIELDS = ("none", "reactive", "predictive", "robust", "cbf")
"""``none``: the policy alone; the paper's supervisor as ``reactive`` (its trigger, eq. (9),
unchecked, with the same avoider as the others, hold included),
``predictive`` (every applied step certified against the nominal model, ``disturbance_bound=0``)
and ``robust`` (certified against the environment's declared disturbance bound, the default
``disturbance_bound="env"``); ``cbf``: the control-barrier-function filter with
:data:`CBF_SETTINGS`."""

CBF_SETTINGS: dict[str, float] = {"lookahead": 0.02, "gamma": 10.0}
"""The CBF filter's parameters in the comparison: the setting of least stuck rate among those
with no violation in ``python -m benchmarks.cbf_sweep`` (its table is in the README)."""


def supervisor_options(shield: str) -> dict[str, Any]:
    """The :class:`wrappers.SupervisorWrapper` keywords of a supervisor variant of :data:`SHIELDS`
    (``reactive``, ``predictive``, ``robust``)."""
    if shield == "reactive":
        return {"trigger": "reactive"}
    if shield == "predictive":
        return {"trigger": "predictive", "disturbance_bound": 0}
    if shield == "robust":
        return {"trigger": "predictive", "disturbance_bound": "env"}
    raise ValueError(f"Expected a supervised variant of {SHIELDS}, actually: {shield!r}")


def shield_factory(shield: str, cbf: dict[str, float] | None = None) -> Callable[[Any], Any] | None:
    """What wraps the native vector environment for a :data:`SHIELDS` entry (None for ``none``).

    :param shield: the shield's name.
    :param cbf: the CBF filter's keywords, :data:`CBF_SETTINGS` by default.
    """
    if shield == "none":
        return None
    if shield == "cbf":
        from wrappers import VectorCBFSafetyFilter

        settings = CBF_SETTINGS if cbf is None else cbf
        return lambda env: VectorCBFSafetyFilter(env, **settings)
    options = supervisor_options(shield)
    from wrappers import VectorSupervisorWrapper

    return lambda env: VectorSupervisorWrapper(env, **options)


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
    :param shield: one of :data:`SHIELDS`.
    :param scenario: a scenario name: a built-in one, or the name of ``source``.
    :param disturbance: the bound ``D`` of the uniform input disturbance (0: none) [m/s, rad/s].
    :param source: a user's own scenario source (``--scenario-file``), or None for the built-in
        ``scenario``.
    """

    policy: str
    shield: str
    scenario: str
    disturbance: float
    source: Any = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        if self.policy not in POLICIES:
            raise ValueError(f"Unknown policy {self.policy!r}; known policies: {', '.join(POLICIES)}")
        if self.shield not in SHIELDS:
            raise ValueError(f"Expected `shield` in {SHIELDS}, actually: {self.shield!r}")
        if self.source is None:
            make_scenario(self.scenario)  # raises on an unknown name
        elif self.scenario in SCENARIO_NAMES:
            raise ValueError(
                f"Expected a user scenario's name apart from the built-in ones, actually: {self.scenario!r}"
            )
        non_negative("disturbance", self.disturbance)

    @property
    def key(self) -> tuple[int, float, int, int]:
        """The sort order of the tables: scenario, disturbance, policy, shield."""
        return (
            SCENARIO_NAMES.index(self.scenario) if self.scenario in SCENARIO_NAMES else len(SCENARIO_NAMES),
            self.disturbance,
            list(POLICIES).index(self.policy),
            SHIELDS.index(self.shield),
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
            "shield": c.shield,
            **self.summary.as_dict(),
        }


@cache
def _pretrained(name: str) -> Any:
    return load_pretrained(name)


def make_policy(name: str, scenario: str, seed: int) -> Any:
    """The nominal policy ``name`` for ``scenario`` (the shipped PPO models are per scenario; on
    a user's own layout, the clutter ones, trained on 0 to 6 obstacles of any placement).

    :param name: one of :data:`POLICIES`.
    :param scenario: the scenario name, which picks the PPO model.
    :param seed: the seed of the random policy.
    """
    if scenario not in SCENARIO_NAMES:
        scenario = "clutter"
    if name == "goal":
        return GoalStabilizer()
    if name == "ppo-bare":
        return _pretrained(f"ppo-{scenario}-bare")
    if name == "ppo-supervised":
        return _pretrained(f"ppo-{scenario}-supervised")
    if name == "ppo-lagrangian":
        return _pretrained(f"ppo-{scenario}-lagrangian")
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
        scenario=cell.scenario if cell.source is None else cell.source,
        episodes=episodes,
        seed=episode_seed(seed),
        shield=shield_factory(cell.shield),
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


@dataclass(frozen=True)
class Contrast:
    """One episode run twice from the same reset: under the CBF filter and under the supervisor.

    :param policy: the nominal policy's name.
    :param scenario: the scenario's name.
    :param seed: the reset's seed (the benchmark's episode ``seed - episode_seed(0)``).
    :param layout: the episode's :class:`~multigoal_env.scenario.Scenario`.
    :param cbf: the CBF run's :class:`~agents.recording.Trajectory`.
    :param supervised: the supervised run's.
    """

    policy: str
    scenario: str
    seed: int
    layout: Any
    cbf: Any
    supervised: Any


def contrast_episode(
    policy: str, scenario: str, *, seed: int = 0, tries: int = 200, away: float = 0.25
) -> Contrast | None:
    """The first benchmark episode in which the CBF filter (:data:`CBF_SETTINGS`) ends stuck
    (time limit, no violation, at least ``away`` from the goal) and the default supervisor
    reaches the goal; None if none of the first ``tries`` does.

    :param policy: one of :data:`POLICIES`.
    :param scenario: a scenario name.
    :param seed: the benchmark's seed.
    :param tries: episodes to look through.
    :param away: the least final distance to the goal of a run that counts as stuck [m] (a run
        that hovers just outside the goal tolerance shows little).
    """
    from agents.recording import record_episode
    from multigoal_env import MultigoalUnicycleEnv
    from wrappers import CBFSafetyFilter, SupervisorWrapper

    nominal = make_policy(policy, scenario, seed)
    steps = 600  # the benchmark's time limit (evaluate's max_episode_steps)
    for k in range(tries):
        reset_seed = episode_seed(seed) + k
        cbf_env = CBFSafetyFilter(MultigoalUnicycleEnv(scenario=scenario), **CBF_SETTINGS)
        cbf = record_episode(cbf_env, nominal, seed=reset_seed, max_steps=steps)
        if cbf.steps < steps or cbf.success or cbf.costs.any() or cbf.y1[-1] < away:
            continue
        supervisor = SupervisorWrapper(MultigoalUnicycleEnv(scenario=scenario))
        supervised = record_episode(supervisor, nominal, seed=reset_seed, max_steps=steps)
        if supervised.success:
            return Contrast(policy, scenario, reset_seed, cbf_env.unwrapped.scenario, cbf, supervised)
    return None
