"""Training under the supervisor with Stable-Baselines3, end to end (a few thousand steps)."""

import json
import re

import numpy as np
import pytest
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.callbacks import BaseCallback

from agents import train as train_module
from agents.train import TrainConfig, train


class CountCosts(BaseCallback):
    """Sums the safety cost of every executed step, from the training infos."""

    def __init__(self):
        super().__init__()
        self.cost = 0.0
        self.steps = 0
        self.overridden = 0

    def _on_step(self):
        for info in self.locals["infos"]:
            self.cost += info["cost"]
            self.overridden += info["overridden"]
            self.steps += 1
        return True


@pytest.mark.slow
def test_supervised_training_never_violates_and_saves_a_model_that_predicts(tmp_path):
    counter = CountCosts()
    config = TrainConfig(
        algo="ppo",
        supervised=True,
        timesteps=4096,
        n_envs=2,
        eval_episodes=20,
        eval_freq=2048,
        progress_bar=False,
    )
    result = train(config, tmp_path / "model.zip", callbacks=[counter])
    assert counter.steps >= 4096 and counter.overridden > 0
    assert counter.cost == 0.0  # the predictive shield held during all of training
    model = PPO.load(result.path, device="cpu")
    obs = np.zeros((3, 23), dtype=np.float32)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (3, 2)
    card = json.loads(result.path.with_suffix(".json").read_text())
    assert card["command"].startswith("python -m agents.train --algo ppo --supervised --scenario paper")
    assert card["evaluation"]["episodes"] == 20 and card["evaluation"]["failure_rate"] == 0.0


@pytest.mark.slow
def test_supervised_training_on_the_native_vector_env(tmp_path):
    counter = CountCosts()
    config = TrainConfig(
        supervised=True,
        timesteps=4096,
        n_envs=8,
        eval_episodes=10,
        eval_freq=4096,
        progress_bar=False,
        vec_env="native",
    )
    result = train(config, tmp_path / "native.zip", callbacks=[counter])
    assert counter.steps >= 4096 and counter.cost == 0.0 and counter.overridden > 0
    assert "--vec-env native" in json.loads(result.path.with_suffix(".json").read_text())["command"]


@pytest.mark.slow
def test_the_command_with_sac_on_the_bare_clutter_scenario(tmp_path, capsys):
    train_module.main(
        [
            *("--algo", "sac"),
            "--no-supervised",
            *("--scenario", "clutter"),
            *("--timesteps", "300"),
            *("--n-envs", "1"),
            *("--eval-episodes", "4"),
            "--no-progress-bar",
            *("--out", str(tmp_path / "sac")),
        ]
    )
    printed = capsys.readouterr().out
    assert "saved" in printed and "held-out evaluation (4 episodes" in printed
    assert isinstance(SAC.load(tmp_path / "sac.zip", device="cpu"), SAC)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"algo": "dqn"}, "Expected `algo` in ['ppo', 'sac'], actually: 'dqn'"),
        ({"scenario": "maze"}, "Expected `scenario` in ['clutter', 'paper'], actually: 'maze'"),
        ({"timesteps": 0}, "Expected `timesteps` to be a positive integer, actually: 0"),
        ({"override_penalty": -1.0}, "Expected `override_penalty` to be non-negative, actually: -1.0"),
        ({"vec_env": "async"}, "Expected `vec_env` in ('subproc', 'native'), actually: 'async'"),
    ],
)
def test_config_is_validated(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        TrainConfig(**kwargs)
