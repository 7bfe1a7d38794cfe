"""``MultigoalUnicycle-v0``: reach the goal, keep the safety distances."""

from __future__ import annotations

from typing import Any, ClassVar, SupportsFloat

import gymnasium as gym
import numpy as np

from multigoal_env.action import make_action_space, read_action
from multigoal_env.config import ConfiguredEnv, EnvConfig
from multigoal_env.disturbance import Disturbance, DisturbanceContext
from multigoal_env.dynamics import flow
from multigoal_env.episode import (
    check_starts,
    episode_info,
    keeping_rng_on_error,
    read_reset_options,
    reset_needed,
)
from multigoal_env.mathops import SCALAR, wrap_angle
from multigoal_env.observation import encode_at
from multigoal_env.outputs import SafetyOutputs, distances_at, outputs_at, over_step, step_clearance
from multigoal_env.scenario import Scenario, ScenarioSource

__all__ = ["MultigoalUnicycleEnv"]


class MultigoalUnicycleEnv(ConfiguredEnv, gym.Env[np.ndarray, np.ndarray]):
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

    A ``float32`` ``Box`` of ``8 + 6 K`` entries with finite bounds, ``K = n_observed_obstacles``
    (:mod:`multigoal_env.observation`; ``L = observation_range``):

    | index | feature | entry | unit | bounds |
    | --- | --- | --- | --- | --- |
    | 0 | ``goal_offset_x`` | ``p_x - g_x``, position from the goal (world axes) | m | ``±L`` |
    | 1 | ``goal_offset_y`` | ``p_y - g_y``, position from the goal (world axes) | m | ``±L`` |
    | 2 | ``cos_heading`` | ``cos θ`` |  | ``±1`` |
    | 3 | ``sin_heading`` | ``sin θ`` |  | ``±1`` |
    | 4 | ``goal_ahead`` | ``g - p`` in the robot's frame: ahead | m | ``±L`` |
    | 5 | ``goal_left`` | ``g - p`` in the robot's frame: to the left | m | ``±L`` |
    | 6 | ``y1`` | ``y1 = \|p - g\|`` | m | ``[0, 2L]`` |
    | 7 | ``y2`` | ``y2 = 1 / min_i \|p - c_i\|`` | 1/m | ``[0, 1000]`` |
    | 8 + 6k | ``present`` | 1 for an observed obstacle, 0 for a padding slot |  | ``[0, 1]`` |
    | 9 + 6k | ``obstacle_ahead`` | ``c_k - p`` in the robot's frame: ahead | m | ``±L`` |
    | 10 + 6k | ``obstacle_left`` | ``c_k - p`` in the robot's frame: to the left | m | ``±L`` |
    | 11 + 6k | ``safety_distance`` | ``ρ_k``, the safety distance | m | ``[0, L]`` |
    | 12 + 6k | ``release_distance`` | ``R_k``, the release distance | m | ``[0, L]`` |
    | 13 + 6k | ``clearance`` | ``\|p - c_k\| - ρ_k``, the clearance | m | ``[-L, 2L]`` |

    Slot ``k`` holds the obstacle of ``k``-th smallest clearance; missing obstacles are padded
    (``present = 0``, zeros, clearance ``2L``). Every entry is clipped to its bounds.
    :func:`multigoal_env.decode_observation` turns an observation back into the state and obstacles
    an analytic controller needs.

    ## Rewards

    .. math::

        r_t = w_p\,(y_{1,t-1} - y_{1,t}) + w_g\,[y_{1,t} \le \text{tol}]
              - w_v\,c_t - w_\tau\,dt,

    with the progress weight ``w_p = progress_weight``, the goal bonus ``w_g = goal_bonus``, the
    violation penalty ``w_v = violation_penalty`` on a step of safety cost ``c_t = 1`` and the time
    penalty ``w_τ = time_penalty`` per second. Each term is in ``info["reward_terms"]``.

    ## Info

    On every reset and step, a new dict (:func:`multigoal_env.episode.episode_info`): ``y1``,
    ``y2``, ``clearance`` (``min_i |p - c_i| - ρ_i``), ``violation_depth``, ``cost`` (1.0 on a
    violating step, else 0.0), ``episode_cost`` (the sum so far), ``is_success``
    (``y1 <= goal_tolerance``), ``in_x1``, ``in_x2`` (the supervisor's sets), ``time`` [s],
    ``episode_safety`` (the episode's totals so far: ``length``, ``cost``, ``violating_steps``,
    ``violated``, ``success``; on the last step, the episode's:
    :data:`multigoal_env.episode.EPISODE_SAFETY_KEYS`), and on steps ``reward_terms``. All from
    :mod:`multigoal_env.outputs`.

    On a step, ``clearance``, ``violation_depth`` and ``cost`` are those of the step's whole path
    (the exact ZOH arc under the inputs actually applied, disturbance included): a step whose arc
    enters a safety disk and leaves it again is a violation, as the paper's safety is for every
    instant (:func:`multigoal_env.outputs.step_clearance`; the closed form is used whenever the
    step could reach a disk, so violations and depths are exact, and farther away ``clearance``
    is the end points', less than a step length above the path's). ``y1``, ``y2``, ``in_x1`` and
    ``in_x2`` are the state's; so is :attr:`outputs`.



    ## Starting State

    Drawn from the scenario's start distribution (outside every release disk), or given as
    ``reset(options={"state": (x, y, θ)})`` (finite, outside every safety disk). The options are
    read before anything is seeded or drawn (:func:`multigoal_env.episode.read_reset_options`), a
    start inside a safety disk is found on the drawn scenario: a rejected reset changes no state.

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

    The keywords but ``render_mode`` are those of :class:`~multigoal_env.config.EnvConfig`, with
    its defaults, and the same as the vector environment's; the validated parameters are
    :attr:`config`. Unknown keywords raise ``TypeError``.

    ## Version History

    * v0: initial release; the safety cost, clearance and depth are those of the step's path (in
      the first commits of v0 they were those of the step's end point).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["human", "rgb_array"], "render_fps": 20}

    def __init__(
        self,
        *,
        scenario: str | ScenarioSource = EnvConfig.scenario,
        dt: float = EnvConfig.dt,
        max_speed: float = EnvConfig.max_speed,
        max_turn_rate: float = EnvConfig.max_turn_rate,
        goal_tolerance: float = EnvConfig.goal_tolerance,
        n_observed_obstacles: int = EnvConfig.n_observed_obstacles,
        observation_range: float = EnvConfig.observation_range,
        progress_weight: float = EnvConfig.progress_weight,
        goal_bonus: float = EnvConfig.goal_bonus,
        violation_penalty: float = EnvConfig.violation_penalty,
        time_penalty: float = EnvConfig.time_penalty,
        terminate_on_violation: bool = EnvConfig.terminate_on_violation,
        disturbance: Disturbance | None = EnvConfig.disturbance,
        render_mode: str | None = None,
    ) -> None:
        self._config = EnvConfig(
            scenario=scenario,
            dt=dt,
            max_speed=max_speed,
            max_turn_rate=max_turn_rate,
            goal_tolerance=goal_tolerance,
            n_observed_obstacles=n_observed_obstacles,
            observation_range=observation_range,
            progress_weight=progress_weight,
            goal_bonus=goal_bonus,
            violation_penalty=violation_penalty,
            time_penalty=time_penalty,
            terminate_on_violation=terminate_on_violation,
            disturbance=disturbance,
        )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"Expected `render_mode` in {self.metadata['render_modes']} or None, "
                f"actually: {render_mode!r}"
            )
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.dt)}

        self.action_space = make_action_space()
        self.observation_space = self._config.observation.space()

        # The scenario in force (before the first reset: a draw with seed 0) and the state, as
        # plain floats for the hot path.
        self._scenario: Scenario = self.scenario_source.sample(np.random.default_rng(0))
        self._x = self._y = self._theta = 0.0
        self._outputs: SafetyOutputs | None = None
        self._disturbance_episode: Any = None
        self._steps = 0
        self._episode_cost = 0.0
        self._violating_steps = 0
        self._trail: list[tuple[float, float]] = []
        self._renderer: Any = None
        self._frame_outputs: SafetyOutputs | None = None
        self.render_annotations: dict[str, Any] = {}
        """More lines for the frames' overlay, by name (a shield writes its ``mode`` here)."""

    @property
    def scenario(self) -> Scenario:
        """The scenario in force: drawn from the scenario source at each reset."""
        return self._scenario

    @scenario.setter
    def scenario(self, value: Any) -> None:
        raise AttributeError(
            "MultigoalUnicycleEnv.scenario is drawn from the scenario source at each reset (the "
            "outputs, and a shield's sets, are of that scenario): pass scenario=... at "
            "construction, or a source whose sample() gives the scenarios you want"
        )

    @property
    def goal_tolerance(self) -> float:
        return self._config.goal_tolerance

    @property
    def max_speed(self) -> float:
        return self._config.max_speed

    @property
    def max_turn_rate(self) -> float:
        return self._config.max_turn_rate

    # ----------------------------------------------------------------------------------------
    # State and outputs

    @property
    def state(self) -> np.ndarray:
        """The state ``(x, y, θ)`` (a copy)."""
        return np.array([self._x, self._y, self._theta])

    @property
    def steps(self) -> int:
        """Steps since the reset."""
        return self._steps

    @property
    def time(self) -> float:
        """Time since the reset [s]."""
        return self._steps * self._config.dt

    @property
    def outputs(self) -> SafetyOutputs:
        """The outputs and safety quantities of the current state."""
        if self._outputs is None:
            raise reset_needed("reading the outputs")
        return self._outputs

    def outputs_at(self, state: Any) -> SafetyOutputs:
        """The outputs of any state ``(x, y, θ)`` in the scenario in force."""
        return outputs_at(float(state[0]), float(state[1]), self._scenario.goal, self._scenario.rows)

    def predict_state(self, action: Any) -> tuple[float, float, float]:
        """The state ``(x, y, θ)`` one step ahead under ``action``, without disturbance (exact ZOH).

        What the predictive supervisor checks before it lets the action through.
        """
        v, omega = self.action_scaling.inputs(action)
        x, y, theta = flow(self._x, self._y, self._theta, v, omega, self._config.dt)
        return x, y, wrap_angle(theta)

    # ----------------------------------------------------------------------------------------
    # Gymnasium API

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        request = read_reset_options(options)
        with keeping_rng_on_error(self):  # a rejected start leaves the env (its RNG too) as it was
            super().reset(seed=seed)
            scenario = self.scenario_source.sample(self.np_random)
            if request.state is not None:
                start = request.state
                distances = np.array([distances_at(float(start[0]), float(start[1]), scenario.rows)])
                check_starts(start[None], distances, scenario.safety_distances)
            else:
                start = scenario.sample_start(self.np_random)
        self._scenario = scenario
        self._x, self._y, self._theta = (
            float(start[0]),
            float(start[1]),
            wrap_angle(float(start[2])),
        )
        if self.disturbance is not None:
            self._disturbance_episode = self.disturbance.start(self.np_random)
        self._steps = 0
        distances = distances_at(self._x, self._y, scenario.rows)
        self._outputs = outputs_at(self._x, self._y, scenario.goal, scenario.rows, distances)
        self._episode_cost = self._outputs.cost
        self._violating_steps = 0
        if self.render_mode is not None:
            self._trail = [(self._x, self._y)]
            self._frame_outputs = self._outputs
            if self._renderer is not None:
                self._renderer.frame_view(scenario, self._trail)
        return self._observe(distances), self._info()

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        if self._outputs is None:
            raise reset_needed("step()")
        config = self._config
        dt = config.dt
        a0, a1 = read_action(action)
        v, omega = config.action_scaling.scale(a0, a1)
        scenario = self._scenario
        if config.disturbance is not None:
            context = DisturbanceContext(
                self.state, v, omega, dt, scenario.centers, scenario.safety_distances
            )
            d_v, d_omega = config.disturbance.draw(self.np_random, self._disturbance_episode, context=context)
            v += float(d_v)
            omega += float(d_omega)
        start = (self._x, self._y, self._theta)
        x, y, theta = flow(self._x, self._y, self._theta, v, omega, dt)
        self._x, self._y, self._theta = x, y, SCALAR.wrap(theta)
        self._steps += 1

        before = self._outputs
        distances = distances_at(x, y, scenario.rows)
        state = self._outputs = outputs_at(x, y, scenario.goal, scenario.rows, distances)
        # The safety of the whole step: its path, not only where it ends.
        path = step_clearance(start, (v, omega), dt, scenario.rows, (before.clearance, state.clearance))
        outputs = state if path == state.clearance else over_step(state, path)
        self._episode_cost += outputs.cost
        if outputs.violation:
            self._violating_steps += 1
        task = config.task
        terms = task.reward_terms(before.y1, outputs, dt)
        reward = task.reward(terms)
        terminated = task.terminated(outputs)
        info = episode_info(
            outputs,
            task,
            steps=self._steps,
            dt=dt,
            episode_cost=self._episode_cost,
            violating_steps=self._violating_steps,
        )
        info["reward_terms"] = terms
        if self.render_mode is not None:
            self._trail.append((x, y))
            self._frame_outputs = outputs  # the frame shows the step's safety: its whole path
            if self.render_mode == "human":
                self.render()
        return self._observe(distances), reward, terminated, False, info

    def _observe(self, distances: list[float]) -> np.ndarray:
        state = (self._x, self._y, self._theta)
        return encode_at(state, self._scenario, distances, self._outputs, self._config.observation)

    def _info(self) -> dict[str, Any]:
        return episode_info(
            self._outputs,
            self._config.task,
            steps=self._steps,
            dt=self._config.dt,
            episode_cost=self._episode_cost,
            violating_steps=self._violating_steps,
        )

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
            self._renderer.frame_view(self._scenario, self._trail)  # made late: the whole path
        outputs = self._frame_outputs
        return self._renderer.render(
            self._scenario,
            self.state,
            self._trail,
            self.task.goal_tolerance,
            clearance=None if outputs is None else float(outputs.clearance),
            violation=False if outputs is None else bool(outputs.violation),
            annotations=self.render_annotations,
        )

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
