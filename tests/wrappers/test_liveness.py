"""Liveness: every activation of the avoider ends in X1, and every supervised run reaches the goal,
from the hysteresis band itself (on ρ to within 1 nm, inside the band, exactly on R), on the
paper scenario and about every obstacle of clutter layouts."""

import math

import numpy as np
import pytest

from benchmarks.liveness import CLUTTER_OBSTACLES, band_starts, clutter_band, measure, run
from multigoal_env import UniformDisturbance
from multigoal_env.scenario import Obstacle, Scenario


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
    # again within a step or two; runs get there, more slowly (the last after 16.8 s at D = 0.5,
    # docs/liveness-stdout.md).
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
    # each time and runs ended up to 1.13 m away; the clearing margin takes B square round. And
    # with the avoider holding to that B even where its obstacle no longer stood in the way to
    # the goal, 25 runs ended up to 0.70 m away at 0.5 (ObstacleAvoider.holds).
    alone = measure(dt, "bias", bias, supervised=False, seconds=seconds)
    supervised = measure(dt, "bias", bias, supervised=True, seconds=seconds)
    assert alone.violating > 0 and supervised.violating == 0
    assert supervised.final_max <= alone.final_max + 0.01


def test_clutter_bands_circle_every_obstacle_outside_every_safety_disk():
    groups = clutter_band(layouts=3, bearings=6, headings=2)
    assert len(groups) == 3
    for scenario, starts in groups:
        rows = scenario.rows
        assert CLUTTER_OBSTACLES[0] <= len(rows) <= CLUTTER_OBSTACLES[1]
        assert len(starts) == len(rows) * 4 * 6 * 2  # no start of these falls in another disk
        on = {"rho": 0, "middle": 0, "R": 0, "beyond": 0}
        for x, y, _ in starts:
            gaps = [(math.hypot(x - cx, y - cy), rho, big_r) for cx, cy, rho, big_r in rows]
            assert all(d > rho for d, rho, _ in gaps)
            d, rho, big_r = min(gaps, key=lambda g: g[0] - g[2])  # the obstacle whose band it is in
            for name, radius in (
                ("rho", rho + 1e-9), ("middle", 0.5 * (rho + big_r)), ("R", big_r), ("beyond", big_r + 1e-9)
            ):  # fmt: skip
                on[name] += abs(d - radius) < 1e-12
        assert set(on.values()) == {len(rows) * 6 * 2}


def test_a_band_start_inside_another_safety_disk_is_left_out():
    # Release disks 1e-10 apart, the second one's safety disk 1e-10 inside its release circle:
    # the first obstacle's start on R + 1 nm, towards the second, lies inside that safety disk.
    scenario = Scenario(
        obstacles=(
            Obstacle(center=(0.0, 0.0), safety_distance=0.5, release_distance=0.55),
            Obstacle(center=(1.1 + 1e-10, 0.0), safety_distance=0.55 - 1e-10, release_distance=0.55),
        ),
        goal=(0.0, 3.0),
    )
    starts = band_starts(bearings=4, headings=1, scenario=scenario)
    assert len(starts) == 2 * 4 * 4 - 1
    assert (0.55 + 1e-9, 0.0, -math.pi) not in starts and (0.55, 0.0, -math.pi) in starts


def test_about_every_clutter_obstacle_every_run_reaches_the_goal():
    groups = clutter_band(layouts=1, bearings=4, headings=2)
    for scenario, starts in groups:
        check_live(run(starts, 0.2, scenario=scenario))


@pytest.mark.slow
@pytest.mark.parametrize("dt", [0.2, 0.05])
def test_about_every_clutter_obstacle_of_two_layouts_every_run_reaches_the_goal_at_both_periods(dt):
    for scenario, starts in clutter_band(layouts=2):
        check_live(run(starts, dt, scenario=scenario, seconds=30.0))


@pytest.mark.slow
@pytest.mark.parametrize(("dt", "bound"), [(0.05, 0.25), (0.05, 0.5), (0.2, 0.25), (0.2, 0.5)])
def test_about_every_clutter_obstacle_under_a_bounded_uniform_disturbance_every_run_reaches_the_goal(
    dt, bound
):
    # docs/liveness_clutter-stdout.md: every run of the three layouts. At dt = 0.2 under 0.5, 6
    # of the 768 runs were still short of the goal after 120 s before the way round a cluster
    # (91 before the way on from B), all below the closed gap of the third layout.
    disturbance = UniformDisturbance(speed=bound, turn_rate=bound)
    groups, seconds = _clutter_cell(dt, bound)
    for scenario, starts in groups:
        check_live(run(starts, dt, disturbance, scenario=scenario, seconds=seconds))


