"""MultigoalUnicycleEnv: registration, the Gymnasium contract, validation, rewards, rendering."""

import math
import re
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import DependencyNotInstalled
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import multigoal_env
from multigoal_env import (
    MAX_EPISODE_STEPS,
    MultigoalUnicycleEnv,
    Obstacle,
    Scenario,
    StartRegion,
    UniformDisturbance,
)

ENV_IDS = list(multigoal_env.ENV_IDS)
INFO_KEYS = {
    "y1",
    "y2",
    "clearance",
    "violation_depth",
    "cost",
    "episode_cost",
    "is_success",
    "in_x1",
    "in_x2",
    "time",
}


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_registered_with_time_limit(env_id):
    env = gym.make(env_id)
    assert env.spec.max_episode_steps == MAX_EPISODE_STEPS
    assert isinstance(env.unwrapped, MultigoalUnicycleEnv)


@pytest.mark.slow
def test_make_with_module_prefix_needs_no_prior_import():
    code = (
        "import gymnasium as gym\n"
        "env = gym.make('multigoal_env:MultigoalUnicycle-v0')\n"
        "obs, info = env.reset(seed=0)\n"
        "print(obs.shape)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "(26,)"


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_env_checkers_pass_without_warnings(env_id):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        gym_check_env(gym.make(env_id, render_mode="rgb_array").unwrapped)
        sb3_check_env(gym.make(env_id).unwrapped)
    assert [str(w.message) for w in caught] == []


def rollout(env_id, seed, steps=200, **kwargs):
    env = gym.make(env_id, **kwargs)
    env.action_space.seed(seed)
    obs, info = env.reset(seed=seed)
    trace = [(obs, info)]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        trace.append((obs, reward, terminated, truncated, info))
        if terminated or truncated:
            obs, info = env.reset()
            trace.append((obs, info))
    return trace


def _assert_same(a, b):
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for key in a:
            _assert_same(a[key], b[key])
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            _assert_same(x, y)
    else:
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_seeded_rollouts_are_identical(env_id):
    kwargs = {"disturbance": UniformDisturbance(speed=0.2, turn_rate=0.5)}
    _assert_same(rollout(env_id, 7, **kwargs), rollout(env_id, 7, **kwargs))
    first = rollout(env_id, 7, steps=3)
    other = rollout(env_id, 8, steps=3)
    assert not np.array_equal(first[0][0], other[0][0])


def test_info_on_reset_and_step_is_new_each_call():
    env = gym.make("MultigoalUnicycle-v0")
    _, info_a = env.reset(seed=0)
    _, info_b = env.reset(seed=0)
    assert INFO_KEYS <= info_a.keys() and info_a is not info_b
    _, _, _, _, step_a = env.step(np.zeros(2))
    _, _, _, _, step_b = env.step(np.zeros(2))
    assert INFO_KEYS | {"reward_terms"} <= step_a.keys()
    assert step_a is not step_b and step_a["reward_terms"] is not step_b["reward_terms"]


def test_reward_is_the_documented_formula():
    weights = {"progress_weight": 2.0, "goal_bonus": 3.0, "violation_penalty": 4.0, "time_penalty": 0.5}
    env = gym.make("MultigoalUnicycle-v0", **weights)
    # Start just outside the safety disk, heading into the obstacle: a violating step follows.
    _, info = env.reset(seed=0, options={"state": (0.5, 1.02, -math.pi / 2)})
    previous = info["y1"]
    _, reward, _, _, info = env.step(np.array([1.0, 0.0]))
    assert info["cost"] == 1.0
    expected = 2.0 * (previous - info["y1"]) - 4.0 - 0.5 * 0.05
    assert reward == pytest.approx(expected)
    assert sum(info["reward_terms"].values()) == pytest.approx(reward)
    assert info["episode_cost"] == 1.0


def test_reaching_the_goal_terminates_with_the_bonus():
    env = gym.make("MultigoalUnicycle-v0")
    env.reset(seed=0, options={"state": (0.1, 0.0, math.pi)})
    _, _, terminated, truncated, info = env.step(np.array([0.0, 0.0]))
    assert not terminated and not info["is_success"]
    # 0.06 m towards the goal at v = 1.2 m/s over 0.05 s.
    _, _, terminated, truncated, info = env.step(np.array([0.4, 0.0]))
    assert info["y1"] == pytest.approx(0.04)
    assert terminated and not truncated and info["is_success"]
    assert info["reward_terms"]["goal"] == 10.0


def test_violation_ends_the_episode_only_when_asked():
    for flag in (False, True):
        env = gym.make("MultigoalUnicycle-v0", terminate_on_violation=flag)
        env.reset(seed=0, options={"state": (0.5, 1.02, -math.pi / 2)})
        _, _, terminated, _, info = env.step(np.array([1.0, 0.0]))
        assert info["cost"] == 1.0 and terminated == flag


def test_time_limit_truncates():
    env = gym.make("MultigoalUnicycle-v0")
    env.reset(seed=0)
    for _ in range(MAX_EPISODE_STEPS - 1):
        _, _, terminated, truncated, _ = env.step(np.zeros(2))
        assert not truncated
    _, _, terminated, truncated, _ = env.step(np.zeros(2))
    assert truncated and not terminated


def test_out_of_range_actions_are_clipped():
    a, b = gym.make("MultigoalUnicycle-v0"), gym.make("MultigoalUnicycle-v0")
    a.reset(seed=3)
    b.reset(seed=3)
    obs_a = a.step(np.array([7.0, -3.0]))[0]
    obs_b = b.step(np.array([1.0, -1.0]))[0]
    np.testing.assert_array_equal(obs_a, obs_b)


@pytest.mark.parametrize(
    ("action", "message"),
    [
        (np.array([np.nan, 0.0]), "Expected `action` to be finite, actually"),
        (np.array([0.0, np.inf]), "Expected `action` to be finite, actually"),
        (np.zeros(3), "Expected `action` of shape (2,) and a numeric dtype, actually: shape (3,)"),
        (
            [[0.1, 0.2]],
            "Expected `action` of shape (2,) and a numeric dtype, actually: shape (1, 2)",
        ),
        ("go", "Expected `action` to be 2 finite numbers, actually: 'go'"),
        (None, "Expected `action` of shape (2,) and a numeric dtype"),
    ],
)
def test_bad_actions_raise_and_leave_the_state_unchanged(action, message):
    env = gym.make("MultigoalUnicycle-v0").unwrapped
    env.reset(seed=0)
    state, time = env.state, env.time
    with pytest.raises(ValueError, match=re.escape(message)):
        env.step(action)
    np.testing.assert_array_equal(env.state, state)
    assert env.time == time


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"start": (1, 2, 3)}, "Unknown reset option(s) ['start']; known options: ['state']"),
        (
            {"state": (0.5, 0.5, 0.0)},
            'Expected `options["state"]` outside every safety disk, actually: [0.5, 0.5, 0.0] is '
            "inside that of obstacle 0 (rho = 0.5), at distance 0 of its centre",
        ),
        (
            {"state": (1.0, math.nan, 0.0)},
            'Expected `options["state"]` to be finite, actually: (1.0, nan, 0.0)',
        ),
        (
            {"state": (1.0, 2.0)},
            'Expected `options["state"]` to be (x, y, theta), of shape (3,), actually: (1.0, 2.0)',
        ),
        ({"state": "abc"}, 'Expected `options["state"]` to be (x, y, theta), of shape (3,)'),
        ([("state", 1)], "Expected `options` to be a dict or None"),
    ],
)
def test_bad_reset_options(options, message):
    env = gym.make("MultigoalUnicycle-v0")
    with pytest.raises(ValueError, match=re.escape(message)):
        env.reset(seed=0, options=options)


