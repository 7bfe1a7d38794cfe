"""The control-barrier-function safety filter as a shield: for one robot and for a batch.

The standard modern alternative to the paper's supervisor, beside it on the same contract
(:mod:`wrappers.shielding`): the action given to ``step`` is the nominal one, and the filter
applies the action nearest to it whose inputs satisfy the CBF condition of every obstacle
(:mod:`wrappers.cbf`: the look-ahead-point barrier, the linear class-K function ``γ h``, the
look-ahead velocity metric, the exact two-variable QP). Where the QP is infeasible (possible only
from a state outside the barrier's safe set) the filter applies the documented fallback of
:func:`wrappers.cbf.solve_qp_batch` and reports ``info["filter_feasible"] = False``.

Unlike the supervisor's certificate, the CBF condition is a continuous-time one: it does not
certify a step of finite length, nor guard against a disturbance (``margin`` is the usual
remedy). The benchmark measures what that costs.

``info`` gains, on every step, ``nominal_action`` and ``applied_action`` (the shields' keys),
``filter_active`` (the action was changed), ``filter_feasible`` and ``barrier``
(:math:`\\min_i h_i` [m²] at the state the filter acted on; ``inf`` without obstacles); on reset,
``barrier``.
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium.utils import RecordConstructorArgs
from gymnasium.vector import VectorWrapper

from multigoal_env.env import MultigoalUnicycleEnv
from multigoal_env.vector_env import MultigoalUnicycleVectorEnv
from wrappers.cbf import CBFParameters, barrier_batch, filter_batch, filter_one
from wrappers.shielding import (
    add_episode_counts,
    add_vector_info,
    check_shielded_env,
    check_stepped_once,
    read_nominal,
    read_nominal_batch,
    step_base,
)

__all__ = ["FILTER_INFO_KEYS", "CBFSafetyFilter", "VectorCBFSafetyFilter"]

FILTER_INFO_KEYS = ("nominal_action", "applied_action", "filter_active", "filter_feasible", "barrier")
"""What a CBF filter adds to ``info`` on every step."""


class CBFSafetyFilter(gym.Wrapper[np.ndarray, np.ndarray, np.ndarray, np.ndarray], RecordConstructorArgs):
    """A CBF safety filter around ``MultigoalUnicycleEnv`` (see the module docstring).

    :param env: a ``MultigoalUnicycleEnv``, possibly wrapped (``gymnasium.make`` output), with no
        action wrapper in between (``TypeError``).
    :param lookahead: :math:`l`, the look-ahead distance [m], > 0.
    :param gamma: :math:`γ` of the class-K function :math:`α(h) = γ h` [1/s], > 0.
    :param margin: :math:`μ`, kept beyond every safety distance [m], >= 0.
    """

    is_shield = True
    """A shield: another shield refuses to wrap it (:mod:`wrappers.shielding`)."""

    def __init__(self, env: gym.Env, lookahead: float = 0.1, gamma: float = 5.0, margin: float = 0.0) -> None:
        RecordConstructorArgs.__init__(self, lookahead=lookahead, gamma=gamma, margin=margin)
        gym.Wrapper.__init__(self, env)
        self._base: MultigoalUnicycleEnv = check_shielded_env(
            env, MultigoalUnicycleEnv, wrapper="CBFSafetyFilter"
        )
        self.parameters = CBFParameters(lookahead=lookahead, gamma=gamma, margin=margin)
        """The filter's :class:`~wrappers.cbf.CBFParameters` (validated)."""
        self._dtype = self._base.action_space.dtype
        self._overridden_steps = 0

    def _barrier(self) -> float:
        base, p = self._base, self.parameters
        scenario = base.scenario
        h = barrier_batch(
            np.asarray(base.state)[None],
            scenario.centers[None],
            scenario.safety_distances[None],
            p.lookahead,
            p.margin,
        )
        return float(h.min(initial=np.inf))

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        info["barrier"] = self._barrier()
        self._overridden_steps = 0
        add_episode_counts(info, {"overridden_steps": 0})
        return obs, info

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        base = self._base
        nominal = read_nominal(action, self._dtype)
        scaling = base.action_scaling
        a0, a1 = nominal.tolist()
        v, omega = scaling.scale(a0, a1)
        scenario = base.scenario
        u, feasible, barrier = filter_one(
            base.state,
            (v, omega),
            scenario.centers,
            scenario.safety_distances,
            self.parameters,
            scaling.max_speed,
            scaling.max_turn_rate,
        )
        v_f, omega_f = float(u[0]), float(u[1])
        active = v_f != v or omega_f != omega
        applied = scaling.to_action(v_f, omega_f).astype(self._dtype) if active else nominal
        steps = base.steps
        obs, reward, terminated, truncated, info = self.env.step(applied)
        if base.steps != steps + 1:  # a layer in between stepped it unseen (check_stepped_once)
            check_stepped_once(steps, base.steps, wrapper="CBFSafetyFilter")
        info["nominal_action"] = nominal
        info["applied_action"] = applied.copy() if applied is nominal else applied
        info["filter_active"] = active
        info["filter_feasible"] = bool(feasible)
        info["barrier"] = float(barrier)
        self._overridden_steps += active
        add_episode_counts(info, {"overridden_steps": self._overridden_steps})
        return obs, reward, terminated, truncated, info


