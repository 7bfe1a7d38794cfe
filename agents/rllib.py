"""Training with RLlib: the environments under names, the safety metrics, a policy adapter.

An optional part (``pip install torch==2.13.0 -e ".[rllib]"``): ``ray[rllib]`` pins
``gymnasium==1.2.2`` exactly, so it lives in an environment of its own, and the core install and
``[all]`` stay on the newest Gymnasium. This module imports Ray; nothing else in the project does
at import time (``agents.train --engine rllib`` imports it when it trains).

* :func:`register_envs` registers, with ``ray.tune.registry.register_env``, one creator per kind
  of environment (:data:`ENV_NAMES`): the bare environment, under the paper's supervisor, under
  the CBF filter. Each builds the single environment, or, when RLlib asks for a vector one
  (``env_runners(gym_env_vectorize_mode="vector_entry_point")`` adds ``num_envs`` to the config),
  the native vector environment under the batched shield. The config keys are
  :data:`ENV_CONFIG_KEYS`.
* :class:`SafetyMetricsCallback` reports, per training iteration, the episodes' mean cost, the
  violation rate, the override rate, the success rate and the exact mean length, from the
  totals the environment itself carries in the last ``info`` of every episode
  (``info["episode_safety"]``, :data:`multigoal_env.episode.EPISODE_SAFETY_KEYS`). Summing
  per-step values in a callback is wrong when RLlib splits an episode across sampling calls:
  the callback sees only the last fragment, and each fragment repeats the previous one's last
  step (a 600-step limit shows as 601 steps in RLlib's own ``episode_len_mean``). The totals are
  logged as sums, which RLlib merges exactly across env runners; the rates are formed from
  them once per iteration, into ``result["safety"]``.
* :class:`RLlibPolicy` loads the policy (the ``RLModule``) of a checkpoint and acts with SB3's
  ``predict`` signature, deterministically (the mean of the Gaussian), so that it stands where
  a Stable-Baselines3 model stands: as the supervisor's nominal policy, in
  :func:`agents.rollout.evaluate`, in the benchmarks.
* :func:`train_rllib` is ``python -m agents.train --engine rllib`` (:mod:`agents.train`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from ray.rllib.callbacks.callbacks import RLlibCallback

from agents.cli import RAY_LOCAL

if TYPE_CHECKING:
    from agents.train import TrainConfig

__all__ = [
    "ENV_CONFIG_KEYS",
    "ENV_NAMES",
    "LOCAL",
    "RAY_EXCLUDES",
    "SAFETY_METRICS",
    "RLlibPolicy",
    "SafetyMetricsCallback",
    "init_ray",
    "make_env",
    "register_envs",
    "rllib_config",
    "safety_metrics",
    "train_rllib",
]

ENV_NAMES = {
    "multigoal-unicycle": None,
    "multigoal-unicycle-supervised": "supervisor",
    "multigoal-unicycle-cbf": "cbf",
}
"""The registered names, with the shield each puts over the environment (None: none)."""

ENV_CONFIG_KEYS = {
    None: ("scenario", "max_episode_steps", "env_kwargs", "num_envs"),
    "supervisor": ("trigger", "dwell_time", "override_penalty", "disturbance_bound"),
    "cbf": ("lookahead", "gamma", "margin"),
}
"""The keys of an ``env_config``: those of every name (``scenario``: ``"paper"`` or
``"clutter"``; ``max_episode_steps``, default 600; ``env_kwargs``: more keywords of the
environment, e.g. ``{"dt": 0.1}``; ``num_envs``: set by RLlib for a vector environment), and the
shield's keywords (:class:`wrappers.SupervisorWrapper`, :class:`wrappers.CBFSafetyFilter`)."""

_TOTALS = ("episodes", "steps", "cost", "violated", "overridden_steps", "successes")
SAFETY_METRICS = (
    "episodes",
    "ep_len_mean",
    "ep_cost_mean",
    "violation_rate",
    "override_rate",
    "success_rate",
)
"""The entries of ``result["safety"]`` after each iteration: the episodes that ended in it, their
mean length and cost, the share that violated, the share of their steps a shield overrode
(absent without a shield) and the share that ended at the goal."""


