"""The paper's switching supervisor: the plant-agnostic rule, the Gymnasium wrappers, and the
adapter that lets Stable-Baselines3 train on the native vector environment."""

from wrappers.sb3_vec_env import SB3VecEnv
from wrappers.supervisor import NOMINAL, SAFE, Supervisor, Transition, transition
from wrappers.supervisor_wrapper import TRIGGERS, SupervisorWrapper
from wrappers.vector_supervisor import VectorSupervisorWrapper

__all__ = [
    "NOMINAL",
    "SAFE",
    "TRIGGERS",
    "SB3VecEnv",
    "Supervisor",
    "SupervisorWrapper",
    "Transition",
    "VectorSupervisorWrapper",
    "transition",
]
