"""The native vector environment: the single environment's semantics, on arrays."""

import math
import re

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import multigoal_env
from multigoal_env import MultigoalUnicycleVectorEnv, UniformDisturbance, WorstCaseDisturbance

ENV_IDS = list(multigoal_env.ENV_IDS)
SINGLE_KEYS = (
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
)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_make_vec_uses_the_native_entry_point(env_id):
    env = gym.make_vec(env_id, num_envs=3)
    assert isinstance(env, MultigoalUnicycleVectorEnv)
    assert env.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert env.max_episode_steps == multigoal_env.MAX_EPISODE_STEPS
    assert env.observation_space.shape == (3, 26)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_robot_i_is_the_single_env_seeded_s_plus_i(env_id):
    n, seed = 6, 40
    vec = gym.make_vec(env_id, num_envs=n)
    singles = [gym.make(env_id) for _ in range(n)]
    obs, info = vec.reset(seed=seed)
    rng = np.random.default_rng(0)
    alive = np.ones(n, dtype=bool)
    single_obs = [env.reset(seed=seed + i) for i, env in enumerate(singles)]
    for i, (o, single_info) in enumerate(single_obs):
        np.testing.assert_allclose(obs[i], o, atol=1e-5)
        for key in SINGLE_KEYS:
            assert info[key][i] == pytest.approx(single_info[key], abs=1e-9), key
    for _ in range(120):
        actions = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        obs, rewards, terminated, truncated, info = vec.step(actions)
        for i, env in enumerate(singles):
            if not alive[i]:
                continue
            o, r, term, trunc, single_info = env.step(actions[i])
            np.testing.assert_allclose(obs[i], o, atol=1e-5)  # float32 trig in the batch
            assert rewards[i] == pytest.approx(r, abs=1e-9)
            assert (terminated[i], truncated[i]) == (term, trunc)
            for key in SINGLE_KEYS:
                assert info[key][i] == pytest.approx(single_info[key], abs=1e-9), key
            for name, value in single_info["reward_terms"].items():
                assert info["reward_terms"][name][i] == pytest.approx(value, abs=1e-9)
            np.testing.assert_allclose(vec.states[i], env.unwrapped.state, atol=1e-12)
            alive[i] = not (term or trunc)


def test_same_trajectories_from_given_starts():
    starts = np.array([[2.0, 0.5, 3.0], [1.5, 1.5, -2.0], [-1.0, 2.0, 0.5]])
    vec = MultigoalUnicycleVectorEnv(3, scenario="paper")
    vec.reset(seed=0, options={"state": starts})
    single = multigoal_env.MultigoalUnicycleEnv(scenario="paper")
    actions = np.random.default_rng(1).uniform(-1, 1, (50, 3, 2))
    for k in range(50):
        vec.step(actions[k])
    for i in range(3):
        single.reset(seed=0, options={"state": starts[i]})
        for k in range(50):
            single.step(actions[k, i])
        np.testing.assert_allclose(vec.states[i], single.state, atol=1e-12)


def test_next_step_autoreset():
    vec = MultigoalUnicycleVectorEnv(2, scenario="paper", max_episode_steps=3)
    vec.reset(seed=0)
    for _ in range(2):
        _, _, _, truncated, _ = vec.step(np.zeros((2, 2)))
        assert not truncated.any()
    _, _, _, truncated, _ = vec.step(np.zeros((2, 2)))
    assert truncated.all()
    ended = vec.states.copy()
    obs, rewards, terminated, truncated, info = vec.step(np.ones((2, 2)))  # ignored: a reset
    assert not (terminated.any() or truncated.any())
    np.testing.assert_array_equal(rewards, 0.0)
    np.testing.assert_array_equal(info["time"], 0.0)
    assert not np.allclose(vec.states, ended)
    np.testing.assert_array_equal(vec.steps, 0)


