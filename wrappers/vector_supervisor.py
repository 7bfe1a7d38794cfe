"""The supervisor for a batch of robots: :class:`SupervisorWrapper`'s semantics, on arrays."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import VectorWrapper

from multigoal_env.vector_env import MultigoalUnicycleVectorEnv
from wrappers.shield import (
    BatchPlant,
    BatchSafeController,
    ShieldCore,
    ShieldSettings,
    check_safe_controller,
)
from wrappers.shielding import add_episode_counts, add_vector_info, check_shielded_env, step_base

__all__ = ["VectorSupervisorWrapper"]


class VectorSupervisorWrapper(VectorWrapper):
    """Paper eq. (9) for every robot of a :class:`~multigoal_env.MultigoalUnicycleVectorEnv`.

    Exactly :class:`wrappers.SupervisorWrapper`, robot by robot: the same rule
    (:func:`wrappers.transition`, elementwise), both triggers, the dwell time, and one latched
    obstacle and target point B per robot, with the avoidance law evaluated on arrays. The
    actions given to :meth:`step` are the nominal ones ``(n, 2)``; ``info`` gains the single
    wrapper's keys as arrays (``nominal_action`` and ``applied_action`` as ``(n, 2)``). A robot that
    starts a new episode (at reset, or by autoreset) starts the supervisor afresh.

    :param env: the native vector environment.
    :param safe_controller: the mode-2 controller, a :class:`wrappers.shield.BatchSafeController`
        (optionally with ``holds_batch``; checked at construction, ``TypeError`` naming what is
        missing); an :class:`agents.ObstacleAvoider` with default gains by default (its margins those of
        :meth:`wrappers.shield.ShieldSettings.default_avoider`).
    :param dwell_time: ``τ_D`` [s], or ``None`` for the avoider's, per robot and layout.
    :param trigger: ``"predictive"`` or ``"reactive"``.
    :param override_penalty: subtracted from the reward of overridden steps.
    """

    is_shield = True
    """A shield: another shield refuses to wrap it (:mod:`wrappers.shielding`)."""

    def __init__(
        self,
        env: MultigoalUnicycleVectorEnv,
        safe_controller: BatchSafeController | None = None,
        dwell_time: float | None = None,
        trigger: str = "predictive",
        override_penalty: float = 0.0,
        disturbance_bound: Any = "env",
    ) -> None:
        super().__init__(env)
        base = check_shielded_env(env, MultigoalUnicycleVectorEnv, wrapper="VectorSupervisorWrapper")
        settings = ShieldSettings(
            trigger=trigger,
            dwell_time=dwell_time,
            override_penalty=override_penalty,
            disturbance_bound=disturbance_bound,
        )
        certificate = settings.certificate(base)
        if safe_controller is None:
            safe_controller = settings.default_avoider(certificate)
        self.safe_controller = check_safe_controller(safe_controller, batched=True)
        self.trigger = settings.trigger
        self.override_penalty = settings.override_penalty
        self._base: MultigoalUnicycleVectorEnv = base
        self.core = ShieldCore(BatchPlant(self._base, self.safe_controller, certificate), settings)
        """The shield core, on arrays of one entry per robot (:mod:`wrappers.shield`)."""
        self._all = np.ones(self.num_envs, dtype=bool)
        self._all.flags.writeable = False

    @property
    def mode(self) -> np.ndarray:
        """The supervisor's mode for the coming step, per robot: 1 nominal, 2 safe."""
        return self.core.mode

    @property
    def switch_count(self) -> np.ndarray:
        """Switches in each robot's episode so far."""
        return self.core.switch_count

    @property
    def dwell_time(self) -> np.ndarray:
        """:math:`\\tau_D` in force, per robot [s]."""
        return self.core.dwell_time

    def _start(self, starting: np.ndarray) -> None:
        base = self._base
        self.core.start(starting, base.outputs, base.time, base.states)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        mask = None if options is None else options.get("reset_mask")
        self._start(self._all if mask is None else np.asarray(mask, dtype=bool))
        n = self.num_envs
        self._add_masks(
            info, self.core.info(switches=np.zeros(n, dtype=np.int64), overridden=np.zeros(n, dtype=bool))
        )
        add_episode_counts(info, {"overridden_steps": self.core.overridden_steps.copy()}, self._all)
        return obs, info

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        base = self._base
        core = self.core
        decision = core.decide(actions, base.outputs, base.time, base.states)
        acted = core.step_info(decision)
        obs, rewards, terminated, truncated, info = step_base(
            self.env, base, decision.applied, wrapper="VectorSupervisorWrapper"
        )
        rewards = core.penalise(rewards, decision.overridden)
        if "final_info" in info:  # SAME_STEP autoreset: the step's own info, for the robots that ended
            info["final_info"].update({key: value.copy() for key, value in acted.items()})
            add_episode_counts(info["final_info"], {"overridden_steps": core.overridden_steps.copy()})
        fresh = base.steps == 0  # robots that start an episode with this step
        if fresh.any():
            self._start(fresh)
            acted.update(
                core.info(
                    switches=np.where(fresh, 0, decision.switches),
                    overridden=decision.overridden & ~fresh,
                )
            )
        self._add_masks(info, acted)
        add_episode_counts(info, {"overridden_steps": core.overridden_steps.copy()}, self._all)
        return obs, rewards, terminated, truncated, info

    def _add_masks(self, info: dict[str, Any], entries: dict[str, Any]) -> None:
        add_vector_info(info, entries, self._all)
