"""Scenarios: validation, the built-in layouts and their start distributions."""

import math
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from multigoal_env.outputs import outputs_at
from multigoal_env.scenario import (
    ClutterGenerator,
    Obstacle,
    Scenario,
    StartRegion,
    make_scenario,
    paper_scenario,
)


def test_obstacle_rejects_release_not_beyond_safety():
    with pytest.raises(ValueError, match=re.escape("Expected `release_distance` (R) to exceed")):
        Obstacle(center=(0.0, 0.0), safety_distance=0.5, release_distance=0.5)


def test_obstacle_rejects_non_positive_safety():
    with pytest.raises(
        ValueError,
        match=re.escape("Expected `safety_distance` (rho) to be positive, actually: -0.1"),
    ):
        Obstacle(center=(0.0, 0.0), safety_distance=-0.1, release_distance=0.5)


@pytest.mark.parametrize("center", [(math.nan, 0.0), (0.0, math.inf)])
def test_obstacle_rejects_non_finite_centre(center):
    with pytest.raises(ValueError, match=re.escape("Expected `center` to be finite numbers")):
        Obstacle(center=center, safety_distance=0.5, release_distance=0.6)


def test_obstacle_rejects_malformed_centre():
    with pytest.raises(ValueError, match=re.escape("Expected `center` to be a pair (a, b)")):
        Obstacle(center=(1.0, 2.0, 3.0), safety_distance=0.5, release_distance=0.6)


def test_scenario_rejects_overlapping_release_disks():
    a = Obstacle(center=(0.0, 1.0), safety_distance=0.4, release_distance=0.5)
    b = Obstacle(center=(0.9, 1.0), safety_distance=0.3, release_distance=0.45)
    message = "Expected the release disks of `obstacles[0]` and `obstacles[1]` to be disjoint"
    with pytest.raises(ValueError, match=re.escape(message)):
        Scenario(obstacles=(a, b), goal=(0.0, -2.0))


def test_scenario_rejects_goal_inside_release_disk():
    a = Obstacle(center=(0.5, 0.5), safety_distance=0.5, release_distance=0.75)
    with pytest.raises(
        ValueError,
        match=re.escape("Expected `goal` (0.0, 0.0) outside the release disk of `obstacles[0]`"),
    ):
        Scenario(obstacles=(a,))


def test_scenario_rejects_nan_goal():
    with pytest.raises(ValueError, match=re.escape("Expected `goal` to be finite numbers")):
        Scenario(obstacles=(), goal=(math.nan, 0.0))


def test_scenario_rejects_non_obstacles():
    with pytest.raises(
        ValueError, match=re.escape("Expected `obstacles` to be a tuple (or list) of Obstacle")
    ):
        Scenario(obstacles=[(3.0, 0.0, 0.5, 0.6)])


