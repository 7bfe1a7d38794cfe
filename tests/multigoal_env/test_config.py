"""EnvConfig: one validated parameter object, and the two constructors that build it."""

import dataclasses
import inspect
import math
import re

import gymnasium as gym
import numpy as np
import pytest

from multigoal_env import (
    ActionScaling,
    ClutterGenerator,
    EnvConfig,
    MultigoalUnicycleEnv,
    MultigoalUnicycleVectorEnv,
    Task,
    UniformDisturbance,
    paper_scenario,
)
from multigoal_env.observation import ObservationSpec

SINGLE_ONLY = {"render_mode"}
VECTOR_ONLY = {"num_envs", "max_episode_steps", "autoreset_mode", "render_mode"}


def keyword_defaults(cls, *, leave_out):
    signature = inspect.signature(cls.__init__)
    parameters = [p for name, p in signature.parameters.items() if name != "self" and name not in leave_out]
    assert all(p.kind is inspect.Parameter.KEYWORD_ONLY for p in parameters)
    return {p.name: p.default for p in parameters}


def test_both_constructors_take_the_config_keywords_with_its_defaults():
    config_defaults = {field.name: field.default for field in dataclasses.fields(EnvConfig)}
    single = keyword_defaults(MultigoalUnicycleEnv, leave_out=SINGLE_ONLY)
    vector = keyword_defaults(MultigoalUnicycleVectorEnv, leave_out=VECTOR_ONLY)
    assert list(single) == list(vector) == list(config_defaults) == list(EnvConfig.keywords())
    assert single == vector == config_defaults
    extras = set(inspect.signature(MultigoalUnicycleVectorEnv.__init__).parameters) - set(config_defaults)
    assert extras == VECTOR_ONLY | {"self"}
    extras = set(inspect.signature(MultigoalUnicycleEnv.__init__).parameters) - set(config_defaults)
    assert extras == SINGLE_ONLY | {"self"}


def test_defaults_are_those_of_the_parts():
    config = EnvConfig()
    assert config.action_scaling == ActionScaling()
    assert config.task == Task()
    assert config.observation == ObservationSpec()
    assert config.scenario == paper_scenario()
    assert (config.dt, config.disturbance) == (0.05, None)


NON_DEFAULT = {
    "scenario": ClutterGenerator(n_obstacles=(1, 2)),
    "dt": 0.1,
    "max_speed": 2.0,
    "max_turn_rate": 4.0,
    "goal_tolerance": 0.1,
    "n_observed_obstacles": 2,
    "observation_range": 6.0,
    "progress_weight": 1.0,
    "goal_bonus": 2.0,
    "violation_penalty": 3.0,
    "time_penalty": 0.5,
    "terminate_on_violation": True,
    "disturbance": UniformDisturbance(0.1, 0.2),
}


def test_every_keyword_reaches_the_config_in_both_envs():
    assert set(NON_DEFAULT) == set(EnvConfig.keywords())
    expected = EnvConfig(**NON_DEFAULT)
    single = MultigoalUnicycleEnv(**NON_DEFAULT)
    vector = MultigoalUnicycleVectorEnv(2, **NON_DEFAULT)
    assert single.config == vector.config == expected
    for env in (single, vector):
        assert env.dt == 0.1 and env.disturbance == NON_DEFAULT["disturbance"]
        assert env.action_scaling == ActionScaling(2.0, 4.0)
        assert env.task == Task(0.1, True, 1.0, 2.0, 3.0, 0.5)
        assert (env.n_observed_obstacles, env.observation_range) == (2, 6.0)
        assert env.scenario_source is NON_DEFAULT["scenario"]
    assert single.observation_space.shape == vector.single_observation_space.shape == (20,)


