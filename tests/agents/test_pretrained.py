"""The shipped models: present, small, documented, verified before loading, and safe under the
supervisor; other files load only when trusted."""

import base64
import json
import os
import pickle
import re
import shlex
import shutil
import zipfile

import pytest
from stable_baselines3 import PPO

import agents.pretrained as pretrained
from agents import evaluate, load_model, load_pretrained
from agents.pretrained import MODELS, MODELS_DIR, file_sha256, model_card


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
    assert card["command"].endswith(f"--out agents/models/{name}.zip")
    assert card["training_seconds"] > 0 and card["config"]["seed"] == 0
    assert card["sha256"] == file_sha256(path)
    assert card["hyperparameters"]["n_steps"] == 256 and "clip_range" in card["hyperparameters"]
    assert {"python", "torch", "stable-baselines3", "gymnasium", "numpy"} <= set(card["versions"])
    assert card["training_seconds"] <= 15 * 60  # the budget per model on this machine


@pytest.mark.parametrize("name", list(MODELS))
def test_every_model_loads_on_the_cpu_and_is_safe_under_the_supervisor(name):
    model = load_pretrained(name)
    assert isinstance(model, PPO) and str(model.device) == "cpu"
    scenario = model_card(name)["config"]["scenario"]
    result = evaluate(model, scenario=scenario, episodes=8, seed=2_000_000, supervised=True)
    assert result.summary.failure.k == 0
    assert result.summary.success.k >= 6


def copy_models(tmp_path, monkeypatch):
    folder = tmp_path / "models"
    shutil.copytree(MODELS_DIR, folder)
    monkeypatch.setattr(pretrained, "MODELS_DIR", folder)
    return folder


def test_a_changed_model_file_is_refused_before_unpickling(tmp_path, monkeypatch):
    folder = copy_models(tmp_path, monkeypatch)
    path = folder / "ppo-paper-bare.zip"
    unpickled = []
    monkeypatch.setattr(PPO, "load", classmethod(lambda cls, *a, **k: unpickled.append(a)))
    path.write_bytes(path.read_bytes() + b"\0")  # one byte appended: still a valid zip
    with pytest.raises(ValueError, match=re.escape("The model file of 'ppo-paper-bare'")) as error:
        load_pretrained("ppo-paper-bare")
    assert "does not match its card: SHA-256 expected " in str(error.value)
    assert unpickled == []  # nothing was loaded


def test_a_card_without_a_hash_is_refused(tmp_path, monkeypatch):
    folder = copy_models(tmp_path, monkeypatch)
    card = folder / "ppo-paper-bare.json"
    record = json.loads(card.read_text())
    del record["sha256"]
    card.write_text(json.dumps(record))
    with pytest.raises(ValueError, match="SHA-256 expected None"):
        load_pretrained("ppo-paper-bare")


def test_load_model_needs_trust(tmp_path):
    path = MODELS_DIR / "ppo-paper-bare.zip"
    with pytest.raises(ValueError, match=re.escape("Refusing to load") + ".*Pass `trusted=True`"):
        load_model(path)
    with pytest.raises(ValueError, match="Refusing to load"):
        load_model(path, trusted="yes")  # only True vouches
    assert isinstance(load_model(path, trusted=True), PPO)
    with pytest.raises(FileNotFoundError, match="No model file at"):
        load_model(tmp_path / "missing.zip", trusted=True)


class Payload:
    """Unpickling it touches a file: what a crafted model could do with ``os.system``."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (os.system, (f"touch {shlex.quote(self.path)}",))


def crafted_zip(tmp_path, marker):
    """A shipped model with one more serialized entry in its data: a payload run on unpickling."""
    source = MODELS_DIR / "ppo-paper-bare.zip"
    target = tmp_path / "crafted.zip"
    with zipfile.ZipFile(source) as original, zipfile.ZipFile(target, "w") as crafted:
        for item in original.infolist():
            content = original.read(item.filename)
            if item.filename == "data":
                data = json.loads(content)
                data["payload"] = {":serialized:": base64.b64encode(pickle.dumps(Payload(marker))).decode()}
                content = json.dumps(data).encode()
            crafted.writestr(item, content)
    return target


def test_a_crafted_zip_runs_code_only_when_trusted(tmp_path, monkeypatch):
    marker = tmp_path / "ran"
    path = crafted_zip(tmp_path, marker)
    with pytest.raises(ValueError, match="Refusing to load"):
        load_model(path)
    folder = copy_models(tmp_path, monkeypatch)
    shutil.copy(path, folder / "ppo-paper-bare.zip")  # swapped in for a shipped model
    with pytest.raises(ValueError, match="does not match its card"):
        load_pretrained("ppo-paper-bare")
    assert not marker.exists()  # neither loader unpickled it
    try:
        load_model(path, trusted=True)
    except Exception:  # the payload's entry is not a model attribute; it has already run
        pass
    assert marker.exists()  # what `trusted=True` vouches against


@pytest.mark.parametrize("name", ["ppo-clutter-bare", "ppo-clutter-supervised", "ppo-clutter-lagrangian"])
def test_the_clutter_models_work_on_the_one_obstacle_paper_layout(name):
    """Issue 12: trained where 0 to 6 obstacles are drawn, a clutter model has seen padded slots
    and reaches the goal on a layout it never saw (the previous models reached it in 0 of 50)."""
    model = load_pretrained(name)
    result = evaluate(model, scenario="paper", episodes=50, seed=1_000_000, supervised=True)
    assert result.summary.success.k >= 35 and result.summary.failure.k == 0