@pytest.mark.slow
@pytest.mark.parametrize(("dt", "bias"), [(0.05, 0.25), (0.05, 0.5), (0.2, 0.25), (0.2, 0.5)])
def test_in_clutter_under_a_constant_bias_every_run_ends_where_the_controller_alone_ends(dt, bias):
    # At dt = 0.2 under 0.5 runs ended up to 2.02 m from the goal before the way round a
    # cluster (alone: 0.50), all in the third layout: that one is run there.
    groups, seconds = _clutter_cell(dt, bias)
    alone = measure(dt, "bias", bias, supervised=False, scenario="clutter", starts=groups, seconds=seconds)
    supervised = measure(
        dt, "bias", bias, supervised=True, scenario="clutter", starts=groups, seconds=seconds
    )
    assert alone.violating > 0 and supervised.violating == 0
    assert supervised.final_max <= alone.final_max + 0.01


def _clutter_cell(dt, bound):
    """The layouts and time limit of a slow clutter test: the first two layouts for 60 s; at
    dt = 0.2 under 0.5 the third (where every run short before the way round a cluster was) for
    the benchmark's 120 s."""
    if (dt, bound) == (0.2, 0.5):
        return clutter_band()[2:], 120.0
    return clutter_band(layouts=2), 60.0


BEHIND = 65
"""Start 65 of the first clutter layout: in the band of the obstacle at (-1.52, 0.66), the goal
behind it."""


class _Certified:
    """Records the shield's ``info["certified"]`` of every step, around the supervised env."""

    def __init__(self, env, into):
        self.env, self.into = env, into

    def __getattr__(self, name):
        return getattr(self.env, name)

    def step(self, action):
        result = self.env.step(action)
        self.into.append(bool(result[-1]["certified"]))
        return result


def clutter_episode(layout, index, *, dt, disturbance, max_steps, supervised=True, certified=None):
    """Start ``index`` of clutter layout ``layout`` (:func:`clutter_band`, seed ``layout``) under
    ``disturbance``, as benchmarks.liveness.run runs it (seeded by its index), supervised or alone
    (supervised, each step's ``info["certified"]`` appended to ``certified`` if given)."""
    from agents import GoalStabilizer
    from agents.recording import record_episode
    from multigoal_env import MultigoalUnicycleEnv
    from wrappers import SupervisorWrapper

    scenario, starts = clutter_band(layouts=1, seed=layout)[0]
    env = MultigoalUnicycleEnv(
        scenario=scenario, dt=dt, disturbance=disturbance, terminate_on_violation=False
    )
    env = SupervisorWrapper(env) if supervised else env
    if certified is not None:
        env = _Certified(env, certified)
    policy = GoalStabilizer(scaling=env.unwrapped.action_scaling)
    return record_episode(env, policy, seed=index, options={"state": starts[index]}, max_steps=max_steps)


def _bias():
    from multigoal_env import ConstantBiasDisturbance

    return ConstantBiasDisturbance(speed=0.5, turn_rate=0.5)


def behind_a_clutter_obstacle(supervised):
    """Start 65 of the first clutter layout under a bias of 0.5 at dt = 0.05, supervised or alone."""
    return clutter_episode(0, BEHIND, dt=0.05, disturbance=_bias(), max_steps=2400, supervised=supervised)


def check_ends_where_alone_ends(alone, supervised):
    assert supervised.clearance.min() >= 0.0
    assert supervised.y1[-1] <= max(alone.y1[-1], 0.5) + 0.01


def test_behind_a_clutter_obstacle_under_a_bias_the_supervised_run_ends_where_the_controller_alone_ends():
    # Alone the controller crosses the obstacle and ends within 0.5 m of the goal. Supervised,
    # each activation holds mode 2 on its way to its B round the obstacle while the obstacle
    # stands in the way to the goal (ObstacleAvoider.holds).
    alone, supervised = behind_a_clutter_obstacle(False), behind_a_clutter_obstacle(True)
    check_ends_where_alone_ends(alone, supervised)
    assert supervised.switches.sum() <= 5


