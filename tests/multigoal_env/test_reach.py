"""The exact path geometry of one ZOH step and its disturbance tube (multigoal_env.reach)."""

import math
import re

import numpy as np
import pytest
from hypothesis import assume, example, given
from hypothesis import strategies as st

from multigoal_env.dynamics import flow
from multigoal_env.reach import (
    arc_min_distance,
    disturbance_reach,
    path_clearance,
    path_clearance_batch,
    robust_path_clearance,
    robust_path_clearance_batch,
)
from multigoal_env.scenario import FAR, LayoutBatch, paper_scenario

coords = st.floats(-3.0, 3.0)
angles = st.floats(-math.pi, math.pi, exclude_max=True)
speeds = st.one_of(st.just(0.0), st.floats(-3.0, 3.0))
rates = st.one_of(st.sampled_from([0.0, -0.0, 1e-12, -1e-12]), st.floats(-6.0 * math.pi, 6.0 * math.pi))
steps = st.sampled_from([0.005, 0.05, 0.2, 1.0])
speed_bounds = st.one_of(st.just(0.0), st.floats(0.0, 1.0))
turn_bounds = st.one_of(st.just(0.0), st.floats(0.0, 2.0))

SAMPLES = 2001


def sampled_path(x, y, theta, v, omega, t):
    """The exact flow from one state at the times ``t`` (an array)."""
    full = np.full(np.shape(t), 1.0)
    px, py, heading = flow(x * full, y * full, theta * full, v * full, omega * full, t)
    return px, py, heading


def disturbed_path(x, y, theta, v, omega, dt, d_v, d_omega, per_piece=50):
    """The path under a disturbance piecewise constant on ``len(d_v)`` equal pieces of the step,
    sampled at ``per_piece + 1`` times per piece; returns the times and the positions."""
    pieces = len(d_v)
    length = dt / pieces
    local = np.linspace(0.0, length, per_piece + 1)
    times, xs, ys = [], [], []
    for k in range(pieces):
        px, py, heading = sampled_path(x, y, theta, v + d_v[k], omega + d_omega[k], local)
        times.append(k * length + local)
        xs.append(px)
        ys.append(py)
        x, y, theta = px[-1], py[-1], heading[-1]
    return np.concatenate(times), np.concatenate(xs), np.concatenate(ys)


def disturbances(rng, speed_bound, turn_bound, n_interior=4):
    """The four corners of the box, interior points, and two switching (bang-bang) ones."""
    corners = [(sv * speed_bound, sw * turn_bound) for sv in (-1.0, 1.0) for sw in (-1.0, 1.0)]
    cases = [([d_v], [d_w]) for d_v, d_w in corners]
    for _ in range(n_interior):
        d_v, d_w = rng.uniform(-1.0, 1.0, 2) * (speed_bound, turn_bound)
        cases.append(([d_v], [d_w]))
    for _ in range(2):
        signs = rng.choice([-1.0, 1.0], size=(2, 6))
        cases.append((list(signs[0] * speed_bound), list(signs[1] * turn_bound)))
    return cases


@st.composite
def steps_and_points(draw):
    """A step and a point, often near the step's path (where the interior minimum matters)."""
    x, y, theta, v, omega, dt = (
        draw(coords),
        draw(coords),
        draw(angles),
        draw(speeds),
        draw(rates),
        draw(steps),
    )
    if draw(st.booleans()):
        cx, cy = draw(coords), draw(coords)
    else:
        fraction = draw(st.floats(0.0, 1.0))
        offset = draw(st.one_of(st.just(0.0), st.floats(0.0, 0.5)))
        bearing = draw(st.floats(0.0, 2.0 * math.pi))
        px, py, _ = flow(x, y, theta, v, omega, fraction * dt)
        cx, cy = px + offset * math.cos(bearing), py + offset * math.sin(bearing)
    return x, y, theta, v, omega, dt, cx, cy


def point_segment_distance(px, py, qx, qy, cx, cy):
    sx, sy = qx - px, qy - py
    squared = sx * sx + sy * sy
    s = 0.0 if squared == 0.0 else min(1.0, max(0.0, ((cx - px) * sx + (cy - py) * sy) / squared))
    return math.hypot(px + s * sx - cx, py + s * sy - cy)


# --- the closed form is the true minimum over the step ---------------------------------------


