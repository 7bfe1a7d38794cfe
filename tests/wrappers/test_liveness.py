"""Liveness: every activation of the avoider ends in X1, and every supervised run reaches the goal,
from the hysteresis band itself (on ρ to within 1 nm, inside the band, exactly on R)."""

import pytest

from benchmarks.liveness import band_starts, measure, run
from multigoal_env import UniformDisturbance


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
@pytest.mark.parametrize(("dt", "bound"), [(0.2, 0.25), (0.2, 0.5), (0.05, 0.25), (0.05, 0.5)])
def test_from_the_band_under_a_bounded_uniform_disturbance_every_run_reaches_the_goal(dt, bound):
    # Within a minute: at dt = 0.2 the certificate's tube and margin (0.1 m and 0.135 m at
    # D = 0.5) exceed the goal's room for the grown release set, and hand-backs are taken over
    # again within a step or two; runs get there, slowly (the last after 35.8 s at D = 0.5).
    check_live(run(band_starts(), dt, UniformDisturbance(speed=bound, turn_rate=bound), seconds=60.0))


@pytest.mark.slow
@pytest.mark.parametrize(
    ("dt", "bias", "seconds"), [(0.05, 0.25, 30.0), (0.05, 0.5, 60.0), (0.2, 0.25, 60.0), (0.2, 0.5, 60.0)]
)
def test_under_a_constant_bias_every_run_ends_where_the_controller_alone_ends(dt, bias, seconds):
    # Theorem 1's neighbourhood: a constant bias keeps the go-to-goal controller off the goal.
    # Supervised, every run ends within the farthest final distance of the unsupervised runs
    # (which cross the obstacle). Without the shield's grown release set (a hand-back where the
    # robust certificate takes over again at once) runs ended 1.35 m away at a bias of 0.25;
    # without the avoider's speed margin (its |p - c| ~ 0.6 m/s against 0.5 m/s), 30 of the 576
    # ended up to 1.4 m away at 0.5. At dt = 0.2, with the paper's B for activations beyond R
    # (a margin beyond A: a hair of progress per activation, undone by the bias), 130 runs ended
    # up to 1.64 m away at 0.25 (ObstacleAvoider.latch_distance). At 0.5 the goal lies inside
    # the zone the certificate keeps from the disk (0.207 m against r + M_0 = 0.235 m): with the
    # way from a far B clearing only the release disk, the approach was refused near the goal
    # each time and runs ended up to 1.13 m away; the clearing margin takes B square round.
    alone = measure(dt, "bias", bias, supervised=False, seconds=seconds)
    supervised = measure(dt, "bias", bias, supervised=True, seconds=seconds)
    assert alone.violating > 0 and supervised.violating == 0
    assert supervised.final_max <= alone.final_max + 0.01