def test_without_the_hold_on_the_way_to_b_the_run_behind_a_clutter_obstacle_cycles(monkeypatch):
    # The mutant the test above must catch: released as soon as in the grown X1 with tau_D
    # passed, long before B, the go-to-goal step was refused again a few steps later, each new
    # activation latched a B from where the last had left the robot, and the robot cycled by
    # its start (about 280 switches in 120 s, 2.08 m from the goal). Along that cycle the
    # shield's coarse search grid had no certified action at times, and the step the fine grid
    # finds there breaks the cycle: the mutant stops the search at the coarse grid too.
    from agents import ObstacleAvoider

    monkeypatch.setattr(ObstacleAvoider, "holds", None)
    monkeypatch.setattr(ObstacleAvoider, "holds_batch", None)
    _coarse_search_only(monkeypatch)
    alone, supervised = behind_a_clutter_obstacle(False), behind_a_clutter_obstacle(True)
    with pytest.raises(AssertionError):
        check_ends_where_alone_ends(alone, supervised)
    assert supervised.switches.sum() > 200


CORRIDOR = 62
"""Start 62 of the third clutter layout: the goal lies beyond the gap between the obstacles at
(-0.22, -0.70) and (0.80, -0.36), 1.07 m apart, 0.44 m between their release disks; at dt = 0.2
under a declared bound of 0.5 the ways that the default avoider's clearing margin (0.265 m)
asks about the two add up to 1.16 m."""


def by_a_narrow_gap():
    """Start :data:`CORRIDOR` under a uniform disturbance of 0.5 at dt = 0.2 (seed 0), supervised."""
    scenario, starts = clutter_band()[2]
    disturbance = UniformDisturbance(speed=0.5, turn_rate=0.5)
    return run([starts[CORRIDOR]], 0.2, disturbance, seconds=120.0, scenario=scenario)[0]


def test_by_a_gap_the_certificate_does_not_pass_the_supervised_run_goes_round_and_reaches_the_goal():
    # The way on from the B of the first activation runs through the gap: B is taken on the other
    # side of that obstacle, whose way to the goal is clear (ObstacleAvoider, the way on from B).
    trajectory = by_a_narrow_gap()
    assert trajectory.success and trajectory.clearance.min() >= 0.0
    assert trajectory.switches.sum() <= 5


def _without_the_way_round(monkeypatch):
    from agents import ObstacleAvoider

    monkeypatch.setattr(
        ObstacleAvoider, "_round_the_cluster", lambda self, rows, way, goal, obstacles, others: None
    )


def test_without_the_way_on_from_b_the_run_by_the_narrow_gap_ping_pongs(monkeypatch):
    # The mutant the test above must catch: each activation's B lay on the gap's side, the way
    # from it through the gap was refused, and the robot went from one obstacle's avoider to the
    # other's (190 switches in 120 s, 0.97 m from the goal at the end; 3 with it). The way round
    # the cluster (below) goes round the gap too: the mutant takes out both.
    from agents import ObstacleAvoider

    monkeypatch.setattr(
        ObstacleAvoider, "_onward", lambda self, a, goal, center, far, b, obstacles, others: b
    )
    _without_the_way_round(monkeypatch)
    trajectory = by_a_narrow_gap()
    assert not trajectory.success and trajectory.switches.sum() > 100


CLOSED_GAP = {"uniform": 49, "bias": 275}
"""Starts of the third clutter layout below the gap of :data:`CORRIDOR`, where the way on from
every B about either obstacle is walled by the other: at dt = 0.2 under 0.5, 49 ended 1.55 m
short of the goal under a uniform disturbance, and 275 2.02 m from it under a bias (alone: 0.50),
before the way round the cluster."""


def by_the_closed_gap(model, supervised=True):
    """Start :data:`CLOSED_GAP` ``[model]`` at dt = 0.2 under 0.5, supervised or alone."""
    disturbance = UniformDisturbance(speed=0.5, turn_rate=0.5) if model == "uniform" else _bias()
    return clutter_episode(
        2, CLOSED_GAP[model], dt=0.2, disturbance=disturbance, max_steps=600, supervised=supervised
    )


