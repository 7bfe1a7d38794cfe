"""A vector-env call that raises leaves the env exactly as it was: states, layouts, counters and the
generator (issue 16, item 3)."""

import copy
import re

import numpy as np
import pytest

from multigoal_env import MultigoalUnicycleVectorEnv, paper_scenario


def snapshot(env):
    return (
        env.states.copy(),
        copy.deepcopy(env.layouts),
        env.steps.copy(),
        env._episode_cost.copy(),
        copy.deepcopy(env.np_random.bit_generator.state),
    )


def assert_same(before, after):
    for a, b in zip(before, after):
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b)
        elif isinstance(a, dict):
            assert a == b
        else:
            for name in ("goals", "centers", "safety_distances", "release_distances"):
                np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"state": np.array([[0.5, 0.5, 0.0], [2.0, 2.0, 0.0]])}, "inside that of obstacle 0"),
        ({"state": np.array([[2.0, 2.0, np.nan], [2.0, 2.0, 0.0]])}, "Expected `options"),
        ({"reset_mask": np.array([True])}, "Expected `reset_mask` to be a bool array of shape (2,)"),
    ],
)
def test_a_rejected_reset_changes_nothing(options, message):
    env = MultigoalUnicycleVectorEnv(2)
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.full((2, 2), 0.3, np.float32))
    before = snapshot(env)
    with pytest.raises(ValueError, match=re.escape(message)):
        env.reset(seed=5, options=options)
    assert_same(before, snapshot(env))


def test_a_rejected_step_changes_nothing():
    env = MultigoalUnicycleVectorEnv(2)
    env.reset(seed=0)
    before = snapshot(env)
    for bad in (np.full((2, 2), np.nan), np.ones((3, 2)), np.ones((2, 2), dtype=bool)):
        with pytest.raises(ValueError, match="Expected `actions`"):
            env.step(bad)
        assert_same(before, snapshot(env))


def test_an_all_false_mask_with_a_seed_resets_no_robot():
    env = MultigoalUnicycleVectorEnv(3)
    env.reset(seed=0)
    env.step(np.full((3, 2), 0.3, np.float32))
    states = env.states.copy()
    env.reset(seed=9, options={"reset_mask": np.zeros(3, dtype=bool)})
    np.testing.assert_array_equal(env.states, states)


def test_a_source_that_only_samples_scenarios_autoresets_from_their_own_regions():
    """It used to crash at autoreset (the vector env looked for the source's start region)."""

    class OnlySample:
        def sample(self, rng):
            return paper_scenario()

    env = MultigoalUnicycleVectorEnv(3, scenario=OnlySample(), max_episode_steps=5)
    env.reset(seed=0)
    restarted = 0
    for _ in range(12):
        _, _, terminated, truncated, _ = env.step(np.zeros((3, 2), np.float32))
        restarted += int(np.sum(terminated | truncated))
        radius = np.hypot(env.states[:, 0], env.states[:, 1])
        assert np.all((radius >= 1.5) & (radius <= 2.5))  # the paper's start annulus
    assert restarted >= 3
