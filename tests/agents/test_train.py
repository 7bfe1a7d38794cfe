"""Training under the supervisor with Stable-Baselines3, end to end (a few thousand steps)."""

import dataclasses
import importlib.util
import json
import math
import re
import shlex

import numpy as np
import pytest
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.callbacks import BaseCallback

from agents import train as train_module
from agents.output import OutputError
from agents.train import TrainConfig, budget_warnings, resolved_hyperparameters, train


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
    obs = np.zeros((3, 26), dtype=np.float32)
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
    with pytest.warns(UserWarning, match="not more than SAC's `learning_starts` = 5000"):
        train_module.main(
            [
                *("--algo", "sac"),
                "--no-supervised",
                *("--scenario", "clutter"),
                *("--timesteps", "300"),
                *("--n-envs", "1"),
                *("--eval-episodes", "4"),
                "--no-progress",
                *("--out", str(tmp_path / "sac")),
            ]
        )
    printed = capsys.readouterr().out
    assert "saved" in printed and "held-out evaluation (4 episodes" in printed
    assert isinstance(SAC.load(tmp_path / "sac.zip", device="cpu"), SAC)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"algo": "dqn"}, "Expected `algo` in ['ppo', 'ppo-lagrangian', 'sac'], actually: 'dqn'"),
        ({"scenario": "maze"}, "Expected `scenario` in ['clutter', 'paper'], actually: 'maze'"),
        ({"timesteps": 0}, "Expected `timesteps` to be a positive integer, actually: 0"),
        ({"override_penalty": -1.0}, "Expected `override_penalty` to be non-negative, actually: -1.0"),
        ({"vec_env": "async"}, "Expected `vec_env` in ('subproc', 'native'), actually: 'async'"),
        ({"engine": "tf"}, "Expected `engine` in ('sb3', 'rllib'), actually: 'tf'"),
        (
            {"engine": "rllib", "algo": "sac"},
            "Expected `algo` 'ppo' with engine 'rllib' (RLlib's PPO), actually: 'sac'",
        ),
        ({"env_runners": -1}, "Expected `env_runners` to be a non-negative integer, actually: -1"),
        ({"envs_per_runner": 0}, "Expected `envs_per_runner` to be a positive integer, actually: 0"),
    ],
)
def test_config_is_validated(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        TrainConfig(**kwargs)


def test_the_command_names_every_option_that_shapes_the_model():
    config = TrainConfig(
        algo="ppo-lagrangian",
        scenario="clutter",
        timesteps=5000,
        seed=3,
        n_envs=2,
        eval_episodes=7,
        eval_freq=1000,
        tensorboard="runs",
        cost_limit=0.5,
        lagrangian_lr=0.01,
        vec_env="native",
        hyperparameters={"n_steps": 128},
    )
    assert config.command("models/lag.zip") == (
        "python -m agents.train --algo ppo-lagrangian --no-supervised --scenario clutter --timesteps 5000"
        " --seed 3 --n-envs 2 --cost-limit 0.5 --lagrangian-lr 0.01 --eval-episodes 7 --eval-freq 1000"
        " --vec-env native --hyperparameters '{\"n_steps\": 128}' --tensorboard runs --out models/lag.zip"
    )
    # The command parses back to the same configuration.
    args = train_module.build_parser().parse_args(shlex.split(config.command("models/lag.zip"))[3:])
    assert train_module.config_from_args(args) == dataclasses.replace(config, progress_bar=True, verbose=1)


def test_the_rllib_command_parses_back_and_needs_no_ray_to_be_checked():
    config = TrainConfig(
        engine="rllib",
        supervised=True,
        timesteps=20000,
        env_runners=2,
        envs_per_runner=4,
        vec_env="native",
        hyperparameters={"minibatch_size": 64},
    )
    command = config.command("runs/ppo-rllib")
    assert command.startswith(
        "python -m agents.train --engine rllib --num-env-runners 2 --envs-per-runner 4 --algo ppo --supervised"
    )
    args = train_module.build_parser().parse_args(shlex.split(command)[3:])
    assert train_module.config_from_args(args) == dataclasses.replace(config, progress_bar=True, verbose=1)
    assert args.address is None  # where it trains is not part of the model
    # RLlib's keywords are not SB3's: they are not checked against PPO's signature.
    assert train_module.config_from_args(args).hyperparameters == {"minibatch_size": 64}


def test_hyperparameters_resolve_to_every_keyword_the_algorithm_takes():
    resolved = resolved_hyperparameters("ppo", {"n_epochs": 3})
    assert resolved["n_epochs"] == 3 and resolved["n_steps"] == 256  # override, project default
    assert resolved["clip_range"] == 0.2 and resolved["ent_coef"] == 0.0  # SB3's defaults
    assert not {"seed", "device", "verbose", "env", "policy", "tensorboard_log"} & set(resolved)
    with pytest.raises(ValueError, match=re.escape("Unknown hyperparameters of 'sac': ['n_epochs']")):
        resolved_hyperparameters("sac", {"n_epochs": 3})


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (
            {"algo": "ppo", "timesteps": 500, "n_envs": 2},
            "is less than one PPO rollout (n_steps * n_envs = 256 * 2 = 512)",
        ),
        ({"algo": "sac", "timesteps": 5000, "n_envs": 1}, "is not more than SAC's `learning_starts` = 5000"),
    ],
)
def test_a_run_too_short_to_learn_is_named(kwargs, message):
    config = TrainConfig(**kwargs)
    config_ok = dataclasses.replace(config, timesteps=10**6)
    assert budget_warnings(config_ok, resolved_hyperparameters(config.algo)) == []
    (warning,) = budget_warnings(config, resolved_hyperparameters(config.algo))
    assert message in warning and str(kwargs["timesteps"]) in warning


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"cost_limit": math.nan}, "Expected `cost_limit` to be a finite number, actually: nan"),
        ({"lagrangian_lr": 0.0}, "Expected `lagrangian_lr` to be positive, actually: 0.0"),
        ({"verbose": 3}, "Expected `verbose` in (0, 1, 2), actually: 3"),
    ],
)
def test_the_new_options_are_validated(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        TrainConfig(**kwargs)


def test_bad_hyperparameters_are_an_argparse_error(capsys):
    for text, message in (
        ("{", "not JSON"),
        ("[1]", "expected a JSON object"),
        ('{"n_epoch": 3}', "Unknown hyperparameters"),
    ):
        with pytest.raises(SystemExit) as exit_info:
            train_module.main(["--out", "x.zip", "--hyperparameters", text])
        assert exit_info.value.code == 2 and message in capsys.readouterr().err


@pytest.mark.slow
def test_ppo_lagrangian_end_to_end_with_its_card_and_logs(tmp_path, capsys):
    config = TrainConfig(
        algo="ppo-lagrangian",
        timesteps=4096,
        n_envs=2,
        eval_episodes=5,
        eval_freq=2048,
        progress_bar=False,
        tensorboard=str(tmp_path / "tb"),
    )
    result = train(config, tmp_path / "lag.zip")
    printed = capsys.readouterr().out
    for key in ("ep_cost_mean", "violation_rate", "success_rate", "lambda", "eval at 2048 steps"):
        assert key in printed, key
    assert "nan" not in printed
    assert isinstance(PPO.load(result.path, device="cpu"), PPO) and (tmp_path / "lag-best.zip").is_file()
    assert list((tmp_path / "tb").rglob("events.out.tfevents.*"))
    card = json.loads(result.path.with_suffix(".json").read_text(), parse_constant=lambda c: 1 / 0)
    assert card["command"] == config.command(tmp_path / "lag.zip")
    assert card["hyperparameters"]["n_steps"] == 256 and card["hyperparameters"]["clip_range"] == 0.2
    assert set(card["versions"]) >= {"python", "numpy", "torch", "stable-baselines3", "gymnasium"}
    assert card["seeds"]["held_out_evaluation"] == 1_000_000 and card["best_during_training"]["timesteps"] > 0
    assert card["lagrangian"]["cost_limit"] == 0.05 and card["lagrangian"]["final_lambda"] >= 0.0


def test_the_zip_suffix_is_appended_and_the_command_is_shell_quoted():
    config = TrainConfig(tensorboard="my logs", hyperparameters={"policy_kwargs": {"net_arch": [8]}})
    command = config.command("my models/ppo.v2.zip")
    assert shlex.split(command)[-1] == "my models/ppo.v2.zip"
    assert shlex.split(command)[shlex.split(command).index("--tensorboard") + 1] == "my logs"
    args = train_module.build_parser().parse_args(shlex.split(command)[3:])
    assert train_module.config_from_args(args).hyperparameters == {"policy_kwargs": {"net_arch": [8]}}


def test_hyperparameters_that_json_cannot_hold_are_refused_before_training():
    with pytest.raises(ValueError, match=re.escape("Expected `hyperparameters` of JSON values")):
        TrainConfig(hyperparameters={"policy_kwargs": {"activation_fn": object}})


@pytest.mark.slow
def test_a_name_with_a_dot_keeps_it(tmp_path):
    config = TrainConfig(
        timesteps=128, n_envs=1, eval_episodes=2, eval_freq=512, progress_bar=False, verbose=0
    )
    with pytest.warns(UserWarning, match="less than one PPO rollout"):
        result = train(config, tmp_path / "ppo.v2")
    assert result.path == tmp_path / "ppo.v2.zip" and (tmp_path / "ppo.v2.json").is_file()


@pytest.mark.skipif(importlib.util.find_spec("ray") is not None, reason="Ray is installed here")
def test_engine_rllib_without_ray_says_which_extra_to_install(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        train_module.main(["--engine", "rllib", "--timesteps", "100", "--out", str(tmp_path / "r")])
    assert exit_info.value.code == 2
    assert '--engine rllib needs Ray: pip install torch==2.13.0 -e ".[rllib]"' in capsys.readouterr().err
    assert not list(tmp_path.iterdir())  # nothing written, no lock left


@pytest.mark.parametrize("kind", ["file", "other directory", "symlink"])
def test_an_rllib_run_replaces_only_a_checkpoint(tmp_path, kind):
    """``--out`` of an RLlib run is a new path or a checkpoint directory: anything else is refused
    before training, and left as it was."""
    out = tmp_path / "out"
    if kind == "file":
        out.write_text("precious")
    elif kind == "other directory":
        out.mkdir()
        (out / "notes.txt").write_text("precious")
    else:
        (tmp_path / "elsewhere").mkdir()
        out.symlink_to(tmp_path / "elsewhere")
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    with pytest.raises(
        OutputError, match=r"Expected `--out` .* to be a new path or an RLlib checkpoint directory"
    ):
        train_module.train(TrainConfig(engine="rllib", timesteps=10), out)
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before  # nor a lock


def test_an_rllib_checkpoint_or_an_empty_directory_may_be_replaced(tmp_path):
    empty, checkpoint = tmp_path / "empty", tmp_path / "ckpt"
    empty.mkdir()
    (checkpoint / "learner_group").mkdir(parents=True)
    for out in (empty, checkpoint, tmp_path / "new"):
        train_module._check_checkpoint_target(out)  # no error