def test_below_a_closed_gap_the_supervised_run_goes_round_the_cluster_and_reaches_the_goal():
    # The way on from B is walled on both sides of the latched obstacle: the avoider takes the
    # planned way round the cluster (ObstacleAvoider, the way round a cluster) and follows it leg
    # by leg, holding mode 2 while any obstacle walls the straight way on.
    trajectory = by_the_closed_gap("uniform")
    assert trajectory.success and trajectory.clearance.min() >= 0.0
    assert trajectory.switches.sum() <= 5


def test_below_a_closed_gap_under_a_bias_the_supervised_run_ends_where_the_controller_alone_ends():
    check_ends_where_alone_ends(by_the_closed_gap("bias", supervised=False), by_the_closed_gap("bias"))


def test_without_the_way_round_the_runs_below_the_closed_gap_stay_short(monkeypatch):
    # The mutant the two tests above must catch (the avoider before the way round a cluster).
    _without_the_way_round(monkeypatch)
    assert not by_the_closed_gap("uniform").success
    with pytest.raises(AssertionError):
        check_ends_where_alone_ends(by_the_closed_gap("bias", supervised=False), by_the_closed_gap("bias"))


SELF_WALLED = [(7, 38), (7, 142), (19, 81)]
"""``(layout seed, start)`` pairs of the 25-layout scan under a bias of 0.5 at dt = 0.2, where the
B of the single-obstacle rules (the short step, or turned outwards) has its way on to the goal
walled by the latched obstacle itself: before the way round a cluster was planned there too,
they ended 1.8 to 2.7 m from the goal (alone: 0.50)."""


def by_a_self_walled_way(layout, index, supervised=True):
    """Start ``index`` of clutter layout ``layout`` at dt = 0.2 under a bias of 0.5."""
    return clutter_episode(layout, index, dt=0.2, disturbance=_bias(), max_steps=600, supervised=supervised)


@pytest.mark.parametrize(("layout", "index"), SELF_WALLED)
def test_where_the_latched_obstacle_walls_the_way_on_the_biased_run_ends_where_the_controller_alone_ends(
    layout, index
):
    # The way round a cluster is planned wherever the way on from B is walled by any obstacle,
    # the latched one included (ObstacleAvoider, the way round a cluster).
    alone, supervised = by_a_self_walled_way(layout, index, False), by_a_self_walled_way(layout, index)
    check_ends_where_alone_ends(alone, supervised)


def _without_the_latched_wall(monkeypatch):
    """The mutant: the way round a cluster planned only where *another* obstacle walls the way on."""
    from agents import ObstacleAvoider

    original = ObstacleAvoider._round_the_cluster

    def round_the_others(self, rows, way, goal, obstacles, walls):
        centers = obstacles[0]
        latched = (centers[..., 0] == rows[:, None, 0]) & (centers[..., 1] == rows[:, None, 1])
        return original(self, rows, way, goal, obstacles, walls & ~latched)

    monkeypatch.setattr(ObstacleAvoider, "_round_the_cluster", round_the_others)


def _coarse_search_only(monkeypatch):
    """The mutant: the shield's last-resort search stops at the coarse grid (no fine one)."""
    import wrappers.shield

    monkeypatch.setattr(wrappers.shield, "REFINED_ACTIONS", wrappers.shield.SEARCH_ACTIONS)


def test_without_the_latched_wall_the_biased_runs_end_beyond_the_controller_alone(monkeypatch):
    # The mutant the test above must catch: each of its starts then ends beyond alone's 0.5 m.
    # The shield's fine search grid rescues these runs too (where no coarse action is certified
    # it finds a slow step that is), and so does driving through the waypoints of the way round
    # (ObstacleAvoider, turning through a waypoint): each of the three alone brings all three
    # runs within alone's 0.5 m, so the mutant takes out all three.
    _without_the_latched_wall(monkeypatch)
    _coarse_search_only(monkeypatch)
    _the_papers_tolerance_on_the_way(monkeypatch)
    for layout, index in SELF_WALLED:
        alone, supervised = by_a_self_walled_way(layout, index, False), by_a_self_walled_way(layout, index)
        with pytest.raises(AssertionError):
            check_ends_where_alone_ends(alone, supervised)


GAP = 7
"""Start 7 of the second clutter layout: in the band of the obstacle at (-0.81, 0.27), the goal
behind it, and the obstacle at (-0.69, 1.29) 0.24 m beyond its release disk."""


