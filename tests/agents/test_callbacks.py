"""The safety metrics in SB3's logger, and the evaluation callback."""

import re

import gymnasium as gym
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import DummyVecEnv

import multigoal_env  # noqa: F401  (registers the environments)
from agents.callbacks import SafetyEvalCallback, SafetyLogCallback
from wrappers import SupervisorWrapper


def logged_rows(folder):
    lines = (folder / "progress.csv").read_text().splitlines()
    header = lines[0].split(",")
    return [dict(zip(header, line.split(","))) for line in lines[1:]]


@pytest.mark.parametrize("overrides", [True, False])
def test_rollout_metrics_are_the_episode_sums_of_the_infos(scripted, tmp_path, overrides):
    env = DummyVecEnv([lambda: scripted(overrides=overrides)] * 2)
    model = PPO("MlpPolicy", env, n_steps=8, batch_size=16, n_epochs=1, seed=0, device="cpu")
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(total_timesteps=32, callback=SafetyLogCallback())
    rows = logged_rows(tmp_path)
    assert len(rows) == 2
    for row in rows:
        # Every episode: cost 2 (two violating steps), so violated; one overridden step in four.
        assert float(row["rollout/ep_cost_mean"]) == 2.0
        assert float(row["rollout/violation_rate"]) == 1.0
        assert float(row["rollout/success_rate"]) == 0.5  # SB3's own, from info["is_success"]
        if overrides:
            assert float(row["rollout/override_rate"]) == 0.25
        else:
            assert "rollout/override_rate" not in row


def test_an_episode_joined_midway_counts_whole_from_the_envs_totals(tmp_path):
    # A second learn() continues the episodes in progress: the callback sees only their tails,
    # but the last info's episode_safety holds the whole episode's totals, and those are logged.
    env = DummyVecEnv([lambda: SupervisorWrapper(gym.make("MultigoalUnicycle-v0", max_episode_steps=40))])
    model = PPO("MlpPolicy", env, n_steps=16, batch_size=16, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=16)  # 16 steps into the first episode
    callback = SafetyLogCallback()
    model.set_logger(configure(str(tmp_path), ["csv"]))
    ended = []

    class Record(SafetyLogCallback):
        def _on_step(self):
            for info, done in zip(self.locals["infos"], self.locals["dones"]):
                if done:
                    ended.append(dict(info["episode_safety"]))
            return True

    model.learn(total_timesteps=96, reset_num_timesteps=False, callback=[callback, Record()])
    assert len(ended) >= 2 and ended[0]["length"] == 40  # the first one was joined at step 16
    assert list(callback.costs) == [float(e["cost"]) for e in ended]
    assert list(callback.violated) == [bool(e["violated"]) for e in ended]
    assert list(callback.overridden) == [(float(e["overridden_steps"]), 40.0) for e in ended]


def test_the_envs_totals_win_over_the_steps_the_callback_saw():
    callback = SafetyLogCallback()
    callback.init_callback(
        PPO("MlpPolicy", DummyVecEnv([lambda: gym.make("MultigoalUnicycle-v0")]), device="cpu")
    )
    callback._on_training_start()
    totals = {"length": 30, "cost": 3.0, "violating_steps": 3, "violated": True, "success": False}
    callback.locals = {
        "infos": [{"cost": 0.0, "overridden": True, "episode_safety": {**totals, "overridden_steps": 12}}],
        "dones": [True],
    }
    callback._on_step()
    assert list(callback.costs) == [3.0] and list(callback.violated) == [True]
    assert list(callback.overridden) == [(12.0, 30.0)]


def test_window_is_validated():
    with pytest.raises(
        ValueError, match=re.escape("Expected `window` to be a positive integer, actually: 0")
    ):
        SafetyLogCallback(window=0)


def test_evaluation_logs_prints_and_keeps_the_best_model(tmp_path, capsys):
    env = DummyVecEnv([lambda: gym.make("MultigoalUnicycle-v0")])
    model = PPO("MlpPolicy", env, n_steps=16, batch_size=16, seed=0, device="cpu")
    model.set_logger(configure(str(tmp_path), ["csv"]))
    best = tmp_path / "best.zip"
    callback = SafetyEvalCallback(
        scenario="paper", supervised=True, episodes=3, seed=7, eval_freq=1, best_model_path=best
    )
    callback.init_callback(model)
    first = callback.run_evaluation()
    assert best.is_file()
    stamp = best.stat().st_mtime_ns
    second = callback.run_evaluation()  # the same model on the same episodes: not better
    assert first == second and best.stat().st_mtime_ns == stamp
    values = model.logger.name_to_value
    assert values["eval/success_rate"] == first.success.value
    assert values["eval/ep_cost_mean"] == first.mean_cost
    assert values["eval/violation_rate"] == first.failure.value
    assert values["eval/override_rate"] == first.overridden_share
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("eval at 0 steps (3 episodes): success ") and lines[0].endswith("(new best)")
    assert not lines[1].endswith("(new best)")
    assert "nan" not in " ".join(lines)
    assert callback.best_record["timesteps"] == 0 and callback.best_record["episodes"] == 3


def test_evaluation_options_are_validated():
    with pytest.raises(
        ValueError, match=re.escape("Expected `episodes` to be a positive integer, actually: 0")
    ):
        SafetyEvalCallback(scenario="paper", supervised=False, episodes=0, seed=0, eval_freq=1)
