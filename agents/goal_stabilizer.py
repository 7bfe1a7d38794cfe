r"""Controller 1: stabilisation of the unicycle at the goal (paper, "Control Task 1")."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from agents.policy import AnalyticPolicy, Point, Pose, check_fraction, check_gain
from multigoal_env.action import ActionScaling
from multigoal_env.mathops import ops_for
from multigoal_env.observation import ObservedState

__all__ = ["GoalStabilizer", "goal_stabilizer_law"]


def goal_stabilizer_law(pose: Pose, goal: Point, *, k1: float, kappa: float) -> tuple[Any, Any]:
    """The go-to-goal law, elementwise (floats or arrays). See :class:`GoalStabilizer`.

    :param pose: ``(x, y, θ)`` [m, m, rad], floats or arrays of one shape.
    :param goal: ``(g_x, g_y)`` [m], broadcastable against the pose.
    :param k1: gain :math:`k_1` [1/s].
    :param kappa: :math:`\\kappa`, the heading tolerance as a fraction of π.
    """
    x, y, theta = pose
    goal_x, goal_y = goal
    ops = ops_for(x, y, theta, goal_x, goal_y)
    dx, dy = x - goal_x, y - goal_y
    y1 = ops.hypot(dx, dy)
    theta0 = ops.atan2(dy, dx)
    alpha = ops.wrap(theta - theta0 - math.pi)
    aligned = abs(alpha) <= kappa * math.pi
    v = ops.where(aligned, y1, 0.0)
    omega = -k1 * alpha - ops.where(aligned, ops.sin(alpha), 0.0)
    return v, ops.where(y1 > 0.0, omega, 0.0)


class GoalStabilizer(AnalyticPolicy):
    r"""The paper's go-to-goal controller :math:`u_1`.

    With :math:`y_1 = |p - g|`, :math:`\theta_0 = \operatorname{atan2}(y - g_y, x - g_x)` and the
    heading error :math:`\alpha = \operatorname{wrap}(\theta - \theta_0 - \pi) \in [-\pi, \pi)`
    (so that :math:`\theta_0 + \pi` points at the goal):

    .. math::

        v = \begin{cases} y_1 & |\alpha| \le \kappa\pi \\ 0 & \text{otherwise} \end{cases}
        \qquad
        \omega = -k_1 \alpha - \begin{cases} \sin\alpha & |\alpha| \le \kappa\pi \\
        0 & \text{otherwise.} \end{cases}

    Since :math:`\dot\alpha = \omega + \sin(\alpha)\, v / y_1`, the closed loop is
    :math:`\dot\alpha = -k_1 \alpha` in both branches, and
    :math:`\dot V_1 = -y_1 v \cos\alpha \le 0` for :math:`V_1 = y_1^2 / 2`: the robot turns on the
    spot until it faces the goal within :math:`\kappa\pi`, then drives in with
    :math:`y_1 \to 0` exponentially. :math:`|\alpha| > \kappa\pi` lasts at most
    :math:`T_{\max} = \ln(1/\kappa) / k_1`.

    Departure from the printed paper: at the goal (:math:`y_1 = 0`, where :math:`\theta_0` is
    undefined) the law returns :math:`(0, 0)` instead of turning on the spot.

    :param k1: gain :math:`k_1 > 0` of the heading error [1/s].
    :param kappa: :math:`\kappa \in (0, 0.5)`: the robot drives only while
        :math:`|\alpha| \le \kappa\pi`.
    :param scaling: the environment's action scaling, for :meth:`predict`.
    """

    def __init__(
        self, k1: float = 5.0, kappa: float = 1.0 / 3.0, *, scaling: ActionScaling | None = None
    ) -> None:
        super().__init__(scaling=scaling)
        self.k1 = check_gain("k1", k1)
        self.kappa = check_fraction("kappa", kappa)

    def __repr__(self) -> str:
        return f"GoalStabilizer(k1={self.k1:g}, kappa={self.kappa:g})"

    def reset(self, state: Any, scenario: Any) -> None:
        """Nothing to latch: the law is memoryless."""

    def act(self, state: Any, scenario: Any) -> tuple[float, float]:
        """``(v, ω)`` [m/s, rad/s] at ``state`` ``(x, y, θ)`` towards ``scenario.goal``."""
        goal = scenario.goal
        pose = (float(state[0]), float(state[1]), float(state[2]))
        return goal_stabilizer_law(pose, (float(goal[0]), float(goal[1])), k1=self.k1, kappa=self.kappa)

    def _act_observed(self, observed: ObservedState, episode_start: np.ndarray | None) -> tuple[Any, Any]:
        s = observed.state
        return goal_stabilizer_law(
            (s[..., 0], s[..., 1], s[..., 2]), (0.0, 0.0), k1=self.k1, kappa=self.kappa
        )