@given(case=steps_and_points())
def test_arc_min_distance_is_the_sampled_minimum(case):
    x, y, theta, v, omega, dt, cx, cy = case
    px, py, _ = sampled_path(x, y, theta, v, omega, np.linspace(0.0, dt, SAMPLES))
    sampled = np.hypot(px - cx, py - cy)
    closed = arc_min_distance(x, y, theta, v, omega, dt, cx, cy)
    # The true minimum: never above any sample, and the distance is |v|-Lipschitz in t, so the
    # sampled minimum exceeds it by at most |v| times half the sample spacing.
    assert closed <= sampled.min() + 1e-9
    assert closed >= sampled.min() - abs(v) * dt / (SAMPLES - 1) / 2.0 - 1e-12


@given(x=coords, y=coords, theta=angles, v=speeds, dt=steps, cx=coords, cy=coords)
def test_arc_min_distance_straight_is_point_segment_distance(x, y, theta, v, dt, cx, cy):
    end_x, end_y = x + v * dt * math.cos(theta), y + v * dt * math.sin(theta)
    expected = point_segment_distance(x, y, end_x, end_y, cx, cy)
    assert arc_min_distance(x, y, theta, v, 0.0, dt, cx, cy) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize(
    ("v", "center", "expected"),
    [
        (2.0, (2.0, 3.0), 1.0),  # beside the segment (1, 2)-(3, 2)
        (2.0, (4.0, 2.0), 1.0),  # beyond its end
        (2.0, (0.0, 2.0), 1.0),  # behind its start
        (2.0, (0.0, 0.0), math.sqrt(5.0)),
        (2.0, (2.5, 2.0), 0.0),  # on it
        (-2.0, (0.0, 2.5), 0.5),  # backwards: the segment is (1, 2)-(-1, 2)
        (-2.0, (2.0, 2.0), 1.0),
    ],
)
def test_arc_min_distance_straight_closed_form(v, center, expected):
    assert arc_min_distance(1.0, 2.0, 0.0, v, 0.0, 1.0, *center) == pytest.approx(expected, abs=1e-15)


def test_arc_min_distance_quarter_circle_closed_form():
    # Radius 1 about (0, 1), from (0, 0) heading +x, a quarter turn left, ending at (1, 1).
    args = (0.0, 0.0, 0.0, 1.0, 1.0, math.pi / 2)
    s = math.sqrt(0.5)
    assert arc_min_distance(*args, s, 1.0 - s) == pytest.approx(0.0, abs=1e-15)  # on the arc
    assert arc_min_distance(*args, 0.0, 1.0) == pytest.approx(1.0, abs=1e-15)  # its centre
    assert arc_min_distance(*args, 2.0 * s, 1.0 - 2.0 * s) == pytest.approx(1.0, abs=1e-15)  # outside
    assert arc_min_distance(*args, 0.5 * s, 1.0 - 0.5 * s) == pytest.approx(0.5, abs=1e-15)  # inside
    # On the circle but not on the swept quarter: the nearer end point, (0, 0), at sqrt(2).
    assert arc_min_distance(*args, -1.0, 1.0) == pytest.approx(math.sqrt(2.0), abs=1e-15)
    # The same point is reached by a full turn.
    assert arc_min_distance(0.0, 0.0, 0.0, 1.0, 1.0, 2.0 * math.pi, -1.0, 1.0) == pytest.approx(
        0.0, abs=1e-15
    )


def test_arc_min_distance_backwards_arc_closed_form():
    # v < 0, ω > 0 from (0, 0) heading +x: x = -sin t, y = cos t - 1, about (0, -1), radius 1.
    args = (0.0, 0.0, 0.0, -1.0, 1.0, math.pi / 2)
    s = math.sqrt(0.5)
    assert arc_min_distance(*args, -s, s - 1.0) == pytest.approx(0.0, abs=1e-15)
    assert arc_min_distance(*args, 0.0, -1.0) == pytest.approx(1.0, abs=1e-15)
    assert arc_min_distance(*args, s, s - 1.0) == pytest.approx(math.sqrt(2.0 - 2.0 * s), abs=1e-15)


