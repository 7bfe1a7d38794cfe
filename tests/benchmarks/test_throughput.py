"""The throughput benchmark's machinery (the figures themselves come from the command)."""

import gymnasium as gym
import numpy as np
import pytest

from benchmarks.throughput import cases, ratios
from benchmarks.timing import Case, measure, page_faults, peak_memory


@pytest.mark.slow
def test_measure_interleaves_rounds_and_counts_robots():
    table = cases(scale=0.001, sizes=(16, 64))
    measurements = measure(table, rounds=2, warmup=2)
    assert [m.name for m in measurements] == [c.name for c in table]
    by_name = {m.name: m for m in measurements}
    assert by_name["native, N=64"].batch == 64 and by_name["MultigoalUnicycle-v0"].batch == 1
    for m in measurements:
        assert len(m.seconds_per_call) == 2 and m.best > 0
        assert m.steps_per_second == m.batch / m.best
    found = ratios(by_name, largest=64)
    assert set(found) == {
        "single env step time / Pendulum-v1's",
        "supervised single env step time / Pendulum-v1's",
        "native N=64 steps/s / single env's",
        "native N=64 supervised steps/s / single env's",
        "native N=64 CBF-filtered steps/s / CBF-filtered single env's",
    }
    assert all(value > 0 for value in found.values())


def test_peak_memory_grows_with_the_batch():
    small = peak_memory(Case("16", lambda: gym.make_vec("MultigoalUnicycle-v0", num_envs=16), 5))
    large = peak_memory(Case("4096", lambda: gym.make_vec("MultigoalUnicycle-v0", num_envs=4096), 5))
    assert large > 20 * small > 0


class _Touching(gym.Env):
    """An env whose every step writes 64 MiB: into a new array (mapped in afresh: the C allocator
    maps a block that large on its own and unmaps it on free), or into the same one."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (1,))
    action_space = gym.spaces.Box(-1.0, 1.0, (1,))

    def __init__(self, fresh):
        self.fresh = fresh
        self.kept = np.ones(8 * 2**20)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(1, dtype=np.float32), {}

    def step(self, action):
        block = np.empty(8 * 2**20) if self.fresh else self.kept
        block.fill(1.0)
        return np.zeros(1, dtype=np.float32), float(block[-1]), False, False, {}


def test_page_faults_counts_the_pages_an_env_maps_in_per_step():
    pytest.importorskip("resource")
    fresh = page_faults(Case("fresh", lambda: _Touching(True), 5), warmup=2)
    kept = page_faults(Case("kept", lambda: _Touching(False), 5), warmup=2)
    # At least one fault per 2 MiB of the new block (a huge page, where the kernel gives them;
    # one per 4 kB page otherwise); next to nothing for the block written again.
    assert fresh >= 0.9 * (64 * 2**20) / (2 * 2**20)
    assert kept * 10 < fresh
