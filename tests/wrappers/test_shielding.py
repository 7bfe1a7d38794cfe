"""What every shield refuses to wrap: a layer between it and the base environment that it cannot
see through (one that changes, repeats or skips the step, or steps unseen), for the four shields;
and the layers it sees through, which ``gymnasium.make`` and users put there."""

import re

import gymnasium as gym
import numpy as np
import pytest

import multigoal_env  # noqa: F401  (registers the ids)
from benchmarks.cells import CBF_SETTINGS
from wrappers import CBFSafetyFilter, SupervisorWrapper, VectorCBFSafetyFilter, VectorSupervisorWrapper

SINGLE = {
    "SupervisorWrapper": SupervisorWrapper,
    "CBFSafetyFilter": lambda env: CBFSafetyFilter(env, **CBF_SETTINGS),
}
VECTOR = {
    "VectorSupervisorWrapper": VectorSupervisorWrapper,
    "VectorCBFSafetyFilter": lambda env: VectorCBFSafetyFilter(env, **CBF_SETTINGS),
}


class _StepsTwice(gym.Wrapper):
    def step(self, action):
        self.env.step(action)
        return self.env.step(action)


class _NegatesTheAction(gym.Wrapper):
    def step(self, action):
        return self.env.step(-np.asarray(action))


class _StepsInReset(gym.Wrapper):
    def reset(self, **kwargs):
        self.env.reset(**kwargs)
        self.env.step(np.array([1.0, 0.0], dtype=np.float32))
        return self.env.reset(**kwargs)


class _ObservesOnly(gym.ObservationWrapper):
    def observation(self, observation):
        return observation


class _RewardsOnly(gym.RewardWrapper):
    def reward(self, reward):
        return 2.0 * reward


class _VectorStepsTwice(gym.vector.VectorWrapper):
    def step(self, actions):
        self.env.step(actions)
        return self.env.step(actions)


def _make():
    return gym.make("MultigoalUnicycle-v0")


def _monitored():
    from stable_baselines3.common.monitor import Monitor  # what make_vec_env puts under the shield

    return Monitor(_make())


UNSEEN = {
    "RepeatAction": (lambda: gym.wrappers.RepeatAction(_make(), 4), "RepeatAction.step"),
    "MaxAndSkipObservation": (
        lambda: gym.wrappers.MaxAndSkipObservation(_make(), 2),
        "MaxAndSkipObservation.step",
    ),
    "Autoreset": (lambda: gym.wrappers.Autoreset(_make()), "Autoreset.step"),
    "a wrapper stepping twice": (lambda: _StepsTwice(_make()), "_StepsTwice.step"),
    "a wrapper negating the action": (lambda: _NegatesTheAction(_make()), "_NegatesTheAction.step"),
    "a wrapper stepping in reset": (lambda: _StepsInReset(_make()), "_StepsInReset.reset"),
    "under a seen layer": (lambda: gym.wrappers.TimeLimit(_StepsTwice(_make()), 50), "_StepsTwice.step"),
}


@pytest.mark.parametrize("shield", SINGLE)
@pytest.mark.parametrize("case", UNSEEN)
def test_a_layer_with_a_step_or_reset_of_its_own_is_refused_naming_it(shield, case):
    make, owner = UNSEEN[case]
    layer = owner.split(".")[0]
    message = f"{shield} must see every step its environment takes, but {layer} has a"
    with pytest.raises(TypeError, match=re.escape(message)) as error:
        SINGLE[shield](make())
    assert f"({owner})" in str(error.value)
    assert f"e.g. {layer}({shield}(env), ...)" in str(error.value)


SEEN = {
    "gymnasium.make's own": _make,
    "TimeLimit": lambda: gym.wrappers.TimeLimit(_make(), 50),
    "RecordEpisodeStatistics": lambda: gym.wrappers.RecordEpisodeStatistics(_make()),
    "NormalizeReward": lambda: gym.wrappers.NormalizeReward(_make()),
    "NormalizeObservation": lambda: gym.wrappers.NormalizeObservation(_make()),
    "FrameStackObservation": lambda: gym.wrappers.FrameStackObservation(_make(), 2),
    "TimeAwareObservation": lambda: gym.wrappers.TimeAwareObservation(_make()),
    "an observation wrapper": lambda: _ObservesOnly(_make()),
    "a reward wrapper": lambda: _RewardsOnly(_make()),
    "SB3's Monitor": lambda: _monitored(),
}


