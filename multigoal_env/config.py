"""One validated parameter object for both environments.

:class:`EnvConfig` holds what :class:`~multigoal_env.env.MultigoalUnicycleEnv` and
:class:`~multigoal_env.vector_env.MultigoalUnicycleVectorEnv` both take, under the names of their
keyword arguments, and the parts built from them (:attr:`EnvConfig.action_scaling`,
:attr:`EnvConfig.task`, :attr:`EnvConfig.observation`). Both constructors take these keywords
explicitly, with these defaults (a test checks that they agree), and build one ``EnvConfig``.

Each default is defined once: the scenario, ``dt`` and the disturbance here; the others by the part
that owns them (:class:`~multigoal_env.action.ActionScaling`, :class:`~multigoal_env.task.Task`,
:class:`~multigoal_env.observation.ObservationSpec`), which this class reads.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from functools import cached_property
from typing import Any

from multigoal_env.action import ActionScaling
from multigoal_env.disturbance import Disturbance
from multigoal_env.observation import ObservationSpec
from multigoal_env.scenario import ScenarioSource, make_scenario
from multigoal_env.task import Task
from multigoal_env.validation import positive

__all__ = ["ConfiguredEnv", "EnvConfig"]


MAX_PER_STEP = 1e6
"""The largest ``max_speed · dt`` [m] and ``max_turn_rate · dt`` [rad] of one step: beyond it the
state's coordinates, and the squares the outputs take of them, leave the range of floats within
a few steps (a step of a thousand kilometres has no meaning for this task anyway)."""


@dataclass(frozen=True)
class EnvConfig:
    """The parameters of the environments, validated at construction.

    Every error names the parameter and its value. ``scenario`` is stored as a source (a name is
    replaced by the built-in source it names), ``dt`` and ``observation_range`` as floats and
    ``n_observed_obstacles`` as an int.

    :param scenario: ``"paper"``, ``"clutter"``, a :class:`~multigoal_env.scenario.Scenario`, or
        any source with ``sample(rng) -> Scenario`` (drawn at every reset).
    :param dt: control period [s].
    :param max_speed: speed at ``a_0 = 1`` [m/s].
    :param max_turn_rate: turn rate at ``a_1 = 1`` [rad/s].
    :param goal_tolerance: success radius about the goal [m].
    :param n_observed_obstacles: obstacle slots ``K`` in the observation.
    :param observation_range: bound ``L`` of the position entries of the observation [m].
    :param progress_weight: ``w_p`` [1/m].
    :param goal_bonus: ``w_g``.
    :param violation_penalty: ``w_v``, per violating step.
    :param time_penalty: ``w_τ`` [1/s].
    :param terminate_on_violation: end the episode on a violating step.
    :param disturbance: a bounded input disturbance (:mod:`multigoal_env.disturbance`) drawn from
        the environment's ``np_random``, or None.
    """

    scenario: str | ScenarioSource = "paper"
    dt: float = 0.05
    max_speed: float = ActionScaling.max_speed
    max_turn_rate: float = ActionScaling.max_turn_rate
    goal_tolerance: float = Task.goal_tolerance
    n_observed_obstacles: int = ObservationSpec.n_observed_obstacles
    observation_range: float = ObservationSpec.observation_range
    progress_weight: float = Task.progress_weight
    goal_bonus: float = Task.goal_bonus
    violation_penalty: float = Task.violation_penalty
    time_penalty: float = Task.time_penalty
    terminate_on_violation: bool = Task.terminate_on_violation
    disturbance: Disturbance | None = None

    def __post_init__(self) -> None:
        scenario = self.scenario
        if isinstance(scenario, str):
            object.__setattr__(self, "scenario", make_scenario(scenario))
        elif not isinstance(scenario, ScenarioSource):
            raise ValueError(
                "Expected `scenario` to be a name, a Scenario or a source with "
                f"sample(rng) -> Scenario, actually: {scenario!r}"
            )
        object.__setattr__(self, "dt", positive("dt", self.dt))
        # Building the parts validates their parameters, in the order of the keywords.
        _ = self.action_scaling, self.task
        # Products that must stay finite, checked together (each factor alone is valid).
        for name in ("max_speed", "max_turn_rate"):
            per_step = getattr(self, name) * self.dt
            if not per_step <= MAX_PER_STEP:
                raise ValueError(
                    f"Expected `{name}` * `dt` <= {MAX_PER_STEP:g} (the largest input change of one step), "
                    f"actually: {getattr(self, name)!r} * {self.dt!r} = {per_step:g}"
                )
        object.__setattr__(self, "n_observed_obstacles", self.observation.n_observed_obstacles)
        object.__setattr__(self, "observation_range", self.observation.observation_range)
        if self.disturbance is not None and not isinstance(self.disturbance, Disturbance):
            raise ValueError(
                f"Expected `disturbance` to be a Disturbance or None, actually: {self.disturbance!r}"
            )

    @cached_property
    def action_scaling(self) -> ActionScaling:
        """The map between normalised actions and inputs."""
        return ActionScaling(max_speed=self.max_speed, max_turn_rate=self.max_turn_rate)

    @cached_property
    def task(self) -> Task:
        """Success, termination and reward."""
        return Task(
            goal_tolerance=self.goal_tolerance,
            terminate_on_violation=self.terminate_on_violation,
            progress_weight=self.progress_weight,
            goal_bonus=self.goal_bonus,
            violation_penalty=self.violation_penalty,
            time_penalty=self.time_penalty,
        )

    @cached_property
    def observation(self) -> ObservationSpec:
        """The observation's slots and range."""
        return ObservationSpec(
            n_observed_obstacles=self.n_observed_obstacles, observation_range=self.observation_range
        )

    @classmethod
    def keywords(cls) -> tuple[str, ...]:
        """The parameter names, in order: the keyword arguments of both environments."""
        return tuple(field.name for field in fields(cls))


class ConfiguredEnv:
    """The parameters both environments read from their :attr:`config`, as read-only properties."""

    _config: EnvConfig

    @property
    def config(self) -> EnvConfig:
        """The validated parameters, fixed at construction."""
        return self._config

    @config.setter
    def config(self, value: Any) -> None:
        raise AttributeError(
            f"{type(self).__name__}.config is fixed at construction: the spaces, and a shield's "
            "certificate, are built from it; make a new environment with the parameters you want "
            "(e.g. gymnasium.make(env_id, dt=0.1))"
        )

    @property
    def scenario_source(self) -> ScenarioSource:
        """Where each episode's layout is drawn from."""
        return self._config.scenario  # type: ignore[return-value]

    @property
    def dt(self) -> float:
        """The control period [s]."""
        return self._config.dt

    @property
    def action_scaling(self) -> ActionScaling:
        return self._config.action_scaling

    @property
    def task(self) -> Task:
        return self._config.task

    @property
    def disturbance(self) -> Disturbance | None:
        return self._config.disturbance

    @property
    def n_observed_obstacles(self) -> int:
        return self._config.n_observed_obstacles

    @property
    def observation_range(self) -> float:
        """[m]"""
        return self._config.observation_range