def test_same_step_autoreset_reports_the_final_observation():
    vec = MultigoalUnicycleVectorEnv(3, scenario="paper", max_episode_steps=2, autoreset_mode="SameStep")
    vec.reset(seed=0)
    vec.step(np.zeros((3, 2)))
    obs, _, _, truncated, info = vec.step(np.zeros((3, 2)))
    assert truncated.all() and info["_final_obs"].all()
    assert not np.allclose(info["final_obs"], obs)
    np.testing.assert_array_equal(info["final_info"]["time"], 0.1)
    np.testing.assert_array_equal(info["time"], 0.0)
    np.testing.assert_array_equal(vec.steps, 0)


def test_disabled_autoreset_and_reset_mask():
    vec = MultigoalUnicycleVectorEnv(3, scenario="paper", autoreset_mode=AutoresetMode.DISABLED)
    vec.reset(seed=0)
    for _ in range(5):
        vec.step(np.full((3, 2), 0.5))
    before = vec.states.copy()
    vec.reset(options={"reset_mask": np.array([False, True, False])})
    np.testing.assert_array_equal(vec.states[[0, 2]], before[[0, 2]])
    assert not np.allclose(vec.states[1], before[1])
    np.testing.assert_array_equal(vec.steps, [5, 0, 5])


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_seeded_runs_repeat(env_id):
    def run():
        vec = gym.make_vec(env_id, num_envs=4, disturbance=UniformDisturbance(speed=0.3, turn_rate=1.0))
        obs, _ = vec.reset(seed=5)
        trace = [obs]
        rng = np.random.default_rng(2)
        for _ in range(80):
            obs, rewards, _, _, info = vec.step(rng.uniform(-1, 1, (4, 2)))
            trace += [obs, rewards, info["y2"]]
        return trace

    for a, b in zip(run(), run()):
        np.testing.assert_array_equal(a, b)


def test_clutter_layouts_are_valid_and_redrawn_on_autoreset():
    vec = MultigoalUnicycleVectorEnv(64, scenario="clutter", max_episode_steps=1)
    vec.reset(seed=0)
    first = [vec.scenario(i) for i in range(4)]  # Scenario() validates each layout
    vec.step(np.zeros((64, 2)))
    vec.step(np.zeros((64, 2)))  # the autoreset draws new layouts, from the vector's own stream
    assert [vec.scenario(i) for i in range(4)] != first
    assert vec.outputs.in_x1.all()  # starts outside every release disk


