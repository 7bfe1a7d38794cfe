"""Bounded input disturbances."""

import re

import numpy as np
import pytest

from multigoal_env.disturbance import ConstantBiasDisturbance, UniformDisturbance


def test_uniform_draws_fill_the_box_and_stay_in_it():
    model = UniformDisturbance(speed=0.3, turn_rate=1.5)
    rng = np.random.default_rng(0)
    episode = model.start(rng)
    draws = np.array([model.draw(rng, episode) for _ in range(2000)])
    assert np.all(np.abs(draws) <= [0.3, 1.5])
    assert np.abs(draws).max(axis=0) == pytest.approx([0.3, 1.5], rel=0.01)
    assert model.draw(rng, episode, n=5).shape == (5, 2)


def test_constant_bias_is_full_magnitude_and_constant_in_an_episode():
    model = ConstantBiasDisturbance(speed=0.2, turn_rate=0.4)
    rng = np.random.default_rng(1)
    signs = set()
    for _ in range(40):
        episode = model.start(rng)
        np.testing.assert_array_equal(np.abs(episode), [0.2, 0.4])
        first = model.draw(rng, episode)
        np.testing.assert_array_equal(model.draw(rng, episode), first)
        signs.add(tuple(np.sign(first)))
    assert len(signs) == 4
    assert model.start(rng, n=3).shape == (3, 2)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"speed": -0.1}, "Expected `speed` to be non-negative and finite, actually: -0.1"),
        (
            {"turn_rate": float("nan")},
            "Expected `turn_rate` to be non-negative and finite, actually: nan",
        ),
        ({"speed": "0.1"}, "Expected `speed` to be non-negative and finite, actually: '0.1'"),
    ],
)
def test_bounds_are_validated(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        UniformDisturbance(**kwargs)
