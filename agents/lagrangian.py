r"""PPO-Lagrangian: PPO on the reward minus ``λ`` times the safety cost, with ``λ`` learned.

The constrained problem of safe RL (Altman's CMDP; the Lagrangian baseline of Safety-Gymnasium
and OmniSafe studies) is

.. math::

    \max_\pi J_r(\pi) \quad \text{s.t.} \quad J_c(\pi) \le C,

with :math:`J_r` the expected episode return, :math:`J_c` the expected episode cost (here the
number of steps whose path enters a safety disk: the env's ``info["cost"]`` summed over the
episode) and :math:`C` the cost limit. Its Lagrangian :math:`J_r - \lambda (J_c - C)` is
maximised over the policy and minimised over :math:`\lambda \ge 0`, alternately:

* **The policy step** is PPO's, on the per-step reward
  :math:`r'_t = (r_t - \lambda c_t) / (1 + \lambda)` (:class:`LagrangianReward`). Dividing by
  :math:`1 + \lambda` keeps the scale of the advantages bounded as :math:`\lambda` grows (as
  OmniSafe's PPOLag does with its two advantages); the penalty and the reward then trade off at
  the ratio :math:`\lambda`. :math:`\lambda` is held fixed during a rollout.
* **The multiplier step** after every rollout (:class:`LagrangeMultiplierCallback`) is projected
  descent on the multiplier's loss :math:`L(\lambda) = -\lambda\,(\hat J_c - C)`, whose
  gradient is :math:`g = C - \hat J_c`, with Adam's step (as OmniSafe's PPOLag):

  .. math::

      m \leftarrow \beta_1 m + (1 - \beta_1) g, \quad
      v \leftarrow \beta_2 v + (1 - \beta_2) g^2, \quad
      \lambda \leftarrow \max\Bigl(0,\; \lambda - \eta\,
      \frac{m / (1 - \beta_1^t)}{\sqrt{v / (1 - \beta_2^t)} + \epsilon}\Bigr),

  with :math:`\hat J_c` the mean cost of the episodes that ended during the rollout (no update
  when none ended), :math:`\eta` the learning rate, :math:`\beta_1 = 0.9`,
  :math:`\beta_2 = 0.999`, :math:`\epsilon = 10^{-8}`. Adam makes the step about :math:`\eta`
  per rollout whatever the cost's scale while the violation persists: plain gradient ascent would
  jump by hundreds when an untrained policy sits in an obstacle for a whole episode (an episode is
  not ended by a violation, so its cost can reach the time limit). The price is Adam's memory:
  its second moment remembers those large early violations for about :math:`1/(1-\beta_2)` =
  1000 rollouts, so once the policy keeps to the limit, :math:`\lambda` comes down far more
  slowly than it went up (as OmniSafe's does): in practice it settles near its largest value.

It is built on Stable-Baselines3, not a fork: the algorithm is SB3's ``PPO`` unchanged (the model
saves and loads as a ``PPO``, so :func:`agents.load_pretrained` loads it like the others), the
reward transform is a ``VecEnvWrapper`` and the multiplier update a callback. ``λ``, the measured
cost and the limit reach SB3's logger as ``lagrangian/lambda``, ``lagrangian/episode_cost`` and
``lagrangian/cost_limit``.

Departures from the textbook version, for simplicity: the cost is not given a value function of
its own (the penalty enters the reward, so PPO's one critic learns the penalised return, which
is exact for a fixed ``λ``), and ``λ`` follows Adam on the measured violation, not a PID rule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from multigoal_env.validation import is_real

__all__ = ["LagrangeMultiplier", "LagrangeMultiplierCallback", "LagrangianReward"]

_BETA1, _BETA2, _EPSILON = 0.9, 0.999, 1e-8


@dataclass
class LagrangeMultiplier:
    """The multiplier ``λ`` and its update rule (the one mutable object the wrapper and the
    callback share).

    :param cost_limit: ``C``, the limit on the expected episode cost (violating steps per episode).
    :param learning_rate: ``η``, the step size of the multiplier's Adam update.
    :param value: ``λ``, its current value (initially ``λ_0 >= 0``).
    """

    cost_limit: float = 0.05
    learning_rate: float = 0.05
    value: float = 0.0
    history: list[float] = field(default_factory=list, repr=False)
    _moments: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0], repr=False)  # m, v, t

    def __post_init__(self) -> None:
        for name in ("cost_limit", "learning_rate", "value"):
            number = getattr(self, name)
            if not is_real(number):
                raise ValueError(f"Expected `{name}` to be a number, actually: {number!r}")
            if not math.isfinite(number) or number < 0.0:
                raise ValueError(f"Expected `{name}` to be finite and non-negative, actually: {number!r}")
            setattr(self, name, float(number))
        if self.learning_rate == 0.0:
            raise ValueError(f"Expected `learning_rate` to be positive, actually: {self.learning_rate!r}")

    def update(self, episode_costs: list[float]) -> float:
        """One Adam step of ``λ`` on the gradient ``C - mean(episode_costs)``, projected on
        ``λ >= 0``; unchanged for no episodes. Returns ``λ``."""
        if episode_costs:
            gradient = self.cost_limit - float(np.mean(episode_costs))
            m, v, t = self._moments
            t += 1.0
            m = _BETA1 * m + (1.0 - _BETA1) * gradient
            v = _BETA2 * v + (1.0 - _BETA2) * gradient * gradient
            self._moments[:] = (m, v, t)
            step = (m / (1.0 - _BETA1**t)) / (math.sqrt(v / (1.0 - _BETA2**t)) + _EPSILON)
            self.value = max(0.0, self.value - self.learning_rate * step)
        self.history.append(self.value)
        return self.value


class LagrangianReward(VecEnvWrapper):
    """Rewards ``(r - λ c) / (1 + λ)``, with ``c = info["cost"]``; the episode costs kept for
    the multiplier's update.

    Wrap it outside SB3's ``Monitor`` (or ``VecMonitor``), so that the logged episode returns are
    the task's, unpenalised.

    :param venv: the SB3 vector environment (its infos carry ``"cost"``).
    :param multiplier: the shared ``λ``.
    """

    def __init__(self, venv: VecEnv, multiplier: LagrangeMultiplier) -> None:
        super().__init__(venv)
        self.multiplier = multiplier
        self._running = np.zeros(self.num_envs)
        self.finished_costs: list[float] = []

    def reset(self) -> Any:
        self._running[:] = 0.0
        return self.venv.reset()

    def step_wait(self) -> Any:
        obs, rewards, dones, infos = self.venv.step_wait()
        if any("cost" not in info for info in infos):
            raise ValueError("LagrangianReward needs `info['cost']` from every environment at every step")
        costs = np.array([info["cost"] for info in infos], dtype=np.float64)
        self._running += costs
        for i in np.flatnonzero(dones):
            self.finished_costs.append(float(self._running[i]))
            self._running[i] = 0.0
        lam = self.multiplier.value
        shaped = (np.asarray(rewards, dtype=np.float64) - lam * costs) / (1.0 + lam)
        return obs, shaped.astype(np.float32), dones, infos

    def take_finished_costs(self) -> list[float]:
        """The costs of the episodes ended since the last call (and forget them)."""
        costs, self.finished_costs = self.finished_costs, []
        return costs


class LagrangeMultiplierCallback(BaseCallback):
    """Updates ``λ`` at the end of every rollout from the episodes that ended in it, and logs it.

    :param reward: the :class:`LagrangianReward` the training environment is wrapped in.
    """

    def __init__(self, reward: LagrangianReward, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.reward = reward

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        costs = self.reward.take_finished_costs()
        multiplier = self.reward.multiplier
        lam = multiplier.update(costs)
        self.logger.record("lagrangian/lambda", lam)
        self.logger.record("lagrangian/cost_limit", multiplier.cost_limit)
        if costs:
            self.logger.record("lagrangian/episode_cost", float(np.mean(costs)))
