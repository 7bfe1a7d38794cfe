"""Recording single episodes whole, for figures and for the tests of the paper's claims.

:func:`record_episode` runs one episode of a policy on any single environment (wrapped or not)
and keeps its :class:`Trajectory`; :func:`record_go_to_goal` records the paper's go-to-goal
controller from given starts on the paper scenario, with or without the supervisor: the
simulation behind the paper's Fig. 2 (``python -m benchmarks.paper_figure``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from agents.goal_stabilizer import GoalStabilizer
from agents.rollout import Policy
from multigoal_env.env import MultigoalUnicycleEnv
from wrappers.supervisor_wrapper import SupervisorWrapper

__all__ = ["Trajectory", "record_episode", "record_go_to_goal"]


@dataclass(frozen=True)
class Trajectory:
    """One episode, sampled at the decision instants ``t_k = k dt`` (``k = 0 .. n``).

    The first five have ``n + 1`` rows (the reset included), the next five ``n`` (one per step).

    :param times: ``t_k`` [s].
    :param states: ``(x, y, θ)`` [m, m, rad].
    :param y1: distance to the goal [m].
    :param y2: ``1 / dist_Z(p)`` [1/m].
    :param clearance: ``min_i |p - c_i| - ρ_i`` [m].
    :param mode: the supervisor's mode that acted over ``[t_k, t_{k+1})`` (1 without supervisor).
    :param switches: the switches decided at ``t_k`` (0 without supervisor).
    :param overridden: the safe controller acted in the step.
    :param rewards: the step's reward.
    :param costs: the step's safety cost.
    :param terminated: the episode ended by termination.
    :param truncated: the episode ended by truncation.
    :param success: the goal was reached.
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
    """Run ``policy`` on ``env`` for one episode, and keep it.

    The episode ends when the environment terminates or truncates, or after ``max_steps``.

    :param env: a single environment, wrapped or not.
    :param policy: acts on one observation (SB3's ``predict``), deterministically.
    :param seed: the reset's seed.
    :param options: the reset's options (e.g. ``{"state": (x, y, θ)}``).
    :param max_steps: a step limit of its own, or None.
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


def record_go_to_goal(
    starts: Sequence[Sequence[float]],
    *,
    supervised: bool,
    dt: float = 0.05,
    trigger: str = "predictive",
    max_steps: int = 600,
) -> list[Trajectory]:
    """The go-to-goal controller from each start on the paper scenario, supervised or not.

    The controller acts from the observation, as a learned policy would; the supervisor is
    :class:`wrappers.SupervisorWrapper` as shipped.

    :param starts: the initial states ``(x, y, θ)`` [m, m, rad].
    :param supervised: under the supervisor, or the controller alone.
    :param dt: the control period [s].
    :param trigger: the supervisor's trigger (``supervised`` only).
    :param max_steps: the step limit of each episode.
    """
    env: Any = MultigoalUnicycleEnv(scenario="paper", dt=dt)
    if supervised:
        env = SupervisorWrapper(env, trigger=trigger)
    policy = GoalStabilizer(scaling=env.unwrapped.action_scaling)
    return [
        record_episode(env, policy, seed=0, options={"state": tuple(s)}, max_steps=max_steps) for s in starts
    ]
