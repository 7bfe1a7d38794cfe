"""Policies for the unicycle: the paper's two analytic controllers, and reference policies.

Importing the package loads the controllers only (NumPy and the environment's modules), so that
:mod:`wrappers` can use the obstacle avoider without loading the harness. The harness names
(:func:`evaluate`, :func:`summarize`, :func:`record_episode`, :data:`EVALUATION_SEED`,
:func:`load_pretrained`, :func:`load_model`, :data:`PRETRAINED_MODELS`) are still reachable as
``agents.<name>``: they are imported on first use (PEP 562), from :mod:`agents.rollout`,
:mod:`agents.metrics`, :mod:`agents.recording` and :mod:`agents.pretrained`.
"""

from __future__ import annotations

import importlib
from typing import Any

from agents.baselines import (
    AdversarialPolicy,
    RandomPolicy,
    ReversingPolicy,
    SkimmingPolicy,
    TurnOscillationPolicy,
)
from agents.goal_stabilizer import GoalStabilizer, goal_stabilizer_law
from agents.obstacle_avoider import ObstacleAvoider, obstacle_avoider_law, target_point
from agents.policy import AnalyticPolicy

# name -> (module, attribute): the harness, imported when first asked for.
_LAZY: dict[str, tuple[str, str]] = {
    "EVALUATION_SEED": ("agents.rollout", "EVALUATION_SEED"),
    "PRETRAINED_MODELS": ("agents.pretrained", "MODELS"),
    "evaluate": ("agents.rollout", "evaluate"),
    "load_pretrained": ("agents.pretrained", "load_pretrained"),
    "load_model": ("agents.pretrained", "load_model"),
    "record_episode": ("agents.recording", "record_episode"),
    "summarize": ("agents.metrics", "summarize"),
}

__all__ = [
    "EVALUATION_SEED",
    "PRETRAINED_MODELS",
    "AdversarialPolicy",
    "AnalyticPolicy",
    "GoalStabilizer",
    "ObstacleAvoider",
    "RandomPolicy",
    "ReversingPolicy",
    "SkimmingPolicy",
    "TurnOscillationPolicy",
    "evaluate",
    "goal_stabilizer_law",
    "load_model",
    "load_pretrained",
    "obstacle_avoider_law",
    "record_episode",
    "summarize",
    "target_point",
]


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    module, attribute = _LAZY[name]
    value = getattr(importlib.import_module(module), attribute)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})
