"""The observation layout, its bounds, its two encoders and its decoder."""

import math
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import multigoal_env.observation as observation_module
from multigoal_env import MultigoalUnicycleEnv
from multigoal_env.observation import (
    FEATURES_PER_OBSTACLE,
    HEAD,
    HEAD_SIZE,
    OBSTACLE_SLOT,
    Y2_MAX,
    ObservationSpec,
    decode,
    encode_at,
    encode_batch,
    feature_table,
    make_observation_space,
    observation_size,
    slot_index,
)
from multigoal_env.outputs import batch_outputs, distances_at, obstacle_distances, outputs_at
from multigoal_env.scenario import ClutterGenerator, LayoutBatch, paper_scenario

coords = st.floats(-4.0, 4.0, allow_nan=False)
angles = st.floats(-math.pi, math.pi, allow_nan=False)


def observe(x, y, theta, scenario, k=3, obs_range=10.0):
    distances = distances_at(x, y, scenario.rows)
    out = outputs_at(x, y, scenario.goal, scenario.rows, distances)
    obs = encode_at((x, y, theta), scenario, distances, out, ObservationSpec(k, obs_range))
    return obs, out


def observe_batch(states, layouts, k=3, obs_range=10.0):
    distances = obstacle_distances(states[:, :2], layouts.centers)
    out = batch_outputs(states[:, :2], layouts, distances)
    return encode_batch(states, layouts, distances, out, ObservationSpec(k, obs_range))


def test_layout_by_hand_on_the_paper_scenario():
    # Robot at (2, 0) facing the goal (θ = π): the goal is 2 m straight ahead.
    obs, out = observe(2.0, 0.0, math.pi, paper_scenario())
    assert obs.dtype == np.float32 and obs.shape == (observation_size(3),) == (26,)
    np.testing.assert_allclose(obs[:8], [2.0, 0.0, -1.0, 0.0, 2.0, 0.0, 2.0, out.y2], atol=1e-6)
    # Obstacle centre (0.5, 0.5): 1.5 m ahead and 0.5 m to the right (negative left).
    np.testing.assert_allclose(obs[8:14], [1, 1.5, -0.5, 0.5, 0.55, math.hypot(1.5, 0.5) - 0.5], atol=1e-6)
    # The two empty slots: absent, zeros, clearance at its bound 2L.
    np.testing.assert_array_equal(obs[14:], [0, 0, 0, 0, 0, 20.0] * 2)


@given(x=coords, y=coords, theta=angles, seed=st.integers(0, 1000))
def test_observation_lies_in_its_space(x, y, theta, seed):
    scenario = ClutterGenerator().sample(np.random.default_rng(seed))
    obs, _ = observe(x * 5, y * 5, theta, scenario, obs_range=10.0)
    assert make_observation_space(3, 10.0).contains(obs)


@given(x=coords, y=coords, theta=angles, seed=st.integers(0, 1000))
def test_obstacles_are_ordered_by_clearance(x, y, theta, seed):
    scenario = ClutterGenerator().sample(np.random.default_rng(seed))
    obs, out = observe(x, y, theta, scenario, k=6)
    n = len(scenario.obstacles)
    present = obs[HEAD_SIZE::FEATURES_PER_OBSTACLE]
    np.testing.assert_array_equal(present, [1.0] * min(n, 6) + [0.0] * (6 - min(n, 6)))
    clearances = obs[HEAD_SIZE + 5 :: FEATURES_PER_OBSTACLE][:n]
    assert np.all(np.diff(clearances) >= 0)
    if n:
        assert clearances[0] == pytest.approx(out.clearance, abs=1e-5)
    else:
        assert out.clearance == math.inf and np.all(obs[HEAD_SIZE + 5 :: FEATURES_PER_OBSTACLE] == 20.0)


