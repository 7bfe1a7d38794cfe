"""Training throughput of the two engines, side by side: Stable-Baselines3 and RLlib.

``python -m benchmarks.engines [--timesteps T] [--supervised] [--envs N] [--repeats R]``

trains PPO with each engine on the native vector environment (``--envs`` robots in this process;
RLlib samples in the driver, ``num_env_runners=0``), at the same settings: 2,048 steps per
iteration, minibatches of 64, 10 epochs (SB3's ``n_steps = 2048 / N``, RLlib's
``train_batch_size = 2048``), and prints the training time of each (without the held-out
evaluation), the environment steps per second, and the ratio measured in the same run. Each
engine trains ``--repeats`` times, alternating, and the best time of each is kept (the machine is
shared). It needs the ``[rllib]`` extra. :func:`agents.train.train` does the training.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from agents.cli import command_parser, positive_int
from agents.output import exit_on_interrupt

__all__ = ["ITERATION_STEPS", "build_parser", "configs", "main"]

ITERATION_STEPS = 2048
"""Environment steps per PPO iteration, for both engines."""


def configs(*, timesteps: int, supervised: bool, envs: int) -> dict[str, object]:
    """The two training configurations, at the same settings.

    :param timesteps: environment steps of each training.
    :param supervised: train under the supervisor.
    :param envs: robots of the native vector environment (a divisor of :data:`ITERATION_STEPS`).
    """
    from agents.train import TrainConfig

    if ITERATION_STEPS % envs:
        raise ValueError(f"Expected `envs` to divide {ITERATION_STEPS}, actually: {envs!r}")
    common = {
        "supervised": supervised,
        "timesteps": timesteps,
        "vec_env": "native",
        "eval_episodes": 1,
        "eval_freq": 10 * timesteps,  # no evaluation during training
        "progress_bar": False,
        "verbose": 0,
    }
    sb3 = TrainConfig(
        n_envs=envs,
        hyperparameters={"n_steps": ITERATION_STEPS // envs, "batch_size": 64, "n_epochs": 10},
        **common,
    )
    rllib = TrainConfig(
        engine="rllib",
        envs_per_runner=envs,
        hyperparameters={"train_batch_size": ITERATION_STEPS, "minibatch_size": 64, "num_epochs": 10},
        **common,
    )
    return {"sb3": sb3, "rllib": rllib}


def build_parser() -> argparse.ArgumentParser:
    parser = command_parser("benchmarks.engines", __doc__)
    parser.add_argument(
        "--timesteps", type=positive_int, default=10 * ITERATION_STEPS, help="environment steps per training"
    )
    parser.add_argument("--supervised", action="store_true", help="train under the supervisor")
    parser.add_argument("--envs", type=positive_int, default=8, help="robots of the native vector env")
    parser.add_argument("--repeats", type=positive_int, default=2, help="trainings per engine (best kept)")
    return parser


def main(argv: Sequence[str] | None = None) -> dict[str, float]:
    start = time.perf_counter()
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        runs = configs(timesteps=args.timesteps, supervised=args.supervised, envs=args.envs)
    except ValueError as error:
        parser.error(str(error))
    try:
        import ray
    except ImportError:
        parser.error('needs Ray: pip install torch==2.13.0 -e ".[rllib]"')
    from agents.train import train

    best = {name: float("inf") for name in runs}
    ray.init(include_dashboard=False, log_to_driver=False, configure_logging=False)
    try:
        with tempfile.TemporaryDirectory() as scratch:
            for repeat in range(args.repeats):
                for name, config in runs.items():
                    result = train(config, Path(scratch) / f"{name}-{repeat}")
                    best[name] = min(best[name], result.seconds)
    finally:
        ray.shutdown()
    kind = "supervised" if args.supervised else "bare"
    print(
        f"PPO on the native vector env ({args.envs} robots, {kind}), {args.timesteps} steps, "
        f"{ITERATION_STEPS} per iteration, minibatch 64, 10 epochs; best of {args.repeats}:"
    )
    print("| engine | training [s] | env steps/s | s per iteration |")
    print("|---|---:|---:|---:|")
    iterations = args.timesteps / ITERATION_STEPS
    for name, seconds in best.items():
        print(f"| {name} | {seconds:.1f} | {args.timesteps / seconds:.0f} | {seconds / iterations:.2f} |")
    ratio = best["sb3"] / best["rllib"]
    print(f"RLlib trains {ratio:.2f}x as fast as SB3 here (SB3 time / RLlib time)")
    print(f"(wall time {time.perf_counter() - start:.0f} s)")
    return {**best, "ratio": ratio}


if __name__ == "__main__":
    exit_on_interrupt(main)
