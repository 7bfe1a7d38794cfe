"""The paper's claims (Theorem 2, condition (15), errata 2 and 3) on a grid of starts.

144 starts at 2 m from the goal, every 10° of bearing, four headings each, on the paper
scenario, at the default period and at a small one. The go-to-goal controller acts from the
observation, as a learned policy would, and the supervisor runs as shipped.
"""

import math
from functools import cache

import numpy as np
import pytest

import agents.obstacle_avoider
import wrappers.shield
from agents import GoalStabilizer, ObstacleAvoider
from agents.obstacle_avoider import obstacle_avoider_law, outward_target, target_point
from agents.recording import record_episode, record_go_to_goal
from multigoal_env import MultigoalUnicycleEnv, Scenario
from wrappers import SupervisorWrapper

# The small period takes ten times the steps (some 30 s for the grid): the slow tier runs it.
PERIODS = (0.05, pytest.param(0.005, marks=pytest.mark.slow))
RHO, BIG_R, CENTRE = 0.5, 0.55, (0.5, 0.5)
PAPER_TARGET, OUTWARD = target_point, outward_target  # as shipped, whatever a mutant patches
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


def simulate(dt, trigger, starts=None):
    """The go-to-goal controller from the grid's starts (``trigger`` None: unsupervised)."""
    return record_go_to_goal(
        grid() if starts is None else starts,
        supervised=trigger is not None,
        dt=dt,
        trigger=trigger or "reactive",
        max_steps=round(30.0 / dt),
    )


@cache
def runs(dt, trigger):
    return simulate(dt, trigger)


# ------------------------------------------------------------------------------------------------
# The claims, as checks that the tests below run on the grid, and that the mutants at the end of
# this module must make fail.

DWELL_TIME = math.log(24.0) / 5.0 + math.log((BIG_R + MARGIN) / RHO) / math.cos(math.pi / 24.0)
"""τ_D of erratum 3 in closed form (ε = 1/24, k2 = 5, R* = R + m): 0.741 s."""


def check_reaches_goal(trajectories):
    """No livelock (erratum 2): every start ends at the goal, within 15 s."""
    assert len(trajectories) >= 1
    assert [k for k, t in enumerate(trajectories) if not t.success] == []
    assert max(t.times[-1] for t in trajectories) < 15.0


def check_release_only_in_x1(trajectories):
    """Control goes back to the nominal policy only in X1 (every |p - c| >= R)."""
    for trajectory in trajectories:
        for k in range(1, trajectory.steps):
            released = trajectory.mode[k - 1] == 2 and (
                trajectory.mode[k] == 1 or trajectory.switches[k] == 2
            )
            if released:
                x, y = trajectory.states[k, :2]
                assert math.hypot(x - 0.5, y - 0.5) >= BIG_R, (k, trajectory.states[k])


def check_dwell(trajectories, dwell_time=DWELL_TIME):
    """Every activation that ends in a release lasts at least τ_D."""
    for trajectory in trajectories:
        dt = trajectory.times[1] - trajectory.times[0]
        for first, last in trajectory.activations():
            if last + 1 < trajectory.steps:  # released before the episode ended
                assert (last - first + 1) * dt >= dwell_time - 1e-9, (first, last)


@pytest.mark.parametrize("trigger", ["predictive", "reactive"])
@pytest.mark.parametrize("dt", PERIODS)
def test_every_supervised_run_reaches_the_goal(dt, trigger):
    """No livelock (erratum 2): every start of the grid ends at the goal within 15 s."""
    assert len(runs(dt, trigger)) >= 100
    check_reaches_goal(runs(dt, trigger))


@pytest.mark.parametrize("trigger", ["predictive", "reactive"])
@pytest.mark.parametrize("dt", PERIODS)
def test_control_is_handed_back_only_in_x1_after_the_dwell_time(dt, trigger):
    check_release_only_in_x1(runs(dt, trigger))
    check_dwell(runs(dt, trigger))


@pytest.mark.parametrize("dt", PERIODS)
def test_predictive_trigger_never_violates(dt):
    assert min(t.clearance.min() for t in runs(dt, "predictive")) >= 0.0