@given(
    x=coords,
    y=coords,
    theta=angles,
    v=st.floats(-3.0, 3.0),
    turns=st.floats(1.0, 3.0),
    sign=st.sampled_from([-1.0, 1.0]),
    cx=coords,
    cy=coords,
)
def test_arc_min_distance_beyond_one_turn_is_circle_distance(x, y, theta, v, turns, sign, cx, cy):
    # dt = 1 s and |ω| in [2π, 6π]: from one to three full turns.
    dt = 1.0
    omega = sign * turns * 2.0 * math.pi
    radius = v / omega
    ox, oy = x - radius * math.sin(theta), y + radius * math.cos(theta)
    expected = abs(math.hypot(cx - ox, cy - oy) - abs(radius))
    assert arc_min_distance(x, y, theta, v, omega, dt, cx, cy) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize(("along", "lateral"), [(1.0, 1e-6), (2.0, -1e-6), (0.5, 1e-9), (2.9, 3e-7)])
def test_arc_min_distance_accurate_for_huge_radius(along, lateral):
    # ω = 1e-12: radius 3e12 m. The textbook | |c - o| - R | loses all the digits of a 1e-6 m
    # distance; the closed form matches the expansion b - a²/(2R) (error O(a²b/R²), ~1e-25).
    v, omega, dt = 3.0, 1e-12, 1.0
    radius = v / omega
    expected = abs(lateral - along * along / (2.0 * radius))
    got = arc_min_distance(0.0, 0.0, 0.0, v, omega, dt, along, lateral)
    assert got == pytest.approx(expected, rel=1e-12, abs=1e-22)
    # The same geometry rotated, translated, reversed and mirrored.
    c, s = math.cos(2.0), math.sin(2.0)
    # Driving backwards with the heading reversed, turning right: the lateral offset is mirrored.
    cx, cy = 1.0 + along * c + lateral * s, -1.0 + along * s - lateral * c
    mirrored = arc_min_distance(1.0, -1.0, 2.0 + math.pi, -v, -omega, dt, cx, cy)
    # (The centre's coordinates are themselves rounded, by up to 1e-16 m.)
    assert mirrored == pytest.approx(expected, abs=1e-15)


@given(x=coords, y=coords, theta=angles, v=st.floats(-3.0, 3.0), dt=steps, cx=coords, cy=coords)
def test_arc_min_distance_continuous_as_turn_vanishes(x, y, theta, v, dt, cx, cy):
    straight = arc_min_distance(x, y, theta, v, 0.0, dt, cx, cy)
    for omega in (1e-12, -1e-12, 1e-300):
        # The arc is within |v| dt · |ω| dt / 2 of the segment.
        bound = abs(v) * dt * abs(omega) * dt / 2.0 + 1e-14
        assert abs(arc_min_distance(x, y, theta, v, omega, dt, cx, cy) - straight) <= bound


@given(x=coords, y=coords, theta=angles, omega=rates, dt=steps, cx=coords, cy=coords)
def test_arc_min_distance_turn_on_the_spot_is_point_distance(x, y, theta, omega, dt, cx, cy):
    expected = math.hypot(cx - x, cy - y)
    assert arc_min_distance(x, y, theta, 0.0, omega, dt, cx, cy) == pytest.approx(expected, rel=1e-15)
    assert arc_min_distance(x, y, theta, 0.0, omega, dt, x, y) == 0.0


@given(case=steps_and_points())
def test_arc_min_distance_arrays_match_floats(case):
    x, y, theta, v, omega, dt, cx, cy = case
    scalar = arc_min_distance(x, y, theta, v, omega, dt, cx, cy)
    array = arc_min_distance(np.array([x, x]), y, np.array(theta), v, omega, dt, cx, np.array([cy, cy]))
    assert isinstance(scalar, float)
    assert array.shape == (2,)
    assert array == pytest.approx([scalar, scalar], abs=1e-12)


@given(
    x=st.floats(-1e3, 1e3),
    y=st.floats(-1e3, 1e3),
    theta=st.floats(-1e3, 1e3),
    v=speeds,
    omega=st.one_of(rates, st.floats(-1e3, 1e3), st.sampled_from([1e-300, -5e-324])),
    dt=steps,
    cx=st.one_of(st.floats(-1e3, 1e3), st.just(FAR)),
    cy=st.one_of(st.floats(-1e3, 1e3), st.just(FAR)),
)
def test_arc_min_distance_finite_everywhere(x, y, theta, v, omega, dt, cx, cy):
    scalar = arc_min_distance(x, y, theta, v, omega, dt, cx, cy)
    array = arc_min_distance(np.array([x]), y, theta, v, omega, dt, cx, cy)
    at_start = arc_min_distance(x, y, theta, v, omega, dt, x, y)
    assert math.isfinite(scalar)
    assert np.isfinite(array).all()
    # (below 1e-150 m the squares underflow and only an absolute bound holds)
    assert 0.0 <= scalar <= math.hypot(cx - x, cy - y) * (1.0 + 1e-15) + 1e-140
    assert at_start == 0.0