@given(x=coords, y=coords, theta=angles, seed=st.integers(0, 1000))
def test_decode_recovers_state_and_obstacles_in_the_goal_frame(x, y, theta, seed):
    scenario = ClutterGenerator(goal=(0.7, -0.3)).sample(np.random.default_rng(seed))
    obs, _ = observe(x, y, theta, scenario, k=6)
    decoded = decode(obs)
    gx, gy = scenario.goal
    np.testing.assert_allclose(decoded.state[:2], [x - gx, y - gy], atol=1e-5)
    assert math.cos(decoded.state[2] - theta) == pytest.approx(1.0, abs=1e-9)
    seen = sorted(decoded.layout.rows)
    truth = sorted((cx - gx, cy - gy, rho, big_r) for cx, cy, rho, big_r in scenario.rows)
    assert len(seen) == len(truth)
    np.testing.assert_allclose(seen, truth, atol=1e-5)


far = st.floats(-15.0, 15.0, allow_nan=False)  # beyond the observation range L = 10 too


@given(
    points=st.lists(st.tuples(far, far, angles), min_size=1, max_size=8),
    seed=st.integers(0, 1000),
)
def test_batch_encoder_equals_single_encoder(points, seed):
    scenario = ClutterGenerator().sample(np.random.default_rng(seed))
    states = np.array(points)
    # Pad the layout with an inert obstacle, as the vector environment does.
    layouts = LayoutBatch.from_scenarios([scenario], m=len(scenario.obstacles) + 1).tile(len(points))
    singles = [observe(x, y, theta, scenario, k=4)[0] for x, y, theta in points]
    batch = observe_batch(states, layouts, k=4)
    # The batch takes the heading's cosine and sine in single precision: a few float32 ulps.
    np.testing.assert_allclose(batch, np.array(singles), atol=1e-5)


def test_batch_decode_keeps_padding():
    obs, _ = observe(2.0, 1.0, 0.3, paper_scenario())
    decoded = decode(np.stack([obs, obs]))
    assert decoded.state.shape == (2, 3)
    assert decoded.layout.centers.shape == (2, 3, 2)
    np.testing.assert_array_equal(decoded.layout.safety_distances[:, 1:], 0.0)


def test_decode_rejects_a_foreign_vector():
    with pytest.raises(
        ValueError,
        match=re.escape("Expected an observation of shape (8 + 6K,) or (n, 8 + 6K), actually: (7,)"),
    ):
        decode(np.zeros(7))


def test_space_bounds_and_padding_come_from_the_feature_tables():
    spec = ObservationSpec(2, 4.0)
    assert HEAD_SIZE == len(HEAD) == 8 and FEATURES_PER_OBSTACLE == len(OBSTACLE_SLOT) == 6
    space = make_observation_space(2, 4.0)
    np.testing.assert_array_equal(space.low, spec.low)
    np.testing.assert_array_equal(space.high, spec.high)
    head_low = [-4.0, -4.0, -1.0, -1.0, -4.0, -4.0, 0.0, 0.0]
    head_high = [4.0, 4.0, 1.0, 1.0, 4.0, 4.0, 8.0, Y2_MAX]
    np.testing.assert_array_equal(spec.low, head_low + [0.0, -4.0, -4.0, 0.0, 0.0, -4.0] * 2)
    np.testing.assert_array_equal(spec.high, head_high + [1.0, 4.0, 4.0, 4.0, 4.0, 8.0] * 2)
    assert spec.padding == (0.0, 0.0, 0.0, 0.0, 0.0, 8.0)
    assert spec.size == observation_size(2) == 20


@pytest.mark.parametrize(
    ("point", "at_high", "at_low"),
    [
        ((40.0, -30.0, 0.4), [0, 6, 13, 19], [1]),  # far beyond L = 1: positions, y1, clearances
        ((-25.0, 50.0, -2.0), [1, 6, 13, 19], [0]),
        ((0.5, 0.5, 1.0), [7, 19], []),  # at the obstacle's centre: y2
    ],
)
def test_both_encoders_clip_to_the_table_bounds(point, at_high, at_low):
    scenario = paper_scenario()
    spec = ObservationSpec(2, 1.0)
    obs, _ = observe(*point, scenario, k=2, obs_range=1.0)
    batch = observe_batch(np.array([point]), LayoutBatch.from_scenarios([scenario]), k=2, obs_range=1.0)
    for encoded in (obs, batch[0]):
        assert np.all(encoded >= spec.low) and np.all(encoded <= spec.high)
        np.testing.assert_array_equal(encoded[at_high], spec.high[at_high])
        np.testing.assert_array_equal(encoded[at_low], spec.low[at_low])


