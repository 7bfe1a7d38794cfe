"""The native vector environment: N unicycles stepped with array operations, no Python loop."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from multigoal_env.action import DEFAULT_MAX_SPEED, DEFAULT_MAX_TURN_RATE
from multigoal_env.disturbance import Disturbance
from multigoal_env.dynamics import flow
from multigoal_env.env import MultigoalUnicycleEnv
from multigoal_env.mathops import ARRAY
from multigoal_env.observation import encode_batch
from multigoal_env.outputs import SafetyOutputs, batch_outputs, obstacle_distances
from multigoal_env.scenario import (
    ClutterGenerator,
    LayoutBatch,
    Scenario,
    ScenarioSource,
    sample_starts,
)
from multigoal_env.validation import positive_int

__all__ = ["MultigoalUnicycleVectorEnv"]

_RESET_OPTIONS = ("state", "reset_mask")
_INFO_KEYS = (
    "y1", "y2", "clearance", "violation_depth", "cost", "episode_cost",
    "is_success", "in_x1", "in_x2", "time",
)  # fmt: skip


class MultigoalUnicycleVectorEnv(VectorEnv):
    """``num_envs`` copies of :class:`~multigoal_env.env.MultigoalUnicycleEnv` in one set of arrays.

    The dynamics, outputs, observation, reward and termination are those of the single
    environment, computed by the same elementwise laws on arrays of robots
    (:mod:`multigoal_env.dynamics`, :mod:`multigoal_env.outputs`, :mod:`multigoal_env.task`).
    ``info`` carries the single environment's keys as arrays, each with its ``_key`` mask
    (Gymnasium's vector convention), and ``reward_terms`` as a dict of arrays.

    **Seeding.** ``reset(seed=s)`` gives robot ``i`` the layout, start and disturbance episode
    that ``MultigoalUnicycleEnv.reset(seed=s + i)`` gives (as ``SyncVectorEnv`` seeds its copies),
    so that the two agree robot by robot. Everything drawn afterwards, autoresets and
    per-step disturbances, comes from the vector environment's own ``np_random``, for all robots
    at once.

    **Autoreset.** ``autoreset_mode`` is Gymnasium's: ``NEXT_STEP`` (default; a robot that ended
    is reset by the next ``step``, whose action for it is ignored), ``SAME_STEP`` (reset within
    the step, the last observation and info in ``info["final_obs"]`` and ``info["final_info"]``),
    or ``DISABLED`` (reset with ``reset(options={"reset_mask": mask})``).

    **Time limit.** ``max_episode_steps`` (given by ``gymnasium.make_vec`` from the registration)
    truncates each robot's episode, as ``TimeLimit`` does for the single environment.

    The other keyword arguments are the single environment's; rendering is not offered.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int,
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
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: None = None,
    ) -> None:
        num_envs = positive_int("num_envs", num_envs)
        if max_episode_steps is not None:
            max_episode_steps = positive_int("max_episode_steps", max_episode_steps)
        try:
            autoreset_mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(
                f"Expected `autoreset_mode` in {[m.value for m in AutoresetMode]}, actually: "
                f"{autoreset_mode!r}"
            ) from None
        if render_mode is not None:
            raise ValueError(f"The vector environment does not render, got `render_mode`={render_mode!r}")
        # One single environment holds the validated parameters, the spaces, and the per-robot
        # seeded draws of reset(seed=...): one source for all of them.
        self.single_env = MultigoalUnicycleEnv(
            scenario=scenario, dt=dt, max_speed=max_speed, max_turn_rate=max_turn_rate,
            goal_tolerance=goal_tolerance, n_observed_obstacles=n_observed_obstacles,
            observation_range=observation_range, progress_weight=progress_weight,
            goal_bonus=goal_bonus, violation_penalty=violation_penalty, time_penalty=time_penalty,
            terminate_on_violation=terminate_on_violation, disturbance=disturbance,
        )  # fmt: skip
        single = self.single_env
        self.num_envs = int(num_envs)
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.autoreset_mode = autoreset_mode
        self.metadata = {**self.metadata, "autoreset_mode": autoreset_mode}
        self.render_mode = None
        self.dt = single.dt
        self.task = single.task
        self.action_scaling = single.action_scaling
        self.disturbance = single.disturbance
        self.scenario_source = single.scenario_source
        self.single_observation_space = single.observation_space
        self.single_action_space = single.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

        n = self.num_envs
        self.states = np.zeros((n, 3), order="F")
        """The states ``(x, y, θ)`` of the robots, ``(n, 3)`` (Fortran order: columns contiguous)."""
        self.layouts = self._draw_layouts(np.random.default_rng(0), n)
        """The layouts in force, padded: :class:`~multigoal_env.scenario.LayoutBatch`."""
        self.steps = np.zeros(n, dtype=np.int64)
        self._episode_cost = np.zeros(n)
        self._disturbance_episode: np.ndarray | None = None
        self._outputs: SafetyOutputs | None = None
        self._distances = np.zeros((n, 0))
        self._autoreset = np.zeros(n, dtype=bool)
        self._all = np.ones(n, dtype=bool)
        self._all.flags.writeable = False

    # ------------------------------------------------------------------------------------------
    # Draws

    def _draw_layouts(self, rng: np.random.Generator, n: int) -> LayoutBatch:
        source = self.scenario_source
        if isinstance(source, Scenario):
            return LayoutBatch.from_scenarios([source]).tile(n)
        if isinstance(source, ClutterGenerator):
            return source.sample_batch(rng, n)
        return LayoutBatch.from_scenarios([source.sample(rng) for _ in range(n)])

    def _draw_starts(self, rng: np.random.Generator, layouts: LayoutBatch) -> np.ndarray:
        source = self.scenario_source
        region = source.start if isinstance(source, Scenario) else None
        if isinstance(source, ClutterGenerator):
            region = source.start_region
        if region is None:
            raise ValueError(
                "The vector environment draws starts from a Scenario's or a ClutterGenerator's "
                "start region; this scenario source has none: pass reset(options={'state': ...})"
            )
        return sample_starts(rng, region, layouts)

    def _install(self, rows: np.ndarray, layouts: LayoutBatch) -> None:
        """Put ``layouts`` (one per row) into :attr:`layouts`, growing the obstacle slots if need be."""
        m = layouts.centers.shape[1]
        current = self.layouts
        if m > current.centers.shape[1]:
            grown = LayoutBatch.empty(self.num_envs, m)
            k = current.centers.shape[1]
            grown.goals[:] = current.goals
            grown.centers[:, :k] = current.centers
            grown.safety_distances[:, :k] = current.safety_distances
            grown.release_distances[:, :k] = current.release_distances
            self.layouts = current = grown
        k = current.centers.shape[1]
        pad = LayoutBatch.empty(len(rows), k)
        pad.centers[:, :m] = layouts.centers
        pad.safety_distances[:, :m] = layouts.safety_distances
        pad.release_distances[:, :m] = layouts.release_distances
        current.goals[rows] = layouts.goals
        current.centers[rows] = pad.centers
        current.safety_distances[rows] = pad.safety_distances
        current.release_distances[rows] = pad.release_distances

    def _reset_rows(self, rows: np.ndarray, seed: int | None, states: np.ndarray | None) -> None:
        """Draw new episodes for ``rows``: seeded robot by robot, or from ``np_random`` at once."""
        if seed is not None:
            scenarios, starts, episodes = [], [], []
            for i in rows:
                rng, _ = seeding.np_random(int(seed) + int(i))
                scenario = self.scenario_source.sample(rng)
                scenarios.append(scenario)
                if states is None:
                    starts.append(scenario.sample_start(rng))
                if self.disturbance is not None:
                    episodes.append(self.disturbance.start(rng))
            layouts = LayoutBatch.from_scenarios(scenarios)
            self._install(rows, layouts)
            drawn = np.array(starts) if states is None else None
            if self.disturbance is not None and episodes[0] is not None:
                self._set_disturbance_episodes(rows, np.stack(episodes))
        else:
            rng = self.np_random
            layouts = self._draw_layouts(rng, len(rows))
            self._install(rows, layouts)
            drawn = self._draw_starts(rng, layouts) if states is None else None
            if self.disturbance is not None:
                episodes = self.disturbance.start(rng, n=len(rows))
                if episodes is not None:
                    self._set_disturbance_episodes(rows, episodes)
        start = states if states is not None else drawn
        self.states[rows] = start
        self.states[rows, 2] = ARRAY.wrap(self.states[rows, 2])
        self.steps[rows] = 0
        self._episode_cost[rows] = 0.0

    def _set_disturbance_episodes(self, rows: np.ndarray, episodes: np.ndarray) -> None:
        """What the disturbance model keeps per episode (a drawn bias), ``(len(rows), 2)``."""
        if self._disturbance_episode is None:
            self._disturbance_episode = np.zeros((self.num_envs, 2))
        self._disturbance_episode[rows] = episodes

    # ------------------------------------------------------------------------------------------
    # The Gymnasium vector API

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = {} if options is None else options
        if not isinstance(options, dict):
            raise ValueError(f"Expected `options` to be a dict or None, actually: {options!r}")
        unknown = sorted(set(options) - set(_RESET_OPTIONS))
        if unknown:
            raise ValueError(f"Unknown reset option(s) {unknown}; known options: {list(_RESET_OPTIONS)}")
        mask = options.get("reset_mask")
        if mask is None:
            rows = np.arange(self.num_envs)
        else:
            mask = np.asarray(mask)
            if mask.shape != (self.num_envs,) or mask.dtype != bool:
                raise ValueError(
                    f"Expected `reset_mask` to be a bool array of shape ({self.num_envs},), "
                    f"actually: {options['reset_mask']!r}"
                )
            rows = np.flatnonzero(mask)
        states = options.get("state")
        if states is not None:
            states = np.asarray(states, dtype=np.float64)
            if states.shape != (len(rows), 3) or not np.all(np.isfinite(states)):
                raise ValueError(
                    f'Expected `options["state"]` to be finite, of shape ({len(rows)}, 3), '
                    f"actually: {options['state']!r}"
                )
        self._reset_rows(rows, seed, states)
        if states is not None:
            outputs = self._evaluate()
            inside = np.flatnonzero(outputs.violation[rows])
            if len(inside):
                raise ValueError(
                    'Expected `options["state"]` outside every safety disk, actually: robot '
                    f"{int(rows[inside[0]])} is inside one, at {states[inside[0]].tolist()}"
                )
        self._outputs = self._evaluate()
        self._episode_cost[rows] = self._outputs.cost[rows]
        self._autoreset[rows] = False
        return self._observe(), self._info(self._outputs)

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if self._outputs is None:
            raise RuntimeError("Call reset() before step()")
        actions = self.read_actions(actions)
        v = actions[:, 0] * self.action_scaling.max_speed
        omega = actions[:, 1] * self.action_scaling.max_turn_rate
        if self.disturbance is not None:
            drawn = self.disturbance.draw(self.np_random, self._disturbance_episode, n=self.num_envs)
            v = v + drawn[:, 0]
            omega = omega + drawn[:, 1]
        mode = self.autoreset_mode
        # NEXT_STEP: the robots that ended last step start afresh now, and do not move.
        restart = None
        if mode == AutoresetMode.NEXT_STEP and self._autoreset.any():
            restart = np.flatnonzero(self._autoreset)
        if restart is not None and len(restart):
            self._reset_rows(restart, None, None)
            restarted = self.states[restart].copy()
        states = self.states
        x, y, theta = flow(states[:, 0], states[:, 1], states[:, 2], v, omega, self.dt)
        states[:, 0], states[:, 1], states[:, 2] = x, y, ARRAY.wrap(theta)
        self.steps += 1
        previous_y1 = self._outputs.y1
        if restart is not None and len(restart):
            states[restart] = restarted
            self.steps[restart] = 0
        outputs = self._outputs = self._evaluate()
        self._episode_cost += outputs.cost
        terms = self.task.reward_terms(previous_y1, outputs, self.dt)
        terms["time"] = np.full(self.num_envs, terms["time"])  # the one term that is not per robot
        rewards = terms["progress"] + terms["goal"] + terms["violation"] + terms["time"]
        terminated = self.task.terminated(outputs)
        if self.max_episode_steps is None:
            truncated = np.zeros(self.num_envs, dtype=bool)
        else:
            truncated = (self.steps >= self.max_episode_steps) & ~terminated
        if restart is not None and len(restart):
            self._episode_cost[restart] = outputs.cost[restart]
            for value in terms.values():
                value[restart] = 0.0
            rewards[restart] = 0.0
            terminated[restart] = False
            truncated[restart] = False
        info = self._info(outputs)
        info["reward_terms"] = terms
        info["_reward_terms"] = self._all
        obs = self._observe()
        done = terminated | truncated
        if mode == AutoresetMode.SAME_STEP and done.any():
            rows = np.flatnonzero(done)
            final_info = {k: v.copy() for k, v in info.items() if not k.startswith("_")}
            final_info["reward_terms"] = {k: v.copy() for k, v in terms.items()}
            info["final_obs"] = obs.copy()
            info["_final_obs"] = done.copy()
            info["final_info"] = final_info
            info["_final_info"] = done.copy()
            self._reset_rows(rows, None, None)
            self._evaluate(rows)
            self._episode_cost[rows] = outputs.cost[rows]
            fresh = self._info(outputs)
            for key in _INFO_KEYS:
                info[key][rows] = fresh[key][rows]
            obs[rows] = self._observe(rows)
        if mode == AutoresetMode.NEXT_STEP:
            self._autoreset = done
        return obs, rewards, terminated, truncated, info

    # ------------------------------------------------------------------------------------------
    # Helpers

    def read_actions(self, actions: Any) -> np.ndarray:
        """``actions`` as a finite ``(n, 2)`` float array clipped to ``[-1, 1]``, or ``ValueError``."""
        try:
            array = np.asarray(actions, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(
                f"Expected `actions` to be finite numbers of shape ({self.num_envs}, 2), "
                f"actually: {actions!r}"
            ) from None
        if array.shape != (self.num_envs, 2):
            raise ValueError(f"Expected `actions` of shape ({self.num_envs}, 2), actually: {array.shape}")
        # One reduction tells whether all are finite (a NaN or an infinity makes the sum so);
        # only then, or on overflow of the sum, look row by row.
        if not np.isfinite(np.add.reduce(array, axis=None)):
            bad = np.flatnonzero(~np.all(np.isfinite(array), axis=1))
            if len(bad):
                row = int(bad[0])
                values = array[row].tolist()
                raise ValueError(f"Expected `actions` to be finite, actually: row {row} is {values}")
        return np.clip(array, -1.0, 1.0)

    def _evaluate(self, rows: np.ndarray | None = None) -> SafetyOutputs:
        """The outputs of the current states (of ``rows`` only: updated in place); keeps the
        distances to the obstacles for the observation."""
        layouts = self.layouts
        if rows is None:
            self._distances = obstacle_distances(self.states[:, :2], layouts.centers)
            return batch_outputs(
                self.states[:, :2], layouts.goals, layouts.centers,
                layouts.safety_distances, layouts.release_distances, self._distances,
            )  # fmt: skip
        positions = self.states[rows, :2]
        distances = obstacle_distances(positions, layouts.centers[rows])
        self._distances[rows] = distances
        sub = batch_outputs(
            positions, layouts.goals[rows], layouts.centers[rows], layouts.safety_distances[rows],
            layouts.release_distances[rows], distances,
        )  # fmt: skip
        for full, part in zip(self._outputs, sub):
            full[rows] = part
        return self._outputs

    @property
    def outputs(self) -> SafetyOutputs:
        """The outputs of the current states."""
        if self._outputs is None:
            raise RuntimeError("Call reset() before reading the outputs")
        return self._outputs

    @property
    def time(self) -> np.ndarray:
        """Time since each robot's reset [s]."""
        return self.steps * self.dt

    def predict_states(self, actions: Any, *, validated: bool = False) -> np.ndarray:
        """The states one step ahead under ``actions`` ``(n, 2)``, without disturbance.

        ``validated``: ``actions`` already went through :meth:`read_actions`.
        """
        if not validated:
            actions = self.read_actions(actions)
        s = self.states
        x, y, theta = flow(
            s[:, 0], s[:, 1], s[:, 2], actions[:, 0] * self.action_scaling.max_speed,
            actions[:, 1] * self.action_scaling.max_turn_rate, self.dt,
        )  # fmt: skip
        predicted = np.empty((self.num_envs, 3), order="F")
        predicted[:, 0], predicted[:, 1], predicted[:, 2] = x, y, ARRAY.wrap(theta)
        return predicted

    def _observe(self, rows: np.ndarray | None = None) -> np.ndarray:
        """The observations of all robots, or of ``rows``."""
        layouts, outputs = self.layouts, self._outputs
        every = slice(None) if rows is None else rows
        return encode_batch(
            self.states[every], layouts.goals[every], layouts.centers[every],
            layouts.safety_distances[every], layouts.release_distances[every],
            self._distances[every], outputs.y1[every], outputs.y2[every],
            self.single_env.n_observed_obstacles, self.single_env.observation_range,
        )  # fmt: skip

    def _info(self, outputs: SafetyOutputs) -> dict[str, Any]:
        # The outputs' arrays are new at every evaluation; y1, which the next step's reward
        # reads, is handed out as a copy, so that nothing a caller does to info reaches the env.
        info: dict[str, Any] = {
            "y1": outputs.y1.copy(),
            "y2": outputs.y2,
            "clearance": outputs.clearance,
            "violation_depth": outputs.violation_depth,
            "cost": outputs.cost,
            "episode_cost": self._episode_cost.copy(),
            "is_success": self.task.success(outputs.y1),
            "in_x1": outputs.in_x1,
            "in_x2": outputs.in_x2,
            "time": self.steps * self.dt,
        }
        for key in _INFO_KEYS:
            info["_" + key] = self._all
        return info

    def scenario(self, i: int) -> Scenario:
        """Robot ``i``'s layout in force, as a :class:`~multigoal_env.scenario.Scenario`."""
        return self.layouts.scenario(i, name=getattr(self.scenario_source, "name", "custom"))

    def __repr__(self) -> str:
        return f"MultigoalUnicycleVectorEnv(num_envs={self.num_envs})"
