"""The shields: the paper's plant-agnostic switching rule, the shield core, the supervisor
wrappers for the single and the vector environment, and the control-barrier-function filter
beside them (the standard alternative, on the same contract: :mod:`wrappers.shielding`).

``SB3VecEnv``, the adapter that lets Stable-Baselines3 train on the native vector environment,
belongs to the harness: it is reachable as ``wrappers.SB3VecEnv`` but imported (with
Stable-Baselines3 and torch) only when first asked for.
"""

from typing import Any

from wrappers.cbf import CBFParameters
from wrappers.cbf_filter import CBFSafetyFilter, VectorCBFSafetyFilter
from wrappers.shield import BatchSafeController, SafeController, ShieldCore, ShieldSettings
from wrappers.supervisor import NOMINAL, SAFE, Supervisor, Transition, transition
from wrappers.supervisor_wrapper import TRIGGERS, SupervisorWrapper
from wrappers.vector_supervisor import VectorSupervisorWrapper

__all__ = [
    "NOMINAL",
    "SAFE",
    "TRIGGERS",
    "BatchSafeController",
    "CBFParameters",
    "CBFSafetyFilter",
    "SB3VecEnv",
    "SafeController",
    "ShieldCore",
    "ShieldSettings",
    "Supervisor",
    "SupervisorWrapper",
    "Transition",
    "VectorCBFSafetyFilter",
    "VectorSupervisorWrapper",
    "transition",
]

_LAZY = {"SB3VecEnv": "wrappers.sb3_vec_env"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'wrappers' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
