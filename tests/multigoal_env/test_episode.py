"""What the two environments share: reset options, the start check, info, reset-needed."""

import math
import re

import gymnasium as gym
import numpy as np
import pytest

from multigoal_env import MultigoalUnicycleEnv, MultigoalUnicycleVectorEnv
from multigoal_env.disturbance import Disturbance
from multigoal_env.episode import (
    EPISODE_SAFETY_KEYS,
    INFO_KEYS,
    RESET_OPTIONS,
    VECTOR_RESET_OPTIONS,
    batch_episode_info,
    check_starts,
    episode_info,
    read_reset_options,
    reset_needed,
)
from multigoal_env.outputs import batch_outputs, outputs_at
from multigoal_env.scenario import LayoutBatch, paper_scenario
from multigoal_env.task import Task

PAPER = paper_scenario()


def test_reset_options_of_each_env():
    assert RESET_OPTIONS == ("state",) and VECTOR_RESET_OPTIONS == ("state", "reset_mask")
    single = read_reset_options({"state": (1, 2, 3)})
    np.testing.assert_array_equal(single.state, [1.0, 2.0, 3.0])
    assert single.rows is None
    assert read_reset_options(None).state is None
    assert read_reset_options({"state": None}).state is None
    vector = read_reset_options({"reset_mask": np.array([True, False, True])}, num_envs=3)
    np.testing.assert_array_equal(vector.rows, [0, 2])
    assert vector.state is None
    vector = read_reset_options(
        {"state": np.zeros((2, 3)), "reset_mask": np.array([False, True, True])}, num_envs=3
    )
    assert vector.state.shape == (2, 3)
    np.testing.assert_array_equal(read_reset_options({}, num_envs=2).rows, [0, 1])