def test_empty_slots_are_the_table_padding():
    obs, _ = observe(2.0, 1.0, 0.3, paper_scenario(), k=3, obs_range=6.0)
    spec = ObservationSpec(3, 6.0)
    for slot in (1, 2):
        start = HEAD_SIZE + FEATURES_PER_OBSTACLE * slot
        np.testing.assert_array_equal(obs[start : start + FEATURES_PER_OBSTACLE], spec.padding)


def test_encode_at_closed_form_at_a_fixed_state():
    # To the last bit: the float64 features, rounded once to float32.
    obs, _ = observe(2.0, 0.3, 1.0, paper_scenario())
    expected = np.array(
        [2.0, 0.3, math.cos(1.0), math.sin(1.0), 0.0, 0.0, math.hypot(2.0, 0.3), 0.0], dtype=np.float32
    )
    ahead = -(math.cos(1.0) * 2.0 + math.sin(1.0) * 0.3)
    left = math.sin(1.0) * 2.0 - math.cos(1.0) * 0.3
    expected[4:6] = [ahead, left]
    expected[7] = np.float32(1.0 / math.hypot(1.5, -0.2))
    np.testing.assert_array_equal(obs[:8], expected)


@pytest.mark.parametrize(
    ("docstring", "style"),
    [(observation_module.__doc__, "rst"), (MultigoalUnicycleEnv.__doc__, "markdown")],
)
def test_docstring_tables_are_the_feature_table(docstring, style):
    table = feature_table(style)
    text = "\n".join(line.strip() for line in docstring.splitlines())
    assert "\n".join(line.strip() for line in table.splitlines()) in text, (
        f"Paste multigoal_env.observation.feature_table({style!r}) into the docstring"
    )


def test_feature_table_rejects_an_unknown_style():
    with pytest.raises(
        ValueError, match=re.escape("Expected `style` in ['rst', 'markdown'], actually: 'html'")
    ):
        feature_table("html")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (
            {"n_observed_obstacles": 0},
            "Expected `n_observed_obstacles` to be a positive integer, actually: 0",
        ),
        (
            {"observation_range": -1.0},
            "Expected `observation_range` to be positive and finite, actually: -1.0",
        ),
    ],
)
def test_observation_spec_is_validated(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        ObservationSpec(**kwargs)


def test_the_presence_entry_marks_real_slots_and_the_decoder_reads_it():
    obs, _ = observe(2.0, 1.0, 0.3, paper_scenario(), k=3)
    assert [obs[slot_index("present", k)] for k in range(3)] == [1.0, 0.0, 0.0]
    assert len(decode(obs).layout.rows) == 1
    tampered = obs.copy()
    tampered[slot_index("present", 0)] = 0.0  # the obstacle's entries stay, its presence goes
    assert decode(tampered).layout.rows == ()
    assert decode(np.stack([tampered])).layout.safety_distances[0, 0] == 0.0


def test_slot_index_names_the_feature_and_refuses_unknown_ones():
    assert slot_index("present") == HEAD_SIZE
    assert slot_index("clearance", 2) == HEAD_SIZE + 2 * FEATURES_PER_OBSTACLE + 5
    with pytest.raises(
        ValueError, match=re.escape("Unknown obstacle-slot feature 'rho'; known features: present,")
    ):
        slot_index("rho")


def test_a_layout_without_obstacles_is_all_padding_in_both_encoders():
    empty = ClutterGenerator(n_obstacles=(0, 0)).sample(np.random.default_rng(0))
    obs, out = observe(1.0, 2.0, 0.5, empty, k=2)
    spec = ObservationSpec(2, 10.0)
    np.testing.assert_array_equal(obs[HEAD_SIZE:], spec.padding * 2)
    assert out.y2 == 0.0 and out.clearance == math.inf
    layouts = LayoutBatch.from_scenarios([empty], m=3)
    np.testing.assert_array_equal(observe_batch(np.array([[1.0, 2.0, 0.5]]), layouts, k=2)[0], obs)
