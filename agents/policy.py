"""What the analytic controllers share: parameter checks and an SB3-compatible ``predict``."""

from __future__ import annotations

from typing import Any

import numpy as np

from multigoal_env.action import ActionScaling
from multigoal_env.observation import ObservedState, decode
from multigoal_env.validation import is_real, positive

__all__ = ["AnalyticPolicy", "Point", "Pose", "check_fraction", "check_gain"]

Point = tuple[Any, Any]
"""A point ``(x, y)`` [m] as two floats, or two arrays of one shape (a batch of points)."""
Pose = tuple[Any, Any, Any]
"""A pose ``(x, y, θ)`` [m, m, rad] as three floats, or three arrays of one shape."""


def check_gain(name: str, value: Any) -> float:
    """A gain: positive and finite."""
    return positive(name, value)


def check_fraction(name: str, value: Any) -> float:
    """A fraction of π in the open interval (0, 0.5), as the paper's κ and ε."""
    if not (is_real(value) and 0.0 < value < 0.5):
        raise ValueError(f"Expected `{name}` in the open interval (0, 0.5), actually: {value!r}")
    return float(value)


class AnalyticPolicy:
    """An analytic controller that can stand where a Stable-Baselines3 model stands.

    Subclasses give the law in physical units (:meth:`act`, from the true state and scenario)
    and :meth:`_act_observed`, the same law from a decoded observation; :meth:`predict` turns the
    latter into the normalised action of the environment, with SB3's signature.

    :param scaling: the environment's action scaling (``env.unwrapped.action_scaling``).
    """

    def __init__(self, *, scaling: ActionScaling | None = None) -> None:
        if scaling is None:
            scaling = ActionScaling()
        elif not isinstance(scaling, ActionScaling):
            raise ValueError(f"Expected `scaling` to be an ActionScaling, actually: {scaling!r}")
        self.scaling = scaling

    def _act_observed(self, observed: ObservedState, episode_start: np.ndarray | None) -> tuple[Any, Any]:
        raise NotImplementedError

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """The action for ``observation`` ``(obs_dim,)`` or a batch ``(n, obs_dim)``.

        The signature of ``stable_baselines3``'s ``predict``; ``state`` (for recurrent policies)
        and ``deterministic`` are accepted and ignored: the law is deterministic and memoryless
        (or keeps its own latch, see :class:`agents.ObstacleAvoider`).
        """
        observed = decode(observation)
        starts = None if episode_start is None else np.asarray(episode_start, dtype=bool)
        v, omega = self._act_observed(observed, starts)
        return self.scaling.to_action(v, omega), None
