"""``MultigoalUnicycle-v0``: reach the goal, keep the safety distances."""

from __future__ import annotations

from typing import Any, ClassVar, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from multigoal_env.action import (
    DEFAULT_MAX_SPEED,
    DEFAULT_MAX_TURN_RATE,
    ActionScaling,
    read_action,
)
from multigoal_env.disturbance import Disturbance
from multigoal_env.dynamics import flow
from multigoal_env.mathops import SCALAR, wrap_angle
from multigoal_env.observation import encode_at, make_observation_space
from multigoal_env.outputs import SafetyOutputs, distances_at, outputs_at
from multigoal_env.scenario import Scenario, ScenarioSource, make_scenario
from multigoal_env.task import Task
from multigoal_env.validation import positive, positive_int

__all__ = ["MultigoalUnicycleEnv"]

_RESET_OPTIONS = ("state",)


class MultigoalUnicycleEnv(gym.Env[np.ndarray, np.ndarray]):
    r"""A unicycle that must reach a goal while keeping safety distances from circular obstacles.

    This is the plant of "Multigoal output regulation via supervisory control: application to
    stabilization of a unicycle" (Section IV-A) with its two outputs: ``y1``, the distance to the
    goal, to be driven to zero, and ``y2``, the inverse distance to the obstacle set, to be kept
    small. The paper's supervisor is :class:`wrappers.SupervisorWrapper`; this environment is the
    plant alone, for any policy.

    ## Dynamics

    State ``(x, y, θ)``, inputs ``(v, ω)`` held over each control period ``dt`` and integrated
    exactly (:mod:`multigoal_env.dynamics`):
    ``ẋ = (v + d_v) cos θ``, ``ẏ = (v + d_v) sin θ``, ``θ̇ = ω + d_ω``, where ``d`` is the optional
    input disturbance. ``θ`` is kept wrapped to ``[-π, π)``.

    ## Action Space

    ``Box(-1, 1, (2,), float32)``, clipped to the box (never rejected for being out of range):

    | index | action | input | default bound |
    |---|---|---|---|
    | 0 | ``a_0`` | forward speed ``v = a_0 · max_speed`` | 3 m/s |
    | 1 | ``a_1`` | turn rate ``ω = a_1 · max_turn_rate`` | 6π rad/s |

    The defaults leave the paper's controllers unsaturated on the paper scenario (the go-to-goal
    law needs ``v = y1 <= 2.5`` m/s and ``|ω| <= 5π``; the avoidance law ``v <= 0.6`` m/s).
    A non-finite or wrongly shaped action raises ``ValueError`` and leaves the state unchanged.

    ## Observation Space

    A ``float32`` ``Box`` of ``8 + 5 K`` entries with finite bounds, ``K = n_observed_obstacles``
    (:mod:`multigoal_env.observation`; ``L = observation_range``):

    | index | entry | unit |
    |---|---|---|
    | 0, 1 | ``p - g``, position relative to the goal (world axes) | m |
    | 2, 3 | ``cos θ``, ``sin θ`` | |
    | 4, 5 | ``g - p`` in the robot's frame (ahead, left) | m |
    | 6 | ``y1 = \|p - g\|`` | m |
    | 7 | ``y2 = 1 / min_i \|p - c_i\|`` | 1/m |
    | 8+5k, 9+5k | ``c_k - p`` in the robot's frame, k-th obstacle by clearance | m |
    | 10+5k, 11+5k | ``ρ_k``, ``R_k`` | m |
    | 12+5k | clearance ``\|p - c_k\| - ρ_k`` | m |

    Missing obstacles are padded (zeros, clearance ``2L``). :func:`multigoal_env.decode_observation`
    turns an observation back into the state and obstacles an analytic controller needs.

    ## Rewards

    .. math::

        r_t = w_p\,(y_{1,t-1} - y_{1,t}) + w_g\,[y_{1,t} \le \text{tol}]
              - w_v\,c_t - w_\tau\,dt,

    with the progress weight ``w_p = progress_weight``, the goal bonus ``w_g = goal_bonus``, the
    violation penalty ``w_v = violation_penalty`` on a step of safety cost ``c_t = 1`` and the time
    penalty ``w_τ = time_penalty`` per second. Each term is in ``info["reward_terms"]``.

    ## Info

    On every reset and step, a new dict: ``y1``, ``y2``, ``clearance`` (``min_i |p - c_i| - ρ_i``),
    ``violation_depth``, ``cost`` (1.0 on a violating step, else 0.0), ``episode_cost`` (the sum so
    far), ``is_success`` (``y1 <= goal_tolerance``), ``in_x1``, ``in_x2`` (the supervisor's sets),
    ``time`` [s], and on steps ``reward_terms``. All from :mod:`multigoal_env.outputs`.

    ## Starting State

    Drawn from the scenario's start distribution (outside every release disk), or given as
    ``reset(options={"state": (x, y, θ)})`` (finite, outside every safety disk).

    ## Episode End

    ``terminated`` when the goal is reached (``y1 <= goal_tolerance``), and on a violation if
    ``terminate_on_violation``. ``truncated`` is always False here: the time limit is Gymnasium's
    ``TimeLimit``, from ``max_episode_steps`` at registration (600 steps: 30 s at ``dt = 0.05``).

    ## Arguments

    :param scenario: ``"paper"``, ``"clutter"``, a :class:`~multigoal_env.scenario.Scenario`, or
        any source with ``sample(rng) -> Scenario`` (drawn at every reset).
    :param dt: control period [s].
    :param max_speed: speed at ``a_0 = 1`` [m/s].
    :param max_turn_rate: turn rate at ``a_1 = 1`` [rad/s].
    :param goal_tolerance: success radius about the goal [m].
    :param n_observed_obstacles: obstacle slots ``K`` in the observation.
    :param observation_range: bound ``L`` of the position entries [m].
    :param progress_weight: ``w_p`` [1/m].
    :param goal_bonus: ``w_g``.
    :param violation_penalty: ``w_v``, per violating step.
    :param time_penalty: ``w_τ`` [1/s].
    :param terminate_on_violation: end the episode on a violating step.
    :param disturbance: a bounded input disturbance (:mod:`multigoal_env.disturbance`) drawn from
        ``np_random``, or None.
    :param render_mode: ``"human"``, ``"rgb_array"`` or None.

    ## Version History

    * v0: initial release.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["human", "rgb_array"], "render_fps": 20}

    def __init__(
        self,
        *,
        scenario: str | ScenarioSource = "paper",
        dt: float = 0.05,
        max_speed: float = DEFAULT_MAX_SPEED,
        max_turn_rate: float = DEFAULT_MAX_TURN_RATE,
        goal_tolerance: float = 0.05,
        n_observed_obstacles: int = 3,
        observation_range: float = 10.0,
        progress_weight: float = 10.0,
        goal_bonus: float = 10.0,
        violation_penalty: float = 5.0,
        time_penalty: float = 1.0,
        terminate_on_violation: bool = False,
        disturbance: Disturbance | None = None,
        render_mode: str | None = None,
    ) -> None:
        if isinstance(scenario, str):
            scenario = make_scenario(scenario)
        elif not isinstance(scenario, ScenarioSource):
            raise ValueError(
                "Expected `scenario` to be a name, a Scenario or a source with "
                f"sample(rng) -> Scenario, actually: {scenario!r}"
            )
        self.scenario_source: ScenarioSource = scenario
        self.dt = positive("dt", dt)
        self.action_scaling = ActionScaling(max_speed=max_speed, max_turn_rate=max_turn_rate)
        self.task = Task(
            goal_tolerance=goal_tolerance,
            terminate_on_violation=terminate_on_violation,
            progress_weight=progress_weight,
            goal_bonus=goal_bonus,
            violation_penalty=violation_penalty,
            time_penalty=time_penalty,
        )
        self.n_observed_obstacles = positive_int("n_observed_obstacles", n_observed_obstacles)
        self.observation_range = positive("observation_range", observation_range)
        if disturbance is not None and not isinstance(disturbance, Disturbance):
            raise ValueError(f"Expected `disturbance` to be a Disturbance or None, actually: {disturbance!r}")
        self.disturbance = disturbance
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"Expected `render_mode` in {self.metadata['render_modes']} or None, "
                f"actually: {render_mode!r}"
            )
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.dt)}

        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_space = make_observation_space(self.n_observed_obstacles, self.observation_range)

        # The scenario in force (before the first reset: a draw with seed 0) and the state, as
        # plain floats for the hot path.
        self.scenario: Scenario = scenario.sample(np.random.default_rng(0))
        self._x = self._y = self._theta = 0.0
        self._outputs: SafetyOutputs | None = None
        self._disturbance_episode: Any = None
        self._steps = 0
        self._episode_cost = 0.0
        self._trail: list[tuple[float, float]] = []
        self._renderer: Any = None

    # ----------------------------------------------------------------------------------------
    # State and outputs

    @property
    def state(self) -> np.ndarray:
        """The state ``(x, y, θ)`` (a copy)."""
        return np.array([self._x, self._y, self._theta])

    @property
    def time(self) -> float:
        """Time since the reset [s]."""
        return self._steps * self.dt

    @property
    def goal_tolerance(self) -> float:
        return self.task.goal_tolerance

    @property
    def max_speed(self) -> float:
        return self.action_scaling.max_speed

    @property
    def max_turn_rate(self) -> float:
        return self.action_scaling.max_turn_rate

    @property
    def outputs(self) -> SafetyOutputs:
        """The outputs and safety quantities of the current state."""
        if self._outputs is None:
            raise gym.error.ResetNeeded("Call reset() before reading the outputs")
        return self._outputs

    def outputs_at(self, state: Any) -> SafetyOutputs:
        """The outputs of any state ``(x, y, θ)`` in the scenario in force."""
        return outputs_at(float(state[0]), float(state[1]), self.scenario.goal, self.scenario.rows)

    def predict_state(self, action: Any) -> tuple[float, float, float]:
        """The state ``(x, y, θ)`` one step ahead under ``action``, without disturbance (exact ZOH).

        What the predictive supervisor checks before it lets the action through.
        """
        v, omega = self.action_scaling.inputs(action)
        x, y, theta = flow(self._x, self._y, self._theta, v, omega, self.dt)
        return x, y, wrap_angle(theta)

    # ----------------------------------------------------------------------------------------
    # Gymnasium API

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if options is None:
            options = {}
        elif not isinstance(options, dict):
            raise ValueError(f"Expected `options` to be a dict or None, actually: {options!r}")
        unknown = sorted(set(options) - set(_RESET_OPTIONS))
        if unknown:
            raise ValueError(f"Unknown reset option(s) {unknown}; known options: {list(_RESET_OPTIONS)}")
        scenario = self.scenario_source.sample(self.np_random)
        if options.get("state") is not None:
            start = scenario.check_state(options["state"], name='options["state"]')
        else:
            start = scenario.sample_start(self.np_random)
        self.scenario = scenario
        self._x, self._y, self._theta = (
            float(start[0]),
            float(start[1]),
            wrap_angle(float(start[2])),
        )
        if self.disturbance is not None:
            self._disturbance_episode = self.disturbance.start(self.np_random)
        self._steps = 0
        self._episode_cost = 0.0
        distances = distances_at(self._x, self._y, scenario.rows)
        self._outputs = outputs_at(self._x, self._y, scenario.goal, scenario.rows, distances)
        self._episode_cost = self._outputs.cost
        if self.render_mode is not None:
            self._trail = [(self._x, self._y)]
            if self._renderer is not None:
                self._renderer.frame_view(scenario, self.state)
        return self._observe(distances), self._info()

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        if self._outputs is None:
            raise gym.error.ResetNeeded("Call reset() before step()")
        a0, a1 = read_action(action)
        v = a0 * self.action_scaling.max_speed
        omega = a1 * self.action_scaling.max_turn_rate
        if self.disturbance is not None:
            d_v, d_omega = self.disturbance.draw(self.np_random, self._disturbance_episode)
            v += float(d_v)
            omega += float(d_omega)
        x, y, theta = flow(self._x, self._y, self._theta, v, omega, self.dt)
        self._x, self._y, self._theta = x, y, SCALAR.wrap(theta)
        self._steps += 1

        scenario = self.scenario
        previous_y1 = self._outputs.y1
        distances = distances_at(x, y, scenario.rows)
        outputs = self._outputs = outputs_at(x, y, scenario.goal, scenario.rows, distances)
        self._episode_cost += outputs.cost
        terms = self.task.reward_terms(previous_y1, outputs, self.dt)
        reward = terms["progress"] + terms["goal"] + terms["violation"] + terms["time"]
        terminated = self.task.terminated(outputs)
        info = self._info()
        info["reward_terms"] = terms
        if self.render_mode is not None:
            self._trail.append((x, y))
            if self.render_mode == "human":
                self.render()
        return self._observe(distances), reward, terminated, False, info

    def _observe(self, distances: list) -> np.ndarray:
        outputs = self._outputs
        scenario = self.scenario
        return encode_at(
            self._x, self._y, self._theta, scenario.goal, scenario.rows, distances,
            outputs.y1, outputs.y2, self.n_observed_obstacles, self.observation_range,
        )  # fmt: skip

    def _info(self) -> dict[str, Any]:
        outputs = self._outputs
        return {
            "y1": outputs.y1,
            "y2": outputs.y2,
            "clearance": outputs.clearance,
            "violation_depth": outputs.violation_depth,
            "cost": outputs.cost,
            "episode_cost": self._episode_cost,
            "is_success": self.task.success(outputs.y1),
            "in_x1": outputs.in_x1,
            "in_x2": outputs.in_x2,
            "time": self._steps * self.dt,
        }

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn(
                "You are calling render method without specifying any render mode. "
                'Set `render_mode` at initialization, e.g. gym.make("MultigoalUnicycle-v0", '
                'render_mode="rgb_array")'
            )
            return None
        if self._renderer is None:
            from multigoal_env.rendering import Renderer

            self._renderer = Renderer(self.render_mode, fps=self.metadata["render_fps"])
            self._renderer.frame_view(self.scenario, self.state)
        return self._renderer.render(self.scenario, self.state, self._trail, self.task.goal_tolerance)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
