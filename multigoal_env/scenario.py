"""Scenarios: the goal, the circular obstacles and the start distribution.

The paper (Section IV-A) gives the obstacles as a set ``Z = {(ξ_i, ψ_i, ρ_i)}`` of centres and
safety distances, and asks for release distances ``R_i > ρ_i`` with the separation condition
``|c_i - c_j| > R_i + R_j`` ("between any obstacles there always exists a space where the robot can
pass through"). Here each :class:`Obstacle` carries its own ``ρ_i`` and ``R_i``; the supervisor's
sets are then taken obstacle by obstacle (see :mod:`multigoal_env.outputs`).

A :class:`Scenario` is one fixed layout with a start distribution. A *scenario source* is anything
with ``sample(rng) -> Scenario``: a :class:`Scenario` samples itself, a :class:`ClutterGenerator`
draws a new random layout at every reset. The environment accepts either, or a built-in name
(:data:`SCENARIO_NAMES`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Protocol, runtime_checkable

import numpy as np

from multigoal_env.validation import as_real_array, is_real

__all__ = [
    "FAR",
    "SCENARIO_NAMES",
    "ClutterGenerator",
    "LayoutBatch",
    "Obstacle",
    "Scenario",
    "ScenarioSource",
    "StartRegion",
    "make_scenario",
    "paper_scenario",
    "sample_starts",
]


def _check_finite(name: str, value: Any) -> None:
    values = value if isinstance(value, tuple) else (value,)
    for item in values:
        try:
            finite = is_real(item) and math.isfinite(item)
        except OverflowError:  # an int too large for a float
            finite = False
        if not finite:
            raise ValueError(f"Expected `{name}` to be finite numbers, actually: {value!r}")


def _check_pair(name: str, value: Any) -> tuple[float, float]:
    if isinstance(value, (list, np.ndarray)) and len(value) == 2:
        value = tuple(value.tolist() if isinstance(value, np.ndarray) else value)
    if not isinstance(value, tuple) or len(value) != 2:
        raise ValueError(f"Expected `{name}` to be a pair (a, b) of numbers, actually: {value!r}")
    _check_finite(name, value)
    return float(value[0]), float(value[1])


def _check_range(name: str, value: Any, *, positive: bool = False) -> None:
    low, high = _check_pair(name, value)
    if low > high:
        raise ValueError(f"Expected `{name}` = (low, high) with low <= high, actually: {value!r}")
    if positive and low <= 0.0:
        raise ValueError(f"Expected `{name}` to be positive, actually: {value!r}")


@dataclass(frozen=True)
class Obstacle:
    """A circular obstacle.

    :param center: centre ``c_i = (ξ_i, ψ_i)`` [m].
    :param safety_distance: ``ρ_i`` [m], the distance to the centre that must be kept. Being
        closer than ``ρ_i`` is a safety violation; leaving ``|p - c_i| > ρ_i`` leaves the set X2.
    :param release_distance: ``R_i > ρ_i`` [m]. The avoidance controller pushes the robot out to
        this distance, and the supervisor hands control back only once ``|p - c_i| >= R_i`` for
        every obstacle (the set X1).
    """

    center: tuple[float, float]
    safety_distance: float
    release_distance: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _check_pair("center", self.center))
        _check_finite("safety_distance", self.safety_distance)
        _check_finite("release_distance", self.release_distance)
        object.__setattr__(self, "safety_distance", float(self.safety_distance))
        object.__setattr__(self, "release_distance", float(self.release_distance))
        if self.safety_distance <= 0.0:
            raise ValueError(
                f"Expected `safety_distance` (rho) to be positive, actually: {self.safety_distance}"
            )
        if self.release_distance <= self.safety_distance:
            raise ValueError(
                "Expected `release_distance` (R) to exceed `safety_distance` (rho) = "
                f"{self.safety_distance}, actually: {self.release_distance}"
            )


@dataclass(frozen=True)
class StartRegion:
    """Start states drawn about the goal: a sector of an annulus, and a heading range.

    A start is ``goal + r (cos φ, sin φ)`` with heading ``θ``, where ``r``, ``φ`` and ``θ`` are
    drawn uniformly from the three ranges; draws inside a release disk are rejected, so that the
    robot "always starts at an initial position far from the obstacles" (the paper) and the
    supervisor starts in mode 1.

    :param radius: ``(r_min, r_max)``, distance to the goal [m], ``0 < r_min <= r_max``.
    :param bearing: ``(φ_min, φ_max)``, direction from the goal [rad].
    :param heading: ``(θ_min, θ_max)``, heading [rad]; every heading by default.
    """

    radius: tuple[float, float]
    bearing: tuple[float, float] = (-math.pi, math.pi)
    heading: tuple[float, float] = (-math.pi, math.pi)

    def __post_init__(self) -> None:
        _check_range("radius", self.radius, positive=True)
        _check_range("bearing", self.bearing)
        _check_range("heading", self.heading)


@runtime_checkable
class ScenarioSource(Protocol):
    """Anything that gives the scenario for the next episode."""

    def sample(self, rng: np.random.Generator) -> Scenario: ...


_MAX_START_DRAWS = 10_000


@dataclass(frozen=True)
class Scenario:
    """A goal, circular obstacles and a start distribution.

    Validated at construction: every number finite, ``0 < ρ_i < R_i``, release disks pairwise
    disjoint (the paper's separation condition ``|c_i - c_j| > R_i + R_j``), and the goal outside
    every release disk (otherwise ``y1 = 0`` and ``X1`` do not meet, and the problem has no
    solution: the paper's condition (6)).

    :param obstacles: the obstacles, possibly none.
    :param goal: the point ``g`` to stabilise [m] (the origin in the paper).
    :param start: the start distribution, or ``None`` when starts are always given through
        ``reset(options={"state": ...})``.
    :param name: a label for tables and plots.
    """

    obstacles: tuple[Obstacle, ...]
    goal: tuple[float, float] = (0.0, 0.0)
    start: StartRegion | None = None
    name: str = "custom"

    def __post_init__(self) -> None:
        if isinstance(self.obstacles, list):  # a list is as good a sequence; stored as a tuple
            object.__setattr__(self, "obstacles", tuple(self.obstacles))
        if not isinstance(self.obstacles, tuple) or not all(isinstance(o, Obstacle) for o in self.obstacles):
            raise ValueError(
                f"Expected `obstacles` to be a tuple (or list) of Obstacle, actually: {self.obstacles!r}"
            )
        object.__setattr__(self, "goal", _check_pair("goal", self.goal))
        if self.start is not None and not isinstance(self.start, StartRegion):
            raise ValueError(f"Expected `start` to be a StartRegion or None, actually: {self.start!r}")
        for i, a in enumerate(self.obstacles):
            for j in range(i + 1, len(self.obstacles)):
                b = self.obstacles[j]
                gap = math.dist(a.center, b.center)
                if gap <= a.release_distance + b.release_distance:
                    raise ValueError(
                        f"Expected the release disks of `obstacles[{i}]` and `obstacles[{j}]` "
                        "to be disjoint (|c_i - c_j| > R_i + R_j = "
                        f"{a.release_distance + b.release_distance:g}), "
                        f"actually: |c_i - c_j| = {gap:g}"
                    )
            to_goal = math.dist(a.center, self.goal)
            if to_goal <= a.release_distance:
                raise ValueError(
                    f"Expected `goal` {self.goal} outside the release disk of `obstacles[{i}]` "
                    f"(R = {a.release_distance:g}), actually at distance {to_goal:g} of its centre"
                )

    # Derived arrays (properties, never stored copies that could go stale). Read-only.
    @cached_property
    def centers(self) -> np.ndarray:
        """Obstacle centres, shape ``(n, 2)`` [m]."""
        return _frozen(np.array([o.center for o in self.obstacles], dtype=np.float64).reshape(-1, 2))

    @cached_property
    def safety_distances(self) -> np.ndarray:
        """``ρ_i``, shape ``(n,)`` [m]."""
        return _frozen(np.array([o.safety_distance for o in self.obstacles], dtype=np.float64))

    @cached_property
    def release_distances(self) -> np.ndarray:
        """``R_i``, shape ``(n,)`` [m]."""
        return _frozen(np.array([o.release_distance for o in self.obstacles], dtype=np.float64))

    @cached_property
    def rows(self) -> tuple[tuple[float, float, float, float], ...]:
        """``(ξ_i, ψ_i, ρ_i, R_i)`` as plain floats, for the one-robot hot path."""
        return tuple(
            (o.center[0], o.center[1], o.safety_distance, o.release_distance) for o in self.obstacles
        )

    def sample(self, rng: np.random.Generator) -> Scenario:
        """A fixed scenario is its own source."""
        return self

    def sample_start(self, rng: np.random.Generator) -> np.ndarray:
        """A start state ``(x, y, θ)`` from :attr:`start`, outside every release disk."""
        if self.start is None:
            raise ValueError(
                f"Scenario {self.name!r} has no start distribution (`start` is None); "
                'pass the start through reset(options={"state": (x, y, theta)})'
            )
        return sample_starts(rng, self.start, LayoutBatch.from_scenarios([self]))[0]

    def check_state(self, state: Any, *, name: str = "state") -> np.ndarray:
        """``state`` as a float array ``(x, y, θ)``, if finite and outside every safety disk."""
        try:
            array = as_real_array(state)
        except (TypeError, ValueError, OverflowError):
            array = None
        if array is None or array.shape != (3,):
            raise ValueError(f"Expected `{name}` to be (x, y, theta), actually: {state!r}")
        if not np.all(np.isfinite(array)):
            raise ValueError(f"Expected `{name}` to be finite, actually: {state!r}")
        for i, (cx, cy, rho, _) in enumerate(self.rows):
            distance = math.hypot(array[0] - cx, array[1] - cy)
            if distance < rho:
                raise ValueError(
                    f"Expected `{name}` outside the safety disk of obstacle {i} "
                    f"(rho = {rho:g}), actually at distance {distance:g} of its centre: {state!r}"
                )
        return array


def _frozen(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


FAR = 1e9
"""[m] Where padding obstacles sit: with ρ = R = 0 there, they change no output."""


@dataclass(frozen=True)
class LayoutBatch:
    """The layouts of ``n`` robots as padded arrays, for the vectorised paths.

    ``goals`` ``(n, 2)``, ``centers`` ``(n, m, 2)``, ``safety_distances`` and
    ``release_distances`` ``(n, m)``; robots with fewer than ``m`` obstacles are padded with
    inert ones (centre at :data:`FAR`, ``ρ = R = 0``). The arrays are stored in Fortran order
    (robot index fastest), so that a column is contiguous and a minimum over the obstacles is
    vectorised over the robots: 25 times faster than over C-ordered rows at ``n = 8192``.
    """

    goals: np.ndarray
    centers: np.ndarray
    safety_distances: np.ndarray
    release_distances: np.ndarray

    @classmethod
    def empty(cls, n: int, m: int) -> LayoutBatch:
        return cls(
            np.zeros((n, 2), order="F"),
            np.full((n, m, 2), FAR, order="F"),
            np.zeros((n, m), order="F"),
            np.zeros((n, m), order="F"),
        )

    def take(self, rows: np.ndarray) -> LayoutBatch:
        """The layouts of the robots ``rows`` (an index array), as a new batch (copies)."""
        return LayoutBatch(
            self.goals[rows], self.centers[rows], self.safety_distances[rows], self.release_distances[rows]
        )

    def tile(self, n: int) -> LayoutBatch:
        """The first layout, repeated for ``n`` robots."""
        batch = LayoutBatch.empty(n, self.centers.shape[1])
        batch.goals[:] = self.goals[0]
        batch.centers[:] = self.centers[0]
        batch.safety_distances[:] = self.safety_distances[0]
        batch.release_distances[:] = self.release_distances[0]
        return batch

    def growth_room(self) -> np.ndarray:
        r"""Per layout, how far every obstacle may grow (its ρ and R alike) [m].

        Half the goal's release margin :math:`\min_i |g - c_i| - R_i`, and a quarter of the
        narrowest gap :math:`|c_i - c_j| - R_i - R_j` between two release disks: grown by at most
        this, a layout still has the goal in X1 and disjoint release disks (``inf`` without
        obstacles).
        """
        real = self.safety_distances > 0.0
        goals, centers, big_r = self.goals, self.centers, self.release_distances
        to_goal = np.hypot(centers[..., 0] - goals[:, None, 0], centers[..., 1] - goals[:, None, 1])
        room = 0.5 * np.min(np.where(real, to_goal - big_r, np.inf), axis=1, initial=np.inf)
        m = real.shape[1]
        for i in range(m):
            for j in range(i + 1, m):
                gap = np.hypot(*(centers[:, i] - centers[:, j]).T) - big_r[:, i] - big_r[:, j]
                np.minimum(room, np.where(real[:, i] & real[:, j], 0.25 * gap, np.inf), out=room)
        return room

    def grown(self, by: Any) -> LayoutBatch:
        """The layouts with every real obstacle's ρ and R grown by ``by`` [m] (a float, or one
        per layout); keep ``by`` within :meth:`growth_room` for the grown layouts to be valid."""
        by = np.broadcast_to(np.asarray(by, dtype=np.float64), (len(self.goals),))[:, None]
        real = self.safety_distances > 0.0
        batch = LayoutBatch.empty(*real.shape)
        batch.goals[:] = self.goals
        batch.centers[:] = self.centers
        batch.safety_distances[:] = np.where(real, self.safety_distances + by, 0.0)
        batch.release_distances[:] = np.where(real, self.release_distances + by, 0.0)
        return batch

    @classmethod
    def from_scenarios(cls, scenarios: list[Scenario], m: int | None = None) -> LayoutBatch:
        """Pack ``scenarios`` into ``m`` obstacle slots (default: as many as the largest has)."""
        m = max((len(s.obstacles) for s in scenarios), default=0) if m is None else m
        batch = cls.empty(len(scenarios), m)
        for i, scenario in enumerate(scenarios):
            k = len(scenario.obstacles)
            if k > m:
                raise ValueError(f"Scenario {scenario.name!r} has {k} obstacles, more than {m} slots")
            batch.goals[i] = scenario.goal
            batch.centers[i, :k] = scenario.centers
            batch.safety_distances[i, :k] = scenario.safety_distances
            batch.release_distances[i, :k] = scenario.release_distances
        return batch

    def scenario(self, i: int, *, start: StartRegion | None = None, name: str = "custom") -> Scenario:
        """Robot ``i``'s layout as a :class:`Scenario` (validated)."""
        real = self.safety_distances[i] > 0.0
        obstacles = tuple(
            Obstacle((float(c[0]), float(c[1])), float(rho), float(big_r))
            for c, rho, big_r in zip(
                self.centers[i][real],
                self.safety_distances[i][real],
                self.release_distances[i][real],
            )
        )
        goal = (float(self.goals[i, 0]), float(self.goals[i, 1]))
        return Scenario(obstacles=obstacles, goal=goal, start=start, name=name)


def sample_starts(rng: np.random.Generator, region: StartRegion, layouts: LayoutBatch) -> np.ndarray:
    """One start ``(x, y, θ)`` per layout from ``region`` about its goal, outside every release disk.

    Draws for all robots at once and redraws only those that fell inside a disk; with one layout
    this is exactly :meth:`Scenario.sample_start`.
    """
    n = len(layouts.goals)
    starts = np.empty((n, 3))
    pending = np.arange(n)
    for _ in range(_MAX_START_DRAWS):
        m = len(pending)
        r = rng.uniform(*region.radius, size=m)
        phi = rng.uniform(*region.bearing, size=m)
        theta = rng.uniform(*region.heading, size=m)
        goals = layouts.goals[pending]
        x = goals[:, 0] + r * np.cos(phi)
        y = goals[:, 1] + r * np.sin(phi)
        centers = layouts.centers[pending]
        distance = np.hypot(centers[..., 0] - x[:, None], centers[..., 1] - y[:, None])
        ok = np.all(distance >= layouts.release_distances[pending], axis=1)
        starts[pending[ok]] = np.stack([x[ok], y[ok], theta[ok]], axis=-1)
        pending = pending[~ok]
        if len(pending) == 0:
            return starts
    raise ValueError(
        "Expected `start` to reach outside the release disks, actually: "
        f"{_MAX_START_DRAWS} draws from {region!r} all fell inside one"
    )


def paper_scenario() -> Scenario:
    """The paper's simulation: one obstacle at (0.5, 0.5), ρ = 0.5, R = 0.55, goal at the origin.

    Starts lie 1.5 to 2.5 m from the goal, on bearings within 60° of the obstacle's (45°), with
    any heading. The obstacle's safety disk is seen from the goal under ±45°, so for three starts
    in four the straight line to the goal crosses it: those are the starts the supervisor is for.
    """
    return Scenario(
        obstacles=(Obstacle(center=(0.5, 0.5), safety_distance=0.5, release_distance=0.55),),
        goal=(0.0, 0.0),
        start=StartRegion(radius=(1.5, 2.5), bearing=(math.pi / 4 - math.pi / 3, math.pi / 4 + math.pi / 3)),
        name="paper",
    )


@dataclass(frozen=True)
class ClutterGenerator:
    """Random cluttered layouts, one drawn at every reset from the environment's ``np_random``.

    Obstacle centres are drawn uniformly in the disk of radius ``arena_radius`` about the goal,
    with ``ρ`` uniform in ``safety_distance`` and ``R = release_ratio · ρ`` (the paper's ratio
    0.55 / 0.5 by default). A draw is kept only if its release disk stays ``min_gap`` away from
    every other release disk and from the goal, so that the result always satisfies the
    :class:`Scenario` conditions with room for the robot to pass. Starts are drawn on the annulus
    ``start_radius`` about the goal, every bearing and heading, outside every release disk.

    :param n_obstacles: ``(n_min, n_max)``, inclusive; the default includes 0 and 1, so that a policy
        trained here has seen the padding of every slot (and the one-obstacle paper layout).
    :param arena_radius: where obstacle centres may lie, about the goal [m].
    :param safety_distance: ``(ρ_min, ρ_max)`` [m].
    :param release_ratio: ``R / ρ``, > 1.
    :param min_gap: free space kept between release disks, and around the goal [m].
    :param start_radius: ``(r_min, r_max)`` of the starts about the goal [m].
    :param goal: the goal [m].
    """

    n_obstacles: tuple[int, int] = (0, 6)
    arena_radius: float = 2.25
    safety_distance: tuple[float, float] = (0.2, 0.45)
    release_ratio: float = 1.1
    min_gap: float = 0.2
    start_radius: tuple[float, float] = (2.5, 3.0)
    goal: tuple[float, float] = (0.0, 0.0)
    name: str = "clutter"
    max_draws: int = field(default=1000, repr=False)

    def __post_init__(self) -> None:
        low, high = _check_pair("n_obstacles", self.n_obstacles)
        if low != int(low) or high != int(high) or not 0 <= low <= high:
            raise ValueError(
                f"Expected `n_obstacles` = (n_min, n_max) with 0 <= n_min <= n_max integers, "
                f"actually: {self.n_obstacles!r}"
            )
        _check_finite("arena_radius", self.arena_radius)
        if self.arena_radius <= 0.0:
            raise ValueError(f"Expected `arena_radius` to be positive, actually: {self.arena_radius}")
        _check_range("safety_distance", self.safety_distance, positive=True)
        _check_finite("release_ratio", self.release_ratio)
        if self.release_ratio <= 1.0:
            raise ValueError(f"Expected `release_ratio` to exceed 1, actually: {self.release_ratio}")
        _check_finite("min_gap", self.min_gap)
        if self.min_gap < 0.0:
            raise ValueError(f"Expected `min_gap` to be non-negative, actually: {self.min_gap}")
        _check_range("start_radius", self.start_radius, positive=True)
        _check_pair("goal", self.goal)

    @property
    def start_region(self) -> StartRegion:
        """Where starts are drawn: the annulus ``start_radius`` about the goal."""
        return StartRegion(radius=self.start_radius)

    def sample(self, rng: np.random.Generator) -> Scenario:
        """Draw a layout and wrap it as a :class:`Scenario` with the annulus start region."""
        return self.sample_batch(rng, 1).scenario(0, start=self.start_region, name=self.name)

    def sample_batch(self, rng: np.random.Generator, n: int) -> LayoutBatch:
        """Draw ``n`` layouts at once, padded to ``n_obstacles[1]`` slots.

        Each draw round proposes one obstacle to every layout still short of its drawn count,
        and keeps it if it clears the goal and the obstacles already placed; after ``max_draws``
        rounds a layout keeps what it has. With ``n = 1`` this is :meth:`sample`.
        """
        n_min, n_max = int(self.n_obstacles[0]), int(self.n_obstacles[1])
        targets = rng.integers(n_min, n_max + 1, size=n)
        batch = LayoutBatch.empty(n, n_max)
        batch.goals[:] = self.goal
        count = np.zeros(n, dtype=np.int64)
        for _ in range(self.max_draws):
            pending = np.flatnonzero(count < targets)
            m = len(pending)
            if m == 0:
                break
            rho = rng.uniform(*self.safety_distance, size=m)
            big_r = self.release_ratio * rho
            radius = self.arena_radius * np.sqrt(rng.uniform(size=m))
            angle = rng.uniform(-math.pi, math.pi, size=m)
            cx = self.goal[0] + radius * np.cos(angle)
            cy = self.goal[1] + radius * np.sin(angle)
            ok = np.hypot(cx - self.goal[0], cy - self.goal[1]) > big_r + self.min_gap
            placed = batch.centers[pending]
            gaps = np.hypot(placed[..., 0] - cx[:, None], placed[..., 1] - cy[:, None])
            needed = big_r[:, None] + batch.release_distances[pending] + self.min_gap
            ok &= np.all(gaps > needed, axis=1)
            rows, slots = pending[ok], count[pending[ok]]
            batch.centers[rows, slots] = np.stack([cx[ok], cy[ok]], axis=-1)
            batch.safety_distances[rows, slots] = rho[ok]
            batch.release_distances[rows, slots] = big_r[ok]
            count[rows] += 1
        return batch


SCENARIO_NAMES = ("paper", "clutter")


def make_scenario(name: str) -> ScenarioSource:
    """The built-in scenario source called ``name`` (one of :data:`SCENARIO_NAMES`)."""
    if name == "paper":
        return paper_scenario()
    if name == "clutter":
        return ClutterGenerator()
    raise ValueError(f"Unknown scenario {name!r}; known scenarios: {', '.join(SCENARIO_NAMES)}")
