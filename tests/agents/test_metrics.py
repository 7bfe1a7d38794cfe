"""The benchmark's metrics: Wilson intervals, rates, and the summary of hand-built episodes."""

import math

import numpy as np
import pytest

from agents.metrics import EpisodeStats, Rate, summarize, wilson_interval


@pytest.mark.parametrize(
    ("k", "n", "low", "high"),
    [(0, 100, 0.0, 0.0370), (50, 100, 0.4038, 0.5962), (100, 100, 0.9630, 1.0), (3, 10, 0.1078, 0.6032)],
)
def test_wilson_interval_known_values(k, n, low, high):
    got = wilson_interval(k, n)
    assert got == pytest.approx((low, high), abs=1e-4)
    assert wilson_interval(0, 0) == (0.0, 1.0)


@pytest.mark.parametrize("n", [1, 7, 100, 500, 10_000])
def test_wilson_interval_contains_the_rate_at_the_ends(n):
    for k in (0, n):
        low, high = wilson_interval(k, n)
        assert low <= k / n <= high


def test_rate_prints_its_value_and_interval():
    assert str(Rate(1, 2)).startswith("0.500 [")
    assert math.isnan(Rate(0, 0).value)


def two_episodes():
    """The first reaches the goal at step 2 after one violating step; the second is truncated at
    step 3, never violating (the episodes of ``tests/agents/test_rollout.py``'s accumulator)."""
    return EpisodeStats(
        seeds=np.array([7, 8]),
        success=np.array([True, False]),
        violating_steps=np.array([1, 0]),
        max_depth=np.array([0.1, 0.0]),
        min_clearance=np.array([-0.1, 0.3]),
        cost=np.array([1.0, 0.0]),
        steps=np.array([2, 3]),
        time_to_goal=np.array([0.1, math.nan]),
        path_length=np.array([5.0, 3.0]),
        overridden_steps=np.array([1, 1]),
        switches=np.array([2, 2]),
        final_distance=np.array([0.03, 2.7]),
        uncertified_steps=np.array([0, 0]),
        truncated=np.array([False, True]),
        intervened_steps=np.array([1, 2]),
        correction=np.array([1.0, 2.0]),
        max_correction=np.array([1.0, 1.5]),
        chatter=np.array([0.5, 1.0]),
    )


def test_summary_of_two_episodes():
    s = summarize(two_episodes())
    assert s.episodes == 2
    assert (s.success.k, s.success.n, s.failure.k, s.failure.n) == (1, 2, 1, 2)
    assert s.violating_steps_per_episode == 0.5
    assert s.max_violation_depth == pytest.approx(0.1)
    assert s.min_clearance == pytest.approx(-0.1)
    assert s.mean_cost == 0.5
    assert s.time_to_goal == pytest.approx(0.1)  # over the successful episode only
    assert s.path_length == pytest.approx(4.0)
    assert s.overridden_share == pytest.approx(2 / 5)
    assert s.switches_per_episode == 2.0
    assert s.final_distance == pytest.approx((0.03 + 2.7) / 2)
    assert (s.stuck.k, s.stuck.n) == (1, 2)  # the second: truncated, safe, not at the goal
    assert s.intervention_share == pytest.approx(3 / 5)
    assert s.mean_correction == pytest.approx(3.0 / 5)
    assert s.max_correction == 1.5
    assert s.chattering == pytest.approx(1.5 / 3)  # over (2 - 1) + (3 - 1) consecutive pairs


def test_summary_as_dict_keeps_the_csv_columns_in_order():
    assert list(summarize(two_episodes()).as_dict()) == [
        "episodes",
        "success_rate",
        "success_low",
        "success_high",
        "failure_rate",
        "failure_low",
        "failure_high",
        "stuck_rate",
        "stuck_low",
        "stuck_high",
        "violating_steps_per_episode",
        "max_violation_depth",
        "min_clearance",
        "mean_cost",
        "time_to_goal",
        "path_length",
        "overridden_share",
        "switches_per_episode",
        "final_distance",
        "intervention_share",
        "mean_correction",
        "max_correction",
        "chattering",
    ]


def test_episode_stats_concatenate_keeps_the_order():
    both = EpisodeStats.concatenate([two_episodes(), two_episodes()])
    assert len(both) == 4
    np.testing.assert_array_equal(both.seeds, [7, 8, 7, 8])