@pytest.mark.parametrize(
    ("actions", "message"),
    [
        (np.zeros((3, 2)), "Expected `actions` of shape (2, 2), actually: (3, 2)"),
        (
            np.array([[0.0, 0.0], [np.nan, 0.0]]),
            "Expected `actions` to be finite, actually: row 1 is [nan, 0.0]",
        ),
        ("go", "Expected `actions` to be finite numbers of shape (2, 2)"),
        ([[10**400, 0], [0, 0]], "Expected `actions` to be finite numbers of shape (2, 2)"),  # no float
        ([["1", "0"], ["0", "0"]], "Expected `actions` to be finite numbers of shape (2, 2)"),
        ([[True, False], [False, True]], "Expected `actions` to be finite numbers of shape (2, 2)"),
        # What the single env refuses, the vector env refuses: no cast of bools, no dropped
        # imaginary parts.
        (np.ones((2, 2), dtype=bool), "Expected `actions` of a numeric dtype, shape (2, 2), actually"),
        (np.ones((2, 2), dtype=complex), "dtype complex128"),
    ],
)
def test_bad_actions_raise_and_change_nothing(actions, message):
    vec = MultigoalUnicycleVectorEnv(2)
    vec.reset(seed=0)
    states = vec.states.copy()
    with pytest.raises(ValueError, match=re.escape(message)):
        vec.step(actions)
    np.testing.assert_array_equal(vec.states, states)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"num_envs": 0}, "Expected `num_envs` to be a positive integer, actually: 0"),
        (
            {"num_envs": 2, "max_episode_steps": 0},
            "Expected `max_episode_steps` to be a positive integer, actually: 0",
        ),
        (
            {"num_envs": 2, "autoreset_mode": "Later"},
            "Expected `autoreset_mode` in ['NextStep', 'SameStep', 'Disabled'], actually: 'Later'",
        ),
        ({"num_envs": 2, "dt": -1.0}, "Expected `dt` to be positive and finite, actually: -1.0"),
        ({"num_envs": 2, "render_mode": "human"}, "The vector environment does not render"),
    ],
)
def test_bad_parameters(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        MultigoalUnicycleVectorEnv(**kwargs)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (
            {"state": np.zeros((3, 2))},
            'Expected `options["state"]` to be one (x, y, theta) per robot reset, of shape (2, 3)',
        ),
        (
            {"state": [[2.0, 0.0, 0.0], [1.0, math.inf, 0.0]]},
            'Expected `options["state"]` to be finite, actually: [[2.0, 0.0, 0.0], [1.0, inf, 0.0]]',
        ),
        (
            {"state": np.array([[2.0, 0.0, 0.0], [0.5, 0.6, 0.0]])},
            'Expected `options["state"]` outside every safety disk, actually: robot 1 at [0.5, 0.6, 0.0] '
            "is inside that of obstacle 0 (rho = 0.5), at distance 0.1 of its centre",
        ),
        (
            {"state": np.array([[0.5, 0.6, 0.0]]), "reset_mask": np.array([False, True])},
            'Expected `options["state"]` outside every safety disk, actually: robot 1 at [0.5, 0.6, 0.0]',
        ),
        ({"reset_mask": [1, 0]}, "Expected `reset_mask` to be a bool array of shape (2,), actually: [1, 0]"),
        ({"start": 1}, "Unknown reset option(s) ['start']; known options: ['state', 'reset_mask']"),
        ("state", "Expected `options` to be a dict or None, actually: 'state'"),
    ],
)
def test_bad_reset_options(options, message):
    vec = MultigoalUnicycleVectorEnv(2)
    with pytest.raises(ValueError, match=re.escape(message)):
        vec.reset(seed=0, options=options)


@pytest.mark.parametrize(
    "options",
    [
        {"start": 1},
        {"reset_mask": np.array([True, False, True])},
        {"state": np.zeros((3, 2))},
        {"state": np.array([[2.0, 0.0, 0.0], [0.5, 0.6, 0.0]])},  # inside a disk: found after the draw
    ],
)
def test_bad_reset_options_leave_every_robot_unchanged(options):
    vec = MultigoalUnicycleVectorEnv(2, scenario="paper", disturbance=UniformDisturbance(0.1, 0.1))
    vec.reset(seed=0)
    vec.step(np.full((2, 2), 0.5))
    states, steps, layouts = vec.states.copy(), vec.steps.copy(), vec.layouts
    outputs = [value.copy() for value in vec.outputs]
    generator = vec.np_random.bit_generator.state
    with pytest.raises(ValueError):
        vec.reset(options=options)
    np.testing.assert_array_equal(vec.states, states)
    np.testing.assert_array_equal(vec.steps, steps)
    assert vec.layouts is layouts
    for before, after in zip(outputs, vec.outputs):
        np.testing.assert_array_equal(before, after)
    if "state" not in options or options["state"].shape != (2, 3):  # rejected before any draw
        assert vec.np_random.bit_generator.state == generator


def test_step_and_outputs_before_reset_need_a_reset():
    vec = MultigoalUnicycleVectorEnv(2)
    with pytest.raises(gym.error.ResetNeeded, match=re.escape("Call reset() before step()")):
        vec.step(np.zeros((2, 2)))
    with pytest.raises(gym.error.ResetNeeded, match=re.escape("Call reset() before reading the outputs")):
        _ = vec.outputs