def make_env(config: Mapping[str, Any], shield: str | None) -> Any:
    """The environment an ``env_config`` describes (RLlib's creator, before registration).

    :param config: the ``env_config`` (:data:`ENV_CONFIG_KEYS`).
    :param shield: None, ``"supervisor"`` or ``"cbf"``.
    :raises ValueError: an unknown key, naming it and the known ones.
    """
    import gymnasium as gym

    import multigoal_env
    from multigoal_env import MultigoalUnicycleEnv, MultigoalUnicycleVectorEnv

    known = ENV_CONFIG_KEYS[None] + (ENV_CONFIG_KEYS[shield] if shield else ())
    unknown = sorted(set(config) - set(known))
    if unknown:
        raise ValueError(f"Unknown env_config key(s) {unknown}; known keys: {sorted(known)}")
    scenario = config.get("scenario", "paper")
    limit = config.get("max_episode_steps", multigoal_env.MAX_EPISODE_STEPS)
    kwargs = dict(config.get("env_kwargs") or {})
    options = {k: config[k] for k in (ENV_CONFIG_KEYS[shield] if shield else ()) if k in config}
    if "num_envs" in config:
        from gymnasium.vector import AutoresetMode

        from wrappers import VectorCBFSafetyFilter, VectorSupervisorWrapper

        env: Any = MultigoalUnicycleVectorEnv(
            config["num_envs"],
            scenario=scenario,
            max_episode_steps=limit,
            autoreset_mode=AutoresetMode.NEXT_STEP,  # what RLlib's env runners expect
            **kwargs,
        )
        wrapper = {"supervisor": VectorSupervisorWrapper, "cbf": VectorCBFSafetyFilter}.get(shield)
    else:
        from wrappers import CBFSafetyFilter, SupervisorWrapper

        env = gym.wrappers.TimeLimit(MultigoalUnicycleEnv(scenario=scenario, **kwargs), limit)
        wrapper = {"supervisor": SupervisorWrapper, "cbf": CBFSafetyFilter}.get(shield)
    return env if wrapper is None else wrapper(env, **options)


def register_envs() -> tuple[str, ...]:
    """Register :data:`ENV_NAMES` with Ray Tune's registry; returns the names.

    Call it in the driver before building an algorithm; RLlib hands registered creators on to
    its env runners.
    """
    from functools import partial

    from ray.tune.registry import register_env

    for name, shield in ENV_NAMES.items():
        register_env(name, partial(make_env, shield=shield))
    return tuple(ENV_NAMES)


def safety_metrics(totals: Mapping[str, float]) -> dict[str, float]:
    """The iteration's :data:`SAFETY_METRICS` from the sums of its episodes' totals.

    :param totals: the sums (``episodes``, ``steps``, ``cost``, ``violated``, ``successes`` and,
        under a shield, ``overridden_steps``); no episode gives NaN rates, not a division error.
    """
    episodes = float(totals.get("episodes", 0.0))
    steps = float(totals.get("steps", 0.0))

    def share(value: float, of: float) -> float:
        return value / of if of > 0 else math.nan

    metrics = {
        "episodes": int(episodes),
        "ep_len_mean": share(steps, episodes),
        "ep_cost_mean": share(float(totals.get("cost", 0.0)), episodes),
        "violation_rate": share(float(totals.get("violated", 0.0)), episodes),
        "success_rate": share(float(totals.get("successes", 0.0)), episodes),
    }
    if "overridden_steps" in totals:
        metrics["override_rate"] = share(float(totals["overridden_steps"]), steps)
    return metrics


class SafetyMetricsCallback(RLlibCallback):
    """RLlib callback: the safety metrics of each iteration, in ``result["safety"]``.

    Every ended episode logs its totals from ``info["episode_safety"]`` as sums under
    ``env_runners/safety/``; after the iteration, :func:`safety_metrics` turns them into
    :data:`SAFETY_METRICS`. Use it with ``config.callbacks(SafetyMetricsCallback)``.
    """

    def on_episode_end(self, *, episode: Any, metrics_logger: Any = None, **kwargs: Any) -> None:
        totals = episode.get_infos(-1)["episode_safety"]
        values = {
            "episodes": 1,
            "steps": totals["length"],
            "cost": totals["cost"],
            "violated": int(bool(totals["violated"])),
            "successes": int(bool(totals["success"])),
        }
        if "overridden_steps" in totals:
            values["overridden_steps"] = totals["overridden_steps"]
        for key, value in values.items():
            metrics_logger.log_value(("safety", key), float(value), reduce="sum")

    def on_train_result(self, *, result: dict[str, Any], **kwargs: Any) -> None:
        sums = result.get("env_runners", {}).get("safety", {})
        # A sum with nothing logged in the iteration reads NaN: no episode ended, a count of 0.
        values = {k: float(v) for k, v in sums.items() if k in _TOTALS}
        result["safety"] = safety_metrics({k: 0.0 if math.isnan(v) else v for k, v in values.items()})


