"""The supervisor for a batch of robots: :class:`SupervisorWrapper`'s semantics, on arrays."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import VectorWrapper

from agents.obstacle_avoider import ObstacleAvoider
from multigoal_env.outputs import batch_clearance, in_safe_set
from multigoal_env.vector_env import MultigoalUnicycleVectorEnv
from wrappers.supervisor import NOMINAL, SAFE, transition
from wrappers.supervisor_wrapper import SupervisorSettings

__all__ = ["VectorSupervisorWrapper"]

_KEYS = ("supervisor_mode", "overridden", "switches", "switch_count", "dwell_time")


class VectorSupervisorWrapper(VectorWrapper):
    """Paper eq. (9) for every robot of a :class:`~multigoal_env.MultigoalUnicycleVectorEnv`.

    Exactly :class:`wrappers.SupervisorWrapper`, robot by robot: the same rule
    (:func:`wrappers.transition`, elementwise), both triggers, the dwell time, and one latched
    obstacle and target point B per robot, with the avoidance law evaluated on arrays. The
    actions given to :meth:`step` are the nominal ones ``(n, 2)``; ``info`` gains the single
    wrapper's keys as arrays (``nominal_action`` and ``applied_action`` as ``(n, 2)``). A robot that
    starts a new episode (at reset, or by autoreset) starts the supervisor afresh.

    :param env: the native vector environment.
    :param safe_controller: an :class:`agents.ObstacleAvoider` (default gains by default).
    :param dwell_time: ``τ_D`` [s], or ``None`` for the avoider's, per robot and layout.
    :param trigger: ``"predictive"`` or ``"reactive"``.
    :param override_penalty: subtracted from the reward of overridden steps.
    """

    def __init__(
        self,
        env: MultigoalUnicycleVectorEnv,
        safe_controller: ObstacleAvoider | None = None,
        dwell_time: float | None = None,
        trigger: str = "predictive",
        override_penalty: float = 0.0,
    ) -> None:
        super().__init__(env)
        if not isinstance(env.unwrapped, MultigoalUnicycleVectorEnv):
            raise TypeError(
                "VectorSupervisorWrapper wraps a MultigoalUnicycleVectorEnv, actually: "
                f"{type(env.unwrapped).__name__}"
            )
        settings = SupervisorSettings(
            trigger=trigger, dwell_time=dwell_time, override_penalty=override_penalty
        )
        if safe_controller is None:
            safe_controller = ObstacleAvoider()
        elif not isinstance(safe_controller, ObstacleAvoider):
            raise ValueError(
                f"Expected `safe_controller` to be an ObstacleAvoider, actually: {safe_controller!r}"
            )
        self.safe_controller = safe_controller
        self.trigger = settings.trigger
        self.override_penalty = settings.override_penalty
        self._fixed_dwell = settings.dwell_time
        self._base: MultigoalUnicycleVectorEnv = env.unwrapped
        n = self.num_envs
        self.mode = np.full(n, NOMINAL, dtype=np.int8)
        """The supervisor's mode for the coming step, per robot."""
        self.switch_time = np.zeros(n)
        self.switch_count = np.zeros(n, dtype=np.int64)
        self.dwell_time = np.zeros(n)
        self.latch = np.zeros((n, 7))
        """Per robot: the latched obstacle centre, activation point A and target B, and a flag."""
        self._all = np.ones(n, dtype=bool)
        self._all.flags.writeable = False

    def _start(self, rows: np.ndarray) -> None:
        """The initial-mode rule for robots starting an episode now."""
        base = self._base
        if self._fixed_dwell is None:
            self.dwell_time[rows] = self.safe_controller.dwell_times(base.layouts)[rows]
        else:
            self.dwell_time[rows] = self._fixed_dwell
        in_x1 = base.outputs.in_x1[rows]
        self.mode[rows] = np.where(in_x1, NOMINAL, SAFE).astype(np.int8)
        self.switch_time[rows] = base.time[rows]
        self.switch_count[rows] = 0
        safe = rows[~in_x1]
        if len(safe):
            self._latch(safe, base.states[safe])

    def _latch(self, rows: np.ndarray, trigger_states: np.ndarray) -> None:
        base = self._base
        layouts = base.layouts
        sub = type(layouts)(
            layouts.goals[rows], layouts.centers[rows],
            layouts.safety_distances[rows], layouts.release_distances[rows],
        )  # fmt: skip
        self.latch[rows] = self.safe_controller.latch_batch(base.states[rows], sub, trigger_states)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        mask = None if options is None else options.get("reset_mask")
        rows = np.arange(self.num_envs) if mask is None else np.flatnonzero(mask)
        self._start(rows)
        self._add_info(info, switches=np.zeros(self.num_envs, dtype=np.int64))
        return obs, info

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        base = self._base
        nominal = base.read_actions(actions)
        outputs = base.outputs
        leaves = ~outputs.in_x2
        look_states = None
        if self.trigger == "predictive":
            look_states = base.predict_states(nominal, validated=True)
            layouts = base.layouts
            look_clearance = batch_clearance(look_states[:, :2], layouts.centers, layouts.safety_distances)
            leaves = leaves | ~in_safe_set(look_clearance)
        step = transition(self.mode, self.switch_time, base.time, outputs.in_x1, leaves, self.dwell_time)
        engaged = np.flatnonzero(step.engaged)
        if len(engaged):
            trigger_states = base.states[engaged]
            if look_states is not None:
                predicted = outputs.in_x2[engaged]  # in X2 now: the look-ahead triggered
                trigger_states = np.where(predicted[:, None], look_states[engaged], trigger_states)
            self._latch(engaged, trigger_states)
        self.mode, self.switch_time = step.mode, step.switch_time
        self.switch_count = self.switch_count + step.switches
        overridden = self.mode == SAFE
        nominal32 = nominal.astype(np.float32)
        applied = nominal32
        safe = np.flatnonzero(overridden)
        if len(safe):  # the avoidance law, for the robots it drives
            v, omega = self.safe_controller.act_batch(base.states[safe], self.latch[safe])
            applied = nominal32.copy()
            applied[safe] = base.action_scaling.to_action(v, omega)
        acted = {
            "supervisor_mode": self.mode.copy(),
            "overridden": overridden,
            "switches": step.switches,
            "switch_count": self.switch_count.copy(),
            "dwell_time": self.dwell_time.copy(),
            "nominal_action": nominal32,
            "applied_action": applied,
        }
        obs, rewards, terminated, truncated, info = self.env.step(applied)
        if self.override_penalty:
            rewards = rewards - self.override_penalty * overridden
        if "final_info" in info:  # SAME_STEP autoreset: the step's own info, for the robots that ended
            info["final_info"].update({key: value.copy() for key, value in acted.items()})
        fresh = np.flatnonzero(base.steps == 0)  # robots that start an episode with this step
        if len(fresh):
            self._start(fresh)
            acted["supervisor_mode"][fresh] = self.mode[fresh]
            acted["overridden"] = overridden.copy()
            acted["overridden"][fresh] = False
            acted["switches"] = step.switches.copy()
            acted["switches"][fresh] = 0
            acted["switch_count"][fresh] = 0
            acted["dwell_time"][fresh] = self.dwell_time[fresh]
        info.update(acted)
        for key in acted:
            info["_" + key] = self._all
        return obs, rewards, terminated, truncated, info

    def _add_info(self, info: dict[str, Any], *, switches: np.ndarray) -> None:
        info["supervisor_mode"] = self.mode.copy()
        info["overridden"] = np.zeros(self.num_envs, dtype=bool)
        info["switches"] = switches
        info["switch_count"] = self.switch_count.copy()
        info["dwell_time"] = self.dwell_time.copy()
        for key in _KEYS:
            info["_" + key] = self._all