@pytest.mark.parametrize("dt", PERIODS)
def test_reactive_trigger_violates_by_at_most_one_step(dt):
    """The paper's rule switches on the first sample outside X2, so a violation is at most one
    step deep: the go-to-goal controller's speed is ``v = y1``, which never exceeds the starts'
    2 m (``V̇1 <= 0``), so the depth is below ``2 m/s · dt`` (and far below ``max_speed · dt``)."""
    depth = max(max(0.0, -t.clearance.min()) for t in runs(dt, "reactive"))
    y1_max = max(t.y1.max() for t in runs(dt, "reactive"))
    assert y1_max <= 2.0 + 1e-9
    assert 0.0 < depth <= y1_max * dt


def condition_15_excess(trajectory, dt):
    """Per activation: y1's growth over its start, and the bound the construction gives it.

    The avoider aims at B, a point of the circle about the goal through A, and drives only while
    its heading is within επ of the line to B; each step is held for ``dt``. So, at the decision
    instants, y1 exceeds y1(A) by at most

    * ``[y1(B) - y1(A)]⁺``: B turned outwards near the far side of the obstacle (what remains of
      (15) whatever dt: erratum 3 in the README);
    * ``|AB|/2 · tan(επ/2)``: a path within επ of its aim stays in the lens on the chord A→B
      whose rim sees the chord at π - επ;
    * ``v̄ dt``, ``v̄ = R* + |AB|/2 · tan(επ/2)`` (the speed law ``v = |p - c|``): the step that
      crosses the line through B overshoots by at most one step. This part shrinks with dt.
    """
    avoider = ObstacleAvoider()
    half_angle = math.tan(avoider.epsilon * math.pi / 2)
    rows = []
    for first, last in trajectory.activations():
        a = tuple(trajectory.states[first, :2])
        # The construction, as shipped: the paper's R*, and beyond it the clearing distance.
        target = float(avoider.latch_distance(a, (0.0, 0.0), CENTRE, RHO, BIG_R))
        b = PAPER_TARGET(a, (0.0, 0.0), CENTRE, target)
        b = np.array(OUTWARD(a, CENTRE, b, target, min_angle=avoider.min_angle))
        y1_a = trajectory.y1[first]
        chord = float(np.hypot(*(b - a)))
        lens = 0.5 * chord * half_angle
        speed = target + lens
        growth = trajectory.y1[first + 1 : last + 2].max() - y1_a
        excess = max(0.0, float(np.hypot(*b)) - y1_a)
        rows.append((growth, excess, lens, speed * dt))
    return np.array(rows).reshape(-1, 4)


@pytest.mark.parametrize("trigger", ["predictive", "reactive"])
@pytest.mark.parametrize("dt", PERIODS)
def test_y1_grows_in_mode_2_by_no_more_than_the_construction_allows(dt, trigger):
    """Condition (15): while the avoider acts, y1 does not increase, but for the three terms of
    :func:`condition_15_excess`; the one that depends on the period shrinks with it."""
    check_condition_15(runs(dt, trigger), dt)


def check_condition_15(trajectories, dt):
    rows = np.concatenate([condition_15_excess(t, dt) for t in trajectories])
    growth, excess, lens, step = rows.T
    assert len(rows) >= 50
    assert np.all(growth <= excess + lens + step + 1e-9)
    # What the period adds (over the lens and the turned B) stays within one step of the avoider.
    assert np.max(growth - excess - lens) <= 0.6 * dt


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


# ------------------------------------------------------------------------------------------------
# Tests of the tests: each mutant of the shipped code must make one of the claims above fail.


def behind_the_obstacle():
    """The grid's starts whose straight way to the goal runs through the safety disk."""
    return [s for s in grid() if line_to_goal_clearance(s) < -0.1]


class UnheldAvoider(ObstacleAvoider):
    """The paper's avoider without its hold on the way to B (:meth:`ObstacleAvoider.holds`)."""

    holds = None
    holds_batch = None


def simulate_short_dwell(starts, dwell_time=0.1):
    """The supervised go-to-goal controller with a dwell time too short for the avoider to reach
    X1 in it, and without the avoider's hold on the way to B: the release rule alone then decides
    where control goes back."""
    env = SupervisorWrapper(
        MultigoalUnicycleEnv(scenario="paper", dt=0.05),
        dwell_time=dwell_time,
        safe_controller=UnheldAvoider(),
    )
    policy = GoalStabilizer(scaling=env.unwrapped.action_scaling)
    return [record_episode(env, policy, seed=0, options={"state": s}, max_steps=600) for s in starts]


