"""Reference nominal policies: random actions, and an adversary that drives into the obstacles.

Both act from observations with SB3's ``predict`` signature, on one observation or a batch,
so that they stand wherever a learned policy does, with or without the supervisor. They are the
supervisor's stress tests: neither cares about safety.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from agents.policy import check_gain
from multigoal_env.action import ActionScaling
from multigoal_env.observation import HEAD_SIZE

__all__ = ["AdversarialPolicy", "RandomPolicy"]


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
        ahead, left, rho = obs[..., HEAD_SIZE], obs[..., HEAD_SIZE + 1], obs[..., HEAD_SIZE + 2]
        bearing = np.where(rho > 0.0, np.arctan2(left, ahead), 0.0)
        omega = self.gain * bearing
        v = np.full_like(omega, self.scaling.max_speed)
        return self.scaling.to_action(v, omega), None
