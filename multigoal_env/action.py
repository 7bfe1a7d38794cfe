"""The action: normalised ``(a_0, a_1)`` in ``[-1, 1]²``, scaled to the inputs ``(v, ω)``.

``v = a_0 · max_speed`` and ``ω = a_1 · max_turn_rate``. Out-of-range actions are clipped to
``[-1, 1]`` (as SB3 does to the output of a Gaussian policy); non-finite or wrongly shaped actions
raise ``ValueError``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces

from multigoal_env.validation import as_real_array, positive

__all__ = ["DEFAULT_MAX_SPEED", "DEFAULT_MAX_TURN_RATE", "ActionScaling", "make_action_space", "read_action"]

DEFAULT_MAX_SPEED = 3.0
"""[m/s]. The paper's controllers on the paper scenario: ``v = y1 <= 2.5`` (go to goal) and
``v = |p - c| <= 0.6`` (avoidance)."""
DEFAULT_MAX_TURN_RATE = 6.0 * math.pi
"""[rad/s]. The go-to-goal law needs ``|ω| <= k1 π = 5π``, the avoidance law ``k2 π = 5π`` plus
its feed-forward term, which grows only as the robot closes on its target point B."""


def make_action_space() -> spaces.Box:
    """The action space of both environments (per robot): ``Box(-1, 1, (2,), float32)``."""
    return spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)


def read_action(action: Any, *, name: str = "action") -> tuple[float, float]:
    """``action`` as two finite floats, clipped to ``[-1, 1]``, or ``ValueError``."""
    if type(action) is not np.ndarray:
        try:
            action = as_real_array(action)
        except (TypeError, ValueError, OverflowError):
            raise ValueError(f"Expected `{name}` to be 2 finite numbers, actually: {action!r}") from None
    if action.shape != (2,) or action.dtype.kind not in "fiu":
        raise ValueError(
            f"Expected `{name}` of shape (2,) and a numeric dtype, actually: shape "
            f"{action.shape}, dtype {action.dtype}"
        )
    a0, a1 = action.tolist()
    if not (math.isfinite(a0) and math.isfinite(a1)):
        raise ValueError(f"Expected `{name}` to be finite, actually: {action!r}")
    return (
        -1.0 if a0 < -1.0 else 1.0 if a0 > 1.0 else float(a0),
        -1.0 if a1 < -1.0 else 1.0 if a1 > 1.0 else float(a1),
    )


@dataclass(frozen=True)
class ActionScaling:
    """The map between normalised actions and physical inputs.

    :param max_speed: ``|v|`` at ``|a_0| = 1`` [m/s].
    :param max_turn_rate: ``|ω|`` at ``|a_1| = 1`` [rad/s].
    """

    max_speed: float = DEFAULT_MAX_SPEED
    max_turn_rate: float = DEFAULT_MAX_TURN_RATE

    def __post_init__(self) -> None:
        positive("max_speed", self.max_speed)
        positive("max_turn_rate", self.max_turn_rate)

    def inputs(self, action: Any) -> tuple[float, float]:
        """``(v, ω)`` for one action (validated and clipped)."""
        return self.scale(*read_action(action))

    def scale(self, a0: Any, a1: Any) -> tuple[Any, Any]:
        """``(v, ω) = (a_0 · max_speed, a_1 · max_turn_rate)`` for actions already read and
        clipped, elementwise: floats for one robot, arrays for a batch."""
        return a0 * self.max_speed, a1 * self.max_turn_rate

    def to_action(self, v: Any, omega: Any) -> np.ndarray:
        """The normalised, clipped ``float32`` action for inputs ``(v, ω)`` (floats or arrays)."""
        if not (isinstance(v, np.ndarray) or isinstance(omega, np.ndarray)):
            a0, a1 = v / self.max_speed, omega / self.max_turn_rate
            a0 = -1.0 if a0 < -1.0 else 1.0 if a0 > 1.0 else a0
            a1 = -1.0 if a1 < -1.0 else 1.0 if a1 > 1.0 else a1
            return np.array([a0, a1], dtype=np.float32)
        action = np.stack(
            [
                np.asarray(v, dtype=np.float64) / self.max_speed,
                np.asarray(omega, dtype=np.float64) / self.max_turn_rate,
            ],
            axis=-1,
        )
        return np.clip(action, -1.0, 1.0).astype(np.float32)
