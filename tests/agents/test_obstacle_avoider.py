"""Controller 2, the paper's avoidance law, with its errata."""

import itertools
import math
import re

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from agents import ObstacleAvoider, obstacle_avoider_law, target_point
from agents.obstacle_avoider import clearing_distance, outward_target
from multigoal_env import MultigoalUnicycleEnv, Obstacle, Scenario, paper_scenario
from multigoal_env.mathops import wrap_angle

PAPER = paper_scenario()
angles = st.floats(-math.pi, math.pi, allow_nan=False)


def cross(u, v):
    return u[0] * v[1] - u[1] * v[0]


@given(bearing=angles, depth=st.floats(-0.05, 0.3))
def test_target_point_geometry(bearing, depth):
    # A at distance ρ - depth from the paper's obstacle centre, in any direction.
    c, g = np.array([0.5, 0.5]), np.zeros(2)
    a = c + (0.5 - depth) * np.array([math.cos(bearing), math.sin(bearing)])
    distance = 0.555
    b = np.array(target_point((a[0], a[1]), (0.0, 0.0), (c[0], c[1]), distance))
    assert np.linalg.norm(b - g) == pytest.approx(np.linalg.norm(a - g), abs=1e-12)
    assert np.linalg.norm(b - c) == pytest.approx(distance, abs=1e-9)
    side_a, side_b = cross(c - g, a - g), cross(c - g, b - g)
    assert side_a * side_b >= 0.0 or abs(side_a) < 1e-12


def test_target_point_on_the_line_goal_centre_goes_left():
    # A between the goal and c (the paper's point D): footnote 3, a deterministic side.
    d = 0.5 - 0.5 / math.sqrt(2)
    b = target_point((d, d), (0.0, 0.0), (0.5, 0.5), 0.555)
    assert cross((0.5, 0.5), b) > 0.0  # left of goal -> c
    assert math.dist(b, (0.5, 0.5)) == pytest.approx(0.555)


def test_target_point_without_intersection_is_finite_on_the_line():
    # A far beyond c on the line: the circles do not meet; B falls back onto the line.
    b = target_point((3.0, 3.0), (0.0, 0.0), (0.5, 0.5), 0.555)
    assert np.all(np.isfinite(b))
    assert b == pytest.approx((3.0, 3.0))
    b = target_point((0.0, 0.0), (0.0, 0.0), (0.5, 0.5), 0.555)  # A at the goal
    assert b == pytest.approx((0.0, 0.0))


@given(bearing=angles, depth=st.floats(0.0, 0.2))
def test_outward_target_heads_out_steeply_enough(bearing, depth):
    c = np.array([0.5, 0.5])
    a = c + (0.5 - depth) * np.array([math.cos(bearing), math.sin(bearing)])
    b_paper = np.array(target_point((a[0], a[1]), (0.0, 0.0), (c[0], c[1]), 0.555))
    beta = 1.5 * math.pi / 24
    b = np.array(outward_target((a[0], a[1]), (c[0], c[1]), (b_paper[0], b_paper[1]), 0.555, min_angle=beta))
    assert np.linalg.norm(b - c) == pytest.approx(0.555, abs=1e-9)
    direction = (b - a) / np.linalg.norm(b - a)
    normal = (a - c) / np.linalg.norm(a - c)
    assert np.dot(direction, normal) >= math.sin(beta) - 1e-9
    if np.dot(b_paper - a, normal) >= np.linalg.norm(b_paper - a) * math.sin(beta):
        np.testing.assert_array_equal(b, b_paper)  # the paper's B when it is steep enough
    else:  # turned on the side of the paper's B
        assert cross(normal, direction) * cross(normal, b_paper - a) > 0.0


def run_aligned_phase(alpha0, dt=0.0005, seconds=0.25, law=obstacle_avoider_law):
    """The avoider towards a far B, from a heading error α0 within επ; returns t and α(t)."""
    c, a, b = (0.0, 0.0), (0.6, 0.0), (0.6, 5.0)  # B far ahead: the law never arrives
    env = MultigoalUnicycleEnv(scenario=Scenario(obstacles=()), dt=dt, max_turn_rate=100.0)
    env.reset(seed=0, options={"state": (0.6, 0.0, math.pi / 2 - alpha0)})
    alphas = []
    for _ in range(round(seconds / dt)):
        x, y, theta = env.state
        alphas.append(wrap_angle(math.atan2(b[1] - y, b[0] - x) - theta))
        v, omega = law((x, y, theta), c, a, b, k2=5.0, epsilon=1.0 / 24.0)
        env.step(env.action_scaling.to_action(v, omega))
    return np.arange(len(alphas)) * dt, np.array(alphas)


@pytest.mark.parametrize("alpha0", [0.12, -0.08])
def test_erratum_1_derived_feed_forward_gives_exponential_decay(alpha0):
    t, alpha = run_aligned_phase(alpha0)
    np.testing.assert_allclose(alpha, alpha0 * np.exp(-5.0 * t), atol=2e-3 * abs(alpha0))


def printed_law(pose, center, activation, target, *, k2, epsilon):
    """The printed paper's law: feed-forward sin(α) |B - p| / y2, i.e. sin(α) |B - p| |p - c|."""
    (x, y, theta), (c_x, c_y), (b_x, b_y) = pose, center, target
    alpha = wrap_angle(math.atan2(b_y - y, b_x - x) - theta)
    aligned = abs(alpha) <= epsilon * math.pi
    v = math.hypot(x - c_x, y - c_y) if aligned else 0.0
    ff = math.sin(alpha) * math.hypot(b_x - x, b_y - y) * math.hypot(x - c_x, y - c_y)
    return v, k2 * alpha + (ff if aligned else 0.0)


def test_erratum_1_printed_feed_forward_does_not():
    t, alpha = run_aligned_phase(0.12, law=printed_law)
    assert np.max(np.abs(alpha - 0.12 * np.exp(-5.0 * t))) > 0.05 * 0.12


def test_turn_on_the_spot_then_drive_to_b_then_stop():
    avoider = ObstacleAvoider()
    state = np.array([0.5, 1.0, 0.0])  # on the ρ circle, due north of c, facing east
    avoider.reset(state, PAPER)
    b = avoider.target
    assert math.dist(b, (0.5, 0.5)) == pytest.approx(0.555)
    env = MultigoalUnicycleEnv(scenario="paper", dt=0.01)
    env.reset(seed=0, options={"state": tuple(state)})
    for _ in range(400):
        env.step(env.action_scaling.to_action(*avoider.act(env.state, env.scenario)))
    assert env.outputs.in_x1  # arrived past B, in X1
    assert avoider.act(env.state, env.scenario) == (0.0, 0.0)  # and waits there
    assert np.linalg.norm(env.state[:2] - b) < 0.02


@given(
    x=st.floats(-0.2, 1.2),
    y=st.floats(-0.2, 1.2),
    theta=angles,
    ax=st.floats(-0.2, 1.2),
    ay=st.floats(-0.2, 1.2),
)
def test_outputs_are_finite_everywhere(x, y, theta, ax, ay):
    avoider = ObstacleAvoider()
    avoider.reset((ax, ay, 0.0), PAPER)
    v, omega = avoider.act((x, y, theta), PAPER)
    assert math.isfinite(v) and math.isfinite(omega)
    assert v >= 0.0


