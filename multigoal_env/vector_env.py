"""The native vector environment: N unicycles stepped with array operations, no Python loop."""

from __future__ import annotations

from typing import Any, ClassVar, NamedTuple

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from multigoal_env.action import make_action_space
from multigoal_env.buffers import RecycledArray
from multigoal_env.config import ConfiguredEnv, EnvConfig
from multigoal_env.disturbance import Disturbance, DisturbanceContext
from multigoal_env.dynamics import flow
from multigoal_env.episode import (
    EPISODE_SAFETY_KEYS,
    INFO_KEYS,
    batch_episode_info,
    check_starts,
    keeping_rng_on_error,
    read_reset_options,
    reset_needed,
)
from multigoal_env.mathops import ARRAY
from multigoal_env.observation import encode_batch
from multigoal_env.outputs import (
    SafetyOutputs,
    batch_outputs,
    batch_step_clearance,
    obstacle_distances,
    over_step,
)
from multigoal_env.scenario import (
    ClutterGenerator,
    LayoutBatch,
    Scenario,
    ScenarioSource,
    sample_starts,
)
from multigoal_env.validation import as_real_array, positive_int

__all__ = ["MultigoalUnicycleVectorEnv"]


def _read_only(array: np.ndarray) -> np.ndarray:
    """A read-only view of ``array``."""
    view = array.view()
    view.flags.writeable = False
    return view


def _read_only_where(condition: np.ndarray, new: np.ndarray, old: np.ndarray) -> np.ndarray:
    """``np.where(condition, new, old)``, read-only as every ``info`` array the env hands out."""
    mask = condition if new.ndim == 1 else condition.reshape(-1, *([1] * (new.ndim - 1)))
    out = np.where(mask, new, old)
    out.flags.writeable = False
    return out


def _copy_entry(value: Any) -> Any:
    """A copy of one ``info`` entry for ``final_info``: arrays copied, nested dicts (their
    ``_key`` masks dropped) entry by entry."""
    if isinstance(value, dict):
        return {k: v.copy() for k, v in value.items() if not k.startswith("_")}
    return value.copy()


