"""The throughput benchmark's machinery (the figures themselves come from the command)."""

import gymnasium as gym
import pytest

from benchmarks.throughput import cases, ratios
from benchmarks.timing import Case, measure, peak_memory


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
