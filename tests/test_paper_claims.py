"""The paper's claims (Theorem 2, condition (15), errata 2 and 3) on a grid of starts.

144 starts at 2 m from the goal, every 10° of bearing, four headings each, on the paper
scenario, at the default period and at a small one. The go-to-goal controller acts from the
observation, as a learned policy would, and the supervisor runs as shipped.
"""

import math
from functools import cache

import numpy as np
import pytest

from agents import ObstacleAvoider
from agents.recording import record_go_to_goal

# The small period takes ten times the steps (some 30 s for the grid): the slow tier runs it.
PERIODS = (0.05, pytest.param(0.005, marks=pytest.mark.slow))
RHO, BIG_R = 0.5, 0.55
MARGIN = ObstacleAvoider().margin * (BIG_R - RHO)


def grid(n_bearings=36, headings=(0.0, math.pi / 2, math.pi, 3 * math.pi / 2)):
    starts = []
    for k in range(n_bearings):
        phi = 2 * math.pi * k / n_bearings
        starts += [(2 * math.cos(phi), 2 * math.sin(phi), h) for h in headings]
    return starts


def line_to_goal_clearance(start):
    """How far the straight line from the start to the goal (the origin) passes from ρ."""
    p, c = np.asarray(start[:2]), np.array([0.5, 0.5])
    t = np.clip(np.dot(c, p) / np.dot(p, p), 0.0, 1.0)  # closest point of the segment p -> 0
    return np.linalg.norm(t * p - c) - RHO


@cache
def runs(dt, trigger):
    return record_go_to_goal(
        grid(),
        supervised=trigger is not None,
        dt=dt,
        trigger=trigger or "reactive",
        max_steps=round(30.0 / dt),
    )


@pytest.mark.parametrize("trigger", ["predictive", "reactive"])
@pytest.mark.parametrize("dt", PERIODS)
def test_every_supervised_run_reaches_the_goal(dt, trigger):
    """No livelock (erratum 2): every start of the grid ends at the goal within 30 s."""
    trajectories = runs(dt, trigger)
    assert len(trajectories) >= 100
    failed = [k for k, t in enumerate(trajectories) if not t.success]
    assert failed == []
    assert max(t.times[-1] for t in trajectories) < 15.0


@pytest.mark.parametrize("dt", PERIODS)
def test_predictive_trigger_never_violates(dt):
    assert min(t.clearance.min() for t in runs(dt, "predictive")) >= 0.0


@pytest.mark.parametrize("dt", PERIODS)
def test_reactive_trigger_violates_by_at_most_one_step(dt):
    depth = max(max(0.0, -t.clearance.min()) for t in runs(dt, "reactive"))
    assert 0.0 < depth <= 3.0 * dt  # max_speed · dt


@pytest.mark.parametrize("trigger", ["predictive", "reactive"])
@pytest.mark.parametrize("dt", PERIODS)
def test_y1_does_not_grow_in_mode_2_beyond_the_outward_push(dt, trigger):
    """Condition (15): while the avoider acts, y1 does not increase.

    The chord to the paper's B keeps y1 exactly; the deviations are the heading tolerance επ and,
    near the far side of the obstacle, the target turned outwards (erratum 3 in the README). The
    growth in one activation stays below the distance the avoider has to push the robot out,
    ``R* - |A - c|`` (at most 5.5 cm for an activation at ρ).
    """
    worst_ratio = 0.0
    for trajectory in runs(dt, trigger):
        for first, last in trajectory.activations():
            distance = trajectory.clearance[first] + RHO
            push = max(BIG_R, distance) + MARGIN - distance
            growth = trajectory.y1[first + 1 : last + 2].max() - trajectory.y1[first]
            worst_ratio = max(worst_ratio, growth / push)
    assert worst_ratio <= 1.0


@pytest.mark.parametrize("dt", PERIODS)
def test_without_the_supervisor_the_controller_drives_through_the_obstacle(dt):
    """Behind the obstacle (the line to the goal runs 25 cm or more into the disk) every start
    violates; well clear of it none does. (The controller drives before it has quite turned to
    the goal, so paths curve by up to some 40 cm: lines that cut the rim may go either way.)"""
    trajectories = runs(dt, None)
    behind = 0
    for start, trajectory in zip(grid(), trajectories):
        clearance = line_to_goal_clearance(start)
        if clearance < -0.25:
            behind += 1
            assert trajectory.costs.any(), start
        elif clearance > 0.3:
            assert not trajectory.costs.any(), start
    assert behind >= 12
    assert sum(bool(t.costs.any()) for t in trajectories) >= 30