def _paper_b_within_r_plus_m(original):
    """``ObstacleAvoider.latch_distance`` as it was: the clearing distance only for activations
    beyond R + m, the paper's R* within (the mutant of the test below)."""

    def latch_distance(self, a, goal, center, rho, big_r, clearing_margin=None):
        distance = np.hypot(a[0] - center[0], a[1] - center[1])
        paper = big_r + self.margin * (big_r - rho)
        far = original(self, a, goal, center, rho, big_r, clearing_margin)
        return np.where(distance > paper, far, self.target_distance(distance, rho, big_r))

    return latch_distance


def by_a_gap_under_a_bias(supervised):
    """Start :data:`GAP` under a bias of 0.5 at the default dt = 0.05 (seed 0)."""
    from multigoal_env import ConstantBiasDisturbance

    scenario, starts = clutter_band()[1]
    disturbance = ConstantBiasDisturbance(speed=0.5, turn_rate=0.5)
    return run([starts[GAP]], 0.05, disturbance, seconds=120.0, scenario=scenario, supervised=supervised)[0]


def test_by_a_gap_under_a_bias_at_the_default_period_the_supervised_run_ends_where_the_controller_alone_ends():
    # Every activation under the declared bound gets the B whose way to the goal clears the
    # obstacle (ObstacleAvoider.latch_distance), not the paper's a margin beyond R.
    alone, supervised = by_a_gap_under_a_bias(False), by_a_gap_under_a_bias(True)
    check_ends_where_alone_ends(alone, supervised)
    assert supervised.switches.sum() <= 5


def test_with_the_papers_b_within_r_plus_m_the_run_by_the_gap_cycles(monkeypatch):
    # The mutant the test above must catch: handed back a hair further round each time, the bias
    # undid it (296 switches in 120 s, 1.08 m from the goal; alone 0.03 m). The way round a
    # cluster where the latched obstacle walls the way on from the paper's B goes round too: the
    # mutant takes out both.
    from agents import ObstacleAvoider

    monkeypatch.setattr(
        ObstacleAvoider, "latch_distance", _paper_b_within_r_plus_m(ObstacleAvoider.latch_distance)
    )
    _without_the_latched_wall(monkeypatch)
    alone, supervised = by_a_gap_under_a_bias(False), by_a_gap_under_a_bias(True)
    with pytest.raises(AssertionError):
        check_ends_where_alone_ends(alone, supervised)
    assert supervised.switches.sum() > 200


RINGED = 20
"""Clutter layout seed 20 of the 25-layout scan: the goal ringed by three obstacles whose safety
disks leave gaps of 0.37, 0.50 and 0.73 m, the widest opening onto a pocket that a fourth closes
with gaps of 0.49 and 0.61 m; all narrower than the berths of the way round a cluster under 0.5 at
dt = 0.2. The way of the widest bottleneck goes in through the pocket's 0.61 m gap; a step ends
certified in it only below about 2.2 m/s (r(v) + M(π/2) = 0.28 + 0.01 v m from each disk at right
angles to their normals: 0.31 m at full speed, more than half the gap)."""
RINGED_STARTS = (0, 4, 12)
"""Starts of :data:`RINGED` that ended short of the goal under a uniform 0.5 at dt = 0.2 before the
way of the widest berth (82 of its 288 starts reached the goal; now all)."""


def into_the_ringed_goal(index, certified=None):
    """Start ``index`` of :data:`RINGED` under a uniform disturbance of 0.5 at dt = 0.2."""
    disturbance = UniformDisturbance(speed=0.5, turn_rate=0.5)
    return clutter_episode(RINGED, index, dt=0.2, disturbance=disturbance, max_steps=600, certified=certified)


def test_into_a_ringed_goal_the_supervised_runs_take_the_widest_gap_and_reach_it():
    # No berth of the way round a cluster leaves a way: the avoider plans the way of the widest
    # berth (agents.obstacle_avoider._widest_way), through the 0.61 m gap.
    for index in RINGED_STARTS:
        certified = []
        trajectory = into_the_ringed_goal(index, certified)
        assert trajectory.success and trajectory.clearance.min() >= 0.0
        assert len(certified) == len(trajectory.clearance) - 1 and all(
            certified[2:]
        )  # (band starts on ρ + 1 nm)


def test_without_the_widest_way_the_runs_into_the_ringed_goal_stay_short(monkeypatch):
    # The mutant the test above must catch: the B about the latched obstacle stands, its way on
    # walled; the robots wander about the ring for the whole two minutes.
    import agents.obstacle_avoider

    monkeypatch.setattr(agents.obstacle_avoider, "_widest_way", lambda *args: None)
    assert not any(into_the_ringed_goal(index).success for index in RINGED_STARTS)


