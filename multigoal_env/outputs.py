r"""The paper's two outputs, the supervisor's sets, the safety violation and its cost.

This module is the one source of truth for these quantities; the environment, the supervisor
wrapper, the vector environment and the benchmarks all read them from here.

With the position :math:`p = (x, y)`, goal :math:`g` and obstacles :math:`(c_i, ρ_i, R_i)`:

.. math::

    y_1 = |p - g|, \qquad
    y_2 = \frac{1}{\operatorname{dist}_Z(p)}, \quad
    \operatorname{dist}_Z(p) = \min_i |p - c_i| .

The supervisor's sets (paper eq. (9)) are taken obstacle by obstacle, so that each obstacle keeps
its own safety and release distances:

.. math::

    X_2 = \{ |p - c_i| > ρ_i \ \forall i \}, \qquad X_1 = \{ |p - c_i| \ge R_i \ \forall i \},

and :math:`X_1 \subset X_2` since :math:`R_i > ρ_i`. For one obstacle these are exactly the paper's
:math:`|y_2| < Δ = 1/ρ` and :math:`|y_2| \le δ = 1/R`. A *safety violation* is
:math:`|p - c_i| < ρ_i` for some :math:`i`; its depth is :math:`\max_i (ρ_i - |p - c_i|)`, and the
safety cost of a step is 1 on a violating step, 0 otherwise (the convention of safe-control-gym
and Safety-Gymnasium).

Everything follows from three minima over the obstacles: of the distance, of the *clearance*
:math:`|p - c_i| - ρ_i` and of the *release margin* :math:`|p - c_i| - R_i`. Those minima have two
kernels, one for a robot in plain floats (:func:`outputs_at`, the single environment's hot path)
and one for arrays of robots (:func:`batch_outputs`); everything else is derived once, in
:func:`derive`, for both.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from multigoal_env.mathops import ops_for
from multigoal_env.reach import path_clearance, path_clearance_batch
from multigoal_env.scenario import FAR

_PADDING_ONLY = 0.5 * FAR
"""A minimum over the obstacles this large comes from padding alone [m]."""

__all__ = [
    "MIN_DISTANCE",
    "SafetyOutputs",
    "batch_clearance",
    "batch_outputs",
    "batch_step_clearance",
    "derive",
    "distances_at",
    "in_safe_set",
    "obstacle_distances",
    "outputs_at",
    "over_step",
    "step_clearance",
]

MIN_DISTANCE = 1e-12
"""``dist_Z`` is floored here before inverting, so that ``y2`` stays finite at a centre."""


class SafetyOutputs(NamedTuple):
    """The outputs and the safety quantities of one robot (floats) or of a batch (arrays)."""

    y1: Any
    """Distance to the goal [m]."""
    y2: Any
    """Inverse distance to the nearest obstacle centre [1/m]; 0 without obstacles."""
    clearance: Any
    """``min_i |p - c_i| - ρ_i`` [m]: negative exactly on a violation; ``inf`` without obstacles."""
    release_margin: Any
    """``min_i |p - c_i| - R_i`` [m]: non-negative exactly in X1."""
    in_x1: Any
    """In the release set X1 (every ``|p - c_i| >= R_i``)."""
    in_x2: Any
    """In the safe set X2 (every ``|p - c_i| > ρ_i``)."""
    violation: Any
    """Some ``|p - c_i| < ρ_i``."""
    violation_depth: Any
    """``max(0, -clearance)`` [m]."""
    cost: Any
    """The safety cost: 1.0 on a violation, else 0.0."""


def derive(y1: Any, distance: Any, clearance: Any, release_margin: Any) -> SafetyOutputs:
    """Every output from ``y1`` and the three minima over the obstacles, elementwise."""
    ops = ops_for(distance, clearance)
    violation = clearance < 0.0
    # Positional, in field order: y1, y2, clearance, release_margin, in_x1, in_x2, violation,
    # violation_depth, cost (a third faster than keywords, on the one-robot hot path).
    return SafetyOutputs(
        y1,
        1.0 / ops.maximum(distance, MIN_DISTANCE),
        clearance,
        release_margin,
        release_margin >= 0.0,
        in_safe_set(clearance),
        violation,
        ops.maximum(-clearance, 0.0),
        violation * 1.0,
    )


def distances_at(x: float, y: float, rows: tuple[tuple[float, float, float, float], ...]) -> list:
    """``|p - c_i|`` for each obstacle row ``(ξ_i, ψ_i, ρ_i, R_i)``, as floats."""
    return [math.hypot(x - cx, y - cy) for cx, cy, _, _ in rows]


def outputs_at(
    x: float,
    y: float,
    goal: tuple[float, float],
    rows: tuple[tuple[float, float, float, float], ...],
    distances: list | None = None,
) -> SafetyOutputs:
    """The outputs of one robot at ``(x, y)``, in plain floats.

    :param x: abscissa of the position [m].
    :param y: ordinate of the position [m].
    :param goal: the goal ``(g_x, g_y)`` [m].
    :param rows: the obstacles as ``(ξ_i, ψ_i, ρ_i, R_i)`` (``Scenario.rows``) [m].
    :param distances: ``distances_at(x, y, rows)`` if already computed [m].
    """
    if distances is None:
        distances = distances_at(x, y, rows)
    distance = clearance = release_margin = math.inf
    for d, (_, _, rho, big_r) in zip(distances, rows):
        if d < distance:
            distance = d
        if d - rho < clearance:
            clearance = d - rho
        if d - big_r < release_margin:
            release_margin = d - big_r
    return derive(math.hypot(x - goal[0], y - goal[1]), distance, clearance, release_margin)


def obstacle_distances(positions: np.ndarray, centers: np.ndarray) -> np.ndarray:
    """``|p - c_i|``: positions ``(..., 2)``, centres ``(..., n, 2)`` -> ``(..., n)``."""
    positions = np.asarray(positions)
    dx = centers[..., 0] - positions[..., 0, None]
    dy = centers[..., 1] - positions[..., 1, None]
    return np.sqrt(dx * dx + dy * dy)


def batch_outputs(positions: np.ndarray, layouts: Any, distances: np.ndarray | None = None) -> SafetyOutputs:
    """The outputs of robots at ``positions`` ``(..., 2)``, as arrays of shape ``(...)``.

    :param positions: the positions ``(..., 2)`` [m].
    :param layouts: the goals and obstacles: anything with ``goals``, ``centers``,
        ``safety_distances`` and ``release_distances`` (a
        :class:`~multigoal_env.scenario.LayoutBatch`). ``goals`` broadcasts against ``(..., 2)``,
        ``centers`` against ``(..., m, 2)`` and the two distances against ``(..., m)``, so each
        robot may have a layout of its own, or all share one (a batch of one layout). Padding
        obstacles with distances 0 and a far centre leave every output unchanged.
    :param distances: ``obstacle_distances(positions, layouts.centers)`` if already computed [m].
    """
    positions = np.asarray(positions, dtype=np.float64)
    if distances is None:
        distances = obstacle_distances(positions, layouts.centers)
    goals = np.asarray(layouts.goals)
    to_goal_x = positions[..., 0] - goals[..., 0]
    to_goal_y = positions[..., 1] - goals[..., 1]
    return derive(
        np.sqrt(to_goal_x * to_goal_x + to_goal_y * to_goal_y),
        _minimum_over_obstacles(distances),
        _minimum_over_obstacles(distances - layouts.safety_distances),
        _minimum_over_obstacles(distances - layouts.release_distances),
    )


def batch_clearance(positions: np.ndarray, centers: np.ndarray, safety_distances: np.ndarray) -> np.ndarray:
    """The clearance ``min_i |p - c_i| - ρ_i`` alone (what X2 and the violation test need), for
    the supervisor's look-ahead: :func:`batch_outputs`'s ``clearance`` without the rest."""
    return _minimum_over_obstacles(obstacle_distances(positions, centers) - safety_distances)


def in_safe_set(clearance: Any) -> Any:
    """Membership of X2 from the clearance (:func:`derive` uses the same rule)."""
    return clearance > 0.0


def _minimum_over_obstacles(values: np.ndarray) -> np.ndarray:
    """The minimum over the obstacle axis, ``inf`` for a layout of padding alone.

    Padding obstacles sit at :data:`~multigoal_env.scenario.FAR`, so that they never win a
    minimum against a real obstacle; a robot whose layout has none at all gets ``inf``, as the
    single environment's empty minimum does (one reduction to check, the fix only when needed).
    """
    minimum = values[..., 0] if values.shape[-1] == 1 else np.min(values, axis=-1, initial=np.inf)
    if minimum.size and minimum.max() >= _PADDING_ONLY:
        minimum = np.where(minimum >= _PADDING_ONLY, np.inf, minimum)
    return minimum


# ------------------------------------------------------------------------------------------------
# Safety over a whole step


def over_step(outputs: SafetyOutputs, clearance: Any) -> SafetyOutputs:
    """The outputs of the state a step reached, with the safety quantities of the whole step.

    ``clearance``, ``violation``, ``violation_depth`` and ``cost`` become those of the step's
    path (its minimum clearance over :math:`t \\in [0, dt]`, :func:`step_clearance`); ``y1``,
    ``y2``, ``release_margin``, ``in_x1`` and ``in_x2`` stay those of the state, which is what
    the supervisor's sets are about. The paper's safety is for every instant: a step whose arc
    enters a safety disk and leaves it again is a violation.

    :param outputs: the outputs of the state reached.
    :param clearance: the step's path clearance [m].
    """
    violation = clearance < 0.0
    return outputs._replace(
        clearance=clearance,
        violation=violation,
        violation_depth=ops_for(clearance).maximum(-clearance, 0.0),
        cost=violation * 1.0,
    )


def step_clearance(
    start: tuple[float, float, float],
    inputs: tuple[float, float],
    dt: float,
    rows: tuple[tuple[float, float, float, float], ...],
    clearances: tuple[float, float],
) -> float:
    """The minimum over one step's path of ``min_i |p(t) - c_i| - ρ_i``, in plain floats.

    The path is the exact ZOH arc under the inputs actually applied (disturbance included); its
    closed form is :func:`multigoal_env.reach.path_clearance`. Every point of the path is within
    ``L = |v| dt`` of both its ends, so the path clearance lies between ``m - L`` and ``m``, with
    ``m`` the smaller of the end points' clearances. The closed form is evaluated whenever
    ``m < L``, that is whenever the step could reach a safety disk: there the value is exact.
    Farther away ``m`` is returned, which exceeds the path's clearance by less than ``L`` and,
    like it, is positive: the violation, its depth and the cost are exact for every step.

    :param start: the state ``(x, y, θ)`` at the start of the step.
    :param inputs: ``(v, ω)`` as applied over the step [m/s, rad/s].
    :param dt: the step [s].
    :param rows: the obstacles ``(ξ_i, ψ_i, ρ_i, R_i)``.
    :param clearances: the clearance at the start and at the end [m].
    """
    clearance = clearances[0] if clearances[0] < clearances[1] else clearances[1]
    v, omega = inputs
    if clearance >= abs(v) * dt:
        return clearance
    path = path_clearance(start[0], start[1], start[2], v, omega, dt, rows)
    return path if path < clearance else clearance


def batch_step_clearance(
    starts: np.ndarray,
    inputs: tuple[np.ndarray, np.ndarray],
    dt: float,
    layouts: Any,
    clearances: tuple[np.ndarray, np.ndarray],
) -> np.ndarray:
    """:func:`step_clearance` for a batch: ``starts`` ``(n, 3)``, ``inputs`` and ``clearances``
    pairs of ``(n,)`` arrays; the closed form only for the robots whose step could reach a safety
    disk."""
    clearance = np.minimum(clearances[0], clearances[1])
    v, omega = inputs
    rows = np.flatnonzero(clearance < np.abs(v) * dt)
    if len(rows):
        path = path_clearance_batch(
            starts[rows, 0],
            starts[rows, 1],
            starts[rows, 2],
            v[rows],
            omega[rows],
            dt,
            layouts.centers[rows],
            layouts.safety_distances[rows],
            check=False,
        )
        clearance[rows] = np.minimum(clearance[rows], path)
    return clearance
