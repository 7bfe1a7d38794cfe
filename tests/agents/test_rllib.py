"""RLlib (issue 14): the registered environments, the safety metrics through RLlib equal to the
environment's own step-by-step sums when episodes are split across sampling calls, the policy
adapter, and ``python -m agents.train --engine rllib``.

These need the ``[rllib]`` extra (Ray pins ``gymnasium==1.2.2``): ``.ci/run`` runs them in a
second virtual environment with it (``python -m pytest -m rllib``); without Ray they are skipped.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from typing import ClassVar

import numpy as np
import pytest

ray = pytest.importorskip("ray", reason="the [rllib] extra is not installed")
pytest.importorskip("ray.rllib")

from ray.rllib.algorithms.ppo import PPOConfig  # noqa: E402

from agents.rllib import (  # noqa: E402
    ENV_NAMES,
    RLlibPolicy,
    SafetyMetricsCallback,
    make_env,
    register_envs,
    safety_metrics,
)
from agents.rollout import evaluate  # noqa: E402
from multigoal_env import MultigoalUnicycleEnv, MultigoalUnicycleVectorEnv  # noqa: E402
from wrappers import (  # noqa: E402
    CBFSafetyFilter,
    SupervisorWrapper,
    VectorCBFSafetyFilter,
    VectorSupervisorWrapper,
)

pytestmark = [pytest.mark.rllib, pytest.mark.slow]


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    register_envs()
    yield
    ray.shutdown()


def test_the_creators_build_each_kind_single_and_native_vector():
    kinds = {None: (type(None), type(None)), "supervisor": (SupervisorWrapper, VectorSupervisorWrapper)}
    kinds["cbf"] = (CBFSafetyFilter, VectorCBFSafetyFilter)
    for name, shield in ENV_NAMES.items():
        single = make_env({"scenario": "clutter", "max_episode_steps": 12}, shield)
        vector = make_env({"scenario": "clutter", "num_envs": 3}, shield)
        assert isinstance(single.unwrapped, MultigoalUnicycleEnv)
        assert isinstance(vector.unwrapped, MultigoalUnicycleVectorEnv) and vector.num_envs == 3
        if shield is not None:
            assert isinstance(single, kinds[shield][0]) and isinstance(vector, kinds[shield][1]), name
        single.reset(seed=0)
        for _ in range(12):
            *_, truncated, _ = single.step(single.action_space.sample())
        assert truncated  # the time limit of the config


def test_an_unknown_config_key_is_named():
    with pytest.raises(ValueError, match=r"Unknown env_config key\(s\) \['gama'\]; known keys: .*'gamma'"):
        make_env({"gama": 3.0}, "cbf")
    with pytest.raises(ValueError, match=r"\['trigger'\]"):
        make_env({"trigger": "reactive"}, None)  # a supervisor's key on the bare env


def test_safety_metrics_from_sums():
    m = safety_metrics(
        {"episodes": 4, "steps": 100, "cost": 6, "violated": 1, "successes": 3, "overridden_steps": 25}
    )
    assert m == {
        "episodes": 4,
        "ep_len_mean": 25.0,
        "ep_cost_mean": 1.5,
        "violation_rate": 0.25,
        "success_rate": 0.75,
        "override_rate": 0.25,
    }
    empty = safety_metrics({})
    assert empty["episodes"] == 0 and math.isnan(empty["ep_cost_mean"]) and "override_rate" not in empty


class Recorder(SafetyMetricsCallback):
    """The project's callback, plus the ground truth: each episode's step-by-step sums of the
    per-step ``info`` (one ``on_episode_step`` per environment step, whatever the fragments)."""

    steps: ClassVar[dict] = defaultdict(lambda: {"length": 0, "cost": 0.0, "overridden": 0})
    ended: ClassVar[list] = []
    chunk_lengths: ClassVar[list] = []

    def on_episode_step(self, *, episode, **kwargs):
        info = episode.get_infos(-1)
        sums = Recorder.steps[episode.id_]
        sums["length"] += 1
        sums["cost"] += info["cost"]
        sums["overridden"] += bool(
            info.get("overridden", info.get("filter_active", False))
        )  # supervisor, CBF

    def on_episode_end(self, *, episode, **kwargs):
        super().on_episode_end(episode=episode, **kwargs)
        Recorder.ended.append(
            (dict(Recorder.steps.pop(episode.id_)), episode.get_infos(-1)["episode_safety"])
        )
        Recorder.chunk_lengths.append(len(episode))


@pytest.mark.parametrize(
    ("name", "mode"),
    [
        ("multigoal-unicycle", "sync"),
        ("multigoal-unicycle-supervised", "vector_entry_point"),
        ("multigoal-unicycle-cbf", "vector_entry_point"),
    ],
)
def test_totals_through_rllib_equal_the_step_sums_with_split_episodes(local_ray, name, mode):
    limit = 30
    env_config = {"scenario": "clutter", "max_episode_steps": limit, "env_kwargs": {"dt": 0.2}}
    config = (
        PPOConfig()
        .environment(name, env_config=env_config)
        .env_runners(
            num_env_runners=0,
            num_envs_per_env_runner=3,
            rollout_fragment_length=7,  # episodes of 30 steps over 5 sampling calls
            gym_env_vectorize_mode=mode,
        )
        .training(train_batch_size=210, minibatch_size=70, num_epochs=1)
        .callbacks(Recorder)
        .debugging(seed=0)
    )
    algo = config.build_algo()
    Recorder.steps.clear()
    Recorder.ended.clear()
    Recorder.chunk_lengths.clear()
    try:
        results = []
        for _ in range(3):
            before = len(Recorder.ended)
            result = algo.train()
            results.append((result["safety"], Recorder.ended[before:]))
    finally:
        algo.stop()
    ended = [e for _, chunk in results for e in chunk]
    assert len(ended) >= 6
    assert max(Recorder.chunk_lengths) < limit  # RLlib did split the episodes
    for sums, totals in ended:  # the env's totals are the exact step sums
        assert totals["length"] == sums["length"]
        assert totals["cost"] == sums["cost"]
        assert totals["violated"] == (sums["cost"] > 0)
        if "overridden_steps" in totals:
            assert totals["overridden_steps"] == sums["overridden"]
    for metrics, chunk in results:  # and the iteration's metrics are formed from them
        assert metrics["episodes"] == len(chunk)
        if chunk:
            assert metrics["ep_len_mean"] == pytest.approx(np.mean([s["length"] for s, _ in chunk]))
            assert metrics["ep_cost_mean"] == pytest.approx(np.mean([s["cost"] for s, _ in chunk]))
            assert metrics["violation_rate"] == pytest.approx(np.mean([s["cost"] > 0 for s, _ in chunk]))
            if name != "multigoal-unicycle":
                overridden = sum(s["overridden"] for s, _ in chunk)
                assert metrics["override_rate"] == pytest.approx(
                    overridden / sum(s["length"] for s, _ in chunk)
                )
            else:
                assert "override_rate" not in metrics
    if name == "multigoal-unicycle":
        assert sum(s["cost"] for s, _ in ended) > 0  # the bare env violated: costs were summed


def test_train_command_saves_a_checkpoint_the_supervisor_can_use(local_ray, tmp_path, capsys, monkeypatch):
    from agents.train import main

    monkeypatch.chdir(tmp_path)
    out = "ppo-rllib"  # relative, as the README's command gives it (Ray reads absolute paths only)
    result = main(
        [
            "--engine",
            "rllib",
            "--supervised",
            "--timesteps",
            "2600",  # 650 steps per environment: every one ends an episode (600-step limit)
            "--vec-env",
            "native",
            "--envs-per-runner",
            "4",
            "--eval-episodes",
            "8",
            "--no-progress",
            "--out",
            out,
        ]
    )
    printed = capsys.readouterr().out
    lines = [line for line in printed.splitlines() if line.startswith("iteration ")]
    assert len(lines) == 2 and all("override" in line and "success" in line for line in lines)
    assert " 0 episodes" not in lines[1]
    card = json.loads((tmp_path / "ppo-rllib.json").read_text())
    assert card["engine"] == "rllib" and card["steps"] >= 2000
    assert card["command"].startswith("python -m agents.train --engine rllib --num-env-runners 0")
    assert card["hyperparameters"]["num_envs_per_env_runner"] == 4
    assert card["training_safety"][0]["iteration"] == 1
    assert card["evaluation"]["episodes"] == 8

    policy = RLlibPolicy.from_checkpoint(out)
    assert isinstance(result.model, RLlibPolicy)

    obs = np.zeros((5, policy.module.observation_space.shape[0]), dtype=np.float32)
    batch, _ = policy.predict(obs)
    assert batch.shape == (5, 2) and batch.dtype == np.float32 and np.all(np.abs(batch) <= 1.0)
    np.testing.assert_array_equal(policy.predict(obs)[0], batch)  # deterministic
    np.testing.assert_allclose(policy.predict(obs[0])[0], batch[0], atol=1e-6)  # one or many
    # As the supervisor's nominal policy: the shield keeps it safe.
    summary = evaluate(policy, scenario="paper", episodes=8, supervised=True).summary
    assert summary.episodes == 8 and summary.failure.k == 0


def test_a_checkpoint_that_is_not_one_is_refused(tmp_path):
    with pytest.raises(FileNotFoundError, match="Expected an RLlib checkpoint"):
        RLlibPolicy.from_checkpoint(tmp_path)
