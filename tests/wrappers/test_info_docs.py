"""The README's table of the supervisor's ``info`` keys names every key the wrappers add, and tells
``switches`` (this step) from ``switch_count`` (since the reset) (issue 15, item 8)."""

from pathlib import Path

import gymnasium as gym
import numpy as np

import multigoal_env  # noqa: F401
from agents import AdversarialPolicy
from wrappers import SupervisorWrapper
from wrappers.shield import STEP_INFO_KEYS

README = (Path(__file__).resolve().parents[2] / "README.md").read_text(encoding="utf-8")


def test_every_key_is_in_the_readme_table():
    rows = [line for line in README.splitlines() if line.startswith("| `")]
    documented = {key.strip(" `") for row in rows for key in row.split("|")[1].split(",")}
    assert set(STEP_INFO_KEYS) <= documented


def test_switch_count_is_the_sum_of_switches():
    env = SupervisorWrapper(gym.make("MultigoalUnicycle-v0"))
    obs, info = env.reset(seed=0)
    policy, total = AdversarialPolicy(), 0
    for _ in range(200):
        obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
        assert info["switches"] in (0, 1, 2)
        total += info["switches"]
        assert info["switch_count"] == total
        if terminated or truncated:
            break
    assert total > 0 and isinstance(info["switch_count"], (int, np.integer))
