"""The paper's supervisor as a Gymnasium action wrapper: a safety shield for any nominal policy."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium.utils import RecordConstructorArgs

from multigoal_env.env import MultigoalUnicycleEnv
from wrappers.shield import (
    TRIGGERS,
    SafeController,
    ShieldCore,
    ShieldSettings,
    SinglePlant,
    check_safe_controller,
)
from wrappers.shielding import add_episode_counts, check_shielded_env, check_stepped_once

__all__ = ["TRIGGERS", "SupervisorWrapper"]


class SupervisorWrapper(gym.Wrapper[np.ndarray, np.ndarray, np.ndarray, np.ndarray], RecordConstructorArgs):
    """Runs the switching supervisor of paper eq. (9) around ``MultigoalUnicycleEnv``.

    The action given to :meth:`step` is the *nominal* one, from whoever acts: the analytic
    :class:`agents.GoalStabilizer`, a Stable-Baselines3 model, random actions. While the
    supervisor is in mode 1 it is applied as it is; in mode 2 the safe controller's action
    replaces it. The supervisor sees the plant through its outputs: mode 2 starts as soon as the
    state leaves X2 (clearance to some obstacle ``<= 0``), and control goes back once the dwell time
    has passed and the state is in X1 (every release distance reached), and the safe controller no
    longer *holds* (the optional ``holds(state, scenario, elapsed)``: the default avoider holds
    while its obstacle stands in the way to the goal and it is on its way to B, for a bounded
    time; :meth:`agents.ObstacleAvoider.holds`).

    ``trigger="reactive"`` is the paper's trigger, eq. (9), checked on the current state at every
    step, with the same safe controller (its departures from the paper, the hold included); a
    robot can then cross the safety distance within a step, by up to ``max_speed · dt``.
    ``trigger="predictive"`` (the default) also switches when the nominal action would leave X2 by
    the end of the step (exact zero-order-hold prediction, without disturbance), so that the
    nominal action is never applied into a violation.

    ``info`` gains ``supervisor_mode`` (1 or 2), ``overridden`` (mode 2 acted), on steps
    ``nominal_action`` (as given, clipped to the action box) and ``applied_action``, ``switches``
    (at this step), ``switch_count`` (this episode) and ``dwell_time``.

    :param env: a ``MultigoalUnicycleEnv``, possibly wrapped (``gymnasium.make`` output).
    :param safe_controller: the mode-2 controller, a :class:`wrappers.shield.SafeController`
        (``reset(state, scenario, trigger_state=...)``, ``act(state, scenario) -> (v, ω)``,
        ``dwell_time(scenario)``; optionally ``holds(state, scenario, elapsed)``), checked at construction
        (``TypeError`` naming what is missing);
        an :class:`agents.ObstacleAvoider` by default (under the predictive trigger with
        ``speed_margin`` the declared speed bound and ``clearing_margin`` the certificate's:
        :meth:`wrappers.shield.ShieldSettings.default_avoider`).
    :param dwell_time: ``τ_D`` [s]; ``None`` derives it from the safe controller's gains and the
        scenario at every reset (:meth:`agents.ObstacleAvoider.dwell_time`, 0.741 s on the paper
        scenario).
    :param trigger: ``"predictive"`` or ``"reactive"``.
    :param override_penalty: subtracted from the reward on every overridden step (to train a
        nominal policy that needs the shield less).
    """

    is_shield = True
    """A shield: another shield refuses to wrap it (:mod:`wrappers.shielding`)."""

    def __init__(
        self,
        env: gym.Env,
        safe_controller: SafeController | None = None,
        dwell_time: float | None = None,
        trigger: str = "predictive",
        override_penalty: float = 0.0,
        disturbance_bound: Any = "env",
    ) -> None:
        RecordConstructorArgs.__init__(
            self,
            safe_controller=safe_controller,
            dwell_time=dwell_time,
            trigger=trigger,
            override_penalty=override_penalty,
            disturbance_bound=disturbance_bound,
        )
        gym.Wrapper.__init__(self, env)
        base = check_shielded_env(env, MultigoalUnicycleEnv, wrapper="SupervisorWrapper")
        settings = ShieldSettings(
            trigger=trigger,
            dwell_time=dwell_time,
            override_penalty=override_penalty,
            disturbance_bound=disturbance_bound,
        )
        certificate = settings.certificate(base)
        if safe_controller is None:
            safe_controller = settings.default_avoider(certificate)
        self.safe_controller = check_safe_controller(safe_controller, batched=False)
        self.trigger = settings.trigger
        self.override_penalty = settings.override_penalty
        self._base: MultigoalUnicycleEnv = base
        self.core = ShieldCore(SinglePlant(self._base, self.safe_controller, certificate), settings)
        """The shield core: the mode, the clock and the decision (:mod:`wrappers.shield`)."""

    @property
    def mode(self) -> int:
        """The supervisor's mode for the coming step: 1 nominal, 2 safe."""
        return self.core.mode

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        base = self._base
        core = self.core
        core.start(True, base.outputs, 0.0, base.state)
        info.update(core.info(switches=0, overridden=False))
        add_episode_counts(info, {"overridden_steps": 0})
        base.render_annotations["mode"] = core.mode
        return obs, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        base = self._base
        core = self.core
        decision = core.decide(action, base.outputs, base.time, base.state)
        base.render_annotations["mode"] = 2 if decision.overridden else 1  # the step's frame shows it
        steps = base.steps
        obs, reward, terminated, truncated, info = self.env.step(decision.applied)
        if base.steps != steps + 1:  # a layer in between stepped it unseen (check_stepped_once)
            check_stepped_once(steps, base.steps, wrapper="SupervisorWrapper")
        core.step_info(decision, into=info)
        info["episode_safety"]["overridden_steps"] = core.overridden_steps  # add_episode_counts, inlined
        return obs, core.penalise(reward, decision.overridden), terminated, truncated, info
