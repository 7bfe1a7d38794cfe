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
    big, far = obs_range, 2.0 * obs_range
    cos_t, sin_t = math.cos(theta), math.sin(theta)
    gx, gy = goal[0] - x, goal[1] - y
    ahead, left = cos_t * gx + sin_t * gy, cos_t * gy - sin_t * gx
    # Clipping written out as comparisons: this runs at every step of the single env.
    values = [
        -gx if -big <= gx <= big else (-big if gx > 0.0 else big),
        -gy if -big <= gy <= big else (-big if gy > 0.0 else big),
        cos_t,
        sin_t,
        ahead if -big <= ahead <= big else (big if ahead > 0.0 else -big),
        left if -big <= left <= big else (big if left > 0.0 else -big),
        y1 if y1 < far else far,
        y2 if y2 < Y2_MAX else Y2_MAX,
    ]
    if len(rows) == 1:
        order: Any = (0,)
    else:
        clearances = [d - row[2] for d, row in zip(distances, rows)]
        order = sorted(range(len(rows)), key=clearances.__getitem__)[:n_observed]
    for i in order:
        cx, cy, rho, big_r = rows[i]
        dx, dy = cx - x, cy - y
        ahead, left = cos_t * dx + sin_t * dy, cos_t * dy - sin_t * dx
        clearance = distances[i] - rho
        values += (
            ahead if -big <= ahead <= big else (big if ahead > 0.0 else -big),
            left if -big <= left <= big else (big if left > 0.0 else -big),
            rho if rho < big else big,
            big_r if big_r < big else big,
            clearance if -big <= clearance <= far else (far if clearance > 0.0 else -big),
        )
    values += _padding(big) * (n_observed - len(order))
    return np.array(values, dtype=np.float32)


def encode_batch(
    states: np.ndarray,
    goals: np.ndarray,
    centers: np.ndarray,
    safety_distances: np.ndarray,
    release_distances: np.ndarray,
    distances: np.ndarray,
    y1: np.ndarray,
    y2: np.ndarray,
    n_observed: int,
    obs_range: float,
) -> np.ndarray:
    """The observations of a batch, ``(n, obs_dim)``; the same layout as :func:`encode_at`.

    ``states`` ``(n, 3)``, ``goals`` ``(n, 2)``, ``centers`` ``(n, m, 2)``, ``ρ`` and ``R``
    ``(n, m)``, and ``distances`` = ``|p - c_i|`` ``(n, m)``
    (:func:`multigoal_env.outputs.obstacle_distances`). Padding obstacles (``ρ = 0``, far away)
    sort last and are encoded as padding. The heading's cosine and sine are taken in single
    precision, the precision of the observation (so entries may differ from :func:`encode_at`'s
    in their last bit).
    """
    n = len(states)
    big = obs_range
    x, y = states[:, 0], states[:, 1]
    theta = states[:, 2].astype(np.float32)
    cos_t, sin_t = np.cos(theta), np.sin(theta)  # float32: SIMD, and the observation's precision
    # Filled feature by feature (contiguous rows), handed out as (n, obs_dim).
    rows = np.empty((observation_size(n_observed), n), dtype=np.float32)
    # Differences of positions in double precision, then single: products in the observation's
    # precision are half the memory traffic.
    to_goal_x = (goals[:, 0] - x).astype(np.float32)
    to_goal_y = (goals[:, 1] - y).astype(np.float32)
    np.clip(-to_goal_x, -big, big, out=rows[0])
    np.clip(-to_goal_y, -big, big, out=rows[1])
    rows[2] = cos_t
    rows[3] = sin_t
    np.clip(cos_t * to_goal_x + sin_t * to_goal_y, -big, big, out=rows[4])
    np.clip(cos_t * to_goal_y - sin_t * to_goal_x, -big, big, out=rows[5])
    np.minimum(y1, 2.0 * big, out=rows[6])
    np.minimum(y2, Y2_MAX, out=rows[7])
    m = safety_distances.shape[1]
    k = min(m, n_observed)
    padding = np.array(_padding(big), dtype=np.float32)[:, None]
    for slot in range(k, n_observed):
        start = HEAD_SIZE + FEATURES_PER_OBSTACLE * slot
        rows[start : start + FEATURES_PER_OBSTACLE] = padding
    if k == 0:
        return rows.T
    clearance = distances - safety_distances
    order = None
    if m > 1:  # the k obstacles of smallest clearance (padding, far away, sorts last)
        order = np.argsort(clearance, axis=1, kind="stable")[:, :k]
    index = np.arange(n)
    for slot in range(k):
        if order is None:
            c, rho, big_r, clear = (
                centers[:, 0],
                safety_distances[:, 0],
                release_distances[:, 0],
                clearance[:, 0],
            )
        else:
            j = order[:, slot]
            c = centers[index, j]
            rho, big_r, clear = safety_distances[index, j], release_distances[index, j], clearance[index, j]
        dx, dy = (c[:, 0] - x).astype(np.float32), (c[:, 1] - y).astype(np.float32)
        start = HEAD_SIZE + FEATURES_PER_OBSTACLE * slot
        np.clip(cos_t * dx + sin_t * dy, -big, big, out=rows[start])
        np.clip(cos_t * dy - sin_t * dx, -big, big, out=rows[start + 1])
        np.minimum(rho, big, out=rows[start + 2])
        np.minimum(big_r, big, out=rows[start + 3])
        np.clip(clear, -big, 2.0 * big, out=rows[start + 4])
        empty = rho <= 0.0
        if empty.any():  # fewer obstacles than slots: this slot is padding for those robots
            rows[start : start + FEATURES_PER_OBSTACLE, empty] = padding
    return rows.T


def _padding(big: float) -> tuple[float, ...]:
    """The features of an empty obstacle slot: zeros, and the clearance at its bound."""
    return (0.0, 0.0, 0.0, 0.0, 2.0 * big)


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
        raise ValueError(f"Expected an observation of shape (8 + 5K,) or (n, 8 + 5K), actually: {obs.shape}")
    batch = obs.reshape(-1, obs.shape[-1])
    px, py = batch[:, 0], batch[:, 1]
    cos_t, sin_t = batch[:, 2], batch[:, 3]
    theta = np.arctan2(sin_t, cos_t)
    slots = batch[:, HEAD_SIZE:].reshape(len(batch), -1, FEATURES_PER_OBSTACLE)
    ahead, left = slots[..., 0], slots[..., 1]
    c, s = cos_t[:, None], sin_t[:, None]
    centers = np.stack([px[:, None] + c * ahead - s * left, py[:, None] + s * ahead + c * left], axis=-1)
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
