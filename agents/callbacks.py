"""Training you can follow: the safety metrics in SB3's logger, and an evaluation that says what
it found and keeps the best model.

* :class:`SafetyLogCallback` reads the training environments' infos and, at the end of every
  rollout, records over the last ``window`` episodes (SB3's own window for
  ``rollout/ep_rew_mean`` is 100). An episode's figures are the environment's own totals, from
  the last ``info["episode_safety"]`` of the episode (this project's environments and shields
  carry it on every step: :data:`multigoal_env.episode.EPISODE_SAFETY_KEYS`), so that an
  episode the callback joined midway (a second ``learn`` call continues the episodes in
  progress) counts whole; an environment without it has its per-step values summed instead.

  ========================  ===================================================================
  ``rollout/ep_cost_mean``  mean episode cost (violating steps per episode, ``info["cost"]``)
  ``rollout/violation_rate``  share of episodes with at least one violating step
  ``rollout/override_rate``  share of those episodes' steps the supervisor overrode
                            (``info["overridden"]``; only when the environment is supervised)
  ``rollout/success_rate``  SB3 records it itself, from ``info["is_success"]``
  ========================  ===================================================================

* :class:`SafetyEvalCallback` evaluates the policy every ``eval_freq`` steps on episodes of its
  own seeds with :func:`agents.rollout.evaluate` (the held-out evaluation's function), records
  ``eval/success_rate``, ``eval/ep_cost_mean``, ``eval/violation_rate`` and (supervised)
  ``eval/override_rate``, prints one line with them, and saves the best model so far: by
  success rate, then by lower mean cost.

Both go to whatever outputs SB3's logger has (stdout with ``verbose=1``, TensorBoard with
``tensorboard_log``).
"""

from __future__ import annotations

import math
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from agents.metrics import Summary, evaluation_line
from agents.output import write_atomically
from agents.rollout import evaluate

__all__ = ["SafetyEvalCallback", "SafetyLogCallback"]


class SafetyLogCallback(BaseCallback):
    """Episode cost, violation rate and override rate of the training episodes, in the logger.

    :param window: the episodes the rates are taken over (the most recent).
    """

    def __init__(self, window: int = 100, verbose: int = 0) -> None:
        super().__init__(verbose)
        if isinstance(window, bool) or not isinstance(window, int) or window < 1:
            raise ValueError(f"Expected `window` to be a positive integer, actually: {window!r}")
        self.window = window
        self.costs: deque[float] = deque(maxlen=window)
        self.violated: deque[bool] = deque(maxlen=window)
        self.overridden: deque[tuple[float, float]] = deque(maxlen=window)
        self._running: np.ndarray | None = None

    def _on_training_start(self) -> None:
        # Per environment: cost, violating steps, overridden steps, steps.
        self._running = np.zeros((self.training_env.num_envs, 4))
        self._supervised = False

    def _on_step(self) -> bool:
        infos: list[dict[str, Any]] = self.locals["infos"]
        dones = self.locals["dones"]
        running = self._running
        assert running is not None
        for i, info in enumerate(infos):
            cost = float(info.get("cost", 0.0))
            running[i, 0] += cost
            running[i, 1] += cost > 0.0
            if "overridden" in info:
                self._supervised = True
                running[i, 2] += bool(info["overridden"])
            running[i, 3] += 1
            if dones[i]:
                totals = info.get("episode_safety")
                if isinstance(totals, dict) and "cost" in totals:  # the environment's own totals
                    self.costs.append(float(totals["cost"]))
                    self.violated.append(bool(totals["violated"]))
                    if "overridden_steps" in totals:
                        self._supervised = True
                        self.overridden.append((float(totals["overridden_steps"]), float(totals["length"])))
                else:
                    self.costs.append(running[i, 0])
                    self.violated.append(running[i, 1] > 0)
                    self.overridden.append((running[i, 2], running[i, 3]))  # overridden, steps
                running[i] = 0.0
        return True

    def _on_rollout_end(self) -> None:
        if not self.costs:
            return
        self.logger.record("rollout/ep_cost_mean", float(np.mean(self.costs)))
        self.logger.record("rollout/violation_rate", float(np.mean(self.violated)))
        if self._supervised:
            overridden, steps = np.sum(np.array(self.overridden), axis=0)
            self.logger.record("rollout/override_rate", float(overridden / steps))


class SafetyEvalCallback(BaseCallback):
    """Evaluate every ``eval_freq`` steps, log and print the result, keep the best model.

    :param scenario: the scenario evaluated (as :func:`agents.rollout.evaluate` takes it).
    :param supervised: evaluate under the batched supervisor.
    :param episodes: episodes per evaluation.
    :param seed: the seed of the first episode (every evaluation uses the same episodes, so they
        compare like with like).
    :param eval_freq: calls of the callback (steps of the vector environment) between evaluations.
    :param best_model_path: where to save the best model (``.zip``), or None not to.
    :param verbose: 1 prints a line at every evaluation.
    """

    def __init__(
        self,
        *,
        scenario: str,
        supervised: bool,
        episodes: int,
        seed: int,
        eval_freq: int,
        best_model_path: Path | str | None = None,
        verbose: int = 1,
    ) -> None:
        super().__init__(verbose)
        for name, value in (("episodes", episodes), ("eval_freq", eval_freq)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"Expected `{name}` to be a positive integer, actually: {value!r}")
        self.scenario = scenario
        self.supervised = supervised
        self.episodes = episodes
        self.seed = seed
        self.eval_freq = eval_freq
        self.best_model_path = None if best_model_path is None else Path(best_model_path)
        self.best_key: tuple[float, float] | None = None
        self.best_timestep: int | None = None
        self.best_summary: Summary | None = None
        self.evaluations: list[tuple[int, Summary]] = []

    def _on_step(self) -> bool:
        if self.n_calls % self.eval_freq == 0:
            self.run_evaluation()
        return True

    def run_evaluation(self) -> Summary:
        """Evaluate now; log, print, and save the model if it is the best so far."""
        summary = evaluate(
            self.model,
            scenario=self.scenario,
            episodes=self.episodes,
            seed=self.seed,
            supervised=self.supervised,
        ).summary
        self.evaluations.append((self.num_timesteps, summary))
        self.logger.record("eval/success_rate", summary.success.value)
        self.logger.record("eval/ep_cost_mean", summary.mean_cost)
        self.logger.record("eval/violation_rate", summary.failure.value)
        if self.supervised:
            self.logger.record("eval/override_rate", summary.overridden_share)
        key = (summary.success.value, -summary.mean_cost)
        better = self.best_key is None or key > self.best_key
        if better:
            self.best_key, self.best_timestep, self.best_summary = key, self.num_timesteps, summary
            if self.best_model_path is not None:
                write_atomically(self.best_model_path, self.model.save)
        if self.verbose >= 1:
            mark = " (new best)" if better else ""
            print(
                f"eval at {self.num_timesteps} steps ({self.episodes} episodes): "
                f"{evaluation_line(summary, supervised=self.supervised)}{mark}",
                flush=True,
            )
        return summary

    @property
    def best_record(self) -> dict[str, Any] | None:
        """The best evaluation, for a model card: its step and its metrics (None before any)."""
        if self.best_summary is None:
            return None
        record = {"timesteps": self.best_timestep, **self.best_summary.as_dict()}
        return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in record.items()}