@pytest.mark.parametrize("cls", [MultigoalUnicycleEnv, lambda **kw: MultigoalUnicycleVectorEnv(2, **kw)])
def test_unknown_keywords_are_rejected(cls):
    with pytest.raises(TypeError, match="max_sped"):
        cls(max_sped=2.0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"dt": 0.0}, "Expected `dt` to be positive and finite, actually: 0.0"),
        ({"max_speed": -1.0}, "Expected `max_speed` to be positive and finite, actually: -1.0"),
        ({"goal_bonus": math.nan}, "Expected `goal_bonus` to be non-negative and finite, actually: nan"),
        (
            {"n_observed_obstacles": 0},
            "Expected `n_observed_obstacles` to be a positive integer, actually: 0",
        ),
        ({"observation_range": 0.0}, "Expected `observation_range` to be positive and finite, actually: 0.0"),
        ({"disturbance": "wind"}, "Expected `disturbance` to be a Disturbance or None, actually: 'wind'"),
        ({"scenario": "maze"}, "Unknown scenario 'maze'; known scenarios: paper, clutter"),
        ({"scenario": 3}, "Expected `scenario` to be a name, a Scenario or a source"),
    ],
)
def test_config_errors_name_the_parameter(kwargs, message):
    for build in (EnvConfig, MultigoalUnicycleEnv, lambda **kw: MultigoalUnicycleVectorEnv(2, **kw)):
        with pytest.raises(ValueError, match=re.escape(message)):
            build(**kwargs)


def test_config_is_frozen_and_normalised():
    config = EnvConfig(scenario="clutter", dt=1, n_observed_obstacles=np.int64(2), observation_range=5)
    assert config.scenario == ClutterGenerator()
    assert type(config.dt) is float and type(config.observation_range) is float
    assert type(config.n_observed_obstacles) is int
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.dt = 0.1  # type: ignore[misc]


@pytest.mark.parametrize("cls", [EnvConfig, MultigoalUnicycleEnv])
def test_every_keyword_is_documented(cls):
    for name in EnvConfig.keywords():
        assert f":param {name}:" in cls.__doc__, name


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (
            {"max_speed": 1e308, "dt": 10.0},
            "Expected `max_speed` * `dt` <= 1e+06 (the largest input change of one step), actually: 1e+308 * 10.0",
        ),
        (
            {"max_turn_rate": 1e308, "dt": 10.0},
            "Expected `max_turn_rate` * `dt` <= 1e+06 (the largest input change of one step), actually: 1e+308 * 10.0",
        ),
        ({"observation_range": 1e39}, "Expected `observation_range` small enough for float32 bounds"),
    ],
)
def test_parameters_are_checked_together_where_their_product_matters(kwargs, message):
    """Each factor alone is valid; together they would overflow (a -inf state, a NaN reward, a
    bare "math domain error", infinite observation bounds). Both envs refuse them the same way."""
    for make in (MultigoalUnicycleEnv, lambda **kw: MultigoalUnicycleVectorEnv(2, **kw)):
        with pytest.raises(ValueError, match=re.escape(message)):
            make(**kwargs)


def test_the_largest_valid_products_step_finitely():
    env = MultigoalUnicycleEnv(max_speed=1e5, max_turn_rate=1e5, dt=10.0, observation_range=1e30)
    env.reset(seed=0)
    obs, reward, *_ = env.step(np.ones(2, np.float32))
    assert np.isfinite(obs).all() and np.isfinite(reward)


@pytest.mark.parametrize(
    "make", [MultigoalUnicycleEnv, lambda: MultigoalUnicycleVectorEnv(2)], ids=["single", "vector"]
)
def test_the_config_is_fixed_at_construction(make):
    # A shield's certificate is built from dt, the action scaling and the disturbance: a config
    # replaced behind it (0.05 s certified, 0.3 s applied) let it certify steps that violated.
    env = make()
    config = env.config
    with pytest.raises(AttributeError, match=re.escape(".config is fixed at construction")):
        env.config = dataclasses.replace(config, dt=0.3)
    assert env.config is config and env.dt == 0.05
    with pytest.raises(AttributeError, match=re.escape(".config is fixed at construction")):
        gym.make("MultigoalUnicycle-v0").set_wrapper_attr("config", dataclasses.replace(config, dt=0.3))
