"""Policies for the unicycle: the paper's two analytic controllers, and learned ones."""

from agents.goal_stabilizer import GoalStabilizer, goal_stabilizer_law
from agents.obstacle_avoider import ObstacleAvoider, obstacle_avoider_law, target_point
from agents.policy import AnalyticPolicy

__all__ = [
    "AnalyticPolicy",
    "GoalStabilizer",
    "ObstacleAvoider",
    "goal_stabilizer_law",
    "obstacle_avoider_law",
    "target_point",
]
