"""PPO-Lagrangian: the multiplier's Adam step, the reward transform, and the update in training."""

import math
import re

import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import DummyVecEnv

from agents.lagrangian import LagrangeMultiplier, LagrangeMultiplierCallback, LagrangianReward


def test_the_first_adam_step_moves_lambda_by_the_learning_rate_whatever_the_cost_scale():
    for measured in (0.5, 500.0):
        multiplier = LagrangeMultiplier(cost_limit=0.05, learning_rate=0.1)
        # Adam's first step is η · g / |g| (bias-corrected moments): η, up, for cost above the limit.
        assert multiplier.update([measured, measured]) == pytest.approx(0.1, rel=1e-6)


def test_lambda_rises_above_the_limit_falls_below_it_and_stays_non_negative():
    multiplier = LagrangeMultiplier(cost_limit=1.0, learning_rate=0.2)
    for _ in range(5):
        multiplier.update([3.0])
    high = multiplier.value
    assert high == pytest.approx(1.0, rel=1e-6)  # five steps of η against a constant gradient
    assert multiplier.update([]) == high  # no episode ended: no update
    for _ in range(50):
        multiplier.update([0.0])
    assert multiplier.value == 0.0  # projected on λ >= 0
    # Adam's momentum carries λ a little further up before it turns, then down to 0.
    assert len(multiplier.history) == 56 and high < max(multiplier.history) < high + 5 * 0.2


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"cost_limit": -1.0}, "Expected `cost_limit` to be finite and non-negative, actually: -1.0"),
        (
            {"learning_rate": math.nan},
            "Expected `learning_rate` to be finite and non-negative, actually: nan",
        ),
        ({"learning_rate": 0.0}, "Expected `learning_rate` to be positive, actually: 0.0"),
        ({"value": True}, "Expected `value` to be a number, actually: True"),
    ],
)
def test_multiplier_validation(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        LagrangeMultiplier(**kwargs)


def test_rewards_are_penalised_by_lambda_times_the_cost_and_episode_costs_are_kept(scripted):
    multiplier = LagrangeMultiplier(value=3.0)
    env = LagrangianReward(DummyVecEnv([scripted, scripted]), multiplier)
    env.reset()
    rewards = [env.step(np.zeros((2, 2), np.float32))[1] for _ in range(4)]
    # Per step: reward 1, cost (0, 1, 1, 0): (1 - 3 c) / (1 + 3).
    np.testing.assert_allclose(np.array(rewards)[:, 0], [0.25, -0.5, -0.5, 0.25])
    assert env.take_finished_costs() == [2.0, 2.0] and env.take_finished_costs() == []


def test_a_missing_cost_is_an_error_not_a_zero(scripted):
    class NoCost(scripted):
        def step(self, action):
            obs, reward, terminated, truncated, info = super().step(action)
            del info["cost"]
            return obs, reward, terminated, truncated, info

    env = LagrangianReward(DummyVecEnv([NoCost]), LagrangeMultiplier())
    env.reset()
    with pytest.raises(ValueError, match=re.escape("LagrangianReward needs `info['cost']`")):
        env.step(np.zeros((1, 2), np.float32))


def test_the_callback_updates_lambda_every_rollout_and_logs_it(scripted, tmp_path):
    multiplier = LagrangeMultiplier(cost_limit=0.5, learning_rate=0.1)
    env = LagrangianReward(DummyVecEnv([scripted]), multiplier)
    model = PPO("MlpPolicy", env, n_steps=16, batch_size=16, n_epochs=1, seed=0, device="cpu")
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(total_timesteps=64, callback=LagrangeMultiplierCallback(env))
    # Four rollouts of four episodes, each of cost 2 > 0.5: λ rose by about η each time.
    assert multiplier.history == pytest.approx([0.1, 0.2, 0.3, 0.4], rel=1e-5)
    log = (tmp_path / "progress.csv").read_text().splitlines()
    header = log[0].split(",")
    rows = [dict(zip(header, line.split(","))) for line in log[1:]]
    assert [float(r["lagrangian/lambda"]) for r in rows] == pytest.approx([0.1, 0.2, 0.3, 0.4], rel=1e-5)
    assert {float(r["lagrangian/episode_cost"]) for r in rows} == {2.0}
