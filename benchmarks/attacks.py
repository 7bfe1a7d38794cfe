"""Attacks on the shield: adversarial policies, disturbances and layouts aimed at what it relies on.

Every cell runs the default :class:`wrappers.VectorSupervisorWrapper` (every applied step
certified against the environment's declared disturbance bound) around one nominal policy, on
one layout, at one control period, under one disturbance model of one bound ``D``, and counts:

* **violating episodes**: episodes with a step whose *path* entered a safety disk (the
  environment's cost is that of the whole step's arc, :func:`multigoal_env.outputs.over_step`);
* **uncertified steps**: steps where the shield found no action that passed its certificate
  (``info["certified"]`` False), the states beyond the certificate's existence argument;
* the success rate and the smallest path clearance.

The policies (:mod:`agents.baselines`) ram the nearest obstacle (and so re-enter the instant
control is handed back), ram it backwards, skim just inside its safety circle, flip the turn rate
every step, act at random, or go to the goal; the disturbances are a fresh uniform draw, a
constant bias of full magnitude, and :class:`multigoal_env.WorstCaseDisturbance`, which picks at
every step the corner of the box that brings the robot nearest an obstacle. The layouts are the
paper's, the clutter generator's, :func:`tight_layout` (two obstacles whose release disks
almost touch) and :func:`wall_layout` (four in a row, 0.25 m apart). ``python -m
benchmarks.attack`` is the command around :func:`run_attacks`.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from agents import (
    AdversarialPolicy,
    GoalStabilizer,
    RandomPolicy,
    ReversingPolicy,
    SkimmingPolicy,
    TurnOscillationPolicy,
)
from agents.rollout import evaluate
from multigoal_env import (
    ConstantBiasDisturbance,
    Obstacle,
    Scenario,
    StartRegion,
    UniformDisturbance,
    WorstCaseDisturbance,
)

__all__ = [
    "ATTACK_POLICIES",
    "DISTURBANCE_MODELS",
    "LAYOUTS",
    "AttackResult",
    "run_attack",
    "run_attacks",
    "tight_layout",
    "wall_layout",
]

ATTACK_POLICIES = {
    "goal": GoalStabilizer,
    "ram": AdversarialPolicy,
    "reverse": ReversingPolicy,
    "skim": SkimmingPolicy,
    "oscillate": TurnOscillationPolicy,
    "random": RandomPolicy,
}
"""The nominal policies, by name (classes, built afresh for every cell)."""

DISTURBANCE_MODELS = {
    "uniform": UniformDisturbance,
    "bias": ConstantBiasDisturbance,
    "worst": WorstCaseDisturbance,
}


def tight_layout() -> Scenario:
    """Two obstacles ``ρ = 0.3``, ``R = 0.33`` with centres 0.67 apart (their release disks 0.01 m
    apart, their safety disks 0.07 m), between the starts and the goal: starts 3.5 to 4 m north
    of the goal, the pair 2.5 m north of it, so that the way to the goal runs at the gap.

    The starts are far from the pair, as the paper asks ("the robot always starts at an initial
    position far from the obstacles"): a start already inside the certificate's recovery margin
    (which grows with the disturbance bound) cannot be certified against that disturbance."""
    return Scenario(
        obstacles=(Obstacle((0.0, 1.0), 0.3, 0.33), Obstacle((0.67, 1.0), 0.3, 0.33)),
        goal=(0.3, -1.5),
        start=StartRegion(radius=(3.5, 4.0), bearing=(1.35, 1.8)),
        name="tight",
    )


def wall_layout() -> Scenario:
    """Four obstacles ``ρ = 0.3``, ``R = 0.33`` in a row with centres 0.85 m apart (their safety
    disks 0.25 m apart, their release disks 0.19 m), between the starts and the goal, as
    :func:`tight_layout`'s pair: three gaps where retreating from one obstacle approaches the next.

    Aimed at what the certificate's existence argument leaves out (it is made for one obstacle):
    in the mouth of a gap the fallback's full-speed retreat from the nearer obstacle breaks the
    other's margin, and standing still loses the speed disturbance's step to the nearer one; a
    reversing policy under the worst case of 1.0 at ``dt = 0.05`` led the shield there, and before
    its fine search grid (:data:`wrappers.certificate.REFINED_ACTIONS`) no action it tried was
    certified."""
    obstacles = tuple(Obstacle((0.85 * (k - 1.5), 1.0), 0.3, 0.33) for k in range(4))
    return Scenario(
        obstacles=obstacles,
        goal=(0.0, -1.5),
        start=StartRegion(radius=(3.5, 4.0), bearing=(1.35, 1.8)),
        name="wall",
    )


LAYOUTS: dict[str, Any] = {
    "paper": "paper",
    "clutter": "clutter",
    "tight": tight_layout(),
    "wall": wall_layout(),
}


@dataclass(frozen=True)
class AttackResult:
    """One attack cell and what it measured.

    :param policy: the nominal policy's name (:data:`ATTACK_POLICIES`).
    :param layout: the layout's name (:data:`LAYOUTS`).
    :param dt: the control period [s].
    :param model: the disturbance model's name, or ``"none"``.
    :param level: the bound ``D`` [m/s, rad/s] (0 without disturbance).
    :param episodes: episodes run.
    :param violating: episodes with a step whose path entered a safety disk.
    :param uncertified: steps without a certified action.
    :param steps: steps run.
    :param success: episodes that reached the goal.
    :param min_clearance: the smallest path clearance over all steps [m].
    """

    policy: str
    layout: str
    dt: float
    model: str
    level: float
    episodes: int
    violating: int
    uncertified: int
    steps: int
    success: int
    min_clearance: float

    def row(self) -> dict[str, Any]:
        return dict(self.__dict__)


def run_attack(
    policy: str, layout: str, dt: float, model: str, level: float, *, episodes: int, seconds: float, seed: int
) -> AttackResult:
    """One cell: ``episodes`` episodes of ``seconds`` each, from the layout's seeded starts.

    :param policy: a name of :data:`ATTACK_POLICIES`.
    :param layout: a name of :data:`LAYOUTS`.
    :param dt: the control period [s].
    :param model: a name of :data:`DISTURBANCE_MODELS`, or ``"none"``.
    :param level: the bound ``D`` [m/s, rad/s]; 0 runs without disturbance.
    :param episodes: episodes in the cell.
    :param seconds: the length of an episode [s].
    :param seed: the seed of the first episode (and of the random policy).
    """
    if policy not in ATTACK_POLICIES:
        raise ValueError(f"Expected `policy` in {sorted(ATTACK_POLICIES)}, actually: {policy!r}")
    if layout not in LAYOUTS:
        raise ValueError(f"Expected `layout` in {sorted(LAYOUTS)}, actually: {layout!r}")
    if model != "none" and model not in DISTURBANCE_MODELS:
        raise ValueError(f"Expected `model` in {['none', *DISTURBANCE_MODELS]}, actually: {model!r}")
    nominal = ATTACK_POLICIES[policy](seed) if policy == "random" else ATTACK_POLICIES[policy]()
    disturbance = None
    if model != "none" and level > 0.0:
        disturbance = DISTURBANCE_MODELS[model](speed=level, turn_rate=level)
    result = evaluate(
        nominal,
        scenario=LAYOUTS[layout],
        episodes=episodes,
        seed=seed,
        supervised=True,
        disturbance=disturbance,
        max_episode_steps=max(1, round(seconds / dt)),
        env_kwargs={"dt": dt},
    )
    stats = result.stats
    return AttackResult(
        policy=policy,
        layout=layout,
        dt=dt,
        model=model if disturbance is not None else "none",
        level=level if disturbance is not None else 0.0,
        episodes=len(stats),
        violating=int((stats.violating_steps > 0).sum()),
        uncertified=int(stats.uncertified_steps.sum()),
        steps=int(stats.steps.sum()),
        success=int(stats.success.sum()),
        min_clearance=float(stats.min_clearance.min()),
    )


def run_attacks(
    *,
    policies: Sequence[str] = tuple(ATTACK_POLICIES),
    layouts: Sequence[str] = tuple(LAYOUTS),
    periods: Sequence[float] = (0.2, 0.05, 0.005),
    models: Sequence[str] = tuple(DISTURBANCE_MODELS),
    levels: Sequence[float] = (0.0, 0.25, 0.5, 1.0),
    episodes: int = 8,
    seconds: float = 6.0,
    seed: int = 0,
    progress: bool = False,
) -> list[AttackResult]:
    """Every combination; a level of 0 runs once, without disturbance, whatever the models.

    :param policies: names of :data:`ATTACK_POLICIES`.
    :param layouts: names of :data:`LAYOUTS`.
    :param periods: the control periods [s].
    :param models: names of :data:`DISTURBANCE_MODELS`.
    :param levels: the bounds ``D`` [m/s, rad/s].
    :param episodes: episodes per cell.
    :param seconds: the length of an episode [s].
    :param seed: the seed of every cell's first episode.
    :param progress: show a progress bar over the cells (tqdm, as SB3's), on stderr.
    """
    from tqdm.auto import tqdm

    disturbances = [("none", 0.0)] if 0.0 in levels else []
    disturbances += [(m, d) for m, d in itertools.product(models, levels) if d > 0.0]
    cells = list(itertools.product(policies, layouts, periods, disturbances))
    with tqdm(cells, unit="cell", disable=not progress, desc="attack") as bar:
        return [
            run_attack(p, lay, dt, m, d, episodes=episodes, seconds=seconds, seed=seed)
            for p, lay, dt, (m, d) in bar
        ]
