"""MultigoalUnicycle: supervisory safe control of a unicycle, as a Gymnasium environment.

Importing the package registers ``MultigoalUnicycle-v0`` (the paper's scenario) and
``MultigoalUnicycleClutter-v0`` (a random layout of several obstacles at every reset).
"""

from gymnasium.envs.registration import register, registry

from multigoal_env.action import ActionScaling
from multigoal_env.config import EnvConfig
from multigoal_env.disturbance import (
    ConstantBiasDisturbance,
    Disturbance,
    DisturbanceContext,
    UniformDisturbance,
    WorstCaseDisturbance,
)
from multigoal_env.env import MultigoalUnicycleEnv
from multigoal_env.observation import decode as decode_observation
from multigoal_env.outputs import SafetyOutputs
from multigoal_env.scenario import (
    SCENARIO_NAMES,
    ClutterGenerator,
    Obstacle,
    Scenario,
    StartRegion,
    make_scenario,
    paper_scenario,
)
from multigoal_env.task import Task
from multigoal_env.vector_env import MultigoalUnicycleVectorEnv

__all__ = [
    "ENV_IDS",
    "MAX_EPISODE_STEPS",
    "SCENARIO_NAMES",
    "ActionScaling",
    "ClutterGenerator",
    "ConstantBiasDisturbance",
    "Disturbance",
    "DisturbanceContext",
    "EnvConfig",
    "MultigoalUnicycleEnv",
    "MultigoalUnicycleVectorEnv",
    "Obstacle",
    "SafetyOutputs",
    "Scenario",
    "StartRegion",
    "Task",
    "UniformDisturbance",
    "WorstCaseDisturbance",
    "decode_observation",
    "make_scenario",
    "paper_scenario",
]

__version__ = "0.1.0"

MAX_EPISODE_STEPS = 600
"""Time limit of the registered ids: 30 s at the default ``dt = 0.05``."""

ENV_IDS = {"MultigoalUnicycle-v0": "paper", "MultigoalUnicycleClutter-v0": "clutter"}

for _env_id, _scenario in ENV_IDS.items():
    if _env_id not in registry:
        register(
            id=_env_id,
            entry_point="multigoal_env.env:MultigoalUnicycleEnv",
            vector_entry_point="multigoal_env.vector_env:MultigoalUnicycleVectorEnv",
            max_episode_steps=MAX_EPISODE_STEPS,
            kwargs={"scenario": _scenario},
        )
