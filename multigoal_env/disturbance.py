"""Bounded input disturbances ``d = (d_v, d_ω)``, added to the inputs (paper, Theorem 1).

A model is a frozen specification; what varies within an episode (a drawn bias) is returned by
:meth:`Disturbance.start` and handed back to :meth:`Disturbance.draw`, so that one model object can
serve any number of environments. Both draw from the generator they are given, the environment's
``np_random``: the same seed gives the same disturbance sequence, whatever the policy does.

At every step the environments also hand :meth:`Disturbance.draw` a :class:`DisturbanceContext`
(the states, the commanded inputs, the period and the obstacles), for state-aware models such as
:class:`WorstCaseDisturbance`; the random models ignore it.

Every model keeps ``|d_v| <= speed`` and ``|d_ω| <= turn_rate``: ``D = (speed, turn_rate)`` is the
bound of Theorem 1's set of disturbances.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from multigoal_env.dynamics import flow
from multigoal_env.outputs import batch_clearance
from multigoal_env.validation import non_negative

__all__ = [
    "ConstantBiasDisturbance",
    "Disturbance",
    "DisturbanceContext",
    "UniformDisturbance",
    "WorstCaseDisturbance",
]


@dataclass(frozen=True)
class DisturbanceContext:
    """What a state-aware model may read at a step: the robots, their inputs and the obstacles.

    The environments build one at every step, before the state moves. The arrays may be the
    environment's own: read them within :meth:`Disturbance.draw`, never write or keep them.

    :param states: ``(x, y, θ)`` before the step, ``(3,)`` for one robot or ``(n, 3)`` [m, m, rad].
    :param v: the commanded forward speed, before the disturbance: a float or ``(n,)`` [m/s].
    :param omega: the commanded turn rate, before the disturbance: a float or ``(n,)`` [rad/s].
    :param dt: the control period over which the inputs are held [s].
    :param centers: the obstacle centres, ``(m, 2)`` or ``(n, m, 2)`` [m]; padding slots of a
        :class:`~multigoal_env.scenario.LayoutBatch` sit far away with ``ρ = 0``.
    :param safety_distances: ``ρ_i``, ``(m,)`` or ``(n, m)`` [m].
    """

    states: Any
    v: Any
    omega: Any
    dt: float
    centers: Any
    safety_distances: Any


@dataclass(frozen=True)
class Disturbance:
    """Base class: a disturbance bounded by ``speed`` [m/s] and ``turn_rate`` [rad/s].

    :param speed: the bound on ``|d_v|`` [m/s].
    :param turn_rate: the bound on ``|d_ω|`` [rad/s].
    """

    speed: float = 0.0
    turn_rate: float = 0.0

    def __post_init__(self) -> None:
        non_negative("speed", self.speed)
        non_negative("turn_rate", self.turn_rate)

    def start(self, rng: np.random.Generator, n: int | None = None) -> Any:
        """What the model keeps for one episode (``n`` episodes when ``n`` is given)."""
        return None

    def draw(
        self,
        rng: np.random.Generator,
        episode: Any,
        n: int | None = None,
        *,
        context: DisturbanceContext | None = None,
    ) -> np.ndarray:
        """``(d_v, d_ω)`` for one step, shape ``(2,)``, or ``(n, 2)`` for ``n`` robots.

        :param rng: the environment's generator.
        :param episode: what :meth:`start` returned for the episode(s).
        :param n: the number of robots, or None for one.
        :param context: the step's :class:`DisturbanceContext` (the environments always pass it).
        """
        raise NotImplementedError


@dataclass(frozen=True)
class UniformDisturbance(Disturbance):
    """A fresh draw every step, uniform in ``[-speed, speed] × [-turn_rate, turn_rate]``."""

    def draw(
        self,
        rng: np.random.Generator,
        episode: Any,
        n: int | None = None,
        *,
        context: DisturbanceContext | None = None,
    ) -> np.ndarray:
        shape = (2,) if n is None else (n, 2)
        return rng.uniform(-1.0, 1.0, size=shape) * (self.speed, self.turn_rate)


@dataclass(frozen=True)
class ConstantBiasDisturbance(Disturbance):
    """A bias of full magnitude, ``(±speed, ±turn_rate)``: with signs drawn at each reset, or
    fixed by ``signs``.

    :param signs: ``(s_v, s_ω)`` with each ``±1`` for a fixed bias ``(s_v speed, s_ω turn_rate)``
        (nothing is drawn); None draws both signs at each reset.
    """

    signs: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.signs is not None:
            if (
                not isinstance(self.signs, (tuple, list))
                or len(self.signs) != 2
                or any(sign not in (1, -1) or isinstance(sign, bool) for sign in self.signs)
            ):
                raise ValueError(f"Expected `signs` = (±1, ±1) or None, actually: {self.signs!r}")
            object.__setattr__(self, "signs", (float(self.signs[0]), float(self.signs[1])))

    def start(self, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
        shape = (2,) if n is None else (n, 2)
        if self.signs is not None:
            return np.broadcast_to(np.multiply(self.signs, (self.speed, self.turn_rate)), shape).copy()
        signs = np.where(rng.integers(0, 2, size=shape) == 1, 1.0, -1.0)
        return signs * (self.speed, self.turn_rate)

    def draw(
        self,
        rng: np.random.Generator,
        episode: Any,
        n: int | None = None,
        *,
        context: DisturbanceContext | None = None,
    ) -> np.ndarray:
        return episode


# The candidates, in units of the bounds: no disturbance first (it wins ties, e.g. far from every
# obstacle), then the midpoints of the box's edges, then its corners.
_CANDIDATES = np.array(
    [
        [0.0, 0.0],
        [1.0, 0.0],
        [-1.0, 0.0],
        [0.0, 1.0],
        [0.0, -1.0],
        [1.0, 1.0],
        [1.0, -1.0],
        [-1.0, 1.0],
        [-1.0, -1.0],
    ]
)


@dataclass(frozen=True)
class WorstCaseDisturbance(Disturbance):
    r"""A state-aware adversary: at every step, the bounded disturbance that brings the robot
    closest to an obstacle.

    The test adversary for the shield's robustness claim: a shield that is robust to every input
    disturbance with :math:`|d_v| \le` ``speed`` and :math:`|d_\omega| \le` ``turn_rate`` held over
    the step (the bound ``D`` of Theorem 1, under the zero-order hold) must keep the robot safe
    against this one. At every step it evaluates the candidates

    .. math::

        d \in \{0\} \cup \{(\pm D_v, 0), (0, \pm D_\omega)\} \cup \{(\pm D_v, \pm D_\omega)\}

    (the box's centre, the midpoints of its edges and its corners) and returns the one minimising
    the clearance :math:`\min_i |p - c_i| - \rho_i` of the position :math:`p` under the exact
    flow (:func:`multigoal_env.dynamics.flow`) with the commanded inputs plus :math:`d`, taken as
    the smaller of the clearances at the end of the step and at its midpoint (so that a step that
    grazes an obstacle and leaves again counts). Ties go to the first candidate in the order above.

    It is greedy (one step ahead) and sampled (nine candidates, two instants): a strong adversary
    for testing, not the worst case over all disturbance signals. It draws nothing from the
    generator, and needs the step's :class:`DisturbanceContext`, which both environments pass.
    """

    def candidates(self) -> np.ndarray:
        """The nine candidate disturbances ``(d_v, d_ω)``, ``(9, 2)``, in the order of the ties."""
        return _CANDIDATES * (self.speed, self.turn_rate)

    def draw(
        self,
        rng: np.random.Generator,
        episode: Any,
        n: int | None = None,
        *,
        context: DisturbanceContext | None = None,
    ) -> np.ndarray:
        if context is None:
            raise ValueError(
                "WorstCaseDisturbance needs the step's `context` (states, inputs, obstacles): call "
                "draw(rng, episode, n, context=DisturbanceContext(...)), as the environments do"
            )
        states = np.asarray(context.states, dtype=np.float64)
        expected = (3,) if n is None else (n, 3)
        if states.shape != expected:
            raise ValueError(
                f"Expected `context.states` of shape {expected} for n = {n}, actually: {states.shape}"
            )
        centers = np.asarray(context.centers, dtype=np.float64)
        safety_distances = np.asarray(context.safety_distances, dtype=np.float64)
        if n is None:  # one robot: a batch of one
            states, centers, safety_distances = states[None], centers[None], safety_distances[None]
        robots = len(states)
        v = np.broadcast_to(np.asarray(context.v, dtype=np.float64), (robots,))
        omega = np.broadcast_to(np.asarray(context.omega, dtype=np.float64), (robots,))
        candidates = self.candidates()
        # Candidates along axis 0, robots along axis 1: (9, n).
        v = v[None, :] + candidates[:, 0:1]
        omega = omega[None, :] + candidates[:, 1:2]
        x, y, theta = states[:, 0], states[:, 1], states[:, 2]
        score = np.full(v.shape, np.inf)
        for duration in (0.5 * context.dt, context.dt):
            px, py, _ = flow(x, y, theta, v, omega, duration)
            clearance = batch_clearance(np.stack([px, py], axis=-1), centers[None], safety_distances[None])
            score = np.minimum(score, clearance)
        chosen = candidates[np.argmin(score, axis=0)]
        return chosen[0] if n is None else chosen
