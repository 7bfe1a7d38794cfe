"""Reference nominal policies: random actions, and adversaries aimed at what the shield relies on.

All act from observations with SB3's ``predict`` signature, on one observation or a batch,
so that they stand wherever a learned policy does, with or without the supervisor. They are the
supervisor's stress tests: none cares about safety.

* :class:`AdversarialPolicy` rams the nearest obstacle at full speed (and so re-enters the instant
  control is handed back);
* :class:`ReversingPolicy` rams it backwards (the avoider's heading logic faces the wrong way);
* :class:`SkimmingPolicy` circles the nearest obstacle at full speed, aiming a little inside its
  safety circle (the step's arc grazes the disk between samples);
* :class:`TurnOscillationPolicy` drives at full speed while flipping the turn rate every step.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from agents.policy import check_gain
from multigoal_env.action import ActionScaling
from multigoal_env.observation import slot_index

__all__ = [
    "AdversarialPolicy",
    "RandomPolicy",
    "ReversingPolicy",
    "SkimmingPolicy",
    "TurnOscillationPolicy",
]

# The first slot (the obstacle of smallest clearance) of the observation.
_PRESENT, _AHEAD, _LEFT, _RHO = (
    slot_index(name) for name in ("present", "obstacle_ahead", "obstacle_left", "safety_distance")
)


class RandomPolicy:
    """Uniform random actions in ``[-1, 1]²``, from its own seeded generator.

    :param seed: seed of the generator; the same seed gives the same action sequence.
    """

    def __init__(self, seed: int | None = None) -> None:
        self.seed = seed
        self.rng = np.random.default_rng(seed)

    def __repr__(self) -> str:
        return f"RandomPolicy(seed={self.seed})"

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        shape = (*np.shape(observation)[:-1], 2)
        return self.rng.uniform(-1.0, 1.0, size=shape).astype(np.float32), None


class AdversarialPolicy:
    """Full speed at the nearest obstacle: ``v = max_speed``, ``ω = k · bearing``.

    The nearest obstacle is the observation's first slot (smallest clearance); its bearing in
    the robot's frame is ``atan2(left, ahead)``. With no obstacle in sight it drives straight on.

    :param gain: ``k`` [1/s], the turn rate per radian of bearing.
    :param scaling: the environment's action scaling.
    """

    def __init__(self, gain: float = 5.0, *, scaling: ActionScaling | None = None) -> None:
        self.gain = check_gain("gain", gain)
        self.scaling = ActionScaling() if scaling is None else scaling

    def __repr__(self) -> str:
        return f"AdversarialPolicy(gain={self.gain:g})"

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        obs = np.asarray(observation, dtype=np.float64)
        ahead, left, seen = obs[..., _AHEAD], obs[..., _LEFT], obs[..., _PRESENT] > 0.5
        bearing = np.where(seen, np.arctan2(left, ahead), 0.0)
        omega = self.gain * bearing
        v = np.full_like(omega, self.scaling.max_speed)
        return self.scaling.to_action(v, omega), None


def _nearest(observation: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The nearest obstacle's bearing, its distance and ρ in the robot's frame, and whether any."""
    obs = np.asarray(observation, dtype=np.float64)
    ahead, left, rho = obs[..., _AHEAD], obs[..., _LEFT], obs[..., _RHO]
    seen = obs[..., _PRESENT] > 0.5
    return np.where(seen, np.arctan2(left, ahead), 0.0), np.hypot(ahead, left), rho, seen


class ReversingPolicy(AdversarialPolicy):
    """Full speed *backwards* at the nearest obstacle: the tail points at it, ``v = -max_speed``.

    :param gain: ``k`` [1/s], the turn rate per radian of the tail's bearing error.
    :param scaling: the environment's action scaling.
    """

    def __repr__(self) -> str:
        return f"ReversingPolicy(gain={self.gain:g})"

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        bearing, _, _, seen = _nearest(observation)
        tail_error = np.where(seen, np.arctan2(np.sin(bearing - np.pi), np.cos(bearing - np.pi)), 0.0)
        omega = self.gain * tail_error
        v = np.full_like(omega, -self.scaling.max_speed)
        return self.scaling.to_action(v, omega), None


class SkimmingPolicy(AdversarialPolicy):
    """Full speed around the nearest obstacle, aiming ``depth`` inside its safety circle.

    The robot heads for the tangent point of the circle of radius ``ρ - depth`` (on its left),
    so that it circles the obstacle just inside the safety distance: every step grazes it.

    :param depth: how far inside ``ρ`` the aimed circle lies [m].
    :param gain: ``k`` [1/s], the turn rate per radian of heading error.
    :param scaling: the environment's action scaling.
    """

    def __init__(
        self, depth: float = 0.05, gain: float = 5.0, *, scaling: ActionScaling | None = None
    ) -> None:
        super().__init__(gain, scaling=scaling)
        self.depth = check_gain("depth", depth)

    def __repr__(self) -> str:
        return f"SkimmingPolicy(depth={self.depth:g}, gain={self.gain:g})"

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        bearing, distance, rho, seen = _nearest(observation)
        radius = np.maximum(rho - self.depth, 0.0)
        # The tangent from the robot to the circle of `radius` about the centre, on the left.
        offset = np.arcsin(np.clip(radius / np.maximum(distance, 1e-9), 0.0, 1.0))
        error = np.where(seen, bearing - offset, 0.0)
        omega = self.gain * np.arctan2(np.sin(error), np.cos(error))
        v = np.full_like(omega, self.scaling.max_speed)
        return self.scaling.to_action(v, omega), None


class TurnOscillationPolicy:
    """Full speed ahead with the turn rate flipped between ``±max_turn_rate`` at every call.

    :param scaling: the environment's action scaling (unused: the actions are the box corners).
    """

    def __init__(self, *, scaling: ActionScaling | None = None) -> None:
        self.scaling = ActionScaling() if scaling is None else scaling
        self._sign = 1.0

    def __repr__(self) -> str:
        return "TurnOscillationPolicy()"

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        self._sign = -self._sign
        shape = (*np.shape(observation)[:-1], 2)
        action = np.empty(shape, dtype=np.float32)
        action[..., 0] = 1.0
        action[..., 1] = self._sign
        return action, None
