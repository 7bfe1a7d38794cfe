"""Success, termination and the reward's terms."""

import re

import numpy as np
import pytest

from multigoal_env.outputs import batch_outputs, outputs_at
from multigoal_env.scenario import LayoutBatch, paper_scenario
from multigoal_env.task import Task

PAPER = paper_scenario()


def test_terms_on_one_robot_and_a_batch():
    task = Task(progress_weight=2.0, goal_bonus=3.0, violation_penalty=4.0, time_penalty=0.5)
    inside = outputs_at(0.5, 0.9, PAPER.goal, PAPER.rows)  # a violation, 0.9 from the goal
    terms = task.reward_terms(1.0, inside, dt=0.1)
    assert terms == pytest.approx(
        {"progress": 2.0 * (1.0 - inside.y1), "goal": 0.0, "violation": -4.0, "time": -0.05}
    )
    at_goal = outputs_at(0.01, 0.0, PAPER.goal, PAPER.rows)
    assert task.reward_terms(0.02, at_goal, dt=0.1)["goal"] == 3.0
    assert task.success(at_goal.y1) and task.terminated(at_goal)
    batch = batch_outputs(np.array([[0.5, 0.9], [0.01, 0.0]]), LayoutBatch.from_scenarios([PAPER]))
    terms = task.reward_terms(np.array([1.0, 0.02]), batch, dt=0.1)
    np.testing.assert_allclose(terms["goal"], [0.0, 3.0])
    np.testing.assert_allclose(terms["violation"], [-4.0, 0.0])
    np.testing.assert_array_equal(task.terminated(batch), [False, True])
    np.testing.assert_array_equal(Task(terminate_on_violation=True).terminated(batch), [True, True])


def test_reward_is_the_sum_of_the_terms_in_their_order():
    task = Task(progress_weight=2.0, goal_bonus=3.0, violation_penalty=4.0, time_penalty=0.5)
    inside = outputs_at(0.5, 0.9, PAPER.goal, PAPER.rows)
    terms = task.reward_terms(1.0, inside, dt=0.1)
    assert task.reward(terms) == ((terms["progress"] + terms["goal"]) + terms["violation"]) + terms["time"]
    batch = batch_outputs(np.array([[0.5, 0.9], [0.01, 0.0]]), LayoutBatch.from_scenarios([PAPER]))
    terms = task.reward_terms(np.array([1.0, 0.02]), batch, dt=0.1)
    np.testing.assert_allclose(task.reward(terms), sum(terms.values()), rtol=1e-15)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"goal_tolerance": 0.0}, "Expected `goal_tolerance` to be positive and finite, actually: 0.0"),
        ({"goal_bonus": -1.0}, "Expected `goal_bonus` to be non-negative and finite, actually: -1.0"),
        (
            {"time_penalty": float("inf")},
            "Expected `time_penalty` to be non-negative and finite, actually: inf",
        ),
        ({"terminate_on_violation": 1}, "Expected `terminate_on_violation` to be a bool, actually: 1"),
    ],
)
def test_parameters_are_validated(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        Task(**kwargs)
