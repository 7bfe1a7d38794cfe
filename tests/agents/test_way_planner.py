"""The way round a cluster: a visibility graph on circumscribed polygons, checked against closed
forms and by walking every segment of the way."""

import itertools
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from agents.way_planner import SIDES, corner_depth, plan_way


def segment_distance(p, q, c):
    u = np.subtract(q, p)
    length2 = float(u @ u)
    t = 0.0 if length2 == 0.0 else min(1.0, max(0.0, float(np.subtract(c, p) @ u) / length2))
    return math.dist(c, np.add(p, t * u))


def check_way(start, goal, centers, radii, way, slack=1e-9):
    """Every segment keeps out of every disk (from the start and into the goal: no deeper than
    they are)."""
    points = [tuple(start), *map(tuple, way), tuple(goal)]
    for k, (p, q) in enumerate(itertools.pairwise(points)):
        for c, radius in zip(centers, radii):
            limit = radius
            if k == 0:
                limit = min(limit, math.dist(start, c))
            if k == len(points) - 2:
                limit = min(limit, math.dist(goal, c))
            assert segment_distance(p, q, c) >= limit - slack
    return sum(math.dist(p, q) for p, q in itertools.pairwise(points))


def test_a_free_straight_way_has_no_waypoint():
    way = plan_way((0.0, 3.0), (0.0, 0.0), np.array([[2.0, 1.5]]), np.array([0.5]))
    assert way.shape == (0, 2)
    assert plan_way((0.0, 3.0), (0.0, 0.0), np.zeros((0, 2)), np.zeros(0)).shape == (0, 2)


@pytest.mark.parametrize("radius", [0.3, 0.6, 1.0])
def test_round_one_disk_the_way_is_within_the_polygons_factor_of_the_shortest(radius):
    # Start and goal on either side of a disk about the origin: the shortest way is tangent,
    # arc, tangent (closed form); the polygon's way is no shorter and at most 1/cos(pi/SIDES)
    # longer.
    start, goal, center = (0.0, 2.0), (0.0, -2.0), (0.0, 0.0)
    way = plan_way(start, goal, np.array([center]), np.array([radius]))
    length = check_way(start, goal, [center], [radius], way)
    d = 2.0
    tangent = math.sqrt(d * d - radius * radius)
    arc = radius * (math.pi - 2.0 * math.acos(radius / d))
    shortest = 2.0 * tangent + arc
    assert shortest - 1e-9 <= length <= shortest / math.cos(math.pi / SIDES)


@pytest.mark.parametrize("radius", [0.3, 1.0])
def test_the_waypoints_round_a_disk_stand_out_by_the_corner_depth(radius):
    # Every waypoint round a single disk is a corner of its 16-gon: the disk's radius plus the
    # corner depth from its centre (1/cos(pi/16) - 1 = 1.96 % of the radius).
    assert corner_depth(1.0) == pytest.approx(0.019591158208318, rel=1e-12)
    way = plan_way((-3.0, 0.1), (3.0, 0.0), np.array([[0.0, 0.0]]), np.array([radius]))
    assert len(way) >= 1
    distances = np.hypot(way[:, 0], way[:, 1])
    np.testing.assert_allclose(distances, radius + corner_depth(radius), rtol=1e-12)
    assert corner_depth(radius, sides=4) == pytest.approx(radius * (math.sqrt(2.0) - 1.0), rel=1e-12)


def test_a_closed_gap_is_gone_round_and_an_open_one_is_passed():
    centers = np.array([[-0.5, 1.0], [0.5, 1.0]])
    start, goal = (0.0, 2.5), (0.0, 0.0)
    closed = plan_way(start, goal, centers, np.array([0.6, 0.6]))  # the disks overlap
    assert len(closed) > 0 and np.all(np.abs(closed[:, 0]) > 0.5)  # every waypoint outside the gap
    check_way(start, goal, centers, [0.6, 0.6], closed)
    assert plan_way(start, goal, centers, np.array([0.3, 0.3])).shape == (0, 2)  # through the gap


def test_an_enclosed_goal_has_no_way():
    angles = 2.0 * math.pi * np.arange(8) / 8
    ring = 1.5 * np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    assert plan_way((4.0, 0.0), (0.0, 0.0), ring, np.full(8, 0.7)) is None
    assert plan_way((0.0, 0.0), (4.0, 0.0), ring, np.full(8, 0.7)) is None  # an enclosed start


def test_from_inside_a_disk_the_way_goes_no_deeper():
    # The avoider plans from its activation point, often within a way radius (in a closed gap,
    # two): the first segment may start inside a disk but never comes closer to its centre.
    centers = np.array([[-0.5, 1.0], [0.5, 1.0]])
    start = (0.05, 1.3)  # inside both disks of radius 0.6
    way = plan_way(start, (0.0, 0.0), centers, np.array([0.6, 0.6]))
    assert len(way) > 0
    check_way(start, (0.0, 0.0), centers, [0.6, 0.6], way)