# --- the disturbance tube ----------------------------------------------------------------------


def test_disturbance_reach_closed_form():
    assert disturbance_reach(2.0, 0.7, 0.5, 0.1, 0.4) == pytest.approx(0.1 * 0.5 + 2.0 * 0.4 * 0.25 / 2.0)
    assert disturbance_reach(-2.0, 0.0, 0.5, 0.1, 0.4) == disturbance_reach(2.0, 5.0, 0.5, 0.1, 0.4)
    assert disturbance_reach(3.0, 1.0, 0.2, 0.0, 0.0) == 0.0
    # A large turn bound: the cap (2|v| + D_v) dt, both paths' lengths, is the smaller.
    assert disturbance_reach(1.0, 0.0, 1.0, 0.0, 10.0) == pytest.approx(2.0)
    reach = disturbance_reach(np.array([0.0, 1.0, -3.0]), 0.0, 0.2, 0.5, 1.0)
    assert reach == pytest.approx([0.1, 0.1 + 0.02, 0.1 + 0.06])


@given(v=speeds, dt=steps, speed_bound=speed_bounds, turn_bound=turn_bounds)
def test_disturbance_reach_not_above_design_note_bound(v, dt, speed_bound, turn_bound):
    note = speed_bound * dt + (abs(v) + speed_bound) * turn_bound * dt * dt / 2.0
    assert disturbance_reach(v, 0.0, dt, speed_bound, turn_bound) <= note + 1e-15


@given(
    x=coords,
    y=coords,
    theta=angles,
    v=speeds,
    omega=rates,
    dt=steps,
    speed_bound=speed_bounds,
    turn_bound=turn_bounds,
    seed=st.integers(0, 2**32 - 1),
)
def test_disturbance_reach_bounds_every_disturbed_path(
    x, y, theta, v, omega, dt, speed_bound, turn_bound, seed
):
    reach = disturbance_reach(v, omega, dt, speed_bound, turn_bound)
    rng = np.random.default_rng(seed)
    for d_v, d_omega in disturbances(rng, speed_bound, turn_bound):
        t, px, py = disturbed_path(x, y, theta, v, omega, dt, d_v, d_omega)
        nx, ny, heading = sampled_path(x, y, theta, v, omega, t)
        assert np.hypot(px - nx, py - ny).max() <= reach + 1e-12
        if len(d_v) == 1:  # constant: the heading deviates by |d_ω| t <= D_ω t
            _, _, disturbed_heading = sampled_path(x, y, theta, v + d_v[0], omega + d_omega[0], t)
            assert np.all(np.abs(disturbed_heading - heading) <= turn_bound * t + 1e-12)


def test_disturbance_reach_is_nearly_attained():
    x, y, theta, v, omega, dt, speed_bound, turn_bound = 0.3, -0.2, 1.0, 2.0, 0.5, 0.2, 0.3, 1.0
    reach = disturbance_reach(v, omega, dt, speed_bound, turn_bound)
    worst = 0.0
    for d_v, d_omega in disturbances(np.random.default_rng(0), speed_bound, turn_bound):
        t, px, py = disturbed_path(x, y, theta, v, omega, dt, d_v, d_omega)
        nx, ny, _ = sampled_path(x, y, theta, v, omega, t)
        worst = max(worst, np.hypot(px - nx, py - ny).max())
    assert reach / 2.0 <= worst <= reach