@pytest.mark.parametrize("options", [{"start": 1}, {"state": (1.0, 2.0)}, {"state": (0.5, 0.5, 0.0)}])
def test_bad_reset_options_leave_the_episode_unchanged(options):
    env = MultigoalUnicycleEnv(disturbance=UniformDisturbance(speed=0.1, turn_rate=0.1))
    env.reset(seed=3)
    env.step(np.array([0.5, 0.1]))
    state, time, scenario, outputs = env.state, env.time, env.scenario, env.outputs
    generator = env.np_random.bit_generator.state
    with pytest.raises(ValueError):
        env.reset(seed=9, options=options)
    np.testing.assert_array_equal(env.state, state)
    assert (env.time, env.scenario, env.outputs) == (time, scenario, outputs)
    if "state" not in options or len(options["state"]) != 3:  # rejected before any draw
        assert env.np_random.bit_generator.state == generator


def test_reset_from_a_given_state():
    env = gym.make("MultigoalUnicycle-v0")
    _, info = env.reset(seed=0, options={"state": (2.0, 0.0, 3 * math.pi)})
    np.testing.assert_allclose(env.unwrapped.state, [2.0, 0.0, -math.pi])
    assert info["y1"] == 2.0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"dt": 0.0}, "Expected `dt` to be positive and finite, actually: 0.0"),
        ({"dt": math.nan}, "Expected `dt` to be positive and finite, actually: nan"),
        ({"max_speed": -1.0}, "Expected `max_speed` to be positive and finite, actually: -1.0"),
        ({"max_turn_rate": 0}, "Expected `max_turn_rate` to be positive and finite, actually: 0"),
        (
            {"goal_tolerance": -0.1},
            "Expected `goal_tolerance` to be positive and finite, actually: -0.1",
        ),
        (
            {"n_observed_obstacles": 0},
            "Expected `n_observed_obstacles` to be a positive integer, actually: 0",
        ),
        (
            {"n_observed_obstacles": 2.5},
            "Expected `n_observed_obstacles` to be a positive integer, actually: 2.5",
        ),
        (
            {"observation_range": math.inf},
            "Expected `observation_range` to be positive and finite, actually: inf",
        ),
        (
            {"progress_weight": -1.0},
            "Expected `progress_weight` to be non-negative and finite, actually: -1.0",
        ),
        (
            {"violation_penalty": math.nan},
            "Expected `violation_penalty` to be non-negative and finite, actually: nan",
        ),
        (
            {"terminate_on_violation": "yes"},
            "Expected `terminate_on_violation` to be a bool, actually: 'yes'",
        ),
        ({"disturbance": 0.1}, "Expected `disturbance` to be a Disturbance or None, actually: 0.1"),
        (
            {"render_mode": "ascii"},
            "Expected `render_mode` in ['human', 'rgb_array'] or None, actually: 'ascii'",
        ),
        ({"scenario": "maze"}, "Unknown scenario 'maze'; known scenarios: paper, clutter"),
        ({"scenario": 3}, "Expected `scenario` to be a name, a Scenario or a source"),
    ],
)
def test_bad_parameters_name_themselves(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        MultigoalUnicycleEnv(**kwargs)


def test_unknown_keyword_is_a_type_error():
    with pytest.raises(TypeError, match="max_sped"):
        gym.make("MultigoalUnicycle-v0", max_sped=2.0)


def test_custom_scenario_object():
    scenario = Scenario(
        obstacles=(Obstacle((2.0, 0.0), 0.3, 0.4), Obstacle((-2.0, 1.0), 0.5, 0.6)),
        goal=(1.0, 1.0),
        start=StartRegion(radius=(2.0, 2.0)),
        name="two",
    )
    env = gym.make("MultigoalUnicycle-v0", scenario=scenario)
    _, info = env.reset(seed=0)
    assert env.unwrapped.scenario is scenario
    assert info["y1"] == pytest.approx(2.0)


def test_clutter_draws_a_new_layout_per_reset():
    env = gym.make("MultigoalUnicycleClutter-v0")
    env.reset(seed=0)
    first = env.unwrapped.scenario
    env.reset()
    assert env.unwrapped.scenario != first
    env.reset(seed=0)
    assert env.unwrapped.scenario == first


def test_disturbance_is_bounded_and_moves_a_resting_robot():
    env = gym.make("MultigoalUnicycle-v0", disturbance=UniformDisturbance(speed=0.4, turn_rate=0.0))
    env.reset(seed=0, options={"state": (2.0, 0.0, 0.0)})
    moved = 0.0
    for _ in range(50):
        before = env.unwrapped.state
        env.step(np.zeros(2))
        after = env.unwrapped.state
        step_length = math.hypot(*(after[:2] - before[:2]))
        assert step_length <= 0.4 * 0.05 + 1e-12
        assert after[2] == before[2]
        moved += step_length
    assert moved > 0.1


def test_step_before_reset():
    env = MultigoalUnicycleEnv()
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(2))


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_rgb_array_frame_headless(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.array([1.0, 0.5]))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (600, 600, 3)
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 3  # something was drawn
    env.close()


def test_human_mode_runs_headless():
    env = gym.make("MultigoalUnicycle-v0", render_mode="human")
    env.reset(seed=0)
    env.step(np.array([1.0, 0.0]))
    assert env.render() is None
    env.close()


def test_missing_pygame_says_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "pygame", None)
    env = gym.make("MultigoalUnicycle-v0", render_mode="rgb_array")
    env.reset(seed=0)
    with pytest.raises(DependencyNotInstalled, match=re.escape('pip install "multigoal-unicycle[render]"')):
        env.render()


def test_the_scenario_in_force_is_drawn_at_reset_not_assigned():
    # A scenario assigned mid-episode left the outputs (and a shield's sets) of the old one.
    env = MultigoalUnicycleEnv()
    env.reset(seed=0)
    drawn = env.scenario
    with pytest.raises(
        AttributeError, match=re.escape("scenario is drawn from the scenario source at each reset")
    ):
        env.scenario = Scenario(obstacles=())
    assert env.scenario is drawn
