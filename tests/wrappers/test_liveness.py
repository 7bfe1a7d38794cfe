"""Liveness: every activation of the avoider ends in X1, and every supervised run reaches the goal,
from the hysteresis band itself (on ρ to within 1 nm, inside the band, exactly on R)."""

import math

import pytest

from agents import GoalStabilizer
from agents.recording import record_episode
from multigoal_env import MultigoalUnicycleEnv, UniformDisturbance
from wrappers import SupervisorWrapper

RHO, BIG_R, CENTRE = 0.5, 0.55, (0.5, 0.5)


def band_starts(bearings=24, headings=6):
    """Starts on ρ + 1 nm, in the middle of the band, on R and on R + 1 nm, every heading."""
    starts = []
    for radius in (RHO + 1e-9, 0.5 * (RHO + BIG_R), BIG_R, BIG_R + 1e-9):
        for k in range(bearings):
            b = 2 * math.pi * k / bearings
            for h in range(headings):
                theta = -math.pi + 2 * math.pi * h / headings
                starts.append((CENTRE[0] + radius * math.cos(b), CENTRE[1] + radius * math.sin(b), theta))
    return starts


def run(starts, dt, disturbance=None):
    env = SupervisorWrapper(MultigoalUnicycleEnv(scenario="paper", dt=dt, disturbance=disturbance))
    policy = GoalStabilizer(scaling=env.unwrapped.action_scaling)
    return [
        record_episode(env, policy, seed=i, options={"state": s}, max_steps=round(30.0 / dt))
        for i, s in enumerate(starts)
    ]


def check_live(trajectories):
    stuck = [k for k, t in enumerate(trajectories) if not t.success]
    assert stuck == []
    assert min(t.clearance.min() for t in trajectories) >= 0.0


def test_from_the_band_every_run_reaches_the_goal_at_a_large_period():
    check_live(run(band_starts(bearings=12, headings=3), dt=0.2))


@pytest.mark.slow
@pytest.mark.parametrize("dt", [0.2, 0.05, 0.005])
def test_from_the_whole_band_every_run_reaches_the_goal(dt):
    starts = band_starts() if dt > 0.01 else band_starts(bearings=12, headings=3)
    check_live(run(starts, dt))


@pytest.mark.slow
@pytest.mark.parametrize("dt", [0.2, 0.05])
def test_from_the_band_under_a_bounded_uniform_disturbance_every_run_reaches_the_goal(dt):
    check_live(run(band_starts(), dt, UniformDisturbance(speed=0.25, turn_rate=0.25)))
