"""The observation vector: its layout, its space, its encoders and its decoder.

The layout is declared once, as the feature tables :data:`HEAD` (the robot and the goal) and
:data:`OBSTACLE_SLOT` (one observed obstacle); the space's bounds, the padding of an empty slot,
both encoders, the decoder's indices and the table below all come from them. For ``K`` observed
obstacles (``obs_dim = 8 + 6 K``), all ``float32``, with ``L`` the observation range:

=======  ====================  ==================================================  ====  =============
index    feature               entry                                               unit  bounds
=======  ====================  ==================================================  ====  =============
0        ``goal_offset_x``     ``p_x - g_x``, position from the goal (world axes)  m     ``±L``
1        ``goal_offset_y``     ``p_y - g_y``, position from the goal (world axes)  m     ``±L``
2        ``cos_heading``       ``cos θ``                                                 ``±1``
3        ``sin_heading``       ``sin θ``                                                 ``±1``
4        ``goal_ahead``        ``g - p`` in the robot's frame: ahead               m     ``±L``
5        ``goal_left``         ``g - p`` in the robot's frame: to the left         m     ``±L``
6        ``y1``                ``y1 = |p - g|``                                    m     ``[0, 2L]``
7        ``y2``                ``y2 = 1 / min_i |p - c_i|``                        1/m   ``[0, 1000]``
8 + 6k   ``present``           1 for an observed obstacle, 0 for a padding slot          ``[0, 1]``
9 + 6k   ``obstacle_ahead``    ``c_k - p`` in the robot's frame: ahead             m     ``±L``
10 + 6k  ``obstacle_left``     ``c_k - p`` in the robot's frame: to the left       m     ``±L``
11 + 6k  ``safety_distance``   ``ρ_k``, the safety distance                        m     ``[0, L]``
12 + 6k  ``release_distance``  ``R_k``, the release distance                       m     ``[0, L]``
13 + 6k  ``clearance``         ``|p - c_k| - ρ_k``, the clearance                  m     ``[-L, 2L]``
=======  ====================  ==================================================  ====  =============

Obstacles ``k = 0 .. K-1`` are the ``K`` of smallest clearance, nearest first. With fewer
obstacles the remaining slots are padding: ``present = 0``, the other entries zeros and the
clearance at its bound ``2L``. The presence entry tells a learned policy which slots are real
without it having to infer that from ``ρ = 0`` (the clutter scenario draws 0 to 6 obstacles, so
padding is in the training distribution); the decoder reads it too. Every entry is clipped to
its bounds (so beyond ``L`` of the goal the position saturates, and the decoded geometry with it).

:func:`decode` inverts the layout: it returns the state and the observed obstacles in the
goal-centred frame (the goal at the origin, world axes), which is all that the analytic controllers
need, so that they act from the observation alone, exactly where a learned policy would.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from gymnasium import spaces

from multigoal_env.outputs import SafetyOutputs
from multigoal_env.validation import positive, positive_int

__all__ = [
    "FEATURES_PER_OBSTACLE",
    "HEAD",
    "HEAD_SIZE",
    "OBSTACLE_SLOT",
    "Y2_MAX",
    "Feature",
    "ObservationSpec",
    "ObservedLayout",
    "ObservedState",
    "decode",
    "encode_at",
    "encode_batch",
    "feature_table",
    "make_observation_space",
    "observation_size",
    "slot_index",
]

Y2_MAX = 1000.0
_FLOAT32_MAX = float(np.finfo(np.float32).max)
"""Bound of the ``y2`` entry [1/m]: it saturates within 1 mm of an obstacle centre."""


@dataclass(frozen=True)
class Feature:
    """One entry of the observation.

    :param name: its name, which the encoders and the decoder index it by.
    :param low: lower bound: a multiple of the observation range ``L`` if ``per_range``, else
        absolute.
    :param high: upper bound, likewise.
    :param unit: its unit, ``""`` for a pure number.
    :param description: what it is, for the tables (reST inline markup).
    :param per_range: the bounds (and ``padding``) are in units of ``L``.
    :param padding: its value in an empty obstacle slot, in the units of the bounds.
    """

    name: str
    low: float
    high: float
    unit: str
    description: str
    per_range: bool = True
    padding: float = 0.0

    def bounds(self, observation_range: float) -> tuple[float, float]:
        """``(low, high)`` for the range ``L`` [the feature's unit]."""
        if not self.per_range:
            return self.low, self.high
        return self.low * observation_range, self.high * observation_range


HEAD: tuple[Feature, ...] = (
    Feature("goal_offset_x", -1.0, 1.0, "m", "``p_x - g_x``, position from the goal (world axes)"),
    Feature("goal_offset_y", -1.0, 1.0, "m", "``p_y - g_y``, position from the goal (world axes)"),
    Feature("cos_heading", -1.0, 1.0, "", "``cos θ``", per_range=False),
    Feature("sin_heading", -1.0, 1.0, "", "``sin θ``", per_range=False),
    Feature("goal_ahead", -1.0, 1.0, "m", "``g - p`` in the robot's frame: ahead"),
    Feature("goal_left", -1.0, 1.0, "m", "``g - p`` in the robot's frame: to the left"),
    Feature("y1", 0.0, 2.0, "m", "``y1 = |p - g|``"),
    Feature("y2", 0.0, Y2_MAX, "1/m", "``y2 = 1 / min_i |p - c_i|``", per_range=False),
)
"""The features of the robot and the goal, at the start of every observation, in order."""

OBSTACLE_SLOT: tuple[Feature, ...] = (
    Feature("present", 0.0, 1.0, "", "1 for an observed obstacle, 0 for a padding slot", per_range=False),
    Feature("obstacle_ahead", -1.0, 1.0, "m", "``c_k - p`` in the robot's frame: ahead"),
    Feature("obstacle_left", -1.0, 1.0, "m", "``c_k - p`` in the robot's frame: to the left"),
    Feature("safety_distance", 0.0, 1.0, "m", "``ρ_k``, the safety distance"),
    Feature("release_distance", 0.0, 1.0, "m", "``R_k``, the release distance"),
    Feature("clearance", -1.0, 2.0, "m", "``|p - c_k| - ρ_k``, the clearance", padding=2.0),
)
"""The features of one observed obstacle ``k``, repeated for every slot, in order."""

HEAD_SIZE = len(HEAD)
FEATURES_PER_OBSTACLE = len(OBSTACLE_SLOT)

_HEAD_INDEX = {feature.name: i for i, feature in enumerate(HEAD)}
_SLOT_INDEX = {feature.name: j for j, feature in enumerate(OBSTACLE_SLOT)}


def slot_index(name: str, slot: int = 0) -> int:
    """Index in the observation of feature ``name`` of :data:`OBSTACLE_SLOT`, in slot ``slot``."""
    if name not in _SLOT_INDEX:
        raise ValueError(f"Unknown obstacle-slot feature {name!r}; known features: {', '.join(_SLOT_INDEX)}")
    return HEAD_SIZE + FEATURES_PER_OBSTACLE * slot + _SLOT_INDEX[name]


def observation_size(n_observed: int) -> int:
    """Length of the observation for ``n_observed`` obstacle slots."""
    return HEAD_SIZE + FEATURES_PER_OBSTACLE * n_observed


@dataclass(frozen=True)
class ObservationSpec:
    """What the observation shows: ``K`` obstacle slots, and the range ``L`` of its entries.

    :param n_observed_obstacles: obstacle slots ``K``.
    :param observation_range: bound ``L`` of the position entries [m].
    """

    n_observed_obstacles: int = 3
    observation_range: float = 10.0

    def __post_init__(self) -> None:
        n = positive_int("n_observed_obstacles", self.n_observed_obstacles)
        object.__setattr__(self, "n_observed_obstacles", n)
        object.__setattr__(self, "observation_range", positive("observation_range", self.observation_range))
        largest = max(abs(bound) for f in HEAD + OBSTACLE_SLOT for bound in f.bounds(self.observation_range))
        if not largest <= _FLOAT32_MAX:
            raise ValueError(
                f"Expected `observation_range` small enough for float32 bounds (its largest bound, "
                f"{largest:g}, <= {_FLOAT32_MAX:g}), actually: {self.observation_range!r}"
            )

    @property
    def size(self) -> int:
        """``obs_dim = 8 + 6 K``."""
        return observation_size(self.n_observed_obstacles)

    @cached_property
    def low(self) -> np.ndarray:
        """The lower bounds, ``(obs_dim,)`` ``float32``, read-only."""
        return self._bounds(0)

    @cached_property
    def high(self) -> np.ndarray:
        """The upper bounds, ``(obs_dim,)`` ``float32``, read-only."""
        return self._bounds(1)

    @cached_property
    def head_limits(self) -> tuple[float, ...]:
        """``(low_0, high_0, low_1, high_1, ...)`` of :data:`HEAD`, as floats."""
        return tuple(bound for f in HEAD for bound in f.bounds(self.observation_range))

    @cached_property
    def slot_limits(self) -> tuple[float, ...]:
        """``(low_0, high_0, low_1, high_1, ...)`` of :data:`OBSTACLE_SLOT`, as floats."""
        return tuple(bound for f in OBSTACLE_SLOT for bound in f.bounds(self.observation_range))

    @cached_property
    def padding(self) -> tuple[float, ...]:
        """The features of an empty obstacle slot (zeros, and the clearance at its bound)."""
        scale = self.observation_range
        return tuple(f.padding * scale if f.per_range else f.padding for f in OBSTACLE_SLOT)

    @cached_property
    def padding_rows(self) -> np.ndarray:
        """:attr:`padding` for every slot, ``(6 K, 1)`` ``float32``, read-only: the rows of empty
        slots at the end of the observation, for a batch in one assignment."""
        rows = np.array(self.padding * self.n_observed_obstacles, dtype=np.float32)[:, None]
        rows.flags.writeable = False
        return rows

    def space(self) -> spaces.Box:
        """The ``Box`` of the layout (a new one at every call: a space carries its own RNG)."""
        return spaces.Box(low=self.low, high=self.high, dtype=np.float32)

    def _bounds(self, which: int) -> np.ndarray:
        slots = self.n_observed_obstacles
        features = HEAD + OBSTACLE_SLOT * slots
        bound = np.array([f.bounds(self.observation_range)[which] for f in features], dtype=np.float32)
        bound.flags.writeable = False
        return bound


def make_observation_space(n_observed: int, obs_range: float) -> spaces.Box:
    """The ``Box`` of the layout, for ``n_observed`` slots and the range ``obs_range`` [m]."""
    return ObservationSpec(n_observed, obs_range).space()


def encode_at(
    state: tuple[float, float, float],
    layout: Any,
    distances: list[float],
    outputs: SafetyOutputs,
    spec: ObservationSpec,
) -> np.ndarray:
    """The observation of one robot, from plain floats (the single environment's hot path).

    :param state: ``(x, y, θ)`` [m, m, rad].
    :param layout: the goal and the obstacles: anything with ``goal`` and ``rows``
        (a :class:`~multigoal_env.scenario.Scenario`).
    :param distances: ``|p - c_i|`` per row [m] (:func:`multigoal_env.outputs.distances_at`),
        so that nothing is computed twice.
    :param outputs: the robot's outputs (``y1``, ``y2``).
    :param spec: the slots and the range.
    """
    x, y, theta = state
    # The bounds of HEAD and OBSTACLE_SLOT, in their order, and each feature clipped to its own
    # with comparisons written out: two NumPy calls on the vector would cost a third more
    # (this runs at every step of the single env). cos θ and sin θ are within ±1 as computed.
    ox_lo, ox_hi, oy_lo, oy_hi, _, _, _, _, ga_lo, ga_hi, gl_lo, gl_hi, y1_lo, y1_hi, y2_lo, y2_hi = (
        spec.head_limits
    )
    cos_t, sin_t = math.cos(theta), math.sin(theta)
    goal = layout.goal
    gx, gy = goal[0] - x, goal[1] - y  # g - p
    ox, oy = -gx, -gy  # p - g
    ahead, left = cos_t * gx + sin_t * gy, cos_t * gy - sin_t * gx
    y1, y2 = outputs.y1, outputs.y2
    values = [
        ox if ox_lo <= ox <= ox_hi else (ox_lo if ox < ox_lo else ox_hi),
        oy if oy_lo <= oy <= oy_hi else (oy_lo if oy < oy_lo else oy_hi),
        cos_t,
        sin_t,
        ahead if ga_lo <= ahead <= ga_hi else (ga_lo if ahead < ga_lo else ga_hi),
        left if gl_lo <= left <= gl_hi else (gl_lo if left < gl_lo else gl_hi),
        y1 if y1_lo <= y1 <= y1_hi else (y1_lo if y1 < y1_lo else y1_hi),
        y2 if y2_lo <= y2 <= y2_hi else (y2_lo if y2 < y2_lo else y2_hi),
    ]
    rows = layout.rows
    slots = spec.n_observed_obstacles
    if len(rows) == 1:
        order: Any = (0,)
    else:
        clearances = [d - row[2] for d, row in zip(distances, rows)]
        order = sorted(range(len(rows)), key=clearances.__getitem__)[:slots]
    if order:
        _, _, a_lo, a_hi, l_lo, l_hi, r_lo, r_hi, b_lo, b_hi, c_lo, c_hi = spec.slot_limits
    for i in order:
        cx, cy, rho, big_r = rows[i]
        dx, dy = cx - x, cy - y
        ahead, left = cos_t * dx + sin_t * dy, cos_t * dy - sin_t * dx
        clearance = distances[i] - rho
        values += (
            1.0,
            ahead if a_lo <= ahead <= a_hi else (a_lo if ahead < a_lo else a_hi),
            left if l_lo <= left <= l_hi else (l_lo if left < l_lo else l_hi),
            rho if r_lo <= rho <= r_hi else (r_lo if rho < r_lo else r_hi),
            big_r if b_lo <= big_r <= b_hi else (b_lo if big_r < b_lo else b_hi),
            clearance if c_lo <= clearance <= c_hi else (c_lo if clearance < c_lo else c_hi),
        )
    values += spec.padding * (slots - len(order))
    return np.array(values, dtype=np.float32)


def encode_batch(
    states: np.ndarray,
    layouts: Any,
    distances: np.ndarray,
    outputs: SafetyOutputs,
    spec: ObservationSpec,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """The observations of a batch, ``(n, obs_dim)``; the same layout as :func:`encode_at`.

    :param states: ``(n, 3)``, the states ``(x, y, θ)``.
    :param layouts: the padded layouts (:class:`~multigoal_env.scenario.LayoutBatch`): ``goals``
        ``(n, 2)``, ``centers`` ``(n, m, 2)``, ``safety_distances`` and ``release_distances``
        ``(n, m)``. Padding obstacles (``ρ = 0``, far away) sort last and are encoded as padding.
    :param distances: ``|p - c_i|``, ``(n, m)`` (:func:`multigoal_env.outputs.obstacle_distances`).
    :param outputs: the robots' outputs (``y1``, ``y2``, arrays ``(n,)``).
    :param spec: the slots and the range.
    :param out: a C-ordered float32 array ``(obs_dim, n)`` to fill (every entry is written); the
        result is then its transpose, a view. A new one by default.

    The heading's cosine and sine are taken in single precision, the precision of the observation
    (so entries may differ from :func:`encode_at`'s in their last bit).
    """
    n = len(states)
    slots = spec.n_observed_obstacles
    x, y = states[:, 0], states[:, 1]
    # Filled feature by feature (contiguous rows), each written once into its row where it can be
    # (``out=``: no temporaries to copy), clipped where a bound can bind, handed out as (n, obs_dim).
    rows = np.empty((spec.size, n), dtype=np.float32) if out is None else out
    if rows.shape != (spec.size, n) or rows.dtype != np.float32 or not rows.flags.c_contiguous:
        raise ValueError(
            f"Expected `out` to be a C-ordered float32 array of shape {(spec.size, n)}, actually: "
            f"{rows.dtype} {rows.shape}"
        )
    theta = states[:, 2].astype(np.float32)
    cos_t = np.cos(theta, out=rows[_HEAD_INDEX["cos_heading"]])  # float32: SIMD, the observation's
    sin_t = np.sin(theta, out=rows[_HEAD_INDEX["sin_heading"]])  # precision
    # Differences of positions in double precision, rounded once to single: products in the
    # observation's precision are half the memory traffic.
    goals = layouts.goals
    ox = np.subtract(x, goals[:, 0], out=rows[_HEAD_INDEX["goal_offset_x"]], casting="same_kind")
    oy = np.subtract(y, goals[:, 1], out=rows[_HEAD_INDEX["goal_offset_y"]], casting="same_kind")
    # g - p = -(p - g): ahead = -(cos ox + sin oy), left = sin ox - cos oy.
    ahead = np.multiply(cos_t, ox, out=rows[_HEAD_INDEX["goal_ahead"]])
    ahead += sin_t * oy
    np.negative(ahead, out=ahead)
    left = np.multiply(sin_t, ox, out=rows[_HEAD_INDEX["goal_left"]])
    left -= cos_t * oy
    rows[_HEAD_INDEX["y1"]] = outputs.y1
    rows[_HEAD_INDEX["y2"]] = outputs.y2
    low, high = spec.low[:, None], spec.high[:, None]
    for start, stop in _HEAD_CLIPPED:
        np.clip(rows[start:stop], low[start:stop], high[start:stop], out=rows[start:stop])
    safety_distances = layouts.safety_distances
    k = min(safety_distances.shape[1], slots)
    if k < slots:  # slots beyond every layout's obstacles: padding for all robots
        rows[_slot_start(k) :] = spec.padding_rows[: FEATURES_PER_OBSTACLE * (slots - k)]
    if k > 0:
        _encode_obstacles(rows, x, y, cos_t, sin_t, layouts, distances, k, spec)
    return rows.T


_HEAD_CLIPPED = ((0, 2), (4, 8))
"""The rows of :data:`HEAD` whose bounds can bind (all but ``cos θ`` and ``sin θ``)."""


def _slot_start(slot: int) -> int:
    return HEAD_SIZE + FEATURES_PER_OBSTACLE * slot


def _pad(rows: np.ndarray, slot: int, spec: ObservationSpec, robots: np.ndarray) -> None:
    """Write the padding into ``slot`` of the ``robots`` (every robot's empty slots are written
    at once, from :attr:`ObservationSpec.padding_rows`)."""
    start = _slot_start(slot)
    for j, value in enumerate(spec.padding):
        rows[start + j, robots] = value


def _encode_obstacles(
    rows: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    cos_t: np.ndarray,
    sin_t: np.ndarray,
    layouts: Any,
    distances: np.ndarray,
    k: int,
    spec: ObservationSpec,
) -> None:
    """Fill the first ``k`` obstacle slots of ``rows``, clipped: the ``k`` nearest obstacles."""
    centers, safety_distances = layouts.centers, layouts.safety_distances
    release_distances = layouts.release_distances
    clearance = distances - safety_distances
    order = index = None
    if safety_distances.shape[1] > 1:  # the k obstacles of smallest clearance (padding sorts last)
        order = np.argsort(clearance, axis=1, kind="stable")[:, :k]
        index = np.arange(len(x))
    ahead_at, left_at = _SLOT_INDEX["obstacle_ahead"], _SLOT_INDEX["obstacle_left"]
    rho_at, big_r_at = _SLOT_INDEX["safety_distance"], _SLOT_INDEX["release_distance"]
    clear_at, present_at = _SLOT_INDEX["clearance"], _SLOT_INDEX["present"]
    low, high = spec.low[:, None], spec.high[:, None]
    dx = np.empty(len(x), dtype=np.float32)
    for slot in range(k):
        if order is None:
            c, rho = centers[:, 0], safety_distances[:, 0]
            big_r, clear = release_distances[:, 0], clearance[:, 0]
        else:
            j = order[:, slot]
            c, rho = centers[index, j], safety_distances[index, j]
            big_r, clear = release_distances[index, j], clearance[index, j]
        start = _slot_start(slot)
        # c - p in the robot's frame: ahead = cos dx + sin dy, left = cos dy - sin dx.
        np.subtract(c[:, 0], x, out=dx, casting="same_kind")
        left = np.multiply(sin_t, dx, out=rows[start + left_at])
        ahead = np.multiply(cos_t, dx, out=rows[start + ahead_at])
        dy = np.subtract(c[:, 1], y, out=dx, casting="same_kind")
        ahead += sin_t * dy
        np.subtract(cos_t * dy, left, out=left)
        rows[start + rho_at] = rho
        rows[start + big_r_at] = big_r
        rows[start + clear_at] = clear
        rows[start + present_at].fill(1.0)
        block = slice(start + ahead_at, start + FEATURES_PER_OBSTACLE)  # all but the presence
        np.clip(rows[block], low[block], high[block], out=rows[block])
        empty = rho <= 0.0
        if empty.any():  # fewer obstacles than slots: this slot is padding for those robots
            _pad(rows, slot, spec, np.flatnonzero(empty))


def _format_bound(value: float, per_range: bool) -> str:
    if not per_range:
        return f"{value:g}"
    if value == 0.0:
        return "0"
    coefficient = {1.0: "", -1.0: "-"}.get(value, f"{value:g}")
    return f"{coefficient}L"


def _format_bounds(feature: Feature) -> str:
    if feature.low == -feature.high:
        return f"``±{_format_bound(feature.high, feature.per_range)}``"
    low, high = (_format_bound(v, feature.per_range) for v in (feature.low, feature.high))
    return f"``[{low}, {high}]``"


def feature_table(style: str) -> str:
    """The layout as a table, ``"rst"`` (the module docstring's) or ``"markdown"`` (the env's).

    Generated from :data:`HEAD` and :data:`OBSTACLE_SLOT`; a test checks that both docstrings
    carry it verbatim.
    """
    entries = [(str(i), f) for i, f in enumerate(HEAD)]
    entries += [(f"{HEAD_SIZE + j} + {FEATURES_PER_OBSTACLE}k", f) for j, f in enumerate(OBSTACLE_SLOT)]
    header = ("index", "feature", "entry", "unit", "bounds")
    body = [(index, f"``{f.name}``", f.description, f.unit, _format_bounds(f)) for index, f in entries]
    if style == "markdown":
        lines = [header, ("---",) * len(header)]
        lines += [tuple(cell.replace("|", "\\|") for cell in row) for row in body]
        return "\n".join("| " + " | ".join(row) + " |" for row in lines)
    if style == "rst":
        widths = [max(len(row[c]) for row in [header, *body]) for c in range(len(header))]
        rule = "  ".join("=" * width for width in widths)
        lines = [rule, _rst_row(header, widths), rule, *(_rst_row(row, widths) for row in body), rule]
        return "\n".join(lines)
    raise ValueError(f"Expected `style` in ['rst', 'markdown'], actually: {style!r}")


def _rst_row(cells: tuple[str, ...], widths: list[int]) -> str:
    return "  ".join(cell.ljust(width) for cell, width in zip(cells, widths)).rstrip()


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
            f"Expected an observation of shape ({HEAD_SIZE} + {FEATURES_PER_OBSTACLE}K,) or "
            f"(n, {HEAD_SIZE} + {FEATURES_PER_OBSTACLE}K), actually: {obs.shape}"
        )
    batch = obs.reshape(-1, obs.shape[-1])
    px, py = batch[:, _HEAD_INDEX["goal_offset_x"]], batch[:, _HEAD_INDEX["goal_offset_y"]]
    cos_t, sin_t = batch[:, _HEAD_INDEX["cos_heading"]], batch[:, _HEAD_INDEX["sin_heading"]]
    theta = np.arctan2(sin_t, cos_t)
    slots = batch[:, HEAD_SIZE:].reshape(len(batch), -1, FEATURES_PER_OBSTACLE)
    ahead, left = slots[..., _SLOT_INDEX["obstacle_ahead"]], slots[..., _SLOT_INDEX["obstacle_left"]]
    c, s = cos_t[:, None], sin_t[:, None]
    centers = np.stack([px[:, None] + c * ahead - s * left, py[:, None] + s * ahead + c * left], axis=-1)
    rho = slots[..., _SLOT_INDEX["safety_distance"]]
    big_r = slots[..., _SLOT_INDEX["release_distance"]]
    present = slots[..., _SLOT_INDEX["present"]]
    # A padding slot decodes as ρ = R = 0 (as its entries are), whatever else it holds.
    rho, big_r = np.where(present > 0.5, rho, 0.0), np.where(present > 0.5, big_r, 0.0)
    states = np.stack([px, py, theta], axis=-1)
    if obs.ndim == 2:
        layout = ObservedLayout((0.0, 0.0), centers, rho, big_r, rows=())
        return ObservedState(states, layout)
    real = present[0] > 0.5
    rows = tuple(
        (float(cx), float(cy), float(r), float(br))
        for (cx, cy), r, br in zip(centers[0][real], rho[0][real], big_r[0][real])
    )
    layout = ObservedLayout((0.0, 0.0), centers[0][real], rho[0][real], big_r[0][real], rows)
    return ObservedState(states[0], layout)
