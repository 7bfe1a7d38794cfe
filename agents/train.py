"""Training a nominal policy with Stable-Baselines3, on the bare environment or under the supervisor.

``python -m agents.train --algo ppo --supervised --timesteps 300000 --seed 0 --out model.zip``

trains on ``--n-envs`` copies (``SubprocVecEnv`` when more than one; each wrapped in SB3's
``Monitor`` with the safety cost and the success recorded), evaluates during training with an
``EvalCallback`` on its own seeds, shows a progress bar, writes TensorBoard logs when asked, then
saves the model and evaluates it on held-out starts (:data:`agents.rollout.EVALUATION_SEED`
onwards, disjoint from the training seeds ``seed + i``). Under ``--supervised`` the environment
is ``SupervisorWrapper(env, override_penalty=...)``, and the held-out evaluation too is supervised.

:func:`train` is the library function behind the command.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gymnasium.vector import AutoresetMode

import multigoal_env
from agents.metrics import Summary
from agents.rollout import EVALUATION_SEED, evaluate
from multigoal_env import MultigoalUnicycleVectorEnv
from wrappers import SupervisorWrapper, VectorSupervisorWrapper

# Stable-Baselines3 (and torch with it) is imported in the functions that train, so that
# ``--help`` and the configuration's checks do not load it.
if TYPE_CHECKING:
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.callbacks import BaseCallback

__all__ = ["ALGORITHMS", "TrainConfig", "TrainResult", "algorithm_class", "main", "train"]

ALGORITHMS = ("ppo", "sac")
"""The algorithms offered: Stable-Baselines3's PPO and SAC (:func:`algorithm_class`)."""
ENV_IDS = {scenario: env_id for env_id, scenario in multigoal_env.ENV_IDS.items()}
MONITOR_KEYWORDS = ("episode_cost", "is_success")
VEC_ENVS = ("subproc", "native")
CALLBACK_EVAL_SEED = 500_000
"""Seed of the EvalCallback's environments (their own stream, apart from training and held-out)."""


def algorithm_class(name: str) -> type[BaseAlgorithm]:
    """The Stable-Baselines3 class of algorithm ``name``.

    :param name: one of :data:`ALGORITHMS`.
    """
    from stable_baselines3 import PPO, SAC

    classes: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "sac": SAC}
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
    :param hyperparameters: keywords of the algorithm, over :data:`DEFAULT_HYPERPARAMETERS`.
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
    hyperparameters: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.algo not in ALGORITHMS:
            raise ValueError(f"Expected `algo` in {sorted(ALGORITHMS)}, actually: {self.algo!r}")
        if self.vec_env not in VEC_ENVS:
            raise ValueError(f"Expected `vec_env` in {VEC_ENVS}, actually: {self.vec_env!r}")
        if self.scenario not in ENV_IDS:
            raise ValueError(f"Expected `scenario` in {sorted(ENV_IDS)}, actually: {self.scenario!r}")
        for name in ("timesteps", "n_envs", "eval_episodes", "eval_freq"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"Expected `{name}` to be a positive integer, actually: {value!r}")
        if not (isinstance(self.override_penalty, (int, float)) and self.override_penalty >= 0.0):
            raise ValueError(
                f"Expected `override_penalty` to be non-negative, actually: {self.override_penalty!r}"
            )

    @property
    def env_id(self) -> str:
        return ENV_IDS[self.scenario]

    def command(self, out: Path | str) -> str:
        """The command line that reproduces this configuration."""
        flags = [
            f"--algo {self.algo}",
            "--supervised" if self.supervised else "--no-supervised",
            f"--scenario {self.scenario}",
            f"--timesteps {self.timesteps}",
            f"--seed {self.seed}",
            f"--n-envs {self.n_envs}",
        ]
        if self.supervised:
            flags.append(f"--override-penalty {self.override_penalty:g}")
        if self.vec_env != "subproc":
            flags.append(f"--vec-env {self.vec_env}")
        return f"python -m agents.train {' '.join(flags)} --out {out}"


@dataclass(frozen=True)
class TrainResult:
    """A trained model, where it went, and how it did on held-out starts.

    :param model: the trained model.
    :param path: where it was saved (``.zip``; its card is the ``.json`` beside it).
    :param seconds: the training time [s].
    :param evaluation: the held-out evaluation.
    """

    model: BaseAlgorithm
    path: Path
    seconds: float
    evaluation: Summary