class VectorCBFSafetyFilter(VectorWrapper):
    """:class:`CBFSafetyFilter` for every robot of a :class:`~multigoal_env.MultigoalUnicycleVectorEnv`.

    The same filter robot by robot, the QP solved for the whole batch at once in NumPy
    (:func:`wrappers.cbf.filter_batch`); ``info`` gains the single filter's keys as arrays
    (``nominal_action`` and ``applied_action`` as ``(n, 2)``), with their ``_key`` masks.

    :param env: the native vector environment (possibly wrapped, no action wrapper in between).
    :param lookahead: :math:`l` [m], > 0.
    :param gamma: :math:`γ` [1/s], > 0.
    :param margin: :math:`μ` [m], >= 0.
    """

    is_shield = True
    """A shield: another shield refuses to wrap it (:mod:`wrappers.shielding`)."""

    def __init__(
        self, env: MultigoalUnicycleVectorEnv, lookahead: float = 0.1, gamma: float = 5.0, margin: float = 0.0
    ) -> None:
        super().__init__(env)
        self._base: MultigoalUnicycleVectorEnv = check_shielded_env(
            env, MultigoalUnicycleVectorEnv, wrapper="VectorCBFSafetyFilter"
        )
        self.parameters = CBFParameters(lookahead=lookahead, gamma=gamma, margin=margin)
        """The filter's :class:`~wrappers.cbf.CBFParameters` (validated)."""
        self._all = np.ones(self.num_envs, dtype=bool)
        self._all.flags.writeable = False
        self._overridden_steps = np.zeros(self.num_envs, dtype=np.int64)

    def _barriers(self) -> np.ndarray:
        base, p = self._base, self.parameters
        layouts = base.layouts
        h = barrier_batch(base.states, layouts.centers, layouts.safety_distances, p.lookahead, p.margin)
        return h.min(axis=1, initial=np.inf)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        add_vector_info(info, {"barrier": self._barriers()}, self._all)
        mask = options.get("reset_mask") if options else None
        self._overridden_steps[self._all if mask is None else np.asarray(mask, dtype=bool)] = 0
        add_episode_counts(info, {"overridden_steps": self._overridden_steps.copy()}, self._all)
        return obs, info

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        base = self._base
        nominal = read_nominal_batch(base, actions)
        scaling = base.action_scaling
        wide = nominal.astype(np.float64)
        v, omega = scaling.scale(wide[:, 0], wide[:, 1])
        layouts = base.layouts
        u, feasible, barrier = filter_batch(
            base.states,
            np.stack([v, omega], axis=-1),
            layouts.centers,
            layouts.safety_distances,
            self.parameters,
            scaling.max_speed,
            scaling.max_turn_rate,
        )
        active = (u[:, 0] != v) | (u[:, 1] != omega)
        applied = nominal.copy()
        if active.any():
            applied[active] = scaling.to_action(u[active, 0], u[active, 1]).astype(applied.dtype)
        obs, rewards, terminated, truncated, info = step_base(
            self.env, base, applied, wrapper="VectorCBFSafetyFilter"
        )
        acted = {
            "nominal_action": nominal,
            "applied_action": applied,
            "filter_active": active,
            "filter_feasible": feasible,
            "barrier": barrier,
        }
        counts = self._overridden_steps
        counts += active
        if "final_info" in info:  # SAME_STEP autoreset: the step's own info, for the robots that ended
            info["final_info"].update({key: value.copy() for key, value in acted.items()})
            add_episode_counts(info["final_info"], {"overridden_steps": counts.copy()})
        counts[base.steps == 0] = 0  # robots that start an episode with this step
        add_vector_info(info, acted, self._all)
        add_episode_counts(info, {"overridden_steps": counts.copy()}, self._all)
        return obs, rewards, terminated, truncated, info
