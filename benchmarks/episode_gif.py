"""A short GIF of one supervised episode, as the env renders it: the README's animation.

``python -m benchmarks.episode_gif [--out results/supervised.gif] [--every 2]``

runs the paper's go-to-goal controller under the default :class:`wrappers.SupervisorWrapper` from
a start behind the obstacle (the straight line to the goal runs through it), renders every
``--every``-th step with the env's ``rgb_array`` frames (the overlay shows the clearance and the
supervisor's mode; the robot turns purple while the safe controller acts), and writes the frames
as a looping GIF (Pillow, which matplotlib brings).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import gymnasium as gym
import numpy as np

import multigoal_env  # noqa: F401  (registers the environments)
from agents import GoalStabilizer
from agents.cli import command_parser, positive_int
from agents.output import check_writable, exit_on_interrupt, write_atomically
from benchmarks.paper_figure import BEHIND
from wrappers import SupervisorWrapper

__all__ = ["build_parser", "main", "supervised_frames"]


def supervised_frames(*, every: int = 2, max_steps: int = 600, size: int = 360) -> list[np.ndarray]:
    """The frames of one supervised go-to-goal episode from :data:`benchmarks.paper_figure.BEHIND`.

    :param every: keep one step's frame in ``every`` (and the last).
    :param max_steps: the episode's limit [steps].
    :param size: the frames' side [pixels].
    """
    env = SupervisorWrapper(gym.make("MultigoalUnicycle-v0", render_mode="rgb_array"))
    obs, _ = env.reset(seed=0, options={"state": np.array(BEHIND)})
    from multigoal_env.rendering import Renderer

    base = env.unwrapped
    base._renderer = Renderer("rgb_array", size=size)  # the env's, at the size asked
    base._renderer.frame_view(base.scenario, [BEHIND[:2], (0.0, 0.0)])
    policy = GoalStabilizer()
    frames = [env.render()]
    for step in range(1, max_steps + 1):
        obs, _, terminated, truncated, _ = env.step(policy.predict(obs)[0])
        done = terminated or truncated
        if step % every == 0 or done:
            frames.append(env.render())
        if done:
            break
    env.close()
    return frames


def build_parser() -> argparse.ArgumentParser:
    parser = command_parser("benchmarks.episode_gif", __doc__)
    parser.add_argument("--out", type=Path, default=Path("results/supervised.gif"), help="the GIF to write")
    parser.add_argument("--every", type=positive_int, default=2, help="keep one step's frame in EVERY")
    parser.add_argument("--size", type=positive_int, default=360, help="side of the frames [pixels]")
    return parser


def main(argv: Sequence[str] | None = None) -> Path:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        check_writable(args.out)
    except ValueError as error:
        parser.error(str(error))
    from PIL import Image

    frames = supervised_frames(every=args.every, size=args.size)
    images = [Image.fromarray(frame) for frame in frames]
    duration = round(1000 * 0.05 * args.every)  # real time: dt = 0.05 s per step

    def save(path: Path) -> None:
        images[0].save(path, format="GIF", save_all=True, append_images=images[1:], duration=duration, loop=0)

    write_atomically(args.out, save)
    print(f"wrote {args.out}: {len(images)} frames, {duration} ms each")
    return args.out


if __name__ == "__main__":
    exit_on_interrupt(main)
