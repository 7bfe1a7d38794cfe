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
    ``mode``, ``switches``, ``overridden``, ``rewards`` and ``costs`` have ``n`` (one per step:
    the mode that acted over ``[t_k, t_{k+1})`` and the switches decided at ``t_k``; 1 and 0
    without a supervisor).
    """

    times: np.ndarray
    states: np.ndarray
    y1: np.ndarray
    y2: np.ndarray
    clearance: np.ndarray
    mode: np.ndarray
    switches: np.ndarray
    overridden: np.ndarray
    rewards: np.ndarray
    costs: np.ndarray
    terminated: bool
    truncated: bool
    success: bool

    @property
    def steps(self) -> int:
        return len(self.rewards)

    def activations(self) -> list[tuple[int, int]]:
        """``(first, last)`` step indices of each stretch of mode 2 (an activation of the safe
        controller: entered from mode 1, at the reset, or by a release and re-switch at once)."""
        stretches: list[tuple[int, int]] = []
        for k, mode in enumerate(self.mode):
            if mode != 2:
                continue
            if k == 0 or self.mode[k - 1] != 2 or self.switches[k] == 2:
                stretches.append((k, k))
            else:
                stretches[-1] = (stretches[-1][0], k)
        return stretches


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
    modes, switches, overridden, rewards, costs = [], [], [], [], []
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
        switches.append(info.get("switches", 0))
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
        switches=np.array(switches, dtype=np.int8),
        overridden=np.array(overridden, dtype=bool),
        rewards=np.array(rewards),
        costs=np.array(costs),
        terminated=bool(terminated),
        truncated=bool(truncated),
        success=bool(info["is_success"]),
    )
