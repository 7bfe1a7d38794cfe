r"""The task: when an episode succeeds or ends, and the reward, for one robot or a batch.

.. math::

    r_t = w_p\,(y_{1,t-1} - y_{1,t}) + w_g\,[y_{1,t} \le \text{tol}] - w_v\,c_t - w_\tau\,dt

with the safety cost :math:`c_t` of :mod:`multigoal_env.outputs`. Every rule here is elementwise,
so the single and the vector environment share it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from multigoal_env.outputs import SafetyOutputs
from multigoal_env.validation import non_negative, positive

__all__ = ["Task"]


@dataclass(frozen=True)
class Task:
    """Success, termination and reward.

    :param goal_tolerance: success radius ``tol`` about the goal [m].
    :param terminate_on_violation: end the episode on a violating step.
    :param progress_weight: ``w_p`` [1/m].
    :param goal_bonus: ``w_g``, on the step that reaches the goal.
    :param violation_penalty: ``w_v``, per violating step.
    :param time_penalty: ``w_τ`` [1/s].
    """

    goal_tolerance: float = 0.05
    terminate_on_violation: bool = False
    progress_weight: float = 10.0
    goal_bonus: float = 10.0
    violation_penalty: float = 5.0
    time_penalty: float = 1.0

    def __post_init__(self) -> None:
        positive("goal_tolerance", self.goal_tolerance)
        if not isinstance(self.terminate_on_violation, bool):
            raise ValueError(
                f"Expected `terminate_on_violation` to be a bool, actually: {self.terminate_on_violation!r}"
            )
        for name in ("progress_weight", "goal_bonus", "violation_penalty", "time_penalty"):
            non_negative(name, getattr(self, name))

    def success(self, y1: Any) -> Any:
        """The goal is reached: ``y1 <= goal_tolerance``."""
        return y1 <= self.goal_tolerance

    def terminated(self, outputs: SafetyOutputs) -> Any:
        """At the goal, or (if asked) on a violation."""
        done = outputs.y1 <= self.goal_tolerance
        if self.terminate_on_violation:
            done = done | outputs.violation
        return done

    def reward_terms(self, previous_y1: Any, outputs: SafetyOutputs, dt: float) -> dict[str, Any]:
        """The four named terms of the reward; the reward is their sum.

        Elementwise; the ``time`` term is the same for every robot and stays a float.
        """
        return {
            "progress": self.progress_weight * (previous_y1 - outputs.y1),
            "goal": (outputs.y1 <= self.goal_tolerance) * self.goal_bonus,
            "violation": -self.violation_penalty * outputs.cost,
            "time": -self.time_penalty * dt,
        }

    @staticmethod
    def reward(terms: dict[str, Any]) -> Any:
        """The reward: the sum of the terms of :meth:`reward_terms`, in their order."""
        return terms["progress"] + terms["goal"] + terms["violation"] + terms["time"]