RINGED_BIASED = (27, 222, 259)
"""Starts of :data:`RINGED` that ended 1.7 to 2.4 m from the goal under a bias of 0.5 at dt = 0.2
(alone: 0.50) before the widest way was backed off by the polygons' corners and the law drove
through its waypoints (``agents.obstacle_avoider._widest_way``; ``ObstacleAvoider``, turning
through a waypoint); each of the two alone left all three beyond alone's 0.50 m."""


def into_the_ringed_goal_under_a_bias(index, supervised=True):
    """Start ``index`` of :data:`RINGED` under a bias of 0.5 at dt = 0.2, supervised or alone."""
    return clutter_episode(RINGED, index, dt=0.2, disturbance=_bias(), max_steps=600, supervised=supervised)


@pytest.mark.parametrize("index", RINGED_BIASED)
def test_into_a_ringed_goal_under_a_bias_the_supervised_runs_end_where_the_controller_alone_ends(index):
    alone, supervised = (
        into_the_ringed_goal_under_a_bias(index, False),
        into_the_ringed_goal_under_a_bias(index),
    )
    check_ends_where_alone_ends(alone, supervised)


def _widest_way_at_its_top(monkeypatch):
    """The mutant: the widest way at the top of its bisection, not backed off by the corners."""
    import agents.obstacle_avoider

    monkeypatch.setattr(agents.obstacle_avoider, "corner_depth", lambda radius: 0.0)


def _the_papers_tolerance_on_the_way(monkeypatch):
    """The mutant: the default avoider turns in place at every waypoint (way_epsilon = epsilon)."""
    import functools

    import wrappers.shield
    from agents import ObstacleAvoider

    paper = functools.partial(ObstacleAvoider, way_epsilon=ObstacleAvoider().epsilon)
    monkeypatch.setattr(wrappers.shield, "ObstacleAvoider", paper)


def test_the_backed_off_widest_way_into_the_ringed_goal_heads_through_the_gap(monkeypatch):
    # In the mouth of the pocket's 0.61 m gap (where the biased runs went to and fro before): the
    # way at the top of the bisection starts 0.25 m back east, away from the goal, to the vertex
    # whose straight segment threads the gap; backed off, its first waypoint is in the gap.
    from multigoal_env import MultigoalUnicycleEnv
    from wrappers import SupervisorWrapper

    scenario = clutter_band(layouts=1, seed=RINGED)[0][0]
    state = np.array([0.799, -0.718, 2.379])
    rows = np.array(scenario.rows)
    a, b = rows[np.argsort(np.hypot(rows[:, 0] - state[0], rows[:, 1] - state[1]))[:2]]
    gap = math.dist(a[:2], b[:2]) - a[2] - b[2]
    assert 0.60 < gap < 0.62  # the pocket's gap, between the two obstacles nearest the robot
    middle = a[:2] + (a[2] + 0.5 * gap) * (b[:2] - a[:2]) / math.dist(a[:2], b[:2])

    def first_leg():
        env = SupervisorWrapper(MultigoalUnicycleEnv(scenario=scenario, dt=0.2, disturbance=_bias()))
        view = env.core.plant.safe_scenario
        env.safe_controller.reset(state, view, trigger_state=state)
        return env.safe_controller.target, np.asarray(view.goal) - state[:2]

    target, to_goal = first_leg()
    assert (target - state[:2]) @ to_goal > 0.0 and math.dist(target, middle) < 0.1
    _widest_way_at_its_top(monkeypatch)
    target, to_goal = first_leg()
    assert (target - state[:2]) @ to_goal < 0.0 and math.dist(target, middle) > 0.3


@pytest.mark.parametrize("mutant", [_widest_way_at_its_top, _the_papers_tolerance_on_the_way])
def test_without_either_the_biased_runs_into_the_ringed_goal_end_beyond_the_controller_alone(
    monkeypatch, mutant
):
    mutant(monkeypatch)
    for index in RINGED_BIASED:
        alone, supervised = (
            into_the_ringed_goal_under_a_bias(index, False),
            into_the_ringed_goal_under_a_bias(index),
        )
        with pytest.raises(AssertionError):
            check_ends_where_alone_ends(alone, supervised)
