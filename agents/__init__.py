"""Policies for the unicycle: the paper's two analytic controllers, and learned ones."""

from agents.baselines import AdversarialPolicy, RandomPolicy
from agents.evaluation import EVALUATION_SEED, evaluate, record_episode, summarize
from agents.goal_stabilizer import GoalStabilizer, goal_stabilizer_law
from agents.obstacle_avoider import ObstacleAvoider, obstacle_avoider_law, target_point
from agents.policy import AnalyticPolicy
from agents.pretrained import MODELS as PRETRAINED_MODELS
from agents.pretrained import load_pretrained

__all__ = [
    "EVALUATION_SEED",
    "PRETRAINED_MODELS",
    "AdversarialPolicy",
    "AnalyticPolicy",
    "GoalStabilizer",
    "ObstacleAvoider",
    "RandomPolicy",
    "evaluate",
    "goal_stabilizer_law",
    "load_pretrained",
    "obstacle_avoider_law",
    "record_episode",
    "summarize",
    "target_point",
]