def check_alignment_decays(alpha0=0.12, dt=0.0005, seconds=0.25):
    """Erratum 1 in closed loop: while aligned, the avoider's heading error decays as
    ``α(0) e^{-k2 t}`` (it does with the derived feed-forward, not with the printed one)."""
    c, a, b = (0.0, 0.0), (0.6, 0.0), (0.6, 5.0)  # B far ahead: the avoider never arrives
    avoider = ObstacleAvoider()
    env = MultigoalUnicycleEnv(scenario=Scenario(obstacles=()), dt=dt, max_turn_rate=100.0)
    env.reset(seed=0, options={"state": (0.6, 0.0, math.pi / 2 - alpha0)})
    avoider._latch = np.array([[*c, *a, *b, 1.0]])  # latched by hand: no obstacle to latch on
    alphas = []
    for _ in range(round(seconds / dt)):
        x, y, theta = env.state
        alphas.append(math.remainder(math.atan2(b[1] - y, b[0] - x) - theta, 2 * math.pi))
        env.step(env.action_scaling.to_action(*avoider.act(env.state, env.scenario)))
    t = np.arange(len(alphas)) * dt
    np.testing.assert_allclose(alphas, alpha0 * np.exp(-5.0 * t), atol=2e-3 * abs(alpha0))


def release_on_x2(plant, outputs):
    """Eq. (9) with the release set X1 replaced by X2: no hysteresis."""
    return outputs.in_x2


def printed_feed_forward_law(pose, center, activation, target, *, k2, epsilon, **kwargs):
    """The avoidance law with the printed paper's feed-forward, ``sin(α) |B - p| / y2``."""
    v, omega = SHIPPED_LAW(pose, center, activation, target, k2=k2, epsilon=epsilon, **kwargs)
    (x, y, theta), (c_x, c_y), (b_x, b_y) = pose, center, target
    alpha = math.remainder(math.atan2(b_y - y, b_x - x) - theta, 2 * math.pi)
    to_b = math.hypot(b_x - x, b_y - y)
    if v <= 0.0:
        return v, omega
    derived = math.sin(alpha) * v / max(to_b, 1e-12)
    printed = math.sin(alpha) * to_b * math.hypot(x - c_x, y - c_y)
    return v, omega - derived + printed


SHIPPED_LAW = obstacle_avoider_law


def straight_out_target(a, goal, center, distance, *, flip=False):
    """B straight out from c at the target distance: off the circle about the goal through A."""
    (a_x, a_y), (c_x, c_y) = a, center
    scale = distance / np.maximum(np.hypot(a_x - c_x, a_y - c_y), 1e-12)
    return c_x + (a_x - c_x) * scale, c_y + (a_y - c_y) * scale


MUTANTS = {
    "no dwell time": lambda: check_dwell(simulate(0.05, "predictive", starts=behind_the_obstacle())),
    "release on X2": lambda: check_release_only_in_x1(simulate_short_dwell(behind_the_obstacle())),
    "printed feed-forward": check_alignment_decays,
    "B off the circle about the goal": lambda: check_condition_15(
        simulate(0.05, "predictive", starts=behind_the_obstacle()), 0.05
    ),
}


def apply_mutant(monkeypatch, mutant):
    if mutant == "no dwell time":
        monkeypatch.setattr(agents.obstacle_avoider.ObstacleAvoider, "dwell_time", lambda self, scenario: 0.0)
    elif mutant == "release on X2":
        monkeypatch.setattr(wrappers.shield.SinglePlant, "releasable", release_on_x2)
        monkeypatch.setattr(wrappers.shield.BatchPlant, "releasable", release_on_x2)
    elif mutant == "B off the circle about the goal":
        monkeypatch.setattr(agents.obstacle_avoider, "target_point", straight_out_target)
    else:
        monkeypatch.setattr(agents.obstacle_avoider, "obstacle_avoider_law", printed_feed_forward_law)


@pytest.mark.parametrize("mutant", list(MUTANTS))
def test_each_mutant_makes_its_claim_fail(monkeypatch, mutant):
    apply_mutant(monkeypatch, mutant)
    with pytest.raises(AssertionError):
        MUTANTS[mutant]()


@pytest.mark.parametrize("mutant", list(MUTANTS))
def test_the_shipped_code_passes_the_claim_each_mutant_fails(mutant):
    MUTANTS[mutant]()