@given(
    theta=angles,
    v=speeds,
    omega_dt=st.floats(-0.5, 0.5),
    dt=steps,
    speed_bound=speed_bounds,
    turn_bound_dt=st.floats(0.0, 0.5),
)
def test_disturbance_reach_within_factor_two_for_small_turns(
    theta, v, omega_dt, dt, speed_bound, turn_bound_dt
):
    omega, turn_bound = omega_dt / dt, turn_bound_dt / dt
    reach = disturbance_reach(v, omega, dt, speed_bound, turn_bound)
    assume(reach > 1e-9)
    worst = 0.0
    for d_v, d_omega in disturbances(np.random.default_rng(0), speed_bound, turn_bound, n_interior=0)[:4]:
        t, px, py = disturbed_path(0.0, 0.0, theta, v, omega, dt, d_v, d_omega, per_piece=20)
        nx, ny, _ = sampled_path(0.0, 0.0, theta, v, omega, t)
        worst = max(worst, np.hypot(px - nx, py - ny).max())
    assert reach / 2.0 <= worst <= reach + 1e-12


# --- the certificate -------------------------------------------------------------------------


@given(
    x=coords,
    y=coords,
    theta=angles,
    v=speeds,
    omega=rates,
    dt=steps,
    speed_bound=speed_bounds,
    turn_bound=turn_bounds,
    targets=st.lists(
        st.tuples(
            st.floats(0.0, 1.0),
            st.floats(0.0, 1.5),
            st.floats(0.0, 2.0 * math.pi),
            st.one_of(st.just(0.0), st.floats(0.0, 0.05)),
        ),
        min_size=1,
        max_size=3,
    ),
    seed=st.integers(0, 2**32 - 1),
)
def test_robust_path_clearance_certifies_every_disturbed_path(
    x, y, theta, v, omega, dt, speed_bound, turn_bound, targets, seed
):
    # Obstacles placed near the path, each disk as large as the certificate allows, less a margin.
    reach = disturbance_reach(v, omega, dt, speed_bound, turn_bound)
    rows, margins = [], []
    for fraction, offset, bearing, margin in targets:
        px, py, _ = flow(x, y, theta, v, omega, fraction * dt)
        cx, cy = px + offset * math.cos(bearing), py + offset * math.sin(bearing)
        rho = arc_min_distance(x, y, theta, v, omega, dt, cx, cy) - reach - margin
        if rho > 0.0:
            rows.append((cx, cy, rho, 2.0 * rho))
            margins.append(margin)
    assume(rows)
    certificate = robust_path_clearance(
        x, y, theta, v, omega, dt, tuple(rows), speed_bound=speed_bound, turn_bound=turn_bound
    )
    assert certificate == pytest.approx(min(margins), abs=1e-12)
    rng = np.random.default_rng(seed)
    for d_v, d_omega in disturbances(rng, speed_bound, turn_bound):
        _, px, py = disturbed_path(x, y, theta, v, omega, dt, d_v, d_omega)
        for cx, cy, rho, _ in rows:
            assert np.hypot(px - cx, py - cy).min() >= rho - 1e-12


@given(x=coords, y=coords, theta=angles, v=speeds, omega=rates, dt=steps, cx=coords, cy=coords)
@example(x=0.0, y=0.0, theta=0.0, v=7.585533120648551e-157, omega=0.0, dt=0.05, cx=0.0, cy=1.0)
def test_path_clearance_negative_iff_the_sampled_path_enters(x, y, theta, v, omega, dt, cx, cy):
    rho = 0.4
    clearance = path_clearance(x, y, theta, v, omega, dt, ((cx, cy, rho, 0.5),))
    px, py, _ = sampled_path(x, y, theta, v, omega, np.linspace(0.0, dt, SAMPLES))
    sampled = np.hypot(px - cx, py - cy).min() - rho
    resolution = abs(v) * dt / (SAMPLES - 1) / 2.0
    assert sampled - resolution - 1e-12 <= clearance <= sampled + 1e-12


def test_path_clearance_catches_a_step_that_enters_and_leaves():
    # A 0.6 m step straight through a 0.1 m disk centred mid-step: both end points are outside.
    rows = ((0.3, 0.0, 0.1, 0.2),)
    end_x, end_y, _ = flow(0.0, 0.0, 0.0, 3.0, 0.0, 0.2)
    assert math.hypot(end_x - 0.3, end_y) > 0.1
    assert path_clearance(0.0, 0.0, 0.0, 3.0, 0.0, 0.2, rows) == pytest.approx(-0.1)