def test_singular_points():
    avoider = ObstacleAvoider()
    avoider.reset((0.5, 0.5, 0.0), PAPER)  # activated at the centre itself
    assert all(math.isfinite(u) for u in avoider.act((0.5, 0.5, 0.0), PAPER))
    b = avoider.target
    assert all(math.isfinite(u) for u in avoider.act((b[0], b[1], 1.0), PAPER))  # at B
    empty = Scenario(obstacles=())
    avoider.reset((1.0, 1.0, 0.0), empty)
    assert avoider.act((1.0, 1.0, 0.0), empty) == (0.0, 0.0)


def test_latches_the_obstacle_that_triggered():
    scenario = Scenario(
        obstacles=(Obstacle((0.0, 0.0), 0.5, 0.55), Obstacle((1.3, 0.0), 0.5, 0.55)),
        goal=(0.65, -3.0),
    )
    avoider = ObstacleAvoider()
    # Nearer the first obstacle now, but the predicted state would violate the second. A is
    # beyond R + m of either; the long chords run through the other's release disk, so B is the
    # paper's short step: a margin beyond A.
    avoider.reset((0.64, 0.0, 0.0), scenario, trigger_state=(0.82, 0.0, 0.0))
    assert math.dist(avoider.target, (1.3, 0.0)) == pytest.approx(0.66 + 0.005, abs=1e-9)
    avoider.reset((0.64, 0.0, 0.0), scenario)
    assert math.dist(avoider.target, (0.0, 0.0)) == pytest.approx(0.64 + 0.005, abs=1e-9)


def test_activation_beyond_r_pushes_further_out():
    avoider = ObstacleAvoider()
    # 0.7 from c, already in X1, on the goal's side: its way to the goal is clear, B a margin out.
    avoider.reset((0.3, -0.15, 0.0), PAPER)
    assert math.dist((0.3, -0.15), (0.5, 0.5)) == pytest.approx(0.68, abs=1e-2)
    assert math.dist(avoider.target, (0.5, 0.5)) == pytest.approx(math.dist((0.3, -0.15), (0.5, 0.5)) + 0.005)
    # Behind the obstacle: B far enough round the circle about the goal that the straight way
    # from it to the goal clears the release disk (the activation makes progress).
    a = (0.5, 1.2)  # 0.7 from c
    avoider.reset((*a, 0.0), PAPER)
    b = avoider.target
    assert math.dist(b, (0.5, 0.5)) == pytest.approx(
        clearing_distance(a, (0.0, 0.0), (0.5, 0.5), 0.555, min_angle=avoider.min_angle)
    )
    # the straight way from B to the goal misses the release disk
    t = np.clip(np.dot((0.5, 0.5), b) / np.dot(b, b), 0.0, 1.0)
    assert math.dist(t * np.asarray(b), (0.5, 0.5)) > 0.555


@given(bearing=angles, distance=st.floats(0.56, 2.0))
def test_the_latch_distance_is_the_papers_inside_the_release_disk_and_clears_beyond(bearing, distance):
    avoider = ObstacleAvoider()
    a = (0.5 + distance * math.cos(bearing), 0.5 + distance * math.sin(bearing))
    target = avoider.latch_distance(a, (0.0, 0.0), (0.5, 0.5), 0.5, 0.55)
    assert target >= max(distance, 0.55) + 0.005 - 1e-12
    inside = avoider.latch_distance(
        (0.5 + 0.52 * math.cos(bearing), 0.5 + 0.52 * math.sin(bearing)), (0.0, 0.0), (0.5, 0.5), 0.5, 0.55
    )
    assert inside == pytest.approx(0.555)  # in the band: the paper's R* = R + m


def test_default_dwell_time_is_derived_from_the_gains():
    avoider = ObstacleAvoider()
    expected = math.log(24.0) / 5.0 + math.log(0.555 / 0.5) / math.cos(math.pi / 24)
    assert avoider.dwell_time(PAPER) == pytest.approx(expected)
    assert expected == pytest.approx(0.741, abs=5e-4)
    assert ObstacleAvoider(k2=10.0).dwell_time(PAPER) < expected


@given(bearing=angles, distance=st.floats(0.5005, 0.5495), theta=angles)
def test_predict_from_observations_equals_act(bearing, distance, theta):
    # States in the hysteresis band ρ < |p - c| < R of the paper's obstacle, every bearing.
    x, y = 0.5 + distance * math.cos(bearing), 0.5 + distance * math.sin(bearing)
    env = MultigoalUnicycleEnv(scenario="paper")
    out = env.outputs_at((x, y, theta))
    assert out.in_x2 and not out.in_x1
    assume(abs(x - y) > 1e-4)  # off the line goal-centre, where float32 may flip B's side
    # ... and off the boundary where outward_target starts to turn B.
    b_paper = np.array(target_point((x, y), (0.0, 0.0), (0.5, 0.5), 0.555))
    normal = np.array([x - 0.5, y - 0.5]) / math.hypot(x - 0.5, y - 0.5)
    steepness = np.dot(b_paper - (x, y), normal) / np.linalg.norm(b_paper - (x, y))
    assume(abs(steepness - math.sin(1.5 * math.pi / 24)) > 1e-4)
    obs, _ = env.reset(seed=0, options={"state": (x, y, theta)})
    from_obs, from_state = ObstacleAvoider(), ObstacleAvoider()
    from_state.reset(env.state, env.scenario)
    expected = env.action_scaling.to_action(*from_state.act(env.state, env.scenario))
    action, _ = from_obs.predict(obs, episode_start=np.array([True]))
    b_state, b_obs = from_state.target, from_obs.target  # B in world and goal frames (goal at 0)
    np.testing.assert_allclose(b_obs, b_state, atol=1e-5)
    alpha = wrap_angle(math.atan2(b_state[1] - y, b_state[0] - x) - theta)
    assume(abs(abs(alpha) - math.pi / 24) > 1e-3)
    np.testing.assert_allclose(action, expected, atol=2e-4)


