"""Training a nominal policy with Stable-Baselines3: on the bare environment, under the
supervisor, or with a cost limit (PPO-Lagrangian).

``python -m agents.train --algo ppo --supervised --timesteps 300000 --seed 0 --out model.zip``

trains on ``--n-envs`` copies (``SubprocVecEnv`` when more than one; each wrapped in SB3's
``Monitor`` with the safety cost and the success recorded), then saves the model and evaluates it
on held-out starts (:data:`agents.rollout.EVALUATION_SEED` onwards, disjoint from the training
seeds ``seed + i``). Under ``--supervised`` the environment is
``SupervisorWrapper(env, override_penalty=...)``, and the held-out evaluation too is supervised.
``--algo ppo-lagrangian --cost-limit C`` trains PPO on the reward minus ``λ`` times the cost, with
``λ`` learned (:mod:`agents.lagrangian`). ``--engine rllib`` trains RLlib's PPO instead, on a local
Ray instance or a cluster (``--address``), into a checkpoint directory with its card
(:mod:`agents.rllib`; the ``[rllib]`` extra).

What a run shows and keeps:

* SB3's logger (stdout with ``--verbose 1``, TensorBoard with ``--tensorboard DIR``) gets
  ``rollout/ep_cost_mean``, ``rollout/violation_rate``, ``rollout/success_rate`` and, supervised,
  ``rollout/override_rate``; the same under ``eval/`` (:mod:`agents.callbacks`); and ``λ`` under
  ``lagrangian/``.
* Every ``--eval-freq`` steps an evaluation on episodes of its own seeds prints one line and
  saves the best model so far (by success, then lower cost) beside the model, as
  ``<name>-best.zip``.
* Under ``--supervised``, ``rollout/ep_rew_mean`` is the env's reward without the override
  penalty with subprocesses (SB3's ``Monitor`` sits inside the wrapper) and with it on the native
  env (``VecMonitor`` sits outside the batched wrapper); PPO learns from the penalised one in both.
* A warning when the run is too short to learn (fewer steps than one PPO rollout, or than SAC's
  ``learning_starts``).
* The model's card (``<name>.json``): the configuration, the command that reproduces it (every
  option), every hyperparameter the algorithm was built with (defaults included), the seeds, the
  library versions, the training time, the best evaluation and the held-out one.

:func:`train` is the library function behind the command.
"""

from __future__ import annotations

import argparse
import importlib.util
import inspect
import json
import math
import os
import platform
import shlex
import shutil
import time
import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gymnasium.vector import AutoresetMode

import multigoal_env
from agents.cli import command_parser, non_negative_float, non_negative_int, positive_float, positive_int
from agents.metrics import Summary, evaluation_line
from agents.output import (
    OutputError,
    OutputLock,
    check_writable,
    exit_on_interrupt,
    interrupts_held,
    publish_files,
    strict_json,
)
from agents.pretrained import file_sha256
from agents.rollout import EVALUATION_SEED, evaluate
from multigoal_env import MultigoalUnicycleVectorEnv
from wrappers import SupervisorWrapper, VectorSupervisorWrapper

# Stable-Baselines3 (and torch with it) is imported in the functions that train, so that
# ``--help`` and the configuration's checks do not load it.
if TYPE_CHECKING:
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.callbacks import BaseCallback

__all__ = [
    "ALGORITHMS",
    "TrainConfig",
    "TrainResult",
    "algorithm_class",
    "budget_warnings",
    "build_parser",
    "config_from_args",
    "main",
    "resolved_hyperparameters",
    "train",
]

ALGORITHMS = ("ppo", "ppo-lagrangian", "sac")
"""The algorithms offered: Stable-Baselines3's PPO and SAC, and PPO-Lagrangian (SB3's PPO on the
Lagrangian reward of :mod:`agents.lagrangian`; :func:`algorithm_class`)."""
ENV_IDS = {scenario: env_id for env_id, scenario in multigoal_env.ENV_IDS.items()}
MONITOR_KEYWORDS = ("episode_cost", "is_success")
VEC_ENVS = ("subproc", "native")
ENGINES = ("sb3", "rllib")
"""The training engines: Stable-Baselines3 (every algorithm), RLlib (PPO; :mod:`agents.rllib`)."""
CALLBACK_EVAL_SEED = 500_000
"""Seed of the evaluations during training (their own stream, apart from training and held-out)."""
CALLBACK_EPISODES = 20
"""Episodes of each evaluation during training (the same episodes every time)."""
_NOT_HYPERPARAMETERS = (
    "self",
    "policy",
    "env",
    "tensorboard_log",
    "verbose",
    "seed",
    "device",
    "_init_setup_model",
)