def test_path_clearance_without_obstacles_is_infinite():
    assert path_clearance(0.0, 0.0, 0.0, 1.0, 1.0, 0.1, ()) == math.inf
    assert (
        robust_path_clearance(0.0, 0.0, 0.0, 1.0, 1.0, 0.1, (), speed_bound=0.5, turn_bound=0.5) == math.inf
    )


def test_robust_path_clearance_is_path_clearance_minus_reach():
    rows = paper_scenario().rows
    args = (1.5, 1.2, -2.0, 1.0, 0.8, 0.2)
    robust = robust_path_clearance(*args, rows, speed_bound=0.2, turn_bound=0.3)
    assert robust == path_clearance(*args, rows) - disturbance_reach(1.0, 0.8, 0.2, 0.2, 0.3)


# --- batches -----------------------------------------------------------------------------------


@st.composite
def batches(draw):
    n = draw(st.integers(1, 4))
    m = draw(st.integers(0, 4))
    robots = [(draw(coords), draw(coords), draw(angles), draw(speeds), draw(rates)) for _ in range(n)]
    layouts = [
        [(draw(coords), draw(coords), draw(st.floats(0.05, 1.0))) for _ in range(draw(st.integers(0, m)))]
        for _ in range(n)
    ]
    return robots, layouts, m, draw(steps)


def pack(layouts, m):
    centers = np.full((len(layouts), m, 2), FAR, order="F")
    safety_distances = np.zeros((len(layouts), m), order="F")
    for i, layout in enumerate(layouts):
        for j, (cx, cy, rho) in enumerate(layout):
            centers[i, j] = cx, cy
            safety_distances[i, j] = rho
    return centers, safety_distances


@given(batch=batches(), speed_bound=speed_bounds, turn_bound=turn_bounds)
def test_path_clearance_batch_matches_scalar(batch, speed_bound, turn_bound):
    robots, layouts, m, dt = batch
    centers, safety_distances = pack(layouts, m)
    x, y, theta, v, omega = (np.array(column) for column in zip(*robots))
    nominal = path_clearance_batch(x, y, theta, v, omega, dt, centers, safety_distances)
    robust = robust_path_clearance_batch(
        x, y, theta, v, omega, dt, centers, safety_distances, speed_bound=speed_bound, turn_bound=turn_bound
    )
    assert nominal.shape == robust.shape == (len(robots),)
    for i, (robot, layout) in enumerate(zip(robots, layouts)):
        rows = tuple((cx, cy, rho, 2.0 * rho) for cx, cy, rho in layout)
        expected = path_clearance(*robot, dt, rows)
        expected_robust = robust_path_clearance(
            *robot, dt, rows, speed_bound=speed_bound, turn_bound=turn_bound
        )
        if not layout:
            assert nominal[i] == robust[i] == expected == expected_robust == math.inf
        else:
            assert nominal[i] == pytest.approx(expected, abs=1e-12)
            assert robust[i] == pytest.approx(expected_robust, abs=1e-12)


@given(batch=batches(), extra=st.integers(1, 3))
def test_path_clearance_batch_padding_is_inert(batch, extra):
    robots, layouts, m, dt = batch
    x, y, theta, v, omega = (np.array(column) for column in zip(*robots))
    narrow = path_clearance_batch(x, y, theta, v, omega, dt, *pack(layouts, m))
    wide = path_clearance_batch(x, y, theta, v, omega, dt, *pack(layouts, m + extra))
    assert np.array_equal(narrow, wide)
    assert np.array_equal(narrow == np.inf, [not layout for layout in layouts])


def test_path_clearance_batch_without_obstacles_is_infinite():
    states = np.zeros(3)
    empty = path_clearance_batch(states, states, states, 1.0, 0.5, 0.1, np.zeros((3, 0, 2)), np.zeros((3, 0)))
    padded = path_clearance_batch(states, states, states, 1.0, 0.5, 0.1, *pack([[], [], []], 2))
    assert np.array_equal(empty, np.full(3, np.inf))
    assert np.array_equal(padded, np.full(3, np.inf))


def test_path_clearance_batch_reads_layout_batch():
    scenario = paper_scenario()
    layouts = LayoutBatch.from_scenarios([scenario]).tile(5)
    x = np.linspace(-1.0, 2.0, 5)
    clearance = path_clearance_batch(x, 0.2, 0.7, 1.5, -0.4, 0.2, layouts.centers, layouts.safety_distances)
    expected = [path_clearance(xi, 0.2, 0.7, 1.5, -0.4, 0.2, scenario.rows) for xi in x]
    assert clearance == pytest.approx(expected, abs=1e-12)


