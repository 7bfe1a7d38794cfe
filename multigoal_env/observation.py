"""The observation vector: its layout, its space, its encoders and its decoder.

Layout, for ``K`` observed obstacles (``obs_dim = 8 + 5 K``), all ``float32``:

====================  ==========================================================  ===============
index                 entry                                                       bounds
====================  ==========================================================  ===============
0, 1                  ``p - g``: position relative to the goal, world axes [m]    ``±L``
2, 3                  ``cos θ``, ``sin θ``: heading                               ``±1``
4, 5                  ``g - p`` in the robot's frame (ahead, to the left) [m]     ``±L``
6                     ``y1 = |p - g|`` [m]                                        ``[0, 2L]``
7                     ``y2 = 1 / min_i |p - c_i|`` [1/m]                          ``[0, Y2_MAX]``
8 + 5k, 9 + 5k        ``c_k - p`` in the robot's frame (ahead, left) [m]          ``±L``
10 + 5k               ``ρ_k``, safety distance [m]                                ``[0, L]``
11 + 5k               ``R_k``, release distance [m]                               ``[0, L]``
12 + 5k               clearance ``|p - c_k| - ρ_k`` [m]                           ``[-L, 2L]``
====================  ==========================================================  ===============

Obstacles ``k = 0 .. K-1`` are the ``K`` of smallest clearance, nearest first. With fewer
obstacles the remaining slots are padding: zeros, with the clearance at its bound ``2L``; a slot
is padding exactly when its ``ρ`` is 0. ``L`` is the observation range; entries are clipped to
their bounds (so beyond ``L`` of the goal the position saturates, and the decoded geometry with it).

:func:`decode` inverts the layout: it returns the state and the observed obstacles in the
goal-centred frame (the goal at the origin, world axes), which is all that the analytic controllers
need, so that they act from the observation alone, exactly where a learned policy would.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces

__all__ = [
    "FEATURES_PER_OBSTACLE",
    "HEAD_SIZE",
    "Y2_MAX",
    "ObservedLayout",
    "ObservedState",
    "decode",
    "encode_at",
    "encode_batch",
    "make_observation_space",
    "observation_size",
]

HEAD_SIZE = 8
FEATURES_PER_OBSTACLE = 5
Y2_MAX = 1000.0
"""Bound of the ``y2`` entry [1/m]: it saturates within 1 mm of an obstacle centre."""


def observation_size(n_observed: int) -> int:
    """Length of the observation for ``n_observed`` obstacle slots."""
    return HEAD_SIZE + FEATURES_PER_OBSTACLE * n_observed


def _bounds(n_observed: int, obs_range: float) -> tuple[np.ndarray, np.ndarray]:
    big = obs_range
    head_low = [-big, -big, -1.0, -1.0, -big, -big, 0.0, 0.0]
    head_high = [big, big, 1.0, 1.0, big, big, 2.0 * big, Y2_MAX]
    slot_low = [-big, -big, 0.0, 0.0, -big]
    slot_high = [big, big, big, big, 2.0 * big]
    low = np.array(head_low + slot_low * n_observed, dtype=np.float32)
    high = np.array(head_high + slot_high * n_observed, dtype=np.float32)
    return low, high


def make_observation_space(n_observed: int, obs_range: float) -> spaces.Box:
    """The ``Box`` of the layout above."""
    low, high = _bounds(n_observed, obs_range)
    return spaces.Box(low=low, high=high, dtype=np.float32)


def _clip(value: float, bound: float) -> float:
    return -bound if value < -bound else bound if value > bound else value


def encode_at(
    x: float,
    y: float,
    theta: float,
    goal: tuple[float, float],
    rows: tuple[tuple[float, float, float, float], ...],
    distances: list,
    y1: float,
    y2: float,
    n_observed: int,
    obs_range: float,
) -> np.ndarray:
    """The observation of one robot, from plain floats (the single environment's hot path).

    ``distances`` are ``|p - c_i|`` per row (:func:`multigoal_env.outputs.distances_at`), and
    ``y1``, ``y2`` the outputs, so that nothing is computed twice.
    """
    big = obs_range
    cos_t, sin_t = math.cos(theta), math.sin(theta)
    gx, gy = goal[0] - x, goal[1] - y
    values = [
        _clip(x - goal[0], big),
        _clip(y - goal[1], big),
        cos_t,
        sin_t,
        _clip(cos_t * gx + sin_t * gy, big),
        _clip(cos_t * gy - sin_t * gx, big),
        min(y1, 2.0 * big),
        min(y2, Y2_MAX),
    ]
    clearances = [d - row[2] for d, row in zip(distances, rows)]
    order = sorted(range(len(rows)), key=clearances.__getitem__)[:n_observed]
    for i in order:
        cx, cy, rho, big_r = rows[i]
        dx, dy = cx - x, cy - y
        values += (
            _clip(cos_t * dx + sin_t * dy, big),
            _clip(cos_t * dy - sin_t * dx, big),
            min(rho, big),
            min(big_r, big),
            max(-big, min(clearances[i], 2.0 * big)),
        )
    values += (0.0, 0.0, 0.0, 0.0, 2.0 * big) * (n_observed - len(order))
    return np.array(values, dtype=np.float32)


def encode_batch(
    states: np.ndarray,
    goals: np.ndarray,
    centers: np.ndarray,
    safety_distances: np.ndarray,
    release_distances: np.ndarray,
    y1: np.ndarray,
    y2: np.ndarray,
    n_observed: int,
    obs_range: float,
) -> np.ndarray:
    """The observations of a batch, ``(n, obs_dim)``; the same layout as :func:`encode_at`.

    ``states`` ``(n, 3)``, ``goals`` ``(n, 2)``, ``centers`` ``(n, m, 2)`` and the distances
    ``(n, m)``, padded obstacles having ``ρ = R = 0`` (they sort last and are encoded as padding).
    """
    n = len(states)
    big = obs_range
    x, y, theta = states[:, 0], states[:, 1], states[:, 2]
    cos_t, sin_t = np.cos(theta), np.sin(theta)
    out = np.empty((n, observation_size(n_observed)), dtype=np.float32)
    to_goal_x, to_goal_y = goals[:, 0] - x, goals[:, 1] - y
    out[:, 0] = np.clip(-to_goal_x, -big, big)
    out[:, 1] = np.clip(-to_goal_y, -big, big)
    out[:, 2] = cos_t
    out[:, 3] = sin_t
    out[:, 4] = np.clip(cos_t * to_goal_x + sin_t * to_goal_y, -big, big)
    out[:, 5] = np.clip(cos_t * to_goal_y - sin_t * to_goal_x, -big, big)
    out[:, 6] = np.minimum(y1, 2.0 * big)
    out[:, 7] = np.minimum(y2, Y2_MAX)
    dx = centers[..., 0] - x[:, None]
    dy = centers[..., 1] - y[:, None]
    real = safety_distances > 0.0
    clearance = np.where(real, np.hypot(dx, dy) - safety_distances, np.inf)
    order = np.argsort(clearance, axis=1, kind="stable")[:, :n_observed]
    picked = np.take_along_axis
    slot_dx, slot_dy = picked(dx, order, 1), picked(dy, order, 1)
    slot_real = picked(real, order, 1)
    slots = np.zeros((n, n_observed, FEATURES_PER_OBSTACLE), dtype=np.float64)
    k = order.shape[1]
    c, s = cos_t[:, None], sin_t[:, None]
    slots[:, :k, 0] = np.clip(c * slot_dx + s * slot_dy, -big, big)
    slots[:, :k, 1] = np.clip(c * slot_dy - s * slot_dx, -big, big)
    slots[:, :k, 2] = np.minimum(picked(safety_distances, order, 1), big)
    slots[:, :k, 3] = np.minimum(picked(release_distances, order, 1), big)
    slots[:, :k, 4] = np.clip(picked(clearance, order, 1), -big, 2.0 * big)
    slots[:, :k][~slot_real] = (0.0, 0.0, 0.0, 0.0, 2.0 * big)
    slots[:, k:] = (0.0, 0.0, 0.0, 0.0, 2.0 * big)
    out[:, HEAD_SIZE:] = slots.reshape(n, -1)
    return out


@dataclass(frozen=True)
class ObservedLayout:
    """The goal and obstacles seen in an observation, in the goal-centred frame.

    It offers what the controllers read of a :class:`~multigoal_env.scenario.Scenario`
    (``goal``, ``rows`` and the obstacle arrays), without a scenario's validation: it is a
    measurement, not a specification. For a batch of observations the arrays carry a leading
    batch axis, padded slots have ``ρ = R = 0``, and ``rows`` is empty.
    """

    goal: tuple[float, float]
    centers: np.ndarray
    safety_distances: np.ndarray
    release_distances: np.ndarray
    rows: tuple[tuple[float, float, float, float], ...]


@dataclass(frozen=True)
class ObservedState:
    """An observation decoded: the state ``(x, y, θ)`` relative to the goal, and the layout."""

    state: np.ndarray
    layout: ObservedLayout


def decode(observation: Any) -> ObservedState:
    """Invert the layout for one observation ``(obs_dim,)`` or a batch ``(n, obs_dim)``.

    The frame is goal-centred with world axes: the goal at the origin, the state
    ``(x - g_x, y - g_y, θ)``, the obstacle centres ``c_k - g``. Padding slots are dropped for one
    observation and kept with ``ρ = R = 0`` for a batch.
    """
    obs = np.asarray(observation, dtype=np.float64)
    if (
        obs.ndim not in (1, 2)
        or (obs.shape[-1] - HEAD_SIZE) % FEATURES_PER_OBSTACLE != 0
        or (obs.shape[-1] < HEAD_SIZE)
    ):
        raise ValueError(
            f"Expected an observation of shape (8 + 5K,) or (n, 8 + 5K), actually: {obs.shape}"
        )
    batch = obs.reshape(-1, obs.shape[-1])
    px, py = batch[:, 0], batch[:, 1]
    cos_t, sin_t = batch[:, 2], batch[:, 3]
    theta = np.arctan2(sin_t, cos_t)
    slots = batch[:, HEAD_SIZE:].reshape(len(batch), -1, FEATURES_PER_OBSTACLE)
    ahead, left = slots[..., 0], slots[..., 1]
    c, s = cos_t[:, None], sin_t[:, None]
    centers = np.stack(
        [px[:, None] + c * ahead - s * left, py[:, None] + s * ahead + c * left], axis=-1
    )
    rho, big_r = slots[..., 2], slots[..., 3]
    states = np.stack([px, py, theta], axis=-1)
    if obs.ndim == 2:
        layout = ObservedLayout((0.0, 0.0), centers, rho, big_r, rows=())
        return ObservedState(states, layout)
    real = rho[0] > 0.0
    rows = tuple(
        (float(cx), float(cy), float(r), float(br))
        for (cx, cy), r, br in zip(centers[0][real], rho[0][real], big_r[0][real])
    )
    layout = ObservedLayout((0.0, 0.0), centers[0][real], rho[0][real], big_r[0][real], rows)
    return ObservedState(states[0], layout)