def test_a_given_state_is_copied():
    given = np.array([1.0, 2.0, 3.0])
    read = read_reset_options({"state": given})
    given[0] = 9.0
    assert read.state[0] == 1.0


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ([("state", 1)], "Expected `options` to be a dict or None, actually: [('state', 1)]"),
        ({"start": 1}, "Unknown reset option(s) ['start']; known options: ['state']"),
        (
            {"state": (1.0, 2.0)},
            'Expected `options["state"]` to be (x, y, theta), of shape (3,), actually: (1.0, 2.0)',
        ),
        (
            {"state": "abc"},
            "Expected `options[\"state\"]` to be (x, y, theta), of shape (3,), actually: 'abc'",
        ),
        (
            {"state": (1.0, math.inf, 0.0)},
            'Expected `options["state"]` to be finite, actually: (1.0, inf, 0.0)',
        ),
        (  # an int no float holds: the same error, not NumPy's OverflowError
            {"state": (10**400, 0.0, 0.0)},
            'Expected `options["state"]` to be (x, y, theta), of shape (3,), actually: (1000',
        ),
        (
            {"state": (True, True, False)},
            'Expected `options["state"]` to be (x, y, theta), of shape (3,), actually: (True, True, False)',
        ),
    ],
)
def test_single_reset_option_messages(options, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        read_reset_options(options)
    with pytest.raises(ValueError, match=re.escape(message)):
        MultigoalUnicycleEnv().reset(options=options)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ([("state", 1)], "Expected `options` to be a dict or None, actually: [('state', 1)]"),
        ({"start": 1}, "Unknown reset option(s) ['start']; known options: ['state', 'reset_mask']"),
        (
            {"state": [(1.0, 2.0)]},
            'Expected `options["state"]` to be one (x, y, theta) per robot reset, of shape (2, 3), '
            "actually: [(1.0, 2.0)]",
        ),
        (
            {"state": [(2.0, 0.0, 0.0), (1.0, math.nan, 0.0)]},
            'Expected `options["state"]` to be finite, actually: [(2.0, 0.0, 0.0), (1.0, nan, 0.0)]',
        ),
        ({"reset_mask": [1, 0]}, "Expected `reset_mask` to be a bool array of shape (2,), actually: [1, 0]"),
        ({"reset_mask": np.ones(3, dtype=bool)}, "Expected `reset_mask` to be a bool array of shape (2,)"),
    ],
)
def test_vector_reset_option_messages(options, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        read_reset_options(options, num_envs=2)
    with pytest.raises(ValueError, match=re.escape(message)):
        MultigoalUnicycleVectorEnv(2).reset(options=options)


def test_check_starts_names_the_robot_and_the_obstacle():
    states = np.array([[2.0, 0.0, 0.0], [0.5, 0.7, 1.0]])
    layouts = LayoutBatch.from_scenarios([PAPER]).tile(2)
    distances = np.hypot(states[:, :1] - 0.5, states[:, 1:2] - 0.5)
    check_starts(states[:1], distances[:1], layouts.safety_distances[:1])  # outside: no error
    message = (
        'Expected `options["state"]` outside every safety disk, actually: robot 7 at [0.5, 0.7, 1.0] is '
        "inside that of obstacle 0 (rho = 0.5), at distance 0.2 of its centre"
    )
    with pytest.raises(ValueError, match=re.escape(message)):
        check_starts(states, distances, layouts.safety_distances, robots=np.array([3, 7]))
    with pytest.raises(ValueError, match=re.escape("actually: [0.5, 0.7, 1.0] is inside that of obstacle 0")):
        check_starts(states[1:], distances[1:], PAPER.safety_distances)


def test_a_start_on_the_safety_circle_is_accepted():
    # |p - c| = ρ is not a violation (X2 is open, the violation strict): both envs accept it.
    MultigoalUnicycleEnv().reset(options={"state": (1.0, 0.5, 0.0)})
    MultigoalUnicycleVectorEnv(1).reset(options={"state": [(1.0, 0.5, 0.0)]})


def test_info_of_one_robot_and_of_a_batch():
    task = Task()
    one = episode_info(
        outputs_at(2.0, 0.0, PAPER.goal, PAPER.rows),
        task,
        steps=5,
        dt=0.05,
        episode_cost=1.0,
        violating_steps=1,
    )
    assert tuple(one) == INFO_KEYS
    assert (one["y1"], one["episode_cost"], one["time"], one["is_success"]) == (2.0, 1.0, 0.25, False)
    assert one["episode_safety"] == {
        "length": 5,
        "cost": 1.0,
        "violating_steps": 1,
        "violated": True,
        "success": False,
    }
    assert tuple(one["episode_safety"]) == EPISODE_SAFETY_KEYS
    outputs = batch_outputs(np.array([[2.0, 0.0], [0.01, 0.0]]), LayoutBatch.from_scenarios([PAPER]))
    cost, mask = np.zeros(2), np.ones(2, dtype=bool)
    steps, violating = np.array([2, 4]), np.array([0, 0])
    batch = batch_episode_info(
        outputs, task, steps=steps, dt=0.05, episode_cost=cost, violating_steps=violating, mask=mask
    )
    assert set(batch) == set(INFO_KEYS) | {"_" + key for key in INFO_KEYS}
    np.testing.assert_array_equal(batch["is_success"], [False, True])
    np.testing.assert_allclose(batch["time"], [0.1, 0.2])
    totals = batch["episode_safety"]
    assert set(totals) == set(EPISODE_SAFETY_KEYS) | {"_" + key for key in EPISODE_SAFETY_KEYS}
    np.testing.assert_array_equal(totals["success"], [False, True])
    np.testing.assert_array_equal(totals["violated"], [False, False])
    np.testing.assert_array_equal(totals["length"], [2, 4])
    # copies: nothing done to info reaches the environment's running totals
    assert batch["y1"] is not outputs.y1 and batch["episode_cost"] is not cost
    assert totals["length"] is not steps and totals["violating_steps"] is not violating
    assert all(batch["_" + key] is mask for key in INFO_KEYS)
    assert all(totals["_" + key] is mask for key in EPISODE_SAFETY_KEYS)


def test_both_envs_need_a_reset_first():
    assert isinstance(reset_needed("step()"), gym.error.ResetNeeded)
    for env, action in (
        (MultigoalUnicycleEnv(), np.zeros(2)),
        (MultigoalUnicycleVectorEnv(2), np.zeros((2, 2))),
    ):
        with pytest.raises(gym.error.ResetNeeded, match=re.escape("Call reset() before step()")):
            env.step(action)
        with pytest.raises(gym.error.ResetNeeded, match=re.escape("Call reset() before reading the outputs")):
            _ = env.outputs


class RecordingDisturbance(Disturbance):
    """No disturbance; keeps what the environment handed to draw()."""

    def draw(self, rng, episode, n=None, *, context=None):
        self.seen.append((n, context))
        return np.zeros(2) if n is None else np.zeros((n, 2))


def test_both_envs_pass_the_disturbance_context():
    model = RecordingDisturbance()
    object.__setattr__(model, "seen", [])
    env = MultigoalUnicycleEnv(disturbance=model, max_speed=2.0)
    env.reset(seed=0, options={"state": (2.0, 1.0, 0.5)})
    env.step(np.array([0.5, 0.0]))
    n, context = model.seen[-1]
    assert n is None
    np.testing.assert_array_equal(context.states, [2.0, 1.0, 0.5])
    assert (context.v, context.omega, context.dt) == (1.0, 0.0, 0.05)
    np.testing.assert_array_equal(context.centers, PAPER.centers)
    np.testing.assert_array_equal(context.safety_distances, PAPER.safety_distances)
    vec = MultigoalUnicycleVectorEnv(3, scenario="clutter", disturbance=model, max_speed=2.0)
    vec.reset(seed=0)
    states = vec.states.copy()
    vec.step(np.full((3, 2), 0.5))
    n, context = model.seen[-1]
    assert n == 3
    np.testing.assert_array_equal(context.v, [1.0, 1.0, 1.0])
    assert context.centers.shape[:1] == (3,) and context.safety_distances.shape[0] == 3
    assert context.states.shape == states.shape == (3, 3)


def test_a_vector_info_cannot_be_written_into_the_env():
    """Every array of a vector ``info`` is read-only or the caller's own: twin environments, one
    whose every writable ``info`` array is overwritten by the caller, step alike."""
    from gymnasium.vector import AutoresetMode

    envs = [
        MultigoalUnicycleVectorEnv(3, max_episode_steps=7, autoreset_mode=AutoresetMode.SAME_STEP)
        for _ in range(2)
    ]
    results = [env.reset(seed=4) for env in envs]

    def scribble(info):
        written = 0
        for key, value in info.items():
            if isinstance(value, dict):
                written += scribble(value)
            elif isinstance(value, np.ndarray) and not key.startswith("_"):
                if value.flags.writeable:
                    value[...] = ~value if value.dtype == bool else 1
                    written += 1
                else:
                    with pytest.raises(ValueError, match="read-only"):
                        value[...] = 0
        return written

    actions = np.tile([0.8, 0.4], (3, 1))
    final_written = 0
    for _ in range(10):
        final_written += scribble(results[1][-1].get("final_info", {}))  # copies: the caller's own
        scribble(results[1][-1])
        results = [env.step(actions) for env in envs]
        np.testing.assert_array_equal(results[0][0], results[1][0])
        np.testing.assert_array_equal(results[0][1], results[1][1])
    info = results[0][-1]
    for key in ("y1", "y2", "clearance", "in_x2", "episode_cost"):
        assert not info[key].flags.writeable, key
    assert not any(v.flags.writeable for k, v in info["episode_safety"].items() if not k.startswith("_"))
    assert final_written > 0
