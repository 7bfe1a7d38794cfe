"""Frames: the overlay (clearance, a red ring on violation, the shield's mode) and the view of a
render made after the episode (issue 15, item 5)."""

import math

import gymnasium as gym
import numpy as np

import multigoal_env  # noqa: F401
from multigoal_env import rendering
from wrappers import SupervisorWrapper


def has_colour(frame, colour):
    return bool(np.any(np.all(frame == np.array(colour, dtype=np.uint8), axis=-1)))


def ram(env, steps):
    """Full speed at the paper's obstacle from the start, heading at it."""
    frames = []
    for _ in range(steps):
        x, y, theta = env.unwrapped.state
        bearing = math.atan2(0.5 - y, 0.5 - x)
        turn = np.clip(5.0 * math.remainder(bearing - theta, math.tau) / (6 * math.pi), -1, 1)
        _, _, terminated, truncated, info = env.step(np.array([1.0, turn], np.float32))
        frames.append((env.render(), info))
        if terminated or truncated:
            break
    return frames


def test_a_violation_gets_a_red_ring_and_the_overlay_says_so():
    env = gym.make("MultigoalUnicycle-v0", render_mode="rgb_array")
    env.reset(seed=0)
    start = env.render()
    assert not has_colour(start, rendering._VIOLATION) and has_colour(start, rendering._TEXT)
    frames = ram(env, 40)
    violating = [frame for frame, info in frames if info["violation_depth"] > 0.0]
    clear = [frame for frame, info in frames if info["clearance"] > 0.0]
    assert violating and clear
    assert all(has_colour(frame, rendering._VIOLATION) for frame in violating)
    assert not any(has_colour(frame, rendering._VIOLATION) for frame in clear)


def test_the_supervisor_writes_its_mode_into_the_frames():
    env = SupervisorWrapper(gym.make("MultigoalUnicycle-v0", render_mode="rgb_array"))
    env.reset(seed=0)
    frames = ram(env, 60)
    modes = [info["supervisor_mode"] for _, info in frames]
    overridden = [frame for frame, info in frames if info["overridden"]]
    nominal = [frame for frame, info in frames if not info["overridden"]]
    assert 2 in modes and overridden and nominal
    assert all(has_colour(frame, rendering._ROBOT_SAFE) for frame in overridden)
    assert not any(has_colour(frame, rendering._ROBOT_SAFE) for frame in nominal)


def test_a_render_made_after_the_episode_frames_the_whole_path():
    env = gym.make("MultigoalUnicycle-v0", render_mode="rgb_array")
    env.reset(seed=3)
    base = env.unwrapped
    for _ in range(30):
        env.step(np.array([1.0, 0.3], np.float32))  # a loop away from the goal
    env.render()  # the renderer is made now, after the path
    x0, y0, side = base._renderer._view
    xs, ys = zip(*base._trail)
    assert x0 <= min(xs) and max(xs) <= x0 + side and y0 <= min(ys) and max(ys) <= y0 + side
