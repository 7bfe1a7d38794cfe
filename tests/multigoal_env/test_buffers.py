"""Recycled output arrays: handed out again only when no one else can see them."""

import pickle

import cloudpickle
import gymnasium as gym
import numpy as np
import pytest

import multigoal_env  # noqa: F401  (registers the ids)
from multigoal_env import buffers
from multigoal_env.buffers import RecycledArray
from multigoal_env.observation import ObservationSpec, encode_batch


def test_an_array_no_one_holds_is_handed_out_again():
    holder = RecycledArray(np.float32)
    first = holder.take((3, 4))
    address = first.__array_interface__["data"][0]
    del first
    again = holder.take((3, 4))
    assert again.__array_interface__["data"][0] == address
    assert again.dtype == np.float32 and again.shape == (3, 4) and again.flags.c_contiguous


@pytest.mark.parametrize(
    ("keep", "read"),
    [
        (lambda a: a, None),
        (lambda a: a.T, None),
        (lambda a: a[1:, ::2], None),
        (np.asarray, None),
        (memoryview, None),
        (lambda a: [a], lambda kept: kept[0]),
        (lambda a: {"obs": a[0]}, lambda kept: kept["obs"]),
    ],
    ids=["name", "transpose", "slice", "asarray", "memoryview", "list", "dict-of-row"],
)
def test_an_array_still_held_is_never_handed_out(keep, read):
    holder = RecycledArray(np.float64)
    array = holder.take((3, 4))
    array[:] = 7.0
    kept = keep(array)
    del array
    for _ in range(5):
        fresh = holder.take((3, 4))
        fresh[:] = -1.0
        del fresh
    assert np.all(np.asarray(kept if read is None else read(kept)) == 7.0)


def test_a_loop_that_holds_the_last_array_gets_the_one_before():
    holder = RecycledArray(np.float32)
    last = holder.take((2, 2))
    seen = set()
    for _ in range(6):
        new = holder.take((2, 2))
        assert not np.shares_memory(new, last)
        seen.add(new.__array_interface__["data"][0])
        last = new
    assert len(seen) <= 3  # two kept arrays alternate (a third only while the first is replaced)


def test_a_new_shape_gets_a_new_array():
    holder = RecycledArray(np.float32)
    assert holder.take((2, 3)).shape == (2, 3)
    assert holder.take((4, 3)).shape == (4, 3)


def _held_observations_stay_unchanged(env, steps=8):
    env.action_space.seed(1)
    obs, _ = env.reset(seed=3)
    kept = [(obs, obs.copy())]
    for _ in range(steps):
        obs, *_ = env.step(env.action_space.sample())
        kept.append((obs, obs.copy()))
    return all(np.array_equal(held, copy) for held, copy in kept)


def test_the_vector_env_never_writes_into_an_observation_a_caller_holds():
    env = gym.make_vec("MultigoalUnicycle-v0", num_envs=16)
    assert _held_observations_stay_unchanged(env)


def test_a_dropped_observation_is_filled_again():
    env = gym.make_vec("MultigoalUnicycle-v0", num_envs=16)
    env.action_space.seed(1)
    env.reset(seed=3)
    addresses = set()
    for _ in range(6):
        obs, *_ = env.step(env.action_space.sample())
        addresses.add(obs.__array_interface__["data"][0])
        del obs
    assert len(addresses) <= 2


def test_the_held_observation_test_catches_a_holder_that_ignores_references(monkeypatch):
    # A mutant that counts one reference too many as its own hands out arrays a caller holds.
    monkeypatch.setattr(buffers, "_OWN_REFERENCES", 4)
    env = gym.make_vec("MultigoalUnicycle-v0", num_envs=16)
    assert not _held_observations_stay_unchanged(env)


def test_recycled_observations_equal_fresh_ones():
    recycled = gym.make_vec("MultigoalUnicycle-v0", num_envs=16)
    fresh = gym.make_vec("MultigoalUnicycle-v0", num_envs=16)
    fresh.unwrapped._observation_rows = type("Fresh", (), {"take": lambda self, s: np.empty(s, np.float32)})()
    for env in (recycled, fresh):
        env.action_space.seed(5)
    a, _ = recycled.reset(seed=2)
    b, _ = fresh.reset(seed=2)
    np.testing.assert_array_equal(a, b)
    for _ in range(20):
        action = recycled.action_space.sample()
        fresh.action_space.sample()
        a, *_ = recycled.step(action)
        b, *_ = fresh.step(action)
        np.testing.assert_array_equal(a, b)
        a[:] = np.nan  # a caller that scribbles on an observation and drops it: rewritten in full
        del a


def test_encode_batch_refuses_an_out_of_the_wrong_layout():
    spec = ObservationSpec()
    states = np.zeros((4, 3))
    env = gym.make_vec("MultigoalUnicycle-v0", num_envs=4)
    env.reset(seed=0)
    base = env.unwrapped
    for out in (
        np.empty((4, spec.size), np.float32),
        np.empty((spec.size, 4)),
        np.empty((4, spec.size), np.float32).T,
    ):
        with pytest.raises(
            ValueError, match=r"Expected `out` to be a C-ordered float32 array of shape \(26, 4\)"
        ):
            encode_batch(states, base.layouts, base._distances, base.outputs, spec, out)


@pytest.mark.parametrize("dumps", [pickle.dumps, cloudpickle.dumps], ids=["pickle", "cloudpickle"])
def test_a_pickled_env_hands_out_no_observation_twice(dumps):
    # Unpickled, a kept array would not own its memory: the views handed out would refer to the
    # pickle's buffer, and a held observation would be written over (every one the same array).
    env = pickle.loads(dumps(_stepped(gym.make_vec("MultigoalUnicycle-v0", num_envs=4))))
    held = [env.step(env.action_space.sample())[0] for _ in range(4)]
    assert not any(np.shares_memory(a, b) for i, a in enumerate(held) for b in held[i + 1 :])


def test_an_array_that_does_not_own_its_memory_is_not_handed_out_again():
    holder = RecycledArray(np.float32)
    holder._pool = [np.frombuffer(bytearray(24), dtype=np.float32).reshape(2, 3)]
    held = holder.take((2, 3)).T
    assert not np.shares_memory(holder.take((2, 3)), held)


def _stepped(env):
    env.action_space.seed(0)
    env.reset(seed=0)
    for _ in range(3):
        env.step(env.action_space.sample())
    return env
