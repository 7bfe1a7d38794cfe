"""One episode recorded whole: the trajectory's rows, its activations, and the figure's runs."""

import math

import numpy as np
import pytest

from agents import GoalStabilizer
from agents.recording import Trajectory, record_episode, record_go_to_goal
from multigoal_env import MultigoalUnicycleEnv
from wrappers import SupervisorWrapper


def test_record_episode_keeps_the_reset_and_one_row_per_step():
    env = SupervisorWrapper(MultigoalUnicycleEnv(scenario="paper"))
    trajectory = record_episode(env, GoalStabilizer(), seed=3, max_steps=25)
    n = trajectory.steps
    assert n == 25 and not (trajectory.terminated or trajectory.truncated)
    for name in ("times", "states", "y1", "y2", "clearance"):
        assert len(getattr(trajectory, name)) == n + 1, name
    for name in ("mode", "switches", "overridden", "rewards", "costs"):
        assert len(getattr(trajectory, name)) == n, name
    assert trajectory.times[1] == pytest.approx(env.unwrapped.dt)


def test_record_episode_without_a_supervisor_stays_in_mode_1():
    trajectory = record_episode(MultigoalUnicycleEnv(scenario="paper"), GoalStabilizer(), seed=0)
    assert trajectory.terminated and trajectory.success
    assert set(trajectory.mode.tolist()) == {1} and not trajectory.switches.any()


def test_activations_are_the_stretches_of_mode_2():
    mode = np.array([1, 2, 2, 1, 2, 2, 2], dtype=np.int8)
    switches = np.array([0, 1, 0, 1, 1, 2, 0], dtype=np.int8)  # at step 5: released and re-switched
    n = len(mode)
    rows = np.zeros(n + 1)
    trajectory = Trajectory(
        times=rows,
        states=np.zeros((n + 1, 3)),
        y1=rows,
        y2=rows,
        clearance=rows,
        mode=mode,
        switches=switches,
        overridden=mode == 2,
        rewards=np.zeros(n),
        costs=np.zeros(n),
        terminated=False,
        truncated=False,
        success=False,
    )
    assert trajectory.activations() == [(1, 2), (4, 4), (5, 6)]


def test_record_go_to_goal_from_behind_the_obstacle():
    start = (2.0 * math.cos(0.8), 2.0 * math.sin(0.8), 0.8 + math.pi)
    (supervised,) = record_go_to_goal([start], supervised=True)
    (bare,) = record_go_to_goal([start], supervised=False)
    np.testing.assert_allclose(supervised.states[0, :2], start[:2])
    assert supervised.success and supervised.clearance.min() >= 0.0 and 2 in supervised.mode
    assert bare.costs.any()