@pytest.mark.parametrize("shield", SINGLE)
@pytest.mark.parametrize("case", SEEN)
def test_layers_that_hand_the_action_down_once_unchanged_are_seen_through(shield, case):
    env = SINGLE[shield](SEEN[case]())
    env.reset(seed=0)
    env.step(np.array([1.0, 0.0], dtype=np.float32))
    assert env.unwrapped.time == pytest.approx(env.unwrapped.dt)  # one step, seen by the shield


@pytest.mark.parametrize("shield", SINGLE)
def test_the_refused_layer_is_fine_outside_the_shield(shield):
    env = gym.wrappers.RepeatAction(SINGLE[shield](_make()), 2)
    env.reset(seed=0)
    env.step(np.array([1.0, 0.0], dtype=np.float32))


@pytest.mark.parametrize("shield", VECTOR)
def test_a_vector_layer_with_a_step_of_its_own_is_refused(shield):
    inner = _VectorStepsTwice(gym.make_vec("MultigoalUnicycle-v0", num_envs=2))
    with pytest.raises(TypeError, match=re.escape("_VectorStepsTwice has a step() of its own")):
        VECTOR[shield](inner)


@pytest.mark.parametrize("shield", VECTOR)
@pytest.mark.parametrize(
    "layer",
    [gym.wrappers.vector.RecordEpisodeStatistics, gym.wrappers.vector.NormalizeReward],
    ids=["RecordEpisodeStatistics", "NormalizeReward"],
)
def test_vector_layers_that_hand_the_actions_down_once_are_seen_through(shield, layer):
    env = VECTOR[shield](layer(gym.make_vec("MultigoalUnicycle-v0", num_envs=2)))
    env.reset(seed=0)
    env.step(np.ones((2, 2), dtype=np.float32))
    np.testing.assert_array_equal(env.unwrapped.steps, [1, 1])


class _StepsInObservation(gym.ObservationWrapper):
    """Seen through at construction (its step is ObservationWrapper's), but its hook steps."""

    def observation(self, observation):
        if self.env.unwrapped.steps:  # not in reset: the env must have been reset to step
            self.env.unwrapped.step(np.array([1.0, 0.0], dtype=np.float32))
        return observation


class _VectorStepsInObservations(gym.vector.VectorObservationWrapper):
    def observations(self, observations):
        if self.env.unwrapped.steps.any():
            self.env.unwrapped.step(np.ones((self.num_envs, 2), dtype=np.float32))
        return observations


@pytest.mark.parametrize("shield", SINGLE)
def test_a_hook_that_steps_the_env_unseen_stops_the_run_at_that_step(shield):
    env = SINGLE[shield](_StepsInObservation(_make()))
    env.reset(seed=0)
    message = f"{shield} stepped its environment once, but its step count went from 0 to 2"
    with pytest.raises(RuntimeError, match=re.escape(message)):
        env.step(np.array([1.0, 0.0], dtype=np.float32))


@pytest.mark.parametrize("shield", VECTOR)
def test_a_vector_hook_that_steps_the_env_unseen_stops_the_run_at_that_step(shield):
    env = VECTOR[shield](_VectorStepsInObservations(gym.make_vec("MultigoalUnicycle-v0", num_envs=2)))
    env.reset(seed=0)
    with pytest.raises(RuntimeError, match=re.escape("its step count went from 0 to 2 (robot 0)")):
        env.step(np.ones((2, 2), dtype=np.float32))


@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
@pytest.mark.parametrize("shield", VECTOR)
def test_restarts_are_not_hidden_steps(shield, mode):
    # A layer in between (the guard runs), short episodes: robots restart with a step count of 0.
    inner = gym.wrappers.vector.RecordEpisodeStatistics(
        gym.make_vec("MultigoalUnicycle-v0", num_envs=4, max_episode_steps=3, autoreset_mode=mode)
    )
    env = VECTOR[shield](inner)
    env.reset(seed=0)
    for _ in range(10):
        env.step(np.zeros((4, 2), dtype=np.float32))