def algorithm_class(name: str) -> type[BaseAlgorithm]:
    """The Stable-Baselines3 class of algorithm ``name``.

    :param name: one of :data:`ALGORITHMS`.
    """
    from stable_baselines3 import PPO, SAC

    classes: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "ppo-lagrangian": PPO, "sac": SAC}
    if name not in classes:
        raise ValueError(f"Expected `algo` in {sorted(ALGORITHMS)}, actually: {name!r}")
    return classes[name]


# Hyperparameters that trained well here (see the README's table of shipped models).
DEFAULT_HYPERPARAMETERS: dict[str, dict[str, Any]] = {
    "ppo": {
        "n_steps": 256,
        "batch_size": 256,
        "n_epochs": 10,
        "gamma": 0.99,
        "gae_lambda": 0.95,
        "learning_rate": 3e-4,
        "policy_kwargs": {"net_arch": [64, 64]},
    },
    "sac": {"learning_rate": 3e-4, "buffer_size": 200_000, "learning_starts": 5_000, "batch_size": 256},
}
DEFAULT_HYPERPARAMETERS["ppo-lagrangian"] = DEFAULT_HYPERPARAMETERS["ppo"]


def resolved_hyperparameters(algo: str, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """Every keyword the algorithm is built with: its own defaults, under
    :data:`DEFAULT_HYPERPARAMETERS`, under ``overrides`` (the seed, the device, the verbosity and
    the log directory are the run's, not hyperparameters).

    :param algo: one of :data:`ALGORITHMS`.
    :param overrides: keywords over the project's defaults.
    """
    signature = inspect.signature(algorithm_class(algo).__init__)
    values = {
        name: parameter.default
        for name, parameter in signature.parameters.items()
        if name not in _NOT_HYPERPARAMETERS and parameter.default is not inspect.Parameter.empty
    }
    unknown = sorted(set(overrides or {}) - set(values))
    if unknown:
        raise ValueError(f"Unknown hyperparameters of {algo!r}: {unknown}; known: {sorted(values)}")
    return {**values, **DEFAULT_HYPERPARAMETERS[algo], **(overrides or {})}


def budget_warnings(config: TrainConfig, hyperparameters: dict[str, Any]) -> list[str]:
    """Why ``config`` is too short to learn, if it is (one message per reason).

    :param config: the run.
    :param hyperparameters: the algorithm's keywords (:func:`resolved_hyperparameters`).
    """
    messages = []
    if config.algo in ("ppo", "ppo-lagrangian"):
        rollout = hyperparameters["n_steps"] * config.n_envs
        if config.timesteps < rollout:
            messages.append(
                f"`timesteps` = {config.timesteps} is less than one PPO rollout (n_steps * n_envs = "
                f"{hyperparameters['n_steps']} * {config.n_envs} = {rollout}): the policy is updated "
                f"once at most and will learn next to nothing"
            )
    if config.algo == "sac":
        starts = hyperparameters["learning_starts"]
        if config.timesteps <= starts:
            messages.append(
                f"`timesteps` = {config.timesteps} is not more than SAC's `learning_starts` = {starts}: "
                f"no gradient step is taken and the policy stays as initialised"
            )
    return messages


@dataclass(frozen=True)
class TrainConfig:
    """What to train (the command's options).

    :param algo: ``"ppo"`` or ``"sac"``.
    :param supervised: train under ``SupervisorWrapper``.
    :param scenario: ``"paper"`` or ``"clutter"``.
    :param timesteps: environment steps of training.
    :param seed: seed of the model and of the training environments (``seed + i``).
    :param n_envs: training environments.
    :param override_penalty: the supervisor's penalty on overridden steps (``supervised`` only).
    :param eval_episodes: held-out episodes after training.
    :param eval_freq: steps (summed over the environments) between the callback's evaluations.
    :param tensorboard: directory for TensorBoard logs, or None.
    :param progress_bar: show SB3's progress bar.
    :param vec_env: ``"subproc"``: ``n_envs`` single environments in subprocesses (SB3's
        ``make_vec_env``); ``"native"``: the native vector environment (and batched supervisor)
        through :class:`wrappers.SB3VecEnv`, in this process.
    :param verbose: SB3's verbosity (0 silent, 1 the logger's tables and the evaluation lines).
    :param cost_limit: ``C``, PPO-Lagrangian's limit on the episode cost (``ppo-lagrangian`` only).
    :param lagrangian_lr: ``η``, the learning rate of its multiplier (``ppo-lagrangian`` only).
    :param hyperparameters: keywords of the algorithm, over :data:`DEFAULT_HYPERPARAMETERS`
        (with ``engine="rllib"``: keywords of RLlib's ``PPOConfig.training``).
    :param engine: ``"sb3"`` or ``"rllib"`` (:data:`ENGINES`; RLlib trains ``ppo`` only, and
        ignores ``n_envs``, ``eval_freq`` and ``tensorboard``).
    :param env_runners: (RLlib) ``num_env_runners``: 0 samples in the driver.
    :param envs_per_runner: (RLlib) environments per runner.
    """

    algo: str = "ppo"
    supervised: bool = False
    scenario: str = "paper"
    timesteps: int = 300_000
    seed: int = 0
    n_envs: int = 8
    override_penalty: float = 0.5
    eval_episodes: int = 200
    eval_freq: int = 50_000
    tensorboard: str | None = None
    progress_bar: bool = True
    vec_env: str = "subproc"
    verbose: int = 1
    cost_limit: float = 0.05
    lagrangian_lr: float = 0.05
    hyperparameters: dict[str, Any] = field(default_factory=dict)
    engine: str = "sb3"
    env_runners: int = 0
    envs_per_runner: int = 8

    def __post_init__(self) -> None:
        if self.algo not in ALGORITHMS:
            raise ValueError(f"Expected `algo` in {sorted(ALGORITHMS)}, actually: {self.algo!r}")
        if self.engine not in ENGINES:
            raise ValueError(f"Expected `engine` in {ENGINES}, actually: {self.engine!r}")
        if self.engine == "rllib" and self.algo != "ppo":
            raise ValueError(
                f"Expected `algo` 'ppo' with engine 'rllib' (RLlib's PPO), actually: {self.algo!r}"
            )
        for name in ("env_runners", "envs_per_runner"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < (name == "envs_per_runner"):
                kind = "positive" if name == "envs_per_runner" else "non-negative"
                raise ValueError(f"Expected `{name}` to be a {kind} integer, actually: {value!r}")
        if self.vec_env not in VEC_ENVS:
            raise ValueError(f"Expected `vec_env` in {VEC_ENVS}, actually: {self.vec_env!r}")
        if self.scenario not in ENV_IDS:
            raise ValueError(f"Expected `scenario` in {sorted(ENV_IDS)}, actually: {self.scenario!r}")
        for name in ("timesteps", "n_envs", "eval_episodes", "eval_freq"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"Expected `{name}` to be a positive integer, actually: {value!r}")
        for name in ("override_penalty", "cost_limit", "lagrangian_lr"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"Expected `{name}` to be a finite number, actually: {value!r}")
            if value < 0.0 or (name == "lagrangian_lr" and value == 0.0):
                kind = "positive" if name == "lagrangian_lr" else "non-negative"
                raise ValueError(f"Expected `{name}` to be {kind}, actually: {value!r}")
        if self.verbose not in (0, 1, 2) or isinstance(self.verbose, bool):
            raise ValueError(f"Expected `verbose` in (0, 1, 2), actually: {self.verbose!r}")
        if not isinstance(self.hyperparameters, dict):
            raise ValueError(f"Expected `hyperparameters` to be a dict, actually: {self.hyperparameters!r}")
        try:  # the card and its command hold them: JSON values only, checked before any training
            json.dumps(self.hyperparameters, allow_nan=False)
        except (TypeError, ValueError):
            raise ValueError(
                f"Expected `hyperparameters` of JSON values (the card's command repeats them), "
                f"actually: {self.hyperparameters!r}"
            ) from None

    @property
    def env_id(self) -> str:
        return ENV_IDS[self.scenario]

    @property
    def lagrangian(self) -> bool:
        return self.algo == "ppo-lagrangian"

    def command(self, out: Path | str) -> str:
        """The command line that reproduces this configuration: every option that shapes the model
        or its card, defaults included (the progress bar and the verbosity do not)."""
        rllib = (
            f"--engine rllib --num-env-runners {self.env_runners} --envs-per-runner {self.envs_per_runner}"
        )
        flags = [
            *([rllib] if self.engine == "rllib" else []),
            f"--algo {self.algo}",
            "--supervised" if self.supervised else "--no-supervised",
            f"--scenario {self.scenario}",
            f"--timesteps {self.timesteps}",
            f"--seed {self.seed}",
            f"--n-envs {self.n_envs}",
        ]
        if self.supervised:
            flags.append(f"--override-penalty {self.override_penalty:g}")
        if self.lagrangian:
            flags.append(f"--cost-limit {self.cost_limit:g} --lagrangian-lr {self.lagrangian_lr:g}")
        flags.append(f"--eval-episodes {self.eval_episodes} --eval-freq {self.eval_freq}")
        if self.vec_env != "subproc":
            flags.append(f"--vec-env {self.vec_env}")
        if self.hyperparameters:
            flags.append(f"--hyperparameters {shlex.quote(json.dumps(self.hyperparameters, sort_keys=True))}")
        if self.tensorboard is not None:
            flags.append(f"--tensorboard {shlex.quote(str(self.tensorboard))}")
        return f"python -m agents.train {' '.join(flags)} --out {shlex.quote(str(out))}"


@dataclass(frozen=True)
class TrainResult:
    """A trained model, where it went, and how it did on held-out starts.

    :param model: the trained model (an SB3 ``BaseAlgorithm``; with RLlib an
        :class:`agents.rllib.RLlibPolicy`).
    :param path: where it was saved (``.zip``, or RLlib's checkpoint directory; its card is the
        ``.json`` beside it).
    :param seconds: the training time [s].
    :param evaluation: the held-out evaluation.
    """

    model: Any
    path: Path
    seconds: float
    evaluation: Summary


def _make_env(config: TrainConfig, *, n_envs: int, seed: int, monitor: bool) -> Any:
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    # One class for training and callback evaluation (SB3 warns otherwise).
    return make_vec_env(
        # "module:id": a subprocess imports the module (which registers the ids) before making it.
        f"multigoal_env:{config.env_id}",
        n_envs=n_envs,
        seed=seed,
        vec_env_cls=SubprocVecEnv if config.n_envs > 1 else DummyVecEnv,
        wrapper_class=SupervisorWrapper if config.supervised else None,
        wrapper_kwargs={"override_penalty": config.override_penalty} if config.supervised else None,
        monitor_kwargs={"info_keywords": MONITOR_KEYWORDS} if monitor else None,
    )


def _make_native_env(config: TrainConfig, *, n_envs: int, seed: int) -> Any:
    from stable_baselines3.common.vec_env import VecMonitor

    from wrappers import SB3VecEnv

    env: Any = MultigoalUnicycleVectorEnv(
        n_envs,
        scenario=config.scenario,
        max_episode_steps=multigoal_env.MAX_EPISODE_STEPS,
        autoreset_mode=AutoresetMode.SAME_STEP,
    )
    if config.supervised:
        env = VectorSupervisorWrapper(env, override_penalty=config.override_penalty)
    vec = VecMonitor(SB3VecEnv(env), info_keywords=MONITOR_KEYWORDS)
    vec.seed(seed)  # robot i starts as the single env seeded seed + i
    return vec


def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    versions = {"python": platform.python_version()}
    for package in ("multigoal-unicycle", "gymnasium", "numpy", "stable-baselines3", "torch", "ray"):
        try:
            versions[package] = version(package)
        except PackageNotFoundError:  # running from a clone that is not installed (or no Ray)
            if package != "ray":
                versions[package] = "not installed"
    return versions


def _jsonable(value: Any) -> Any:
    """A hyperparameter as JSON can hold it (classes and callables by name)."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    return getattr(value, "__qualname__", repr(value))


def train(
    config: TrainConfig,
    out: Path | str,
    *,
    callbacks: Sequence[BaseCallback] = (),
    address: str | None = None,
) -> TrainResult:
    """Train, save to ``out`` (with ``out``'s ``.json`` beside it: the card), and evaluate.

    :param config: what to train.
    :param out: where to save the model (``.zip`` is appended when missing); the best model of the
        evaluations during training goes beside it, as ``<name>-best.zip``. With RLlib, the
        checkpoint directory (its card: ``<out>.json``).
    :param callbacks: (SB3) run beside the project's (e.g. to watch the training infos).
    :param address: (RLlib) the Ray cluster to train on (``ray.init(address=...)``); None starts
        a local Ray instance.
    """
    out = Path(out)
    rllib = config.engine == "rllib"
    if not rllib and out.suffix != ".zip":
        out = out.with_name(out.name + ".zip")  # added, not replacing: model.v2 -> model.v2.zip
    check_writable(out)
    if rllib:
        _check_checkpoint_target(out)
    lock = OutputLock(out)
    lock.acquire()  # before any work: a second run on the same --out fails now, not at the end
    card = _card_path(config, out)
    new = out.parent / f".{out.name}.new-{os.getpid()}"
    staged = {new if rllib else new.with_name(new.name + ".zip"): out}
    staged[new.with_name(new.name + ".json")] = card
    try:
        if rllib:
            return _train_rllib(config, out, staged, address)
        return _train(config, out, staged, callbacks)
    finally:
        for path in staged:
            _remove(path)
        lock.release()


def _remove(path: Path) -> None:
    """A staged or replaced file or directory, gone (if it is there)."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


def _check_checkpoint_target(out: Path) -> None:
    """``--out`` of an RLlib run: a new path, or an RLlib checkpoint directory to replace
    (:class:`OutputError` otherwise, before any training: nothing else is replaced)."""
    if not (out.exists() or out.is_symlink()):
        return
    if out.is_symlink() or not out.is_dir():
        raise OutputError(
            f"Expected `--out` {out} to be a new path or an RLlib checkpoint directory, actually a file"
        )
    if any(out.iterdir()) and not (
        (out / "rllib_checkpoint.json").exists() or (out / "learner_group").is_dir()
    ):
        raise OutputError(
            f"Expected `--out` {out} to be a new path or an RLlib checkpoint directory, actually a "
            "directory that holds something else; it is not replaced"
        )


def _card_path(config: TrainConfig, out: Path) -> Path:
    """The model's card: ``model.json`` beside ``model.zip``; ``<dir>.json`` beside RLlib's directory."""
    return out.with_name(out.name + ".json") if config.engine == "rllib" else out.with_suffix(".json")


def _train_rllib(
    config: TrainConfig, out: Path, staged: dict[Path, Path], address: str | None
) -> TrainResult:
    from agents.rllib import RLlibPolicy, train_rllib

    staged_checkpoint, staged_card = staged
    run = train_rllib(
        config,
        staged_checkpoint,
        address=address,
        env_runners=config.env_runners,
        envs_per_runner=config.envs_per_runner,
    )
    summary = _held_out(config, RLlibPolicy.from_checkpoint(staged_checkpoint), run["seconds"])
    record = {
        "engine": "rllib",
        "checkpoint": out.name,
        "config": _card_config(config),
        "command": config.command(out),
        "hyperparameters": _jsonable(run["hyperparameters"]),
        "seeds": {"model": config.seed, "held_out_evaluation": EVALUATION_SEED},
        "versions": _versions(),
        "training_seconds": round(run["seconds"], 1),
        "iterations": run["iterations"],
        "steps": run["steps"],
        "training_safety": run["history"],
        "evaluation": {"seed": EVALUATION_SEED, "supervised": config.supervised, **summary.as_dict()},
    }
    staged_card.write_text(strict_json(record), encoding="utf-8")
    old = out.parent / f".{out.name}.old-{os.getpid()}"
    with interrupts_held():  # the checkpoint and its card replace the previous pair together
        if out.exists():
            os.replace(out, old)
        publish_files(staged)
    _remove(old)
    return TrainResult(
        model=RLlibPolicy.from_checkpoint(out), path=out, seconds=run["seconds"], evaluation=summary
    )


def _card_config(config: TrainConfig) -> dict[str, Any]:
    return {k: v for k, v in asdict(config).items() if k not in ("tensorboard", "progress_bar", "verbose")}


def _held_out(config: TrainConfig, policy: Any, seconds: float) -> Summary:
    """The held-out evaluation of a trained policy (announced when verbose)."""
    if config.verbose >= 1:
        print(
            f"trained in {seconds:.0f} s; evaluating on {config.eval_episodes} held-out episodes "
            f"(seeds {EVALUATION_SEED} onwards)",
            flush=True,
        )
    return evaluate(
        policy,
        scenario=config.scenario,
        episodes=config.eval_episodes,
        seed=EVALUATION_SEED,
        supervised=config.supervised,
    ).summary


def _train(
    config: TrainConfig,
    out: Path,
    staged: dict[Path, Path],
    callbacks: Sequence[BaseCallback],
) -> TrainResult:
    from stable_baselines3.common.callbacks import CallbackList

    from agents.callbacks import SafetyEvalCallback, SafetyLogCallback
    from agents.lagrangian import LagrangeMultiplier, LagrangeMultiplierCallback, LagrangianReward

    staged_model, staged_card = list(staged)
    hyperparameters = resolved_hyperparameters(config.algo, config.hyperparameters)
    for message in budget_warnings(config, hyperparameters):
        warnings.warn(message, UserWarning, stacklevel=2)
    make = _make_native_env if config.vec_env == "native" else partial(_make_env, monitor=True)
    env = make(config, n_envs=config.n_envs, seed=config.seed)
    try:
        own: list[BaseCallback] = [SafetyLogCallback()]
        multiplier = None
        if config.lagrangian:
            multiplier = LagrangeMultiplier(cost_limit=config.cost_limit, learning_rate=config.lagrangian_lr)
            env = LagrangianReward(env, multiplier)
            own.append(LagrangeMultiplierCallback(env))
        evaluation = SafetyEvalCallback(
            scenario=config.scenario,
            supervised=config.supervised,
            episodes=CALLBACK_EPISODES,
            seed=CALLBACK_EVAL_SEED + config.seed,
            eval_freq=max(1, config.eval_freq // config.n_envs),
            best_model_path=out.with_name(f"{out.stem}-best.zip"),
            verbose=min(config.verbose, 1),
        )
        own.append(evaluation)
        model = algorithm_class(config.algo)(
            "MlpPolicy",
            env,
            seed=config.seed,
            device="cpu",
            verbose=config.verbose,
            tensorboard_log=config.tensorboard,
            **hyperparameters,
        )
        start = time.perf_counter()
        model.learn(
            total_timesteps=config.timesteps,
            callback=CallbackList([*own, *callbacks]),
            progress_bar=config.progress_bar,
        )
    finally:  # the subprocesses end whatever failed, from building the model on
        env.close()
    seconds = time.perf_counter() - start
    model.save(staged_model)
    summary = _held_out(config, model, seconds)
    record: dict[str, Any] = {
        "sha256": file_sha256(staged_model),
        "config": _card_config(config),
        "command": config.command(out),
        "hyperparameters": _jsonable(hyperparameters),
        "seeds": {
            "model": config.seed,
            "training_envs": f"{config.seed} to {config.seed + config.n_envs - 1} (env i: seed + i)",
            "evaluations_during_training": CALLBACK_EVAL_SEED + config.seed,
            "held_out_evaluation": EVALUATION_SEED,
        },
        "versions": _versions(),
        "training_seconds": round(seconds, 1),
        "best_during_training": evaluation.best_record,
        "evaluation": {"seed": EVALUATION_SEED, "supervised": config.supervised, **summary.as_dict()},
    }
    if multiplier is not None:
        record["lagrangian"] = {
            "cost_limit": multiplier.cost_limit,
            "learning_rate": multiplier.learning_rate,
            "final_lambda": multiplier.value,
            "max_lambda": max(multiplier.history, default=0.0),
        }
    staged_card.write_text(strict_json(record), encoding="utf-8")
    publish_files(staged)  # the model and its card replace the previous pair together
    return TrainResult(model=model, path=out, seconds=seconds, evaluation=summary)


def _hyperparameters(text: str) -> dict[str, Any]:
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise argparse.ArgumentTypeError(f"not JSON ({error}): {text!r}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"expected a JSON object, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The command's options (every one with its default in ``--help``)."""
    parser = command_parser("agents.train", __doc__)
    parser.add_argument("--algo", choices=ALGORITHMS, default="ppo", help="the algorithm")
    parser.add_argument(
        "--supervised",
        action=argparse.BooleanOptionalAction,
        default=False,
        help="train under SupervisorWrapper (else the bare environment)",
    )
    parser.add_argument("--scenario", choices=sorted(ENV_IDS), default="paper", help="the scenario")
    parser.add_argument(
        "--timesteps", type=positive_int, default=300_000, help="environment steps of training"
    )
    parser.add_argument(
        "--seed", type=non_negative_int, default=0, help="seed of the model and of training env i (seed + i)"
    )
    parser.add_argument("--n-envs", type=positive_int, default=8, help="training environments")
    parser.add_argument(
        "--override-penalty",
        type=non_negative_float,
        default=0.5,
        help="reward penalty per overridden step (supervised)",
    )
    parser.add_argument(
        "--cost-limit",
        type=non_negative_float,
        default=0.05,
        help="ppo-lagrangian: limit C on the episode cost",
    )
    parser.add_argument(
        "--lagrangian-lr",
        type=positive_float,
        default=0.05,
        help="ppo-lagrangian: learning rate of the multiplier",
    )
    parser.add_argument(
        "--eval-episodes", type=positive_int, default=200, help="held-out episodes after training"
    )
    parser.add_argument(
        "--eval-freq",
        type=positive_int,
        default=50_000,
        help="steps (all envs) between evaluations during training",
    )
    parser.add_argument("--tensorboard", default=None, help="directory for TensorBoard logs")
    parser.add_argument(
        "--hyperparameters",
        type=_hyperparameters,
        default={},
        help="JSON object of the algorithm's keywords over the project's defaults",
    )
    parser.add_argument("--verbose", type=int, choices=(0, 1, 2), default=1, help="SB3's verbosity")
    parser.add_argument("--no-progress", "--no-progress-bar", action="store_true", help="no progress bar")
    parser.add_argument(
        "--vec-env",
        choices=VEC_ENVS,
        default="subproc",
        help="subprocesses of single envs, or the native vector env in this process",
    )
    parser.add_argument(
        "--engine",
        choices=ENGINES,
        default="sb3",
        help="Stable-Baselines3, or RLlib (PPO; needs the [rllib] extra)",
    )
    parser.add_argument(
        "--num-env-runners",
        type=non_negative_int,
        default=0,
        help="rllib: env runners (Ray actors) sampling in parallel; 0 samples in the driver",
    )
    parser.add_argument(
        "--envs-per-runner", type=positive_int, default=8, help="rllib: environments per env runner"
    )
    parser.add_argument(
        "--address",
        default=None,
        help="rllib: the Ray cluster to train on (e.g. 'auto' after `ray start --head`); default a local one",
    )
    parser.add_argument(
        "--out",
        type=Path,
        required=True,
        help="where to save the model (.zip; with rllib the checkpoint directory)",
    )
    return parser


def config_from_args(args: argparse.Namespace) -> TrainConfig:
    """The configuration the parsed options describe (``ValueError`` naming a bad one)."""
    config = TrainConfig(
        algo=args.algo,
        supervised=args.supervised,
        scenario=args.scenario,
        timesteps=args.timesteps,
        seed=args.seed,
        n_envs=args.n_envs,
        override_penalty=args.override_penalty,
        eval_episodes=args.eval_episodes,
        eval_freq=args.eval_freq,
        tensorboard=args.tensorboard,
        progress_bar=not args.no_progress,
        vec_env=args.vec_env,
        verbose=args.verbose,
        cost_limit=args.cost_limit,
        lagrangian_lr=args.lagrangian_lr,
        hyperparameters=args.hyperparameters,
        engine=args.engine,
        env_runners=args.num_env_runners,
        envs_per_runner=args.envs_per_runner,
    )
    if config.engine == "sb3":
        resolved_hyperparameters(config.algo, config.hyperparameters)
    return config


def main(argv: Sequence[str] | None = None) -> TrainResult:
    start = time.perf_counter()
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        config = config_from_args(args)
    except ValueError as error:
        parser.error(str(error))
    if config.engine == "rllib" and importlib.util.find_spec("ray") is None:
        parser.error('--engine rllib needs Ray: pip install torch==2.13.0 -e ".[rllib]"')
    try:
        result = train(config, args.out, address=args.address)
    except OutputError as error:  # a bad --out, or another run writing it: before any training
        parser.error(str(error))
    s = result.evaluation
    print(f"saved {result.path} (and {_card_path(config, result.path).name}) after {result.seconds:.0f} s")
    print(
        f"held-out evaluation ({s.episodes} episodes from seed {EVALUATION_SEED}"
        f"{', under the supervisor' if config.supervised else ''}): "
        f"{evaluation_line(s, supervised=config.supervised)}"
    )
    print(f"(wall time {time.perf_counter() - start:.0f} s)")
    return result


if __name__ == "__main__":
    exit_on_interrupt(main)