def _make_env(config: TrainConfig, *, n_envs: int, seed: int, monitor: bool) -> Any:
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    # One class for training and callback evaluation (SB3 warns otherwise).
    return make_vec_env(
        config.env_id,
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


def train(config: TrainConfig, out: Path | str, *, callbacks: Sequence[BaseCallback] = ()) -> TrainResult:
    """Train, save to ``out`` (with ``out``'s ``.json`` beside it: the configuration, the command,
    the training time and the held-out evaluation), and evaluate.

    :param config: what to train.
    :param out: where to save the model (``.zip`` is added when missing).
    :param callbacks: run beside the ``EvalCallback`` (e.g. to watch the training infos).
    """
    from stable_baselines3.common.callbacks import CallbackList, EvalCallback

    out = Path(out)
    if out.suffix != ".zip":
        out = out.with_suffix(".zip")
    out.parent.mkdir(parents=True, exist_ok=True)
    make = _make_native_env if config.vec_env == "native" else partial(_make_env, monitor=True)
    env = make(config, n_envs=config.n_envs, seed=config.seed)
    eval_env = make(config, n_envs=1, seed=CALLBACK_EVAL_SEED + config.seed)
    hyperparameters = {**DEFAULT_HYPERPARAMETERS[config.algo], **config.hyperparameters}
    model = algorithm_class(config.algo)(
        "MlpPolicy",
        env,
        seed=config.seed,
        device="cpu",
        verbose=0,
        tensorboard_log=config.tensorboard,
        **hyperparameters,
    )
    callback = EvalCallback(
        eval_env,
        n_eval_episodes=10,
        eval_freq=max(1, config.eval_freq // config.n_envs),
        deterministic=True,
        verbose=0,
    )
    start = time.perf_counter()
    try:
        model.learn(
            total_timesteps=config.timesteps,
            callback=CallbackList([callback, *callbacks]),
            progress_bar=config.progress_bar,
        )
    finally:
        env.close()
        eval_env.close()
    seconds = time.perf_counter() - start
    model.save(out)
    summary = evaluate(
        model,
        scenario=config.scenario,
        episodes=config.eval_episodes,
        seed=EVALUATION_SEED,
        supervised=config.supervised,
    ).summary
    record = {
        "config": {k: v for k, v in asdict(config).items() if k not in ("tensorboard", "progress_bar")},
        "command": config.command(out.name),
        "training_seconds": round(seconds, 1),
        "evaluation": {"seed": EVALUATION_SEED, "supervised": config.supervised, **summary.as_dict()},
    }
    out.with_suffix(".json").write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
    return TrainResult(model=model, path=out, seconds=seconds, evaluation=summary)


def main(argv: Sequence[str] | None = None) -> TrainResult:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--algo", choices=sorted(ALGORITHMS), default="ppo")
    parser.add_argument(
        "--supervised",
        action=argparse.BooleanOptionalAction,
        default=False,
        help="train under SupervisorWrapper (default: the bare environment)",
    )
    parser.add_argument("--scenario", choices=sorted(ENV_IDS), default="paper")
    parser.add_argument("--timesteps", type=int, default=300_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--n-envs", type=int, default=8)
    parser.add_argument("--override-penalty", type=float, default=0.5)
    parser.add_argument("--eval-episodes", type=int, default=200, help="held-out episodes after training")
    parser.add_argument("--eval-freq", type=int, default=50_000, help="steps between callback evaluations")
    parser.add_argument("--tensorboard", default=None, help="directory for TensorBoard logs")
    parser.add_argument("--no-progress-bar", action="store_true")
    parser.add_argument(
        "--vec-env",
        choices=VEC_ENVS,
        default="subproc",
        help="subprocesses of single envs, or the native vector env in this process",
    )
    parser.add_argument("--out", type=Path, required=True, help="where to save the model (.zip)")
    args = parser.parse_args(argv)
    try:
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
            progress_bar=not args.no_progress_bar,
            vec_env=args.vec_env,
        )
    except ValueError as error:
        parser.error(str(error))
    result = train(config, args.out)
    s = result.evaluation
    print(f"saved {result.path} (and {result.path.with_suffix('.json').name}) after {result.seconds:.0f} s")
    print(
        f"held-out evaluation ({s.episodes} episodes from seed {EVALUATION_SEED}"
        f"{', under the supervisor' if config.supervised else ''}): success {s.success}, "
        f"violation {s.failure}, mean cost {s.mean_cost:.3f}, mean time to goal {s.time_to_goal:.2f} s"
    )
    return result


if __name__ == "__main__":
    main()