class RLlibPolicy:
    """An RLlib policy (``RLModule``) with SB3's ``predict``, deterministic.

    :param module: the module (an ``RLModule`` for a continuous action space).
    """

    def __init__(self, module: Any) -> None:
        self.module = module
        self._distribution = module.get_inference_action_dist_cls()

    @classmethod
    def from_checkpoint(cls, path: str | Path, *, policy: str = "default_policy") -> RLlibPolicy:
        """The policy of an algorithm checkpoint (``Algorithm.save_to_path``) or of a module's.

        :param path: the checkpoint directory.
        :param policy: the module's id in a multi-module checkpoint.
        :raises FileNotFoundError: no module checkpoint under ``path``.
        """
        from ray.rllib.core.rl_module.rl_module import RLModule

        path = Path(path)
        module_dir = path / "learner_group" / "learner" / "rl_module" / policy
        if not module_dir.is_dir():
            module_dir = path
        if not (module_dir / "module_state.pt").exists() and not any(module_dir.glob("module_state*")):
            raise FileNotFoundError(
                f"Expected an RLlib checkpoint with the module {policy!r}, actually: {path}"
            )
        return cls(RLModule.from_checkpoint(str(module_dir.resolve())))  # Ray reads absolute paths only

    def __repr__(self) -> str:
        return f"RLlibPolicy({type(self.module).__name__})"

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """The action for ``observation`` ``(obs_dim,)`` or a batch ``(n, obs_dim)``, in ``[-1, 1]``.

        Deterministic always (the distribution's mode), as the benchmarks evaluate.
        """
        import torch

        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        batch = torch.from_numpy(obs[None] if single else obs)
        with torch.no_grad():
            out = self.module.forward_inference({"obs": batch})
            dist = self._distribution.from_logits(out["action_dist_inputs"]).to_deterministic()
            action = dist.sample().numpy().astype(np.float32)
        action = np.clip(action, -1.0, 1.0)
        return (action[0] if single else action), None


def rllib_config(config: TrainConfig, *, env_runners: int, envs_per_runner: int) -> Any:
    """RLlib's ``PPOConfig`` for a training configuration (the env registered by name).

    :param config: the training configuration (``algo`` must be ``"ppo"``).
    :param env_runners: RLlib's ``num_env_runners`` (0: sample in the driver).
    :param envs_per_runner: environments per runner (the native vector environment with
        ``vec_env="native"``, else Gymnasium's ``SyncVectorEnv`` of single ones).
    """
    from ray.rllib.algorithms.ppo import PPOConfig

    shield = "supervisor" if config.supervised else None
    name = next(n for n, s in ENV_NAMES.items() if s == shield)
    env_config: dict[str, Any] = {"scenario": config.scenario}
    if config.supervised:
        env_config["override_penalty"] = config.override_penalty
    hyper = dict(config.hyperparameters)
    batch = hyper.pop("train_batch_size", max(2000, envs_per_runner * max(env_runners, 1) * 200))
    algo_config = (
        PPOConfig()
        .environment(name, env_config=env_config)
        .env_runners(
            num_env_runners=env_runners,
            num_envs_per_env_runner=envs_per_runner,
            gym_env_vectorize_mode="vector_entry_point" if config.vec_env == "native" else "sync",
            rollout_fragment_length="auto",
        )
        .training(train_batch_size=batch, **hyper)
        .callbacks(SafetyMetricsCallback)
        .debugging(seed=config.seed)
    )
    return algo_config


def _line(iteration: int, steps: int, result: dict[str, Any], seconds: float, *, shielded: bool) -> str:
    from agents.metrics import number

    s = result.get("safety", {})
    ret = result.get("env_runners", {}).get("episode_return_mean", math.nan)
    parts = [
        f"iteration {iteration}: {steps} steps",
        f"{s.get('episodes', 0)} episodes",
        f"return {number(ret, '.1f')}",
        f"cost {number(s.get('ep_cost_mean', math.nan), '.3f')}",
        f"violation {number(s.get('violation_rate', math.nan), '.3f')}",
    ]
    if shielded:
        parts.append(f"override {number(s.get('override_rate', math.nan), '.3f')}")
    parts.append(f"success {number(s.get('success_rate', math.nan), '.3f')}")
    parts.append(f"({seconds:.1f} s)")
    return ", ".join(parts)