def test_predict_batch_latches_per_row_and_relatches_on_episode_start():
    env = MultigoalUnicycleEnv(scenario="paper")
    starts = [(0.5, 1.02, 0.0), (1.02, 0.5, 1.0), (0.5, -0.01, 2.0)]
    observations = np.stack([env.reset(seed=0, options={"state": s})[0] for s in starts])
    avoider = ObstacleAvoider()
    actions, _ = avoider.predict(observations, episode_start=np.ones(3, dtype=bool))
    assert actions.shape == (3, 2)
    first = avoider.target.copy()
    avoider.predict(observations[::-1], episode_start=np.array([False, True, False]))
    np.testing.assert_array_equal(avoider.target[[0, 2]], first[[0, 2]])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"k2": 0.0}, "Expected `k2` to be positive and finite, actually: 0.0"),
        ({"k2": math.inf}, "Expected `k2` to be positive and finite, actually: inf"),
        ({"epsilon": 0.6}, "Expected `epsilon` in the open interval (0, 0.5), actually: 0.6"),
        ({"epsilon": -0.1}, "Expected `epsilon` in the open interval (0, 0.5), actually: -0.1"),
        ({"margin": 0.0}, "Expected `margin` in (0, 1], actually: 0.0"),
    ],
)
def test_parameters_are_validated(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        ObstacleAvoider(**kwargs)


def test_the_speed_margin_adds_to_the_speed_law_only_while_driving():
    center, a, b = (0.0, 0.0), (0.6, 0.0), (0.6, 5.0)
    aligned = (0.6, 0.0, math.pi / 2)  # heading straight at B
    turning = (0.6, 0.0, -math.pi / 2)  # facing away from B: turns on the spot
    for margin in (0.0, 0.5):
        v, _ = obstacle_avoider_law(aligned, center, a, b, k2=5.0, epsilon=1 / 24, speed_margin=margin)
        assert v == pytest.approx(0.6 + margin)
        v, _ = obstacle_avoider_law(turning, center, a, b, k2=5.0, epsilon=1 / 24, speed_margin=margin)
        assert v == 0.0
    with pytest.raises(ValueError, match=re.escape("`speed_margin`")):
        ObstacleAvoider(speed_margin=-0.1)


def way_to_goal_clearance(b, goal, c):
    """The least distance from c of the segment from B to the goal."""
    b, goal, c = (np.asarray(p, dtype=float) for p in (b, goal, c))
    u = goal - b
    t = np.clip(np.dot(c - b, u) / np.dot(u, u), 0.0, 1.0)
    return float(np.linalg.norm(b + t * u - c))


def test_the_clearing_margin_widens_the_way_and_stops_at_the_tangent_limit():
    c = (0.5, 0.5)
    bearing = math.radians(140.0)  # behind the paper obstacle, 0.7 from c, in X1
    a = (0.5 + 0.7 * math.cos(bearing), 0.5 + 0.7 * math.sin(bearing))
    for margin in (0.0, 0.05):  # the goal (0.707 from c) lies beyond R + m + margin
        avoider = ObstacleAvoider(clearing_margin=margin)
        avoider.reset((*a, 0.0), PAPER)
        assert way_to_goal_clearance(avoider.target, (0.0, 0.0), c) > 0.555 + margin
    # A margin that would reach past the goal: the way passes the goal almost square to c - g,
    # at _TANGENT of the goal's distance, and no farther round than that.
    avoider = ObstacleAvoider(clearing_margin=0.265)
    avoider.reset((*a, 0.0), PAPER)
    b = avoider.target
    d = math.dist((0.0, 0.0), c)
    assert 0.999 * d < way_to_goal_clearance(b, (0.0, 0.0), c) <= d + 1e-12
    assert math.dist(b, (0.0, 0.0)) == pytest.approx(math.dist(a, (0.0, 0.0)))  # on the circle about the goal
    # a goal within R + m keeps the paper's B, whatever the margin
    inside = Scenario(obstacles=(Obstacle((0.0, 0.552), 0.5, 0.55),), goal=(0.0, 0.0))
    for margin in (0.0, 0.265):
        avoider = ObstacleAvoider(clearing_margin=margin)
        avoider.reset((0.0, 1.152, 0.0), inside)
        assert math.dist(avoider.target, (0.0, 0.552)) == pytest.approx(0.605)
    with pytest.raises(ValueError, match=re.escape("`clearing_margin`")):
        ObstacleAvoider(clearing_margin=-0.1)


@given(bearing=angles, distance=st.floats(0.56, 2.0), margin=st.floats(0.0, 0.5))
def test_the_batch_latch_equals_the_single_latch_with_a_clearing_margin(bearing, distance, margin):
    from multigoal_env.scenario import LayoutBatch

    avoider = ObstacleAvoider(clearing_margin=margin)
    state = (0.5 + distance * math.cos(bearing), 0.5 + distance * math.sin(bearing), 0.0)
    avoider.reset(state, PAPER)
    single = avoider.target
    layouts = LayoutBatch.empty(1, 1)
    layouts.centers[0, 0] = (0.5, 0.5)
    layouts.safety_distances[0, 0], layouts.release_distances[0, 0] = 0.5, 0.55
    rows = avoider.latch_batch(np.array([state]), layouts, np.array([state]))
    np.testing.assert_allclose(rows[0, 4:6], single, rtol=0, atol=1e-12)


def test_the_supervisors_default_avoider_gets_the_declared_speed_bound_when_it_certifies():
    from multigoal_env import MultigoalUnicycleVectorEnv, UniformDisturbance
    from wrappers import SupervisorWrapper, VectorSupervisorWrapper

    disturbed = {"disturbance": UniformDisturbance(speed=0.3, turn_rate=0.1)}
    assert SupervisorWrapper(MultigoalUnicycleEnv(**disturbed)).safe_controller.speed_margin == 0.3
    assert (
        VectorSupervisorWrapper(MultigoalUnicycleVectorEnv(2, **disturbed)).safe_controller.speed_margin
        == 0.3
    )
    reactive = SupervisorWrapper(MultigoalUnicycleEnv(**disturbed), trigger="reactive")
    assert reactive.safe_controller.speed_margin == 0.0  # the paper's rule, the paper's law
    nominal = SupervisorWrapper(MultigoalUnicycleEnv(**disturbed), disturbance_bound=0)
    assert nominal.safe_controller.speed_margin == 0.0
    # and the certificate's clearing margin: r(v_max) + M_0, 0 where it does not certify or
    # without a bound
    robust = SupervisorWrapper(MultigoalUnicycleEnv(**disturbed))
    certificate = robust.core.plant.certificate
    expected = (
        certificate.bound.speed * certificate.dt * 2
        + 2 * (certificate.max_speed * certificate.bound.turn_rate * 0.5 * certificate.dt**2)
        + certificate.bound.speed * certificate.bound.turn_rate * 0.5 * certificate.dt**2
    )
    assert robust.safe_controller.clearing_margin == pytest.approx(expected)
    assert VectorSupervisorWrapper(
        MultigoalUnicycleVectorEnv(2, **disturbed)
    ).safe_controller.clearing_margin == pytest.approx(expected)
    assert reactive.safe_controller.clearing_margin == nominal.safe_controller.clearing_margin == 0.0
    # a turn-rate bound only: (C2) is not needed, the margin is the tube alone, as the allowance
    turn_only = SupervisorWrapper(
        MultigoalUnicycleEnv(disturbance=UniformDisturbance(speed=0.0, turn_rate=0.5), dt=0.2)
    )
    certificate = turn_only.core.plant.certificate
    assert not certificate.robust
    assert turn_only.safe_controller.clearing_margin == pytest.approx(certificate.release_allowance(0.5))
    assert turn_only.safe_controller.clearing_margin == pytest.approx(3.0 * 0.5 * 0.5 * 0.2**2)
    given = ObstacleAvoider()
    assert (
        SupervisorWrapper(MultigoalUnicycleEnv(**disturbed), safe_controller=given).safe_controller is given
    )


def test_a_blocked_far_target_falls_back_to_the_papers_short_step():
    """Beyond R + m the latch distance is long; where its chord runs through a neighbour's release
    disk, the fallbacks (the paper's B, its mirror, straight out) take the paper's short step, so
    that B never lands in the neighbour (a layout found by review: B was 0.116 m inside it)."""
    scenario = Scenario(
        obstacles=(
            Obstacle((1.754, 0.895), 0.24, 0.285),
            Obstacle((0.31, -2.303), 0.449, 0.488),
            Obstacle((-1.782, 1.83), 0.257, 0.318),
            Obstacle((0.859, 1.008), 0.496, 0.539),
        ),
        goal=(0.0, 0.0),
    )
    avoider = ObstacleAvoider()
    a = (1.4649, 1.0574)
    avoider.reset((*a, 0.0), scenario)
    b = avoider.target
    assert math.dist(b, (0.859, 1.008)) > 0.539  # outside the neighbour's release disk
    short = avoider.target_distance(math.dist(a, (1.754, 0.895)), 0.24, 0.285)
    assert math.dist(b, (1.754, 0.895)) == pytest.approx(short, abs=1e-9)


def test_no_clearing_target_when_the_goal_is_within_reach():
    # |g - c| = 0.552 in (R, R + m): no straight way from the circle clears R + m; the paper's B.
    a, goal, c = (0.0, 0.6 + 0.552), (0.0, 0.0), (0.0, 0.552)
    assert clearing_distance(a, goal, c, 0.555, min_angle=0.2) == 0.0


def test_a_blocked_wide_way_falls_back_to_the_release_disks_own_before_the_short_step():
    # A wider way is blocked by a neighbour more often; where the way that clears the release
    # disk only is free, that B is taken, not the paper's short step (on which robots between
    # two obstacles cycled). Random activations beyond R + m in clutter layouts.
    rng = np.random.default_rng(7)
    plain, wide = ObstacleAvoider(), ObstacleAvoider(clearing_margin=0.265)
    short_only_wide = compared = 0
    for seed in range(60):
        env = MultigoalUnicycleEnv(scenario="clutter")
        env.reset(seed=seed)
        scenario = env.scenario
        for _ in range(12 if scenario.rows else 0):
            cx, cy, rho, big_r = scenario.rows[rng.integers(len(scenario.rows))]
            bearing, gap = rng.uniform(-math.pi, math.pi), rng.uniform(0.01, 0.3)
            radius = big_r + 0.1 * (big_r - rho) + gap
            state = (cx + radius * math.cos(bearing), cy + radius * math.sin(bearing), 0.0)
            if any(math.dist(state[:2], (x, y)) <= r for x, y, _, r in scenario.rows):
                continue  # inside another release disk: not an activation beyond R + m
            targets = []
            for avoider in (plain, wide):
                avoider.reset(state, scenario)
                c = tuple(avoider._latch[0, 0:2])
                row = next(r for r in scenario.rows if math.isclose(r[0], c[0]) and math.isclose(r[1], c[1]))
                short = avoider.target_distance(math.dist(state[:2], c), row[2], row[3])
                targets.append(math.isclose(math.dist(avoider.target, c), short, abs_tol=1e-9))
                for x, y, _, r in scenario.rows:  # B is never inside a release disk
                    assert (x, y) == c or math.dist(avoider.target, (x, y)) >= r - 1e-9
            compared += 1
            short_only_wide += targets[1] and not targets[0]
    assert compared > 300 and short_only_wide == 0


@given(seed=st.integers(0, 2**32 - 1), margin=st.sampled_from([0.0, 0.3]))
def test_act_batch_is_the_law_robot_by_robot_on_the_way_and_past_b(seed, margin):
    """The batch evaluates the law past B only for the robots past it: the same actions as the
    law for each robot (on the way to B, at rest in X1, pushed out of the disk it is in)."""
    from multigoal_env.scenario import ClutterGenerator, LayoutBatch

    rng = np.random.default_rng(seed)
    scenarios = [ClutterGenerator().sample(rng) for _ in range(24)]
    layouts = LayoutBatch.from_scenarios(scenarios)
    avoider = ObstacleAvoider(speed_margin=margin)
    starts = np.column_stack([rng.uniform(-1.5, 1.5, (24, 2)), rng.uniform(-math.pi, math.pi, 24)])
    latch = avoider.latch_batch(starts[:, :2], layouts, starts[:, :2])
    # Robots moved from A: some still on the way, some past B (inside a release disk or not).
    b = latch[:, 4:6]
    states = starts.copy()
    states[:, :2] = b + rng.normal(0.0, 0.3, (24, 2))
    states[::3, :2] = starts[::3, :2]
    v, omega = avoider.act_batch(states, latch, layouts)
    past = 0
    for i, scenario in enumerate(scenarios):
        avoider._latch = latch[i : i + 1]
        expected = avoider.act(states[i], scenario)
        assert (v[i], omega[i]) == pytest.approx(expected, rel=1e-12, abs=1e-12), i
        a_to_b = b[i] - latch[i, 2:4]
        past += float(np.dot(b[i] - states[i, :2], a_to_b)) <= 0.0
    assume(past > 0)


def test_the_hold_time_is_the_turn_time_and_the_chord_at_the_activation_speed():
    avoider = ObstacleAvoider()
    a = (0.5, 1.2)  # 0.7 from c, behind the obstacle: B far round
    avoider.reset((*a, 0.0), PAPER)
    b = avoider.target
    expected = math.log(24.0) / 5.0 + math.dist(a, b) / (0.7 * math.cos(math.pi / 24.0))
    assert avoider.hold_time(avoider._latch, 0.5)[0] == pytest.approx(expected, rel=1e-12)
    assert expected > 2.0 * avoider.dwell_time(PAPER)  # the hold outlasts tau_D here


@pytest.mark.parametrize("offset", [0.2, 1e-3, 1e-9, 0.0])
def test_an_activation_point_deep_in_the_safety_disk_is_held_as_if_at_half_of_it(offset):
    # A reactive trigger or a disturbance beyond the bound can latch A deep inside rho, even at c:
    # with |A - c| itself the hold would last some 860 s from 1 mm off c (and 8.6e11 s from c).
    avoider = ObstacleAvoider()
    a, b = (0.5 + offset, 0.5), (1.3, 0.2)
    latch = np.array([[0.5, 0.5, *a, *b, 1.0]])
    expected = math.log(24.0) / 5.0 + math.dist(a, b) / (0.25 * math.cos(math.pi / 24.0))
    assert avoider.hold_time(latch, 0.5)[0] == pytest.approx(expected, rel=1e-12)
    assert expected < 5.0
    # beyond half of rho, |A - c| itself
    shallow = np.array([[0.5, 0.5, 0.8, 0.5, *b, 1.0]])
    assert avoider.hold_time(shallow, 0.5)[0] == pytest.approx(
        math.log(24.0) / 5.0 + math.dist((0.8, 0.5), b) / (0.3 * math.cos(math.pi / 24.0)), rel=1e-12
    )
    avoider._latch = latch
    assert avoider.holds((*a, 0.0), PAPER, expected - 1e-6)
    assert not avoider.holds((*a, 0.0), PAPER, expected)


def test_the_avoider_holds_while_its_obstacle_is_in_the_way_on_the_way_to_b_and_in_time():
    avoider = ObstacleAvoider()
    assert not avoider.holds((0.5, 1.2, 0.0), PAPER, 0.0)  # no latch: nothing to hold
    a, b = (0.5, 1.2), (1.3, 0.2)  # latched by hand: A behind the obstacle, B beyond it
    avoider._latch = np.array([[0.5, 0.5, *a, *b, 1.0]])
    limit = float(avoider.hold_time(avoider._latch, 0.5)[0])
    for p, elapsed, held, why in [
        (a, 0.0, True, "at A: the disk in the way, short of B, in time"),
        (a, limit - 1e-9, True, "just within the time"),
        (a, limit, False, "the time is up"),
        ((1.6, 0.0), 0.0, False, "past the line through B perpendicular to A→B, the disk in the way"),
        ((-0.3, 0.6), 0.0, False, "short of B, in time, but the way to the goal clears R + m"),
        ((0.54, 1.05), 0.0, True, "short of B, in time, the way to the goal through the disk"),
    ]:
        assert avoider.holds((*p, 1.0), PAPER, elapsed) is held, why
    # the way clears R + m exactly where the segment to the goal keeps 0.555 from c
    assert avoider.way_radius((0.0, 0.0), (0.5, 0.5), 0.5, 0.55) == pytest.approx(0.555)


def test_under_a_clearing_margin_the_way_must_clear_the_wider_radius_capped_by_the_goal():
    avoider = ObstacleAvoider(clearing_margin=0.1)
    assert avoider.way_radius((0.0, 0.0), (0.5, 0.5), 0.5, 0.55) == pytest.approx(0.655)
    # a goal within the wider radius caps it just inside the goal's distance from c
    capped = avoider.way_radius((0.0, 0.0), (0.5, 0.5), 0.5, 0.6)
    assert capped == pytest.approx(0.999 * math.hypot(0.5, 0.5))
    # the way from (-0.2, 0.6) to the goal keeps 0.633 from c: clear of R + m = 0.555, not of 0.655
    plain = ObstacleAvoider()
    for each in (avoider, plain):
        each._latch = np.array([[0.5, 0.5, 0.5, 1.2, 1.3, 0.2, 1.0]])
    assert avoider.holds((-0.2, 0.6, 0.0), PAPER, 0.0)
    assert not plain.holds((-0.2, 0.6, 0.0), PAPER, 0.0)


def _holds_by_hand(avoider, state, latch_row, scenario, elapsed):
    """The hold's three conditions for one robot, written out from the docstring."""
    c, a, b = latch_row[0:2], latch_row[2:4], latch_row[4:6]
    p, goal = np.asarray(state[:2], dtype=float), np.asarray(scenario.goal, dtype=float)
    obstacle = min(scenario.obstacles, key=lambda o: math.dist(o.center, c))
    en_route = float(np.dot(b - p, b - a)) > 0.0
    speed = max(math.dist(a, c), 0.5 * obstacle.safety_distance) * math.cos(avoider.epsilon * math.pi)
    in_time = elapsed < math.log(1.0 / avoider.epsilon) / avoider.k2 + math.dist(a, b) / speed
    u = goal - p
    t = min(max(float(np.dot(c - p, u)) / max(float(np.dot(u, u)), 1e-12), 0.0), 1.0)
    radius = avoider.way_radius(tuple(goal), tuple(c), obstacle.safety_distance, obstacle.release_distance)
    return bool(en_route and in_time and math.dist(p + t * u, c) < radius)


def _hold_draw(seed):
    """Activations in the band of obstacles of the paper scenario and a clutter layout, and
    robots about them: the hold's answers in a batch and by hand."""
    from multigoal_env.scenario import ClutterGenerator, LayoutBatch

    rng = np.random.default_rng(seed)
    avoider = ObstacleAvoider()
    scenarios = [PAPER, ClutterGenerator(n_obstacles=(3, 6)).sample(np.random.default_rng(seed))]
    n = 24
    rows, states, which = [], [], []
    while len(rows) < n:
        k = len(rows) % 2
        scenario = scenarios[k]
        obstacle = scenario.obstacles[int(rng.integers(len(scenario.obstacles)))]
        # activations in the obstacle's band, robots about it: both sides of every condition
        bearing, spread = rng.uniform(-math.pi, math.pi), rng.uniform(0.0, 1.0)
        r = obstacle.safety_distance + spread * (obstacle.release_distance - obstacle.safety_distance)
        start = np.asarray(obstacle.center) + r * np.array([math.cos(bearing), math.sin(bearing)])
        if any(
            math.dist(start, o.center) <= o.release_distance for o in scenario.obstacles if o is not obstacle
        ):
            continue
        avoider.reset((*start, 0.0), scenario)
        rows.append(avoider._latch[0])
        states.append([*(start + rng.normal(0.0, 0.1, 2)), 0.0])
        which.append(k)
    latch, states = np.array(rows), np.array(states)
    elapsed = rng.uniform(0.0, 2.0, n)
    layouts = LayoutBatch.from_scenarios([scenarios[k] for k in which])
    batch = avoider.holds_batch(states, latch, layouts, elapsed)
    assert batch.dtype == np.bool_ and batch.shape == (n,)
    by_hand = []
    for i in range(n):
        scenario = scenarios[which[i]]
        by_hand.append(_holds_by_hand(avoider, states[i], latch[i], scenario, elapsed[i]))
        avoider._latch = latch[i : i + 1]
        assert avoider.holds(states[i], scenario, elapsed[i]) is by_hand[i], i
    return batch, np.array(by_hand)


@given(seed=st.integers(0, 2**16))
def test_holds_batch_is_holds_robot_by_robot_and_the_three_conditions(seed):
    batch, by_hand = _hold_draw(seed)
    np.testing.assert_array_equal(batch, by_hand)


def test_the_hold_draws_exercise_both_answers():
    answers = np.concatenate([_hold_draw(seed)[0] for seed in range(10)])
    assert 0.1 < answers.mean() < 0.9


def test_an_inactive_latch_never_holds():
    avoider = ObstacleAvoider()
    avoider.reset((0.0, 0.0, 0.0), Scenario(obstacles=()))
    assert not avoider.holds((0.3, 0.3, 0.0), Scenario(obstacles=()), 0.0)


@pytest.mark.parametrize("order", ["latched first", "latched second"])
def test_the_hold_looks_at_the_latched_obstacle_whatever_its_slot(order):
    # The way from (0.54, 1.05) to the goal passes 0.216 from the latched centre (0.5, 0.5): within
    # its R + m = 0.555, not within the small far obstacle's 0.122 (taking its slot would let go).
    latched = Obstacle(center=(0.5, 0.5), safety_distance=0.5, release_distance=0.55)
    far = Obstacle(center=(3.0, 3.0), safety_distance=0.1, release_distance=0.12)
    obstacles = (latched, far) if order == "latched first" else (far, latched)
    scenario = Scenario(obstacles=obstacles)
    avoider = ObstacleAvoider()
    avoider._latch = np.array([[0.5, 0.5, 0.5, 1.2, 1.3, 0.2, 1.0]])
    assert avoider.holds((0.54, 1.05, 0.0), scenario, 0.0)
    assert not avoider.holds((-0.3, 0.6, 0.0), scenario, 0.0)  # the way clears 0.555


def test_without_obstacles_an_active_latch_does_not_hold():
    avoider = ObstacleAvoider()
    avoider._latch = np.array([[0.5, 0.5, 0.5, 1.2, 1.3, 0.2, 1.0]])
    assert not avoider.holds((0.54, 1.05, 0.0), Scenario(obstacles=()), 0.0)


def _segment_distance_by_hand(p, q, c):
    u = (q[0] - p[0], q[1] - p[1])
    length2 = u[0] ** 2 + u[1] ** 2
    t = 0.0 if length2 == 0.0 else ((c[0] - p[0]) * u[0] + (c[1] - p[1]) * u[1]) / length2
    t = min(1.0, max(0.0, t))
    return math.dist(c, (p[0] + t * u[0], p[1] + t * u[1]))


def _way_room_by_hand(avoider, b, scenario, latched):
    """How far the straight way B→goal keeps outside the way radius of the obstacles other than
    the latched one (the least; inf without others)."""
    room = math.inf
    for x, y, rho, big_r in scenario.rows:
        if (x, y) != latched:
            radius = float(avoider.way_radius(scenario.goal, (x, y), rho, big_r))
            room = min(room, _segment_distance_by_hand(b, scenario.goal, (x, y)) - radius)
    return room


class _NoPlan(ObstacleAvoider):
    """The avoider without the way round a cluster (B as the single-obstacle rules give it)."""

    def _round_the_cluster(self, rows, way, goal, obstacles, others):
        return None


class _NoWayOn(_NoPlan):
    """The avoider without the way on from B either (the mutant: B on A's side whatever its way)."""

    def _onward(self, a, goal, center, far, b, obstacles, others):
        return b


def test_b_goes_round_the_other_way_exactly_where_its_way_on_is_walled_and_the_other_side_has_more_room():
    # Random activations about clutter obstacles. With a clearing margin, where the way from A's
    # side's B (latch_distance, turned outwards) to the goal passes within the way radius of
    # another obstacle, the far B of the other side of the line goal–c (turned outwards, so that
    # its chord heads out of the obstacle) is taken exactly when its way keeps more room from the
    # other obstacles and its chord A→B enters no other release disk; everywhere else B is the
    # avoider's without the rule. Without a clearing margin nothing changes.
    rng = np.random.default_rng(11)
    margin = 0.265  # the shield's clearing margin r(v_max) + M_0 at dt = 0.2 under D = 0.5
    flipped = walled = compared = 0
    for seed in range(40):
        env = MultigoalUnicycleEnv(scenario="clutter")
        env.reset(seed=seed)
        scenario = env.scenario
        goal = scenario.goal
        for _ in range(15 if len(scenario.rows) > 1 else 0):
            cx, cy, rho, big_r = scenario.rows[rng.integers(len(scenario.rows))]
            bearing, radius = rng.uniform(-math.pi, math.pi), rng.uniform(rho + 1e-6, big_r + 0.3)
            a = (cx + radius * math.cos(bearing), cy + radius * math.sin(bearing))
            if any(math.dist(a, (x, y)) <= r for x, y, _, r in scenario.rows if (x, y) != (cx, cy)):
                continue  # inside another release disk
            compared += 1
            for clearing_margin in (0.0, margin):
                taken = _NoPlan(clearing_margin=clearing_margin)  # (the way round: tests below)
                natural = _NoWayOn(clearing_margin=clearing_margin)
                taken.reset((*a, 0.0), scenario)
                natural.reset((*a, 0.0), scenario)
                c = tuple(float(v) for v in taken._latch[0, 0:2])
                _, _, c_rho, c_big_r = next(row for row in scenario.rows if row[:2] == c)
                beta = taken.min_angle
                d = float(taken.latch_distance(a, goal, c, c_rho, c_big_r))
                side = outward_target(a, c, target_point(a, goal, c, d), d, min_angle=beta)
                room = _way_room_by_hand(taken, side, scenario, c)
                if clearing_margin == 0.0 or room >= 0.0:
                    assert np.array_equal(taken.target, natural.target)
                    continue
                walled += 1
                reach = float(taken.way_radius(goal, c, c_rho, c_big_r))
                far = max(
                    float(taken.target_distance(math.dist(a, c), c_rho, c_big_r)),
                    float(clearing_distance(a, goal, c, reach, min_angle=beta)),
                )
                other = outward_target(a, c, target_point(a, goal, c, far, flip=True), far, min_angle=beta)
                chord_clear = all(
                    _segment_distance_by_hand(a, other, (x, y)) >= r
                    for x, y, _, r in scenario.rows
                    if (x, y) != c
                )
                if not (_way_room_by_hand(taken, other, scenario, c) > room and chord_clear):
                    assert np.array_equal(taken.target, natural.target)
                    continue
                flipped += 1
                np.testing.assert_allclose(taken.target, other, rtol=0, atol=1e-12)
                chord = np.subtract(taken.target, a)
                normal = np.subtract(a, c) / math.dist(a, c)
                assert chord @ normal >= np.linalg.norm(chord) * math.sin(beta) - 1e-9  # heads out
    assert compared > 300 and walled > 20 and 0 < flipped < walled


@pytest.mark.parametrize("radius", [0.5 + 1e-6, 0.525, 0.55])
@pytest.mark.parametrize(
    "bearing", [0.25 * math.pi, 0.5 * math.pi, math.pi, -0.25 * math.pi, -0.75 * math.pi]
)
def test_with_a_clearing_margin_every_activation_gets_the_clearing_distance(bearing, radius):
    # From just outside ρ to R (within R + m): the paper's R* without a clearing margin; with
    # one, the distance from which the way to the goal clears the wider radius (here capped by
    # the goal's distance from c: about 0.75 m from c for A between c and the goal, up to 1.53 m
    # straight behind the obstacle).
    c, goal, rho, big_r = (0.5, 0.5), (0.0, 0.0), 0.5, 0.55
    a = (c[0] + radius * math.cos(bearing), c[1] + radius * math.sin(bearing))
    paper = ObstacleAvoider()
    assert paper.latch_distance(a, goal, c, rho, big_r) == pytest.approx(0.555)
    wide = ObstacleAvoider(clearing_margin=0.265)
    reach = wide.way_radius(goal, c, rho, big_r)
    clear = clearing_distance(a, goal, c, reach, min_angle=wide.min_angle)
    assert wide.latch_distance(a, goal, c, rho, big_r) == pytest.approx(max(0.555, clear), abs=1e-12)
    assert clear > 0.7


# ---------------------------------------------------------------------------------------------
# The way round a cluster


WALL = Scenario(
    goal=(0.0, 0.0),
    obstacles=tuple(Obstacle((x, 1.2), 0.25, 0.3) for x in (-1.0, 0.0, 1.0)),
    name="wall",
)
"""Three obstacles 1 m apart in a row between a start above the middle one and the goal: 0.4 m
between their release disks, less than the ways a clearing margin of 0.265 asks of two."""


def _way_of(avoider, state, scenario=WALL):
    avoider.reset(state, scenario)
    row = avoider._latch[0]
    count = int(row[7])
    return row, np.concatenate([row[4:6][None], row[8 : 8 + 2 * count].reshape(-1, 2)])


def test_where_the_way_on_is_walled_b_is_the_first_waypoint_of_the_way_round_the_cluster():
    from agents.way_planner import plan_way

    avoider = ObstacleAvoider(clearing_margin=0.265)
    state = (0.05, 1.75, -math.pi / 2)  # in front of the gap, the goal straight through it
    row, way = _way_of(avoider, state)
    rows = np.array(WALL.rows)
    radii = avoider.way_radius(WALL.goal, (rows[:, 0], rows[:, 1]), rows[:, 2], rows[:, 3])
    assert radii[0] + radii[1] > 1.0 and radii[1] + radii[2] > 1.0  # both gaps closed for them
    expected = plan_way(state[:2], WALL.goal, rows[:, :2], radii)
    assert len(expected) >= 2
    np.testing.assert_array_equal(way, expected[: len(way)])
    # Every leg, A -> B -> ... -> the goal, keeps out of every way radius (from A, no deeper).
    points = [state[:2], *way, WALL.goal]
    for k, (p, q) in enumerate(itertools.pairwise(points)):
        for (cx, cy, _, _), radius in zip(WALL.rows, radii):
            limit = min(radius, math.dist(state[:2], (cx, cy))) if k == 0 else radius
            assert _segment_distance_by_hand(p, q, (cx, cy)) >= limit - 1e-9
    # Without it, B is one about the latched obstacle, whose way on runs into the other's radius.
    plain = _NoPlan(clearing_margin=0.265)
    plain.reset(state, WALL)
    assert not np.allclose(plain.target, avoider.target)
    c = tuple(float(v) for v in plain._latch[0, :2])
    assert _way_room_by_hand(plain, tuple(plain.target), WALL, c) < 0.0


def test_without_a_clearing_margin_or_a_walled_way_there_is_no_way_round():
    # The nominal model: the paper's rows of 7. A clearing margin with the way on free: no waypoint.
    nominal = ObstacleAvoider()
    nominal.reset((0.05, 1.75, 0.0), WALL)
    assert nominal._latch.shape == (1, 7)
    wide = ObstacleAvoider(clearing_margin=0.265)
    wide.reset((-1.6, 1.2, 0.0), WALL)  # beside the wall: the way to the goal is open
    assert wide._latch.shape == (1, 8 + 2 * 11) and wide._latch[0, 7] == 0.0
    plain = _NoPlan(clearing_margin=0.265)
    plain.reset((-1.6, 1.2, 0.0), WALL)
    assert np.array_equal(wide.target, plain.target)


def test_the_law_follows_the_way_leg_by_leg():
    from agents.obstacle_avoider import _leg

    avoider = ObstacleAvoider(clearing_margin=0.265)
    state = (0.05, 1.75, -math.pi / 2)
    row, way = _way_of(avoider, state)
    latch = row[None]
    points = np.concatenate([np.array(state[:2])[None], way])

    def leg_at(p):
        a_x, a_y, b_x, b_y = (float(v[0]) for v in _leg(latch, np.array([p[0]]), np.array([p[1]])))
        return (a_x, a_y), (b_x, b_y)

    for k in range(len(points) - 1):
        middle = 0.5 * (points[k] + points[k + 1])
        assert leg_at(middle) == (tuple(points[k]), tuple(points[k + 1]))
    beyond = points[-1] + (points[-1] - points[-2])  # past the last waypoint's line: the last leg
    assert leg_at(beyond) == (tuple(points[-2]), tuple(points[-1]))
    # The hold: the time of every leg, each with its turn.
    lengths = np.linalg.norm(np.diff(points, axis=0), axis=1).sum()
    reach = max(math.dist(state[:2], row[:2]), 0.125)
    expected = len(way) * avoider._turn_time() + lengths / (reach * math.cos(avoider.epsilon * math.pi))
    assert avoider.hold_time(latch, 0.25)[0] == pytest.approx(expected, rel=1e-12)


def _turned_from_the_leg(latch, p, degrees):
    """A pose at ``p`` heading ``degrees`` off the direction to its leg's end."""
    from agents.obstacle_avoider import _leg

    _, _, b_x, b_y = (float(v[0]) for v in _leg(latch, np.array([p[0]]), np.array([p[1]])))
    return (float(p[0]), float(p[1]), math.atan2(b_y - p[1], b_x - p[0]) - math.radians(degrees))


@pytest.mark.parametrize(("degrees", "within"), [(20.0, True), (-40.0, True), (50.0, False)])
def test_on_the_legs_after_b_the_law_drives_through_the_turn_and_on_the_chord_it_stands(degrees, within):
    # At a waypoint the way turns by 22.5 degrees or more: on the legs after B the law drives
    # while within way_epsilon (pi/4) of the leg's end, on the chord A -> B within the paper's
    # epsilon only (ObstacleAvoider, turning through a waypoint). Single and batch alike.
    from agents.obstacle_avoider import _one_layout

    avoider = ObstacleAvoider(clearing_margin=0.265, speed_margin=0.5)
    paper = ObstacleAvoider(clearing_margin=0.265, speed_margin=0.5, way_epsilon=avoider.epsilon)
    state = (0.05, 1.75, -math.pi / 2)
    row, way = _way_of(avoider, state)
    paper.reset(state, WALL)
    latch = row[None]
    points = np.concatenate([np.array(state[:2])[None], way])
    assert len(points) >= 4  # the chord and at least two legs after B
    layouts = _one_layout(WALL)
    for k in range(len(points) - 1):
        pose = _turned_from_the_leg(latch, 0.5 * (points[k] + points[k + 1]), degrees)
        drives = within and k > 0
        for law, expected in ((avoider, drives), (paper, False)):  # the mutant stands on every leg
            v, omega = law.act(pose, WALL)
            v_batch, omega_batch = law.act_batch(np.array([pose]), latch, layouts)
            assert (v > 0.0) is expected and bool(v_batch[0] > 0.0) is expected
            assert (v_batch[0], omega_batch[0]) == pytest.approx((v, omega), rel=1e-12)
        if drives:  # the paper's speed law with the margin, and its feed-forward
            v, omega = avoider.act(pose, WALL)
            assert v == pytest.approx(math.dist(pose[:2], row[:2]) + 0.5, rel=1e-12)
            alpha = math.radians(degrees)
            to_b = math.dist(pose[:2], points[k + 1])
            assert omega == pytest.approx(avoider.k2 * alpha + math.sin(alpha) * v / to_b, rel=1e-9)


def test_past_the_ways_end_the_push_out_of_a_release_disk_keeps_the_papers_tolerance():
    # Past the last waypoint's line, inside a release disk: straight out of it, driving only
    # within the paper's epsilon of the way out, single and batch alike (a scalar law that took
    # way_epsilon there too drove at 20 degrees off it, where the batch stood).
    from agents.obstacle_avoider import _LATCH, _WAYPOINTS, _leg_index, _one_layout

    avoider = ObstacleAvoider(clearing_margin=0.265, speed_margin=0.5)
    c_x, c_y, _, big_r = WALL.rows[0]
    p = np.array([c_x + big_r - 1e-3, c_y])  # just inside the first release disk, its way out +x
    b, last = p + np.array([-1.0, 0.5]), p + np.array([-0.2, 0.0])  # the last leg ends 0.2 m behind p
    row = np.zeros(_LATCH + 1 + 2 * (_WAYPOINTS - 1))
    row[:_LATCH] = (c_x, c_y, *(b - np.array([1.0, 0.0])), *b, 1.0)
    row[_LATCH], row[_LATCH + 1 : _LATCH + 3] = 1.0, last
    latch = row[None]
    avoider._latch = latch
    *_, leg = _leg_index(latch, p[:1], p[1:])
    assert leg[0] == 1 and (last - p) @ (last - b) <= 0.0  # on the last leg, past its end
    layouts = _one_layout(WALL)
    for degrees, drives in ((0.0, True), (20.0, False)):
        pose = (float(p[0]), float(p[1]), -math.radians(degrees))
        v, omega = avoider.act(pose, WALL)
        v_batch, omega_batch = avoider.act_batch(np.array([pose]), latch, layouts)
        assert (v > 0.0) is drives and bool(v_batch[0] > 0.0) is drives
        assert (v_batch[0], omega_batch[0]) == pytest.approx((v, omega), rel=1e-12)


@pytest.mark.parametrize("value", [0.01, 0.5, -0.25, math.nan, "0.25"])
def test_a_way_epsilon_outside_epsilon_to_a_half_is_refused_by_name(value):
    with pytest.raises(ValueError, match=r"`way_epsilon`.*actually: " + re.escape(repr(value))):
        ObstacleAvoider(way_epsilon=value)


def test_on_the_way_round_the_hold_lasts_while_any_obstacle_walls_the_way_on():
    avoider = ObstacleAvoider(clearing_margin=0.265)
    state = (0.05, 1.75, -math.pi / 2)
    row, way = _way_of(avoider, state)
    from agents.obstacle_avoider import _one_layout

    layout = _one_layout(WALL)
    on_the_way = 0.5 * (way[0] + way[1])
    held = avoider.holds_batch(np.array([[*on_the_way, 0.0]]), row[None], layout, np.array([0.5]))
    assert held[0]  # the way from there to the goal is still walled
    late = avoider.holds_batch(np.array([[*on_the_way, 0.0]]), row[None], layout, np.array([1e3]))
    assert not late[0]  # for at most the hold time
    past = way[-1] + 0.01 * (way[-1] - way[-2])
    assert not avoider.holds_batch(np.array([[*past, 0.0]]), row[None], layout, np.array([0.5]))[0]


RING_BEARINGS = (0.0, 80.0, 170.0, 255.0)
"""Four obstacles of ρ 0.55 about the goal, 1 m from it: gaps of 0.186, 0.314, 0.251 and (from
255° round to 0°) 0.487 m between their safety disks; the release disks (R = 0.6) disjoint."""


def _ring(rho=0.55, big_r=0.6, turn=0.0):
    centers = [(math.cos(math.radians(b + turn)), math.sin(math.radians(b + turn))) for b in RING_BEARINGS]
    return Scenario(goal=(0.0, 0.0), obstacles=tuple(Obstacle(c, rho, big_r) for c in centers), name="ring")


def _least_distances(points, centers):
    """The least distance of the polyline ``points`` from each centre."""
    return np.array(
        [min(_segment_distance_by_hand(p, q, c) for p, q in itertools.pairwise(points)) for c in centers]
    )


# The share of a radius that the planner's 16-gons stand out beyond their disks at the corners.
CORNERS = 1.0 / math.cos(math.pi / 16) - 1.0  # (agents.way_planner.corner_depth(1.0), by hand)


@pytest.mark.parametrize("turn", [0.0, 5.0, 12.5])
def test_the_widest_way_passes_the_widest_gap_in_its_middle(turn):
    from agents.obstacle_avoider import _widest_way
    from agents.way_planner import plan_way

    ring = _ring(turn=turn)
    centers = np.array(ring.centers)
    rho = np.array(ring.safety_distances)
    start = (2.5 * math.cos(math.radians(125.0 + turn)), 2.5 * math.sin(math.radians(125.0 + turn)))
    assert plan_way(start, ring.goal, centers, np.full(4, 0.9)) is None  # every gap closed at 0.9
    way = _widest_way(np.array(start), ring.goal, centers, rho, np.full(4, 0.9))
    least = _least_distances([start, *way, ring.goal], centers)
    # The widest gap's half width: 1 m from the goal, 105° apart, its centres 2 sin(52.5°) apart;
    # the way is the one of that berth less the polygons' corners (2 % beyond the disks), whose
    # own corners may close it by as much again.
    half = math.sin(math.radians(52.5))
    assert half * (1.0 - 2.0 * CORNERS) <= least[0] <= half * (1.0 - CORNERS) + 1e-9
    assert abs(least[0] - least[3]) <= 4.0 * half * CORNERS  # about its middle: both sides within
    assert np.all(least >= half * (1.0 - 2.0 * CORNERS))  # and no nearer any other
    # The shortest way about the safety disks themselves goes straight through the gap in front
    # (90° apart: sin 45° = 0.707 m from its centres).
    shortest = plan_way(start, ring.goal, centers, rho)
    assert len(shortest) == 0
    assert _least_distances([start, ring.goal], centers)[1:3] == pytest.approx([math.sqrt(0.5)] * 2)


def test_no_widest_way_where_the_safety_disks_close_the_ring():
    from agents.obstacle_avoider import _widest_way

    ring = _ring()
    centers = np.array(ring.centers)
    start = np.array([2.5, 0.5])
    assert _widest_way(start, ring.goal, centers, np.full(4, 0.82), np.full(4, 0.9)) is None


def test_where_no_berth_of_the_shares_leaves_a_way_the_avoider_takes_the_widest(monkeypatch):
    # A clearing margin of 0.4: the way radii (0.999, the goal's distance) and three quarters of
    # their excess (0.90) close every gap of the ring; the avoider plans the widest way instead,
    # through the 0.487 m gap, rather than keep a B whose way on is walled.
    import agents.obstacle_avoider as module

    ring = _ring()
    avoider = ObstacleAvoider(clearing_margin=0.4)
    c = ring.centers[1]
    out = math.radians(80.0)
    state = (c[0] + 0.62 * math.cos(out), c[1] + 0.62 * math.sin(out), out + math.pi)
    row, way = _way_of(avoider, state, ring)
    assert len(way) >= 2
    least = _least_distances([state[:2], *way, ring.goal], ring.centers)
    half = math.sin(math.radians(52.5))
    assert half * (1.0 - 2.0 * CORNERS) <= min(least[0], least[3]) and least[0] <= half + 1e-9
    # The mutant: without the widest way, no way at all (B about the latched obstacle stands).
    monkeypatch.setattr(module, "_widest_way", lambda *args: None)
    row, way = _way_of(avoider, state, ring)
    assert row[7] == 0.0 and len(way) == 1


def test_where_the_widest_way_is_straight_on_b_is_the_goal(monkeypatch):
    # Inside the ring, below the 80° obstacle: the way on from its B is walled at every berth of
    # the shares, and at the widest common berth the straight way from A to the goal is free.
    # B is then the goal itself, not the B whose way on is walled.
    import agents.obstacle_avoider as module

    ring = _ring()
    avoider = ObstacleAvoider(clearing_margin=0.4)
    state = (0.242, -0.485, 0.906)
    widest = []
    original = module._widest_way
    monkeypatch.setattr(module, "_widest_way", lambda *args: widest.append(original(*args)) or widest[-1])
    row, way = _way_of(avoider, state, ring)
    assert len(widest) == 1 and widest[0].shape == (0, 2)  # straight on at that berth
    assert tuple(avoider.target) == ring.goal and row[7] == 0.0
    monkeypatch.setattr(module, "_widest_way", lambda *args: None)  # as when no way is found
    avoider.reset(state, ring)
    assert tuple(avoider.target) != ring.goal


def test_a_way_longer_than_the_latch_row_keeps_its_first_waypoints(monkeypatch):
    # From outside the ring, west of its 80° obstacle, the widest way goes round the 170° and
    # 255° ones to the gap from 255° to 0°, hugging the polygons: more waypoints than a latch row
    # holds. The row keeps the first _WAYPOINTS (B and 11 more), in order.
    import agents.obstacle_avoider as module

    ring = _ring()
    widest = []
    original = module._widest_way
    monkeypatch.setattr(module, "_widest_way", lambda *args: widest.append(original(*args)) or widest[-1])
    avoider = ObstacleAvoider(clearing_margin=0.4)
    c = ring.centers[1]
    out = math.radians(180.0)
    state = (c[0] + 0.62 * math.cos(out), c[1] + 0.62 * math.sin(out), out + math.pi)
    row, way = _way_of(avoider, state, ring)
    assert len(widest) == 1 and len(widest[0]) > module._WAYPOINTS
    assert row[7] == module._WAYPOINTS - 1
    np.testing.assert_array_equal(way, widest[0][: module._WAYPOINTS])
