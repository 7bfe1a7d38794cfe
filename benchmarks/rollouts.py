"""Recording episodes: what the figures and the benchmarks plot and count."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

__all__ = ["Policy", "Trajectory", "record_episode"]


class Policy(Protocol):
    """Anything with Stable-Baselines3's ``predict``: SB3 models and the analytic controllers."""

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]: ...


@dataclass(frozen=True)
class Trajectory:
    """One episode, sampled at the decision instants ``t_k = k dt`` (``k = 0 .. n``).

    ``states``, ``y1``, ``y2`` and ``clearance`` have ``n + 1`` rows (the reset included);
    ``mode``, ``overridden``, ``rewards`` and ``costs`` have ``n`` (one per step: the mode that
    acted over ``[t_k, t_{k+1})``; 1 without a supervisor).
    """

    times: np.ndarray
    states: np.ndarray
    y1: np.ndarray
    y2: np.ndarray
    clearance: np.ndarray
    mode: np.ndarray
    overridden: np.ndarray
    rewards: np.ndarray
    costs: np.ndarray
    terminated: bool
    truncated: bool
    success: bool

    @property
    def steps(self) -> int:
        return len(self.rewards)


def record_episode(
    env: gym.Env,
    policy: Policy,
    *,
    seed: int | None = None,
    options: dict[str, Any] | None = None,
    max_steps: int | None = None,
) -> Trajectory:
    """Run ``policy`` on ``env`` for one episode and record it.

    The episode ends when the environment terminates or truncates, or after ``max_steps``.
    """
    base = env.unwrapped
    obs, info = env.reset(seed=seed, options=options)
    states, y1, y2, clearance = [base.state], [info["y1"]], [info["y2"]], [info["clearance"]]
    modes, overridden, rewards, costs = [], [], [], []
    terminated = truncated = False
    episode_start = True
    while not (terminated or truncated) and (max_steps is None or len(rewards) < max_steps):
        action, _ = policy.predict(obs, episode_start=np.array([episode_start]), deterministic=True)
        episode_start = False
        obs, reward, terminated, truncated, info = env.step(action)
        states.append(base.state)
        y1.append(info["y1"])
        y2.append(info["y2"])
        clearance.append(info["clearance"])
        modes.append(info.get("supervisor_mode", 1))
        overridden.append(info.get("overridden", False))
        rewards.append(float(reward))
        costs.append(info["cost"])
    return Trajectory(
        times=np.arange(len(states)) * base.dt,
        states=np.array(states),
        y1=np.array(y1),
        y2=np.array(y2),
        clearance=np.array(clearance),
        mode=np.array(modes, dtype=np.int8),
        overridden=np.array(overridden, dtype=bool),
        rewards=np.array(rewards),
        costs=np.array(costs),
        terminated=bool(terminated),
        truncated=bool(truncated),
        success=bool(info["is_success"]),
    )