def test_parameters_are_the_single_envs():
    vec = MultigoalUnicycleVectorEnv(2, n_observed_obstacles=5, observation_range=7.0, dt=0.1)
    single = multigoal_env.MultigoalUnicycleEnv(n_observed_obstacles=5, observation_range=7.0, dt=0.1)
    assert vec.config == single.config
    assert (vec.n_observed_obstacles, vec.observation_range, vec.dt) == (5, 7.0, 0.1)
    assert vec.single_observation_space == single.observation_space
    assert vec.single_action_space == single.action_space
    assert not hasattr(vec, "single_env")


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_worst_case_disturbance_agrees_robot_by_robot(env_id):
    n, seed, model = 4, 11, WorstCaseDisturbance(speed=0.3, turn_rate=1.0)
    vec = gym.make_vec(env_id, num_envs=n, disturbance=model, autoreset_mode=AutoresetMode.DISABLED)
    singles = [gym.make(env_id, disturbance=model).unwrapped for _ in range(n)]
    vec.reset(seed=seed)
    for i, env in enumerate(singles):
        env.reset(seed=seed + i)
    actions = np.random.default_rng(3).uniform(-1, 1, (40, n, 2))
    for k in range(40):
        vec.step(actions[k])
        for i, env in enumerate(singles):
            env.step(actions[k, i])
    for i, env in enumerate(singles):
        np.testing.assert_allclose(vec.states[i], env.state, atol=1e-9)


def test_info_masks_and_reward_terms():
    vec = gym.make_vec("MultigoalUnicycle-v0", num_envs=4)
    vec.reset(seed=0)
    _, rewards, _, _, info = vec.step(np.zeros((4, 2)))
    for key in SINGLE_KEYS:
        assert info[key].shape == (4,) and info["_" + key].all()
    total = sum(info["reward_terms"].values())
    np.testing.assert_allclose(total, rewards)
    np.testing.assert_allclose(info["reward_terms"]["time"], -0.05)
    assert math.isclose(float(info["time"][0]), 0.05)


def test_a_validated_step_is_the_step_of_the_read_actions():
    # What a shield hands down after reading (and certifying) the actions: the same step.
    twins = [MultigoalUnicycleVectorEnv(6, scenario="clutter") for _ in range(2)]
    for vec in twins:
        vec.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(40):
        raw = rng.uniform(-2.0, 2.0, (6, 2)).astype(np.float32)  # some beyond the box
        read = twins[1].read_actions(raw).astype(np.float32)
        plain, fast = twins[0].step(raw), twins[1].step(read, validated=True)
        for a, b in zip(plain[:4], fast[:4], strict=True):
            np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(twins[0].states, twins[1].states)
        np.testing.assert_array_equal(plain[4]["episode_safety"]["cost"], fast[4]["episode_safety"]["cost"])


def test_what_the_shields_read_is_read_only():
    # The state, the layouts, the step counts and the outputs are views the caller cannot write
    # through: a state written behind the env's back left outputs (and a shield's shortcut on a
    # large clearance) of another state, and one full-speed step was certified into the disk.
    env = MultigoalUnicycleVectorEnv(3, scenario="clutter")
    env.reset(seed=0)
    before = env.states.copy()
    for array in (
        env.states,
        env.steps,
        env.layouts.goals,
        env.layouts.centers,
        env.layouts.safety_distances,
        env.layouts.release_distances,
        *env.outputs,
    ):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 0.0
    with pytest.raises(AttributeError, match=re.escape("put robots somewhere with reset(options=")):
        env.states = np.zeros((3, 3))
    # The views follow the env: after a step (and over new obstacle slots) they are current.
    env.step(np.ones((3, 2)))
    assert not np.array_equal(env.states, before)
    np.testing.assert_array_equal(env.steps, [1, 1, 1])
    np.testing.assert_array_equal(env.outputs.clearance, env._outputs.clearance)
    env.reset(seed=5)
    np.testing.assert_array_equal(env.layouts.centers, env._layouts.centers)
