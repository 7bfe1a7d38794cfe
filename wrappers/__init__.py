"""The paper's switching supervisor: the plant-agnostic rule and the Gymnasium wrapper."""

from wrappers.supervisor import NOMINAL, SAFE, Supervisor, Transition, transition
from wrappers.supervisor_wrapper import TRIGGERS, SupervisorWrapper

__all__ = [
    "NOMINAL",
    "SAFE",
    "TRIGGERS",
    "Supervisor",
    "SupervisorWrapper",
    "Transition",
    "transition",
]
