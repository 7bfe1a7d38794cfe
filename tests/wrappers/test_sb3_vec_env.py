"""The SB3 VecEnv adapter over the native vector environment."""

import re

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecMonitor

from multigoal_env import MultigoalUnicycleVectorEnv
from wrappers import SB3VecEnv, VectorSupervisorWrapper


def make(n=4, **kwargs):
    return MultigoalUnicycleVectorEnv(n, autoreset_mode=AutoresetMode.SAME_STEP, **kwargs)


def test_refuses_the_disabled_autoreset():
    with pytest.raises(
        ValueError,
        match=re.escape(
            "Expected a vector environment with autoreset_mode=AutoresetMode.SAME_STEP or NEXT_STEP"
        ),
    ):
        SB3VecEnv(MultigoalUnicycleVectorEnv(2, autoreset_mode=AutoresetMode.DISABLED))


@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP])
def test_both_autoreset_modes_give_sb3_its_same_step_semantics(mode):
    adapter = SB3VecEnv(MultigoalUnicycleVectorEnv(2, autoreset_mode=mode, max_episode_steps=3))
    adapter.reset()
    for _ in range(2):
        adapter.step(np.zeros((2, 2)))
    obs, _, dones, infos = adapter.step(np.zeros((2, 2)))
    assert dones.all()
    for i, info in enumerate(infos):
        assert info["TimeLimit.truncated"] is True and info["time"] == pytest.approx(0.15)
        assert not np.allclose(info["terminal_observation"], obs[i])  # obs is the next episode's
    obs2, _, dones, _ = adapter.step(np.zeros((2, 2)))
    assert not dones.any() and adapter.env.steps.tolist() == [1, 1]  # the new episodes moved


def test_ppo_trains_on_gymnasiums_default_vector_env():
    env = VecMonitor(SB3VecEnv(gym.make_vec("MultigoalUnicycle-v0", num_envs=8, max_episode_steps=40)))
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=128, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=1024)
    assert model.num_timesteps >= 1024 and len(model.ep_info_buffer) > 0


def test_seed_then_reset_matches_single_envs():
    adapter = SB3VecEnv(make(3))
    adapter.seed(9)
    obs = adapter.reset()
    for i in range(3):
        single, _ = gym.make("MultigoalUnicycle-v0").reset(seed=9 + i)
        np.testing.assert_allclose(obs[i], single, atol=1e-5)  # float32 trig in the batch
    assert "y1" in adapter.reset_infos[0]


def test_terminal_observation_and_time_limit_flag():
    adapter = SB3VecEnv(make(2, max_episode_steps=3))
    adapter.reset()
    for _ in range(2):
        _, _, dones, _ = adapter.step(np.zeros((2, 2)))
        assert not dones.any()
    obs, rewards, dones, infos = adapter.step(np.zeros((2, 2)))
    assert dones.all() and rewards.dtype == np.float32
    for i, info in enumerate(infos):
        assert info["TimeLimit.truncated"] is True
        assert info["time"] == pytest.approx(0.15)  # the ending step's own info
        assert not np.allclose(info["terminal_observation"], obs[i])


def test_goal_reached_is_not_a_truncation():
    adapter = SB3VecEnv(make(1))
    adapter.env.reset(seed=0, options={"state": np.array([[0.06, 0.0, np.pi]])})
    _, _, dones, infos = adapter.step(np.array([[0.2, 0.0]]))
    assert dones[0] and infos[0]["TimeLimit.truncated"] is False and infos[0]["is_success"]


def test_ppo_trains_on_the_supervised_native_batch():
    env = VecMonitor(
        SB3VecEnv(VectorSupervisorWrapper(make(8), override_penalty=0.2)), info_keywords=("is_success",)
    )
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=128, n_epochs=2, seed=0, device="cpu")
    model.learn(total_timesteps=1024)
    assert model.num_timesteps >= 1024
