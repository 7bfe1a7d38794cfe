"""A tiny environment with known rewards, costs and overrides, for the training callbacks."""

import gymnasium as gym
import numpy as np
import pytest

EPISODE = (  # per step of a 4-step episode: reward, cost, overridden
    (1.0, 0.0, True),
    (1.0, 1.0, False),
    (1.0, 1.0, False),
    (1.0, 0.0, False),
)


class Scripted(gym.Env):
    """Four steps per episode; the reward, cost and override of each step as in :data:`EPISODE`;
    success on every other episode."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

    def __init__(self, overrides: bool = True):
        self.overrides = overrides
        self.t = 0
        self.episodes = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(2, np.float32), {}

    def step(self, action):
        reward, cost, overridden = EPISODE[self.t]
        self.t += 1
        done = self.t == len(EPISODE)
        info = {"cost": cost}
        if self.overrides:
            info["overridden"] = overridden
        if done:
            info["is_success"] = self.episodes % 2 == 0
            self.episodes += 1
        return np.zeros(2, np.float32), reward, done, False, info


@pytest.fixture
def scripted():
    """The class :class:`Scripted`."""
    return Scripted
