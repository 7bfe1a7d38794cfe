"""Shipped models: PPO policies trained here, loadable without training.

``agents.load_pretrained(name)`` returns the Stable-Baselines3 model on the CPU, ready to be the
nominal policy of :class:`wrappers.SupervisorWrapper` (or to act alone). Each model has a card
beside it (``<name>.json``): the command and seed that reproduce it, the training time measured
here, and its held-out evaluation at training time.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # imported by load_pretrained alone: listing or describing models stays light
    from stable_baselines3 import PPO

__all__ = ["MODELS", "MODELS_DIR", "load_pretrained", "model_card"]

MODELS_DIR = Path(__file__).resolve().parent / "models"

MODELS: dict[str, str] = {
    "ppo-paper-bare": "PPO on the bare paper scenario (violations penalised in the reward only)",
    "ppo-paper-supervised": "PPO under the supervisor on the paper scenario (override penalty 0.5)",
    "ppo-clutter-bare": "PPO on the bare clutter scenario",
    "ppo-clutter-supervised": "PPO under the supervisor on the clutter scenario (override penalty 0.5)",
}


def _path(name: str) -> Path:
    if name not in MODELS:
        raise ValueError(f"Unknown pretrained model {name!r}; known models: {', '.join(MODELS)}")
    path = MODELS_DIR / f"{name}.zip"
    if not path.is_file():
        raise FileNotFoundError(f"The model file of {name!r} is missing: {path}")
    return path


def load_pretrained(name: str) -> PPO:
    """The shipped model ``name``, on the CPU.

    :param name: one of :data:`MODELS`.
    """
    from stable_baselines3 import PPO

    return PPO.load(_path(name), device="cpu")


def model_card(name: str) -> dict[str, Any]:
    """The card of model ``name``: configuration, command, training time, evaluation.

    :param name: one of :data:`MODELS`.
    """
    return json.loads(_path(name).with_suffix(".json").read_text(encoding="utf-8"))
