"""The paper's supervisor as a Gymnasium action wrapper: a safety shield for any nominal policy."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium.utils import RecordConstructorArgs

from agents.obstacle_avoider import ObstacleAvoider
from multigoal_env.action import read_action
from multigoal_env.env import MultigoalUnicycleEnv
from multigoal_env.outputs import SafetyOutputs
from multigoal_env.validation import non_negative
from wrappers.supervisor import NOMINAL, SAFE, Supervisor

__all__ = ["TRIGGERS", "SupervisorSettings", "SupervisorWrapper"]

TRIGGERS = ("predictive", "reactive")


@dataclass(frozen=True)
class SupervisorSettings:
    """What both supervisor wrappers take, validated once.

    :param trigger: ``"predictive"`` or ``"reactive"``.
    :param dwell_time: ``τ_D`` [s], or None for the safe controller's, derived per layout.
    :param override_penalty: subtracted from the reward on overridden steps.
    """

    trigger: str = "predictive"
    dwell_time: float | None = None
    override_penalty: float = 0.0

    def __post_init__(self) -> None:
        if self.trigger not in TRIGGERS:
            raise ValueError(f"Expected `trigger` in {TRIGGERS}, actually: {self.trigger!r}")
        object.__setattr__(self, "override_penalty", non_negative("override_penalty", self.override_penalty))
        if self.dwell_time is not None:
            object.__setattr__(self, "dwell_time", non_negative("dwell_time", self.dwell_time))


def _in_x1(outputs: SafetyOutputs) -> bool:
    return outputs.in_x1


def _in_x2(outputs: SafetyOutputs) -> bool:
    return outputs.in_x2


class SupervisorWrapper(gym.Wrapper[np.ndarray, np.ndarray, np.ndarray, np.ndarray], RecordConstructorArgs):
    """Runs the switching supervisor of paper eq. (9) around ``MultigoalUnicycleEnv``.

    The action given to :meth:`step` is the *nominal* one, from whoever acts: the analytic
    :class:`agents.GoalStabilizer`, a Stable-Baselines3 model, random actions. While the
    supervisor is in mode 1 it is applied as it is; in mode 2 the safe controller's action
    replaces it. The supervisor sees the plant through its outputs: mode 2 starts as soon as the
    state leaves X2 (clearance to some obstacle ``<= 0``), and control goes back once the dwell time
    has passed and the state is in X1 (every release distance reached).

    ``trigger="reactive"`` is the paper's rule, checked on the current state at every step; a
    robot can then cross the safety distance within a step, by up to ``max_speed · dt``.
    ``trigger="predictive"`` (the default) also switches when the nominal action would leave X2 by
    the end of the step (exact zero-order-hold prediction, without disturbance), so that the
    nominal action is never applied into a violation.

    ``info`` gains ``supervisor_mode`` (1 or 2), ``overridden`` (mode 2 acted), on steps
    ``nominal_action`` (as given, clipped to the action box) and ``applied_action``, ``switches``
    (at this step), ``switch_count`` (this episode) and ``dwell_time``.

    :param env: a ``MultigoalUnicycleEnv``, possibly wrapped (``gymnasium.make`` output).
    :param safe_controller: the mode-2 controller, with ``reset(state, scenario, trigger_state=)``
        and ``act(state, scenario) -> (v, ω)``; an :class:`agents.ObstacleAvoider` by default.
    :param dwell_time: ``τ_D`` [s]; ``None`` derives it from the safe controller's gains and the
        scenario at every reset (:meth:`agents.ObstacleAvoider.dwell_time`, 0.741 s on the paper
        scenario).
    :param trigger: ``"predictive"`` or ``"reactive"``.
    :param override_penalty: subtracted from the reward on every overridden step (to train a
        nominal policy that needs the shield less).
    """

    def __init__(
        self,
        env: gym.Env,
        safe_controller: ObstacleAvoider | None = None,
        dwell_time: float | None = None,
        trigger: str = "predictive",
        override_penalty: float = 0.0,
    ) -> None:
        RecordConstructorArgs.__init__(
            self,
            safe_controller=safe_controller,
            dwell_time=dwell_time,
            trigger=trigger,
            override_penalty=override_penalty,
        )
        gym.Wrapper.__init__(self, env)
        if not isinstance(env.unwrapped, MultigoalUnicycleEnv):
            raise TypeError(
                f"SupervisorWrapper wraps a MultigoalUnicycleEnv, actually: {type(env.unwrapped).__name__}"
            )
        settings = SupervisorSettings(
            trigger=trigger, dwell_time=dwell_time, override_penalty=override_penalty
        )
        if safe_controller is None:
            safe_controller = ObstacleAvoider()
        elif not (
            callable(getattr(safe_controller, "act", None))
            and callable(getattr(safe_controller, "reset", None))
        ):
            raise ValueError(
                "Expected `safe_controller` to have act(state, scenario) and reset(state, "
                f"scenario, trigger_state=...), actually: {safe_controller!r}"
            )
        self.safe_controller = safe_controller
        self.trigger = settings.trigger
        self.override_penalty = settings.override_penalty
        self._fixed_dwell = settings.dwell_time
        self.supervisor: Supervisor[SafetyOutputs] = Supervisor(
            in_inner=_in_x1,
            in_outer=_in_x2,
            dwell_time=0.0 if settings.dwell_time is None else settings.dwell_time,
        )
        self._base: MultigoalUnicycleEnv = env.unwrapped

    @property
    def mode(self) -> int:
        """The supervisor's mode for the coming step: 1 nominal, 2 safe."""
        return self.supervisor.mode

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        base = self._base
        if self._fixed_dwell is None:
            self.supervisor.dwell_time = self.safe_controller.dwell_time(base.scenario)
        mode = self.supervisor.reset(base.outputs, time=0.0)
        if mode == SAFE:
            self.safe_controller.reset(base.state, base.scenario)
        info["supervisor_mode"] = mode
        info["overridden"] = False
        info["switches"] = 0
        info["switch_count"] = 0
        info["dwell_time"] = self.supervisor.dwell_time
        return obs, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        base = self._base
        nominal_action = np.array(read_action(action), dtype=np.float32)
        outputs = base.outputs
        lookahead = None
        if self.trigger == "predictive":
            lookahead_state = base.predict_state(nominal_action)
            lookahead = base.outputs_at(lookahead_state)
        supervisor = self.supervisor
        count_before = supervisor.switch_count
        mode = supervisor.update(outputs, base.time, lookahead)
        if supervisor.engaged:
            state = base.state
            trigger_state = state if lookahead is None or not outputs.in_x2 else lookahead_state
            self.safe_controller.reset(state, base.scenario, trigger_state=trigger_state)
        if mode == NOMINAL:
            applied = nominal_action
        else:
            v, omega = self.safe_controller.act(base.state, base.scenario)
            applied = base.action_scaling.to_action(v, omega)
        obs, reward, terminated, truncated, info = self.env.step(applied)
        overridden = mode == SAFE
        if overridden and self.override_penalty:
            reward = float(reward) - self.override_penalty
        info["supervisor_mode"] = mode
        info["overridden"] = overridden
        info["nominal_action"] = nominal_action
        info["applied_action"] = applied.copy() if mode == NOMINAL else applied
        info["switches"] = supervisor.switch_count - count_before
        info["switch_count"] = supervisor.switch_count
        info["dwell_time"] = supervisor.dwell_time
        return obs, reward, terminated, truncated, info