def test_disks_of_radius_zero_are_left_out():
    way = plan_way((0.0, 2.0), (0.0, -2.0), np.array([[0.0, 0.0], [5.0, 5.0]]), np.array([0.0, 1.0]))
    assert way.shape == (0, 2)


disks = st.lists(
    st.tuples(st.floats(-2.0, 2.0), st.floats(-2.0, 2.0), st.floats(0.05, 0.8)), min_size=1, max_size=6
)


@settings(max_examples=60, deadline=None)
@given(disks=disks, start=st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0)))
def test_every_way_found_keeps_out_of_every_disk(disks, start):
    centers = np.array([d[:2] for d in disks])
    radii = np.array([d[2] for d in disks])
    goal = (0.0, -3.5)
    assume(
        all(math.dist(start, c) > r + 1e-3 and math.dist(goal, c) > r + 1e-3 for c, r in zip(centers, radii))
    )
    way = plan_way(start, goal, centers, radii)
    if way is not None:
        check_way(start, goal, centers, radii, way)


def _random_ring(seed, count):
    """``count`` disks of radius 0.2 to 0.6 m about the goal (the origin), 0.8 to 1.5 m from it,
    and a start 3 m out."""
    rng = np.random.default_rng(seed)
    bearings = np.sort(rng.uniform(0.0, 2.0 * math.pi, count))
    distance = rng.uniform(0.8, 1.5, count)
    centers = np.stack([distance * np.cos(bearings), distance * np.sin(bearings)], axis=1)
    radii = rng.uniform(0.2, 0.6, count)
    b = rng.uniform(0.0, 2.0 * math.pi)
    return centers, radii, (3.0 * math.cos(b), 3.0 * math.sin(b))


def _ways_by_berth(centers, radii, start, berths):
    return [plan_way(start, (0.0, 0.0), centers, radii + t) is not None for t in berths]


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), count=st.integers(3, 6))
def test_larger_disks_leave_no_way_smaller_ones_do_not_while_the_goal_is_outside_them(seed, count):
    # What the avoider's bisection of the widest berth relies on (agents.obstacle_avoider's
    # _widest_way): grown by a common berth t, the disks leave a way exactly for t below some t*,
    # as long as no disk reaches the goal (the start stays 3 m out).
    centers, radii, start = _random_ring(seed, count)
    room = float(np.min(np.hypot(*centers.T) - radii))  # the goal's clearance
    assume(room > 0.01)
    found = _ways_by_berth(centers, radii, start, np.linspace(0.0, 0.999 * room, 41))
    closed = found.index(False) if False in found else len(found)
    assert not any(found[closed:])


def test_a_disk_that_swallows_the_goal_can_open_a_way_again():
    # Beyond the goal's clearance, a way into the goal may pass within a disk no deeper than the
    # goal itself: larger disks then can leave a way that smaller ones did not (here about
    # t = 0.6 m, where the disk 0.866 m from the goal reaches it).
    centers, radii, start = _random_ring(3, 3)
    found = _ways_by_berth(centers, radii, start, np.linspace(0.0, 0.8, 161))
    closed = found.index(False)
    assert any(found[closed:])
    assert np.linspace(0.0, 0.8, 161)[closed] > float(np.min(np.hypot(*centers.T) - radii))


def test_beyond_the_most_disks_no_way_is_planned():
    # The time grows as the square of the nodes times the disks: past MOST_DISKS the planner
    # gives up (the avoider keeps its B), unless the straight way is free.
    from agents.way_planner import MOST_DISKS

    many = np.array([[x, 1.0] for x in np.linspace(-8.0, 8.0, MOST_DISKS + 1)])
    radii = np.full(len(many), 0.3)
    assert plan_way((0.0, 2.0), (0.0, 0.0), many, radii) is None
    assert plan_way((0.0, 2.0), (0.0, 0.0), many[:MOST_DISKS], radii[:MOST_DISKS]) is not None
    assert plan_way((20.0, 2.0), (20.0, 0.0), many, radii).shape == (0, 2)  # far from them all


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"sides": 2}, r"Expected `sides` to be an int >= 3, actually: 2"),
        ({"centers": np.zeros((2, 3))}, r"Expected `centers` of shape \(m, 2\) and `radii` of shape \(m,\)"),
        ({"radii": np.ones(3)}, r"actually: \(2, 2\) and \(3,\)"),
        ({"start": (0.0, np.nan)}, r"Expected `start` to be two finite numbers"),
        ({"goal": (1.0,)}, r"Expected `goal` to be two finite numbers"),
        ({"radii": np.array([np.inf, 1.0])}, r"Expected finite `centers` and `radii`"),
    ],
)
def test_bad_arguments_are_named(kwargs, message):
    arguments = {
        "start": (0.0, 3.0),
        "goal": (0.0, 0.0),
        "centers": np.array([[0.0, 1.5], [2.0, 2.0]]),
        "radii": np.ones(2),
    }
    arguments.update(kwargs)
    sides = arguments.pop("sides", SIDES)
    with pytest.raises(ValueError, match=message):
        plan_way(arguments["start"], arguments["goal"], arguments["centers"], arguments["radii"], sides=sides)
