"""Rendering and the env checkers print nothing of pygame's own: no audio-subsystem noise (ALSA,
XDG_RUNTIME_DIR), no banner (issue 15, item 6)."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = """
import gymnasium as gym, numpy as np
import multigoal_env
from gymnasium.utils.env_checker import check_env
env = gym.make("MultigoalUnicycle-v0", render_mode="human")
env.reset(seed=0)
env.step(np.zeros(2, np.float32))
env.render()
env.close()
check_env(gym.make("MultigoalUnicycle-v0", render_mode="rgb_array").unwrapped)
print("done")
"""


@pytest.mark.slow
def test_human_rendering_and_check_env_are_quiet():
    env = {k: v for k, v in os.environ.items() if k not in ("SDL_AUDIODRIVER", "PYGAME_HIDE_SUPPORT_PROMPT")}
    env.update(SDL_VIDEODRIVER="dummy", PYTHONPATH=str(ROOT))
    result = subprocess.run(
        [sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env, timeout=120
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "done"
    for noise in ("ALSA", "XDG_RUNTIME_DIR", "pygame-ce", "Hello from the pygame community"):
        assert noise not in result.stdout + result.stderr, noise
