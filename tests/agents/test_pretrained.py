"""The shipped models: present, small, loadable, and safe under the supervisor."""

import re

import pytest
from stable_baselines3 import PPO

from agents import evaluate, load_pretrained
from agents.pretrained import MODELS, MODELS_DIR, model_card


def test_unknown_name_lists_the_known_ones():
    with pytest.raises(
        ValueError, match=re.escape("Unknown pretrained model 'ppo'; known models: ppo-paper-bare, ")
    ):
        load_pretrained("ppo")


@pytest.mark.parametrize("name", list(MODELS))
def test_every_model_is_shipped_small_and_documented(name):
    path = MODELS_DIR / f"{name}.zip"
    assert path.is_file() and path.stat().st_size < 1_000_000
    card = model_card(name)
    assert card["command"].startswith("python -m agents.train --algo ppo")
    assert card["training_seconds"] > 0 and card["config"]["seed"] == 0


@pytest.mark.parametrize("name", list(MODELS))
def test_every_model_loads_on_the_cpu_and_is_safe_under_the_supervisor(name):
    model = load_pretrained(name)
    assert isinstance(model, PPO) and str(model.device) == "cpu"
    scenario = model_card(name)["config"]["scenario"]
    result = evaluate(model, scenario=scenario, episodes=8, seed=2_000_000, supervised=True)
    assert result.summary.failure.k == 0
    assert result.summary.success.k >= 6