class MultigoalUnicycleVectorEnv(ConfiguredEnv, VectorEnv):
    """``num_envs`` copies of :class:`~multigoal_env.env.MultigoalUnicycleEnv` in one set of arrays.

    The dynamics, outputs, observation, reward and termination are those of the single
    environment, computed by the same elementwise laws on arrays of robots
    (:mod:`multigoal_env.dynamics`, :mod:`multigoal_env.outputs`, :mod:`multigoal_env.task`).
    ``info`` carries the single environment's keys as arrays, each with its ``_key`` mask
    (Gymnasium's vector convention), and ``reward_terms`` as a dict of arrays. The arrays of the
    single environment's keys are read-only (views of the outputs, copies of the running totals:
    :func:`multigoal_env.episode.batch_episode_info`), so that nothing written into ``info``
    reaches the environment; ``final_info`` holds writable copies.

    **Seeding.** ``reset(seed=s)`` gives robot ``i`` the layout, start and disturbance episode
    that ``MultigoalUnicycleEnv.reset(seed=s + i)`` gives (as ``SyncVectorEnv`` seeds its copies),
    so that the two agree robot by robot. Everything drawn afterwards, autoresets and
    per-step disturbances, comes from the vector environment's own ``np_random``, for all robots
    at once.

    **Autoreset.** ``autoreset_mode`` is Gymnasium's: ``NEXT_STEP`` (default; a robot that ended
    is reset by the next ``step``, whose action for it is ignored), ``SAME_STEP`` (reset within
    the step, the last observation and info in ``info["final_obs"]`` and ``info["final_info"]``),
    or ``DISABLED`` (reset with ``reset(options={"reset_mask": mask})``).

    **Observations.** Every observation handed out is the caller's: the environment never writes
    into one a caller still holds (by a name, a view, a buffer export or a container). Once all are
    dropped its array is filled again for a later step instead of a new one being allocated
    (:mod:`multigoal_env.buffers`: at N = 8192 a new 852 kB array a step cost 130 to 175 page
    faults).

    **Time limit.** ``max_episode_steps`` (given by ``gymnasium.make_vec`` from the registration)
    truncates each robot's episode, as ``TimeLimit`` does for the single environment.

    **Reset options.** ``state``, ``(k, 3)`` for the ``k`` robots reset, and ``reset_mask``, read
    by the single environment's parser (:func:`multigoal_env.episode.read_reset_options`), with
    its messages, before anything is seeded or drawn; a given start inside a safety disk is found
    on the drawn layouts, before anything is installed. A rejected reset changes no robot.

    :param num_envs: the number of robots ``n``.
    :param max_episode_steps: the time limit of every robot's episode [steps], or None.
    :param autoreset_mode: Gymnasium's :class:`~gymnasium.vector.AutoresetMode` (or its value).
    :param render_mode: None only: the vector environment does not render.

    The other keywords are the single environment's (:class:`~multigoal_env.config.EnvConfig`),
    with the same defaults; the validated parameters are :attr:`config`. Unknown keywords raise
    ``TypeError``.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int,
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
        self.num_envs = num_envs
        self.max_episode_steps = max_episode_steps
        self.autoreset_mode = autoreset_mode
        self.metadata = {**self.metadata, "autoreset_mode": autoreset_mode}
        self.render_mode = None
        self.single_observation_space = self._config.observation.space()
        self.single_action_space = make_action_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

        n = self.num_envs
        self._states = np.zeros((n, 3), order="F")
        self._layouts = self._draw_layouts(np.random.default_rng(0), n)
        self._layouts_seen: tuple[LayoutBatch, LayoutBatch] | None = None  # (layouts, read-only views)
        self._steps = np.zeros(n, dtype=np.int64)
        self._episode_cost = np.zeros(n)
        self._violating_steps = np.zeros(n, dtype=np.int64)
        self._disturbance_episode: np.ndarray | None = None
        self._outputs: SafetyOutputs | None = None
        self._distances = np.zeros((n, 0))
        self._autoreset = np.zeros(n, dtype=bool)
        self._all = np.ones(n, dtype=bool)
        self._all.flags.writeable = False
        self._observation_rows = RecycledArray(np.float32)
        """The observation of every robot, feature by feature; a new one whenever a caller still
        holds the last (:mod:`multigoal_env.buffers`)."""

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

    def _draw(self, rows: np.ndarray, seed: int | None, draw_starts: bool) -> _Episodes:
        """New episodes for ``rows``, drawn but not installed: seeded robot by robot (robot ``i``
        as the single environment seeded ``seed + i``), or from ``np_random`` at once."""
        disturbance = self.disturbance
        source = self.scenario_source
        if seed is None and isinstance(source, (Scenario, ClutterGenerator)):
            rng = self.np_random
            layouts = self._draw_layouts(rng, len(rows))
            starts = self._draw_starts(rng, layouts) if draw_starts else None
            episodes = None if disturbance is None else disturbance.start(rng, n=len(rows))
            return _Episodes(layouts, starts, episodes)
        # Robot by robot: seeded (robot i as the single env seeded seed + i), or, for a source
        # that only samples scenarios, from np_random: each start from its own scenario's region.
        scenarios, starts_drawn, episodes_drawn = [], [], []
        for i in rows:
            rng = self.np_random if seed is None else seeding.np_random(int(seed) + int(i))[0]
            scenario = source.sample(rng)
            scenarios.append(scenario)
            if draw_starts:
                starts_drawn.append(scenario.sample_start(rng))
            if disturbance is not None:
                episodes_drawn.append(disturbance.start(rng))
        episodes = None
        if episodes_drawn and episodes_drawn[0] is not None:
            episodes = np.stack(episodes_drawn)
        starts = np.array(starts_drawn).reshape(-1, 3) if draw_starts else None
        return _Episodes(LayoutBatch.from_scenarios(scenarios), starts, episodes)

    def _start(self, rows: np.ndarray, episodes: _Episodes, starts: np.ndarray) -> None:
        """Install the drawn ``episodes`` for ``rows``, from the states ``starts``."""
        self._install(rows, episodes.layouts)
        if episodes.disturbance is not None:
            self._set_disturbance_episodes(rows, episodes.disturbance)
        self._states[rows] = starts
        self._states[rows, 2] = ARRAY.wrap(self._states[rows, 2])
        self._steps[rows] = 0
        self._episode_cost[rows] = 0.0
        self._violating_steps[rows] = 0

    def _restart(self, rows: np.ndarray) -> None:
        """Autoreset: new episodes for ``rows`` from ``np_random``."""
        episodes = self._draw(rows, None, draw_starts=True)
        self._start(rows, episodes, episodes.starts)

    def _install(self, rows: np.ndarray, layouts: LayoutBatch) -> None:
        """Put ``layouts`` (one per row) into :attr:`layouts`, growing the obstacle slots if need be."""
        m = layouts.centers.shape[1]
        current = self._layouts
        if m > current.centers.shape[1]:
            grown = LayoutBatch.empty(self.num_envs, m)
            k = current.centers.shape[1]
            grown.goals[:] = current.goals
            grown.centers[:, :k] = current.centers
            grown.safety_distances[:, :k] = current.safety_distances
            grown.release_distances[:, :k] = current.release_distances
            self._layouts = current = grown
        k = current.centers.shape[1]
        pad = LayoutBatch.empty(len(rows), k)
        pad.centers[:, :m] = layouts.centers
        pad.safety_distances[:, :m] = layouts.safety_distances
        pad.release_distances[:, :m] = layouts.release_distances
        current.goals[rows] = layouts.goals
        current.centers[rows] = pad.centers
        current.safety_distances[rows] = pad.safety_distances
        current.release_distances[rows] = pad.release_distances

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
        request = read_reset_options(options, num_envs=self.num_envs)
        rows, given = request.rows, request.state
        with keeping_rng_on_error(self):  # a rejected start leaves the env (its RNG too) as it was
            super().reset(seed=seed)
            episodes = self._draw(rows, seed, draw_starts=given is None)
            if given is not None:
                layouts = episodes.layouts
                distances = obstacle_distances(given[:, :2], layouts.centers)
                check_starts(given, distances, layouts.safety_distances, robots=rows)
        self._start(rows, episodes, episodes.starts if given is None else given)
        self._outputs = self._evaluate()
        self._episode_cost[rows] = self._outputs.cost[rows]
        self._autoreset[rows] = False
        return self._observe(), self._info(self._outputs)

    def step(
        self, actions: Any, *, validated: bool = False
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """One step of every robot under ``actions`` ``(n, 2)`` (read by :meth:`read_actions`).

        ``validated``: ``actions`` are already read (finite, ``(n, 2)``, within ``[-1, 1]``, as
        :meth:`read_actions` returns them or their cast to the action dtype): a shield that has
        read and certified them steps the environment without a second reading (only their
        finiteness is checked again, by one sum).
        """
        if self._outputs is None:
            raise reset_needed("step()")
        if validated:
            actions = np.asarray(actions, dtype=np.float64)
            if not np.isfinite(np.add.reduce(actions, axis=None)):  # never a NaN into the state
                actions = self.read_actions(actions)  # (raises, naming the row)
        else:
            actions = self.read_actions(actions)
        v, omega = self.action_scaling.scale(actions[:, 0], actions[:, 1])
        if self.disturbance is not None:
            layouts = self._layouts
            context = DisturbanceContext(
                self._states, v, omega, self.dt, layouts.centers, layouts.safety_distances
            )
            drawn = self.disturbance.draw(
                self.np_random, self._disturbance_episode, n=self.num_envs, context=context
            )
            v = v + drawn[:, 0]
            omega = omega + drawn[:, 1]
        mode = self.autoreset_mode
        # NEXT_STEP: the robots that ended last step start afresh now, and do not move.
        restart = None
        if mode == AutoresetMode.NEXT_STEP and self._autoreset.any():
            restart = np.flatnonzero(self._autoreset)
        if restart is not None and len(restart):
            self._restart(restart)
            restarted = self._states[restart].copy()
        start = self._states  # kept as the step's start: the new states go into a new array
        x, y, theta = flow(start[:, 0], start[:, 1], start[:, 2], v, omega, self.dt)
        states = self._states = np.empty_like(start)
        states[:, 0], states[:, 1], states[:, 2] = x, y, ARRAY.wrap(theta)
        self._steps += 1
        before = self._outputs
        if restart is not None and len(restart):
            states[restart] = restarted
            self._steps[restart] = 0
        state = self._outputs = self._evaluate()
        # The safety of the whole step: its path, not only where it ends.
        path = batch_step_clearance(
            start, (v, omega), self.dt, self._layouts, (before.clearance, state.clearance)
        )
        if restart is not None and len(restart):  # a restarted robot did not move: its start counts
            path[restart] = state.clearance[restart]
        outputs = over_step(state, path)
        self._episode_cost += outputs.cost
        self._violating_steps += outputs.violation
        task = self.task
        terms = task.reward_terms(before.y1, outputs, self.dt)
        rewards = task.reward(terms)
        terms["time"] = np.full(self.num_envs, terms["time"])  # the one term that is not per robot
        terminated = task.terminated(outputs)
        if self.max_episode_steps is None:
            truncated = np.zeros(self.num_envs, dtype=bool)
        else:
            truncated = (self._steps >= self.max_episode_steps) & ~terminated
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
            final_info = {k: _copy_entry(v) for k, v in info.items() if not k.startswith("_")}
            info["final_obs"] = obs.copy()
            info["_final_obs"] = done.copy()
            info["final_info"] = final_info
            info["_final_info"] = done.copy()
            self._restart(rows)
            started = self._evaluate(rows)  # the new episodes' starts (the step's path is the old one's)
            self._episode_cost[rows] = started.cost[rows]
            fresh = self._info(started)
            for key in INFO_KEYS:  # the new episodes' entries for the robots that ended
                if key == "episode_safety":
                    for total in EPISODE_SAFETY_KEYS:
                        info[key][total] = _read_only_where(done, fresh[key][total], info[key][total])
                else:
                    info[key] = _read_only_where(done, fresh[key], info[key])
            obs[rows] = self._observe(rows)
        if mode == AutoresetMode.NEXT_STEP:
            self._autoreset = done
        return obs, rewards, terminated, truncated, info

    # ------------------------------------------------------------------------------------------
    # Helpers

    def read_actions(self, actions: Any) -> np.ndarray:
        """``actions`` as a finite ``(n, 2)`` float array clipped to ``[-1, 1]``, or ``ValueError``.

        The single environment's rule (:func:`~multigoal_env.action.read_action`), row by row: an
        array of another kind than real numbers (bool, complex, object) is refused, not cast.
        """
        if isinstance(actions, np.ndarray) and actions.dtype.kind not in "fiu":
            raise ValueError(
                f"Expected `actions` of a numeric dtype, shape ({self.num_envs}, 2), actually: shape "
                f"{actions.shape}, dtype {actions.dtype}"
            )
        try:
            if isinstance(actions, np.ndarray):
                array = np.asarray(actions, dtype=np.float64)
            else:
                array = as_real_array(actions)  # lists: no bools, strings or complex numbers cast
        except (TypeError, ValueError, OverflowError):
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
        layouts = self._layouts
        if rows is None:
            self._distances = obstacle_distances(self._states[:, :2], layouts.centers)
            return batch_outputs(self._states[:, :2], layouts, self._distances)
        positions = self._states[rows, :2]
        sub = layouts.take(rows)
        distances = obstacle_distances(positions, sub.centers)
        self._distances[rows] = distances
        for full, part in zip(self._outputs, batch_outputs(positions, sub, distances)):
            full[rows] = part
        return self._outputs

    # The robots' state, as the shields read it: read-only views (writing into one raises
    # ``ValueError``), so that nothing outside the environment makes its outputs stale; a robot
    # is put somewhere by ``reset(options={"state": ...})``, which checks and evaluates it.

    @property
    def states(self) -> np.ndarray:
        """The states ``(x, y, θ)`` of the robots, ``(n, 3)`` (Fortran order: columns
        contiguous), read-only."""
        return _read_only(self._states)

    @states.setter
    def states(self, value: Any) -> None:
        raise AttributeError(
            "MultigoalUnicycleVectorEnv.states is the environment's own (its outputs, and a "
            "shield's decisions, are of those states): put robots somewhere with "
            "reset(options={'state': ..., 'reset_mask': ...})"
        )

    @property
    def layouts(self) -> LayoutBatch:
        """The layouts in force, padded (:class:`~multigoal_env.scenario.LayoutBatch`), read-only."""
        seen = self._layouts_seen
        if seen is None or seen[0] is not self._layouts:  # new slots since: new views
            layouts = self._layouts
            arrays = (layouts.goals, layouts.centers, layouts.safety_distances, layouts.release_distances)
            views = LayoutBatch(*(_read_only(a) for a in arrays))
            seen = self._layouts_seen = (layouts, views)
        return seen[1]

    @property
    def steps(self) -> np.ndarray:
        """Steps since each robot's reset, read-only."""
        return _read_only(self._steps)

    @property
    def outputs(self) -> SafetyOutputs:
        """The outputs of the current states (read-only views)."""
        if self._outputs is None:
            raise reset_needed("reading the outputs")
        return SafetyOutputs(*(_read_only(value) for value in self._outputs))

    @property
    def time(self) -> np.ndarray:
        """Time since each robot's reset [s]."""
        return self._steps * self.dt

    def predict_states(self, actions: Any, *, validated: bool = False) -> np.ndarray:
        """The states one step ahead under ``actions`` ``(n, 2)``, without disturbance.

        ``validated``: ``actions`` already went through :meth:`read_actions`.
        """
        if not validated:
            actions = self.read_actions(actions)
        s = self._states
        v, omega = self.action_scaling.scale(actions[:, 0], actions[:, 1])
        x, y, theta = flow(s[:, 0], s[:, 1], s[:, 2], v, omega, self.dt)
        predicted = np.empty((self.num_envs, 3), order="F")
        predicted[:, 0], predicted[:, 1], predicted[:, 2] = x, y, ARRAY.wrap(theta)
        return predicted

    def _observe(self, rows: np.ndarray | None = None) -> np.ndarray:
        """The observations of all robots, or of ``rows``."""
        spec = self._config.observation
        if rows is None:
            out = self._observation_rows.take((spec.size, self.num_envs))
            return encode_batch(self._states, self._layouts, self._distances, self._outputs, spec, out)
        outputs = SafetyOutputs(*(value[rows] for value in self._outputs))
        layouts, distances = self._layouts.take(rows), self._distances[rows]
        return encode_batch(self._states[rows], layouts, distances, outputs, spec)

    def _info(self, outputs: SafetyOutputs) -> dict[str, Any]:
        return batch_episode_info(
            outputs,
            self.task,
            steps=self._steps,
            dt=self.dt,
            episode_cost=self._episode_cost,
            violating_steps=self._violating_steps,
            mask=self._all,
        )

    def scenario(self, i: int) -> Scenario:
        """Robot ``i``'s layout in force, as a :class:`~multigoal_env.scenario.Scenario`."""
        return self._layouts.scenario(i, name=getattr(self.scenario_source, "name", "custom"))

    def __repr__(self) -> str:
        return f"MultigoalUnicycleVectorEnv(num_envs={self.num_envs})"


class _Episodes(NamedTuple):
    """New episodes for some robots, drawn and not yet installed."""

    layouts: LayoutBatch
    starts: np.ndarray | None
    disturbance: np.ndarray | None
