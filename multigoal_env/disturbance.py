"""Bounded input disturbances ``d = (d_v, d_ω)``, added to the inputs (paper, Theorem 1).

A model is a frozen specification; what varies within an episode (a drawn bias) is returned by
:meth:`Disturbance.start` and handed back to :meth:`Disturbance.draw`, so that one model object can
serve any number of environments. Both draw from the generator they are given, the environment's
``np_random``: the same seed gives the same disturbance sequence, whatever the policy does.

Every model keeps ``|d_v| <= speed`` and ``|d_ω| <= turn_rate``: ``D = (speed, turn_rate)`` is the
bound of Theorem 1's set of disturbances.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from multigoal_env.validation import non_negative

__all__ = ["ConstantBiasDisturbance", "Disturbance", "UniformDisturbance"]


@dataclass(frozen=True)
class Disturbance:
    """Base class: a disturbance bounded by ``speed`` [m/s] and ``turn_rate`` [rad/s]."""

    speed: float = 0.0
    turn_rate: float = 0.0

    def __post_init__(self) -> None:
        non_negative("speed", self.speed)
        non_negative("turn_rate", self.turn_rate)

    def start(self, rng: np.random.Generator, n: int | None = None) -> Any:
        """What the model keeps for one episode (``n`` episodes when ``n`` is given)."""
        return None

    def draw(self, rng: np.random.Generator, episode: Any, n: int | None = None) -> np.ndarray:
        """``(d_v, d_ω)`` for one step, shape ``(2,)``, or ``(n, 2)`` for ``n`` robots."""
        raise NotImplementedError


@dataclass(frozen=True)
class UniformDisturbance(Disturbance):
    """A fresh draw every step, uniform in ``[-speed, speed] × [-turn_rate, turn_rate]``."""

    def draw(self, rng: np.random.Generator, episode: Any, n: int | None = None) -> np.ndarray:
        shape = (2,) if n is None else (n, 2)
        return rng.uniform(-1.0, 1.0, size=shape) * (self.speed, self.turn_rate)


@dataclass(frozen=True)
class ConstantBiasDisturbance(Disturbance):
    """A bias of full magnitude, ``(±speed, ±turn_rate)`` with signs drawn at each reset."""

    def start(self, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
        shape = (2,) if n is None else (n, 2)
        signs = np.where(rng.integers(0, 2, size=shape) == 1, 1.0, -1.0)
        return signs * (self.speed, self.turn_rate)

    def draw(self, rng: np.random.Generator, episode: Any, n: int | None = None) -> np.ndarray:
        return episode