def train_rllib(
    config: TrainConfig, out: Path, *, address: str | None, env_runners: int, envs_per_runner: int
) -> dict[str, Any]:
    """Train RLlib's PPO until ``config.timesteps`` env steps, printing the safety metrics of
    every iteration, and save the checkpoint to the directory ``out``.

    :param config: the training configuration (:class:`agents.train.TrainConfig`).
    :param out: the directory the checkpoint is saved into (:func:`agents.train.train` stages it
        there and publishes it with the card).
    :param address: the Ray cluster (``ray.init(address=...)``); None: a local Ray instance,
        unless Ray is already initialised (then that one is used, and left running).
    :param env_runners: RLlib's ``num_env_runners``.
    :param envs_per_runner: environments per runner.
    :returns: ``{"seconds", "iterations", "steps", "history", "hyperparameters"}`` (history:
        each iteration's safety metrics, with its steps).
    """
    import logging

    import ray

    if config.verbose < 2:  # RLlib's notices (the API stack, deprecations, GPU monitoring) at -v 2
        for name in ("ray", "ray.rllib", "ray.tune"):
            logging.getLogger(name).setLevel(logging.ERROR)
    started_ray = init_ray(address, quiet=config.verbose < 2)
    try:
        register_envs()
        algo = rllib_config(config, env_runners=env_runners, envs_per_runner=envs_per_runner).build_algo()
        history = []
        start = time.perf_counter()
        steps, iteration = 0, 0
        try:
            while steps < config.timesteps:
                tick = time.perf_counter()
                result = algo.train()
                iteration += 1
                steps = int(result.get("num_env_steps_sampled_lifetime", 0) or _lifetime_steps(result))
                history.append({"iteration": iteration, "steps": steps, **result.get("safety", {})})
                if config.verbose >= 1:
                    print(
                        _line(
                            iteration, steps, result, time.perf_counter() - tick, shielded=config.supervised
                        ),
                        flush=True,
                    )
            seconds = time.perf_counter() - start
            algo.save_to_path(str(Path(out).resolve()))
            hyperparameters = _hyperparameters(algo.config)
        finally:
            algo.stop()
    finally:
        if started_ray:
            ray.shutdown()
    return {
        "seconds": seconds,
        "iterations": iteration,
        "steps": steps,
        "history": history,
        "hyperparameters": hyperparameters,
    }


_CARD_SETTINGS = (
    "lr",
    "gamma",
    "lambda",
    "train_batch_size",
    "minibatch_size",
    "num_epochs",
    "clip_param",
    "vf_clip_param",
    "vf_loss_coeff",
    "entropy_coeff",
    "kl_coeff",
    "kl_target",
    "grad_clip",
    "use_kl_loss",
    "num_env_runners",
    "num_envs_per_env_runner",
    "rollout_fragment_length",
    "gym_env_vectorize_mode",
    "seed",
)


LOCAL = RAY_LOCAL
"""The address of a Ray instance started on this machine (as ``None``)."""
RAY_EXCLUDES = [".git", ".venv*", "results", "runs", "**/__pycache__", "*.egg-info", ".hypothesis"]
"""What is not shipped to a cluster with the project's directory."""
PROJECT_ROOT = Path(__file__).resolve().parents[1]


def init_ray(address: str | None, *, quiet: bool = True) -> bool:
    """Start a local Ray instance (``address`` None or :data:`LOCAL`) or connect to a cluster.

    A local instance's workers share this process's working directory and ``sys.path``. On a
    cluster, the project's directory (without :data:`RAY_EXCLUDES`) is shipped as the jobs'
    working directory (Ray's ``runtime_env``); the packages it needs must be installed on every
    node. Nothing is done if Ray is already initialised.

    :param address: None or ``"local"``, or a cluster's address (``"auto"``, ``"ray://host:10001"``).
    :param quiet: keep the workers' logs and Ray's own logging setup out of this process.
    :returns: whether this call started Ray (then the caller shuts it down).
    """
    import ray

    if ray.is_initialized():
        return False
    options: dict[str, Any] = {"log_to_driver": not quiet, "configure_logging": not quiet}
    if address is None or address == LOCAL:
        ray.init(include_dashboard=False, **options)
    else:
        runtime_env = {"working_dir": str(PROJECT_ROOT), "excludes": RAY_EXCLUDES}
        ray.init(address=address, runtime_env=runtime_env, **options)
    return True


def _hyperparameters(algo_config: Any) -> dict[str, Any]:
    """The settings of RLlib's ``PPOConfig`` that shape the model, for the card."""
    settings = algo_config.to_dict()
    card = {key: settings[key] for key in _CARD_SETTINGS if key in settings}
    card["model_config"] = algo_config.model_config  # the network (RLlib's defaults filled in)
    return card


def _lifetime_steps(result: dict[str, Any]) -> int:
    return int(result.get("env_runners", {}).get("num_env_steps_sampled_lifetime", 0))