# --- validation --------------------------------------------------------------------------------

STEP = (0.0, 0.0, 0.0, 1.0, 0.5)


def entry_points(dt, speed_bound=0.1, turn_bound=0.1):
    rows = ((1.0, 1.0, 0.3, 0.4),)
    centers, safety = np.ones((1, 1, 2)), np.full((1, 1), 0.3)
    bounds = {"speed_bound": speed_bound, "turn_bound": turn_bound}
    return [
        lambda: arc_min_distance(*STEP, dt, 1.0, 1.0),
        lambda: path_clearance(*STEP, dt, rows),
        lambda: path_clearance_batch(*STEP, dt, centers, safety),
        lambda: disturbance_reach(1.0, 0.5, dt, speed_bound, turn_bound),
        lambda: robust_path_clearance(*STEP, dt, rows, **bounds),
        lambda: robust_path_clearance_batch(*STEP, dt, centers, safety, **bounds),
    ]


@pytest.mark.parametrize("dt", [0.0, -0.1, math.nan, math.inf, "0.1", True])
def test_entry_points_reject_bad_dt(dt):
    message = f"Expected `dt` to be positive and finite, actually: {dt!r}"
    for call in entry_points(dt):
        with pytest.raises(ValueError, match=re.escape(message)):
            call()


@pytest.mark.parametrize("name", ["speed_bound", "turn_bound"])
@pytest.mark.parametrize("value", [-0.1, math.nan, math.inf])
def test_entry_points_reject_bad_bounds(name, value):
    message = f"Expected `{name}` to be non-negative and finite, actually: {value!r}"
    for call in entry_points(0.1, **{name: value})[3:]:
        with pytest.raises(ValueError, match=re.escape(message)):
            call()


def test_path_clearance_batch_rejects_bad_shapes():
    with pytest.raises(
        ValueError, match=re.escape("Expected `centers` of shape (n, m, 2), actually: (2, 2)")
    ):
        path_clearance_batch(*STEP, 0.1, np.zeros((2, 2)), np.zeros(2))
    with pytest.raises(
        ValueError,
        match=re.escape(
            "Expected `safety_distances` of shape (2, 3) (that of `centers` without its last axis)"
        ),
    ):
        path_clearance_batch(*STEP, 0.1, np.zeros((2, 3, 2)), np.zeros((3, 2)))
    with pytest.raises(
        ValueError, match=re.escape("Expected `theta` of shape (2,) or a float, actually: (3,)")
    ):
        path_clearance_batch(0.0, 0.0, np.zeros(3), 1.0, 0.0, 0.1, np.zeros((2, 3, 2)), np.zeros((2, 3)))


def test_the_unchecked_batch_path_gives_the_checked_result():
    rng = np.random.default_rng(0)
    n, m = 64, 3
    x, y, theta = rng.uniform(-2, 2, n), rng.uniform(-2, 2, n), rng.uniform(-3, 3, n)
    v, omega = rng.uniform(-3, 3, n), rng.uniform(-18, 18, n)
    centers, rho = rng.uniform(-2, 2, (n, m, 2)), rng.uniform(0.1, 0.5, (n, m))
    checked = path_clearance_batch(x, y, theta, v, omega, 0.05, centers, rho)
    unchecked = path_clearance_batch(x, y, theta, v, omega, 0.05, centers, rho, check=False)
    np.testing.assert_array_equal(checked, unchecked)


def test_float32_arrays_are_taken_as_their_values():
    # A straight step of 0.1 m towards a centre 2 m ahead, in float32 arrays: 1.9 m, not NaN
    # (the half-angle floor is below float32's range, so the kernels widen first).
    f32 = np.float32
    zero, speed = np.zeros(3, dtype=f32), np.full(3, 1.0, dtype=f32)
    distance = arc_min_distance(zero, zero, zero, speed, zero, 0.1, np.full(3, 2.0, dtype=f32), zero)
    np.testing.assert_allclose(distance, 1.9, rtol=1e-7)
    x, y, theta = flow(zero, zero, zero, speed, zero, 0.1)
    np.testing.assert_allclose(x, 0.1, rtol=1e-7)
    np.testing.assert_array_equal(y, 0.0)