def test_lists_arrays_and_numpy_scalars_are_numbers_too():
    """A list of obstacles, a list or array as a pair, a NumPy scalar as a distance (issues 15, 16)."""
    obstacle = Obstacle(np.array([3.0, 0.0]), np.float32(0.5), np.float64(0.6))
    assert obstacle.center == (3.0, 0.0) and type(obstacle.safety_distance) is float
    assert obstacle.safety_distance == 0.5 and obstacle.release_distance == 0.6
    scenario = Scenario(obstacles=[obstacle], goal=[0.0, 0.0])
    assert scenario.obstacles == (obstacle,) and scenario.goal == (0.0, 0.0)
    with pytest.raises(ValueError, match=re.escape("Expected `safety_distance` to be finite numbers")):
        Obstacle((3.0, 0.0), np.float32("nan"), 0.6)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"radius": (0.0, 1.0)}, "Expected `radius` to be positive, actually: (0.0, 1.0)"),
        (
            {"radius": (2.0, 1.0)},
            "Expected `radius` = (low, high) with low <= high, actually: (2.0, 1.0)",
        ),
        (
            {"radius": (1.0, 2.0), "heading": (math.nan, 1.0)},
            "Expected `heading` to be finite numbers",
        ),
    ],
)
def test_start_region_validation(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        StartRegion(**kwargs)


def test_paper_scenario_is_the_papers():
    scenario = paper_scenario()
    (obstacle,) = scenario.obstacles
    assert obstacle.center == (0.5, 0.5)
    assert (obstacle.safety_distance, obstacle.release_distance) == (0.5, 0.55)
    assert scenario.goal == (0.0, 0.0)


def _segment_crosses_disk(start, end, center, radius):
    start, end, center = map(np.asarray, (start, end, center))
    direction = end - start
    t = np.clip(np.dot(center - start, direction) / np.dot(direction, direction), 0.0, 1.0)
    return np.linalg.norm(start + t * direction - center) < radius


def test_paper_starts_mostly_head_through_the_obstacle():
    scenario = paper_scenario()
    rng = np.random.default_rng(0)
    (obstacle,) = scenario.obstacles
    starts = [scenario.sample_start(rng) for _ in range(2000)]
    crossing = np.mean([_segment_crosses_disk(s[:2], scenario.goal, obstacle.center, 0.5) for s in starts])
    assert crossing >= 0.5, crossing
    assert crossing < 0.95, crossing  # and some starts have a free line, for comparison
    for s in starts:
        assert outputs_at(s[0], s[1], scenario.goal, scenario.rows).in_x1


@given(seed=st.integers(0, 2**32 - 1))
def test_clutter_layouts_always_satisfy_the_conditions(seed):
    rng = np.random.default_rng(seed)
    generator = ClutterGenerator()
    scenario = generator.sample(rng)  # __post_init__ validates separation and goal
    assert generator.n_obstacles[0] <= len(scenario.obstacles) <= generator.n_obstacles[1]
    for o in scenario.obstacles:
        assert math.dist(o.center, scenario.goal) > o.release_distance + generator.min_gap
        assert o.release_distance == pytest.approx(generator.release_ratio * o.safety_distance)
    start = scenario.sample_start(rng)
    assert outputs_at(start[0], start[1], scenario.goal, scenario.rows).in_x1


def test_clutter_draws_differ_and_repeat_with_the_seed():
    generator = ClutterGenerator()
    a = generator.sample(np.random.default_rng(1))
    b = generator.sample(np.random.default_rng(2))
    assert a != b
    assert a == generator.sample(np.random.default_rng(1))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n_obstacles": (4, 2)}, "Expected `n_obstacles` = (n_min, n_max)"),
        ({"release_ratio": 1.0}, "Expected `release_ratio` to exceed 1, actually: 1.0"),
        ({"arena_radius": -1.0}, "Expected `arena_radius` to be positive, actually: -1.0"),
        ({"min_gap": -0.1}, "Expected `min_gap` to be non-negative, actually: -0.1"),
    ],
)
def test_clutter_generator_validation(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        ClutterGenerator(**kwargs)


def test_make_scenario_rejects_unknown_name():
    with pytest.raises(
        ValueError, match=re.escape("Unknown scenario 'maze'; known scenarios: paper, clutter")
    ):
        make_scenario("maze")


def test_scenario_without_start_distribution_says_how_to_start():
    scenario = Scenario(obstacles=())
    with pytest.raises(ValueError, match=re.escape('reset(options={"state": (x, y, theta)})')):
        scenario.sample_start(np.random.default_rng(0))


def test_start_region_entirely_inside_a_disk_is_reported():
    scenario = Scenario(
        obstacles=(Obstacle((0.0, 3.0), 0.5, 1.0),),
        start=StartRegion(radius=(3.0, 3.0), bearing=(math.pi / 2, math.pi / 2)),
    )
    with pytest.raises(ValueError, match=re.escape("to reach outside the release disks")):
        scenario.sample_start(np.random.default_rng(0))


@pytest.mark.parametrize(
    ("state", "message"),
    [
        ((0.5, 0.6, 0.0), "Expected `state` outside the safety disk of obstacle 0"),
        ((0.0, math.nan, 0.0), "Expected `state` to be finite"),
        ((1.0, 2.0), "Expected `state` to be (x, y, theta)"),
        ("abc", "Expected `state` to be (x, y, theta)"),
        ((10**400, 0.0, 0.0), "Expected `state` to be (x, y, theta)"),  # no float holds it
        ((True, True, False), "Expected `state` to be (x, y, theta)"),  # bools are not positions
    ],
)
def test_check_state(state, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        paper_scenario().check_state(state)


def test_derived_arrays_are_read_only_views_of_the_obstacles():
    scenario = paper_scenario()
    np.testing.assert_array_equal(scenario.centers, [[0.5, 0.5]])
    with pytest.raises(ValueError):
        scenario.centers[0, 0] = 1.0
    assert scenario.rows == ((0.5, 0.5, 0.5, 0.55),)


def test_layout_batch_take_selects_robots():
    layouts = ClutterGenerator().sample_batch(np.random.default_rng(0), 5)
    rows = np.array([3, 1])
    taken = layouts.take(rows)
    for name in ("goals", "centers", "safety_distances", "release_distances"):
        np.testing.assert_array_equal(getattr(taken, name), getattr(layouts, name)[rows])
    assert taken.scenario(0) == layouts.scenario(3)


def test_growth_room_is_half_the_goal_margin_and_a_quarter_of_the_narrowest_gap():
    from multigoal_env.scenario import LayoutBatch

    paper = LayoutBatch.from_scenarios([paper_scenario()])
    np.testing.assert_allclose(paper.growth_room(), [0.5 * (math.sqrt(0.5) - 0.55)])
    # Two obstacles whose release disks are 0.2 apart, the goal far away: the gap binds.
    pair = Scenario(obstacles=(Obstacle((0.0, 5.0), 0.3, 0.4), Obstacle((1.0, 5.0), 0.3, 0.4)))
    np.testing.assert_allclose(LayoutBatch.from_scenarios([pair]).growth_room(), [0.05])
    empty = LayoutBatch.from_scenarios([Scenario(obstacles=())])
    assert np.isinf(empty.growth_room()).all()


@given(seed=st.integers(0, 2**16), share=st.floats(0.0, 0.999))
def test_layouts_grown_within_their_room_are_valid_scenarios(seed, share):
    layouts = ClutterGenerator().sample_batch(np.random.default_rng(seed), 4)
    room = layouts.growth_room()  # inf for a layout without obstacles: any growth is valid
    grown = layouts.grown(share * np.where(np.isfinite(room), room, 1.0))
    for i in range(4):
        scenario = grown.scenario(i)  # validated: goal in X1, release disks disjoint
        real = layouts.safety_distances[i] > 0.0
        np.testing.assert_allclose(
            scenario.release_distances - scenario.safety_distances,
            (layouts.release_distances[i] - layouts.safety_distances[i])[real],
        )


def test_the_default_clutter_draws_every_count_from_none_to_six():
    """So that a policy trained on clutter has seen every padding of its slots (issue 12)."""
    layouts = ClutterGenerator().sample_batch(np.random.default_rng(0), 700)
    counts = np.bincount((layouts.safety_distances > 0.0).sum(axis=1), minlength=7)
    assert counts.tolist() == [c for c in counts if c > 50] and len(counts) == 7
