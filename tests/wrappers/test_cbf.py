"""The CBF filter's numerical core: barriers, constraints, the exact 2-D QP and the filter."""

import dataclasses
import math
import re
import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from multigoal_env.dynamics import flow
from multigoal_env.scenario import FAR
from wrappers.cbf import (
    FEASIBILITY_TOLERANCE,
    CBFParameters,
    barrier_batch,
    barrier_constraints,
    filter_batch,
    filter_one,
    solve_qp_batch,
)

MAX_SPEED = 3.0
MAX_TURN_RATE = 6.0 * math.pi
angles = st.floats(-math.pi, math.pi, allow_nan=False)
coordinates = st.floats(-5.0, 5.0, allow_nan=False)
TIGHT = {"tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12, "tol_feas": 1e-12, "tol_ktratio": 1e-10}
"""Clarabel's tolerances for the reference: its defaults (1e-8) leave errors of some 1e-6 in u."""


def normalised_slack(u, A, b, weights):
    """``(a_i · u - b_i) / |a_i|_{W⁻¹}`` for the rows with ``a_i != 0``, ``(n, m)`` (others: inf)."""
    norm = np.sqrt((A**2 / weights).sum(axis=-1))
    with np.errstate(divide="ignore", invalid="ignore"):
        slack = (np.einsum("nmk,nk->nm", A, u) - b) / norm
    return np.where(norm > 0.0, slack, np.inf)


def random_instances(rng, n, max_rows=6):
    """Random QPs: directions and sizes of the rows, offsets, boxes, metrics; with degenerate
    families mixed in: duplicated, parallel and anti-parallel rows, rows parallel to the box edges,
    zero rows, and padding (``A = 0``, ``b = -inf``)."""
    m = max_rows
    u_nom = rng.uniform(-4.0, 4.0, (n, 2))
    angle = rng.uniform(0.0, 2.0 * np.pi, (n, m))
    angle = np.where(rng.random((n, m)) < 0.15, rng.integers(0, 4, (n, m)) * np.pi / 2, angle)
    size = 10.0 ** rng.uniform(-1.0, 1.0, (n, m))
    A = np.stack([np.cos(angle), np.sin(angle)], axis=-1) * size[..., None]
    b = rng.normal(0.0, 1.5, (n, m)) * size
    copy = rng.random(n) < 0.2  # row 1 a scaled (possibly reversed) copy of row 0
    scale = rng.choice([1.0, 2.0, -1.0, -0.5], n)
    A[copy, 1] = A[copy, 0] * scale[copy, None]
    b[copy, 1] = np.where(rng.random(copy.sum()) < 0.5, b[copy, 0] * scale[copy], b[copy, 1])
    zero = rng.random((n, m)) < 0.05
    A[zero] = 0.0
    b[zero] = np.where(rng.random(zero.sum()) < 0.7, -np.abs(b[zero]), np.abs(b[zero]) + 0.1)
    count = rng.integers(0, m + 1, n)
    padding = np.arange(m)[None] >= count[:, None]
    A[padding] = 0.0
    b[padding] = -np.inf
    lower = -rng.uniform(0.2, 3.0, 2)
    upper = rng.uniform(0.2, 3.0, 2)
    weights = 10.0 ** rng.uniform(-1.0, 1.0, 2)
    return u_nom, A, b, lower, upper, weights


def reference_solution(u_nom, A, b, lower, upper, weights):
    """Clarabel's solution through qpsolvers, or ``None`` when it finds the QP infeasible."""
    import qpsolvers  # the dev extra's reference solver: a missing one fails, it is not skipped
    from scipy import sparse

    rows = np.isfinite(b)
    G = sparse.csc_matrix(-A[rows]) if rows.any() else None
    h = -b[rows] if rows.any() else None
    P = sparse.csc_matrix(np.diag(2.0 * weights))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Clarabel warns on infeasible problems
        return qpsolvers.solve_qp(
            P, -2.0 * weights * u_nom, G, h, lb=lower, ub=upper, solver="clarabel", **TIGHT
        )


def best_worst_slack(A, b, lower, upper, weights):
    """``max over the box of min_i (a_i · u - b_i) / |a_i|_{W⁻¹}`` by linear programming (``inf``
    without rows, ``-inf`` with a zero row ``0 · u >= b > 0``)."""
    from scipy import optimize

    rows = np.isfinite(b)
    norm = np.sqrt((A**2 / weights).sum(axis=-1))
    if (rows & (norm == 0.0) & (b > 0.0)).any():
        return -np.inf
    rows &= norm > 0.0
    if not rows.any():
        return np.inf
    a_ub = np.column_stack([-A[rows], norm[rows]])
    result = optimize.linprog(
        [0.0, 0.0, -1.0],
        A_ub=a_ub,
        b_ub=-b[rows],
        bounds=[(lower[0], upper[0]), (lower[1], upper[1]), (None, None)],
        method="highs",
    )
    return np.inf if result.status == 3 else -result.fun


def objective(u, u_nom, weights):
    return (weights * (u - u_nom) ** 2).sum(axis=-1)


# --------------------------------------------------------------------------------------------
# Parameters


def test_cbf_parameters_defaults_are_valid_and_frozen():
    params = CBFParameters()
    assert (params.lookahead, params.gamma, params.margin) == (0.1, 5.0, 0.0)
    assert params.weights.tolist() == [1.0, 0.1**2]
    with pytest.raises(dataclasses.FrozenInstanceError):
        params.gamma = 1.0


@pytest.mark.parametrize(
    ("name", "value", "rule"),
    [
        ("lookahead", 0.0, "positive"),
        ("lookahead", -0.1, "positive"),
        ("lookahead", math.inf, "positive"),
        ("lookahead", math.nan, "positive"),
        ("lookahead", "0.1", "positive"),
        ("lookahead", True, "positive"),
        ("gamma", 0.0, "positive"),
        ("gamma", -5.0, "positive"),
        ("gamma", math.inf, "positive"),
        ("margin", -0.01, "non-negative"),
        ("margin", math.nan, "non-negative"),
        ("margin", math.inf, "non-negative"),
    ],
)
def test_cbf_parameters_reject_bad_values_naming_them(name, value, rule):
    message = f"Expected `{name}` to be {rule} and finite, actually: {value!r}"
    with pytest.raises(ValueError, match=re.escape(message)):
        CBFParameters(**{name: value})


def test_cbf_parameters_accept_a_zero_margin_and_integers():
    params = CBFParameters(lookahead=1, gamma=2, margin=0)
    assert (params.lookahead, params.gamma, params.margin) == (1.0, 2.0, 0.0)


# --------------------------------------------------------------------------------------------
# Barriers and constraints


@given(angles, st.floats(0.0, 5.0), angles, st.floats(0.05, 1.0), st.floats(0.01, 0.5), st.floats(0.0, 0.2))
def test_barrier_batch_closed_form_at_a_known_distance(theta, distance, bearing, rho, lookahead, margin):
    # Robot at the origin heading θ, centre at distance D in direction φ: by the law of cosines
    # |p_l - c|² = l² + D² - 2 l D cos(θ - φ).
    center = distance * np.array([math.cos(bearing), math.sin(bearing)])
    h = barrier_batch([[0.0, 0.0, theta]], [[center]], [[rho]], lookahead, margin)
    squared = lookahead**2 + distance**2 - 2.0 * lookahead * distance * math.cos(theta - bearing)
    assert h.shape == (1, 1)
    assert h[0, 0] == pytest.approx(squared - (rho + lookahead + margin) ** 2, abs=1e-12)


def test_barrier_batch_padding_is_infinite_and_shapes_follow_the_layout():
    states = np.zeros((2, 3))
    centers = np.array([[[1.0, 0.0], [FAR, FAR]], [[0.0, 2.0], [FAR, FAR]]])
    rho = np.array([[0.5, 0.0], [0.5, 0.0]])
    h = barrier_batch(states, centers, rho, lookahead=0.1)
    assert h[:, 1].tolist() == [math.inf, math.inf]
    assert h[0, 0] == pytest.approx(0.9**2 - 0.6**2)
    assert h[1, 0] == pytest.approx(0.1**2 + 4.0 - 0.6**2)
    A, b = barrier_constraints(states, centers, rho, CBFParameters())
    assert A.shape == (2, 2, 2) and b.shape == (2, 2)
    assert A[:, 1].tolist() == [[0.0, 0.0], [0.0, 0.0]]
    assert b[:, 1].tolist() == [-math.inf, -math.inf]


@given(
    st.tuples(coordinates, coordinates, angles),
    st.tuples(st.floats(-3.0, 3.0), st.floats(-10.0, 10.0)),
    st.tuples(coordinates, coordinates),
    st.floats(0.05, 1.0),
    st.floats(0.01, 0.5),
)
def test_barrier_constraints_hdot_is_the_derivative_along_the_unicycle_flow(state, u, center, rho, lookahead):
    # a · u = ḣ: the central difference of h along the exact flow, forwards and backwards in time.
    params = CBFParameters(lookahead=lookahead, gamma=3.0, margin=0.05)
    A, b = barrier_constraints([state], [[center]], [[rho]], params)
    eps = 1e-6

    def h_at(dt):
        moved = flow(*state, u[0], u[1], dt)
        return barrier_batch([moved], [[center]], [[rho]], lookahead, params.margin)[0, 0]

    derivative = (h_at(eps) - h_at(-eps)) / (2.0 * eps)
    scale = 1.0 + abs(derivative) + float(np.abs(A).sum())
    assert A[0, 0] @ np.asarray(u) == pytest.approx(derivative, abs=1e-6 * scale)
    assert b[0, 0] == pytest.approx(-params.gamma * h_at(0.0))


def test_barrier_constraints_closed_form_heading_at_the_centre():
    # Heading +x towards a centre 2 m ahead: p_l - c = (l - 2, 0), so a = 2 (l - 2, 0).
    params = CBFParameters(lookahead=0.2, gamma=4.0)
    A, b = barrier_constraints([[0.0, 0.0, 0.0]], [[[2.0, 0.0]]], [[0.5]], params)
    assert A[0, 0].tolist() == pytest.approx([2.0 * (0.2 - 2.0), 0.0])
    assert b[0, 0] == pytest.approx(-4.0 * (1.8**2 - 0.7**2))


# --------------------------------------------------------------------------------------------
# The exact QP


def check_against_reference(seed, n):
    rng = np.random.default_rng(seed)
    u_nom, A, b, lower, upper, weights = random_instances(rng, n)
    u, feasible = solve_qp_batch(u_nom, A, b, lower, upper, weights)
    assert ((u >= lower) & (u <= upper)).all()
    deviation, objective_gap, infeasible, borderline = 0.0, 0.0, 0, 0
    for k in range(n):
        reference = reference_solution(u_nom[k], A[k], b[k], lower, upper, weights)
        if (reference is None) != (not feasible[k]):
            # Only where the feasible set is all but empty may the two disagree.
            worst = best_worst_slack(A[k], b[k], lower, upper, weights)
            assert abs(worst) < 1e-7, (k, worst, feasible[k])
            borderline += 1
            continue
        if reference is None:
            infeasible += 1
            # The fallback maximises the worst normalised slack: the LP's optimum.
            worst = best_worst_slack(A[k], b[k], lower, upper, weights)
            ours = normalised_slack(u[k : k + 1], A[k : k + 1], b[k : k + 1], weights).min()
            if np.isfinite(worst):
                assert ours == pytest.approx(worst, abs=1e-7)
            continue
        deviation = max(deviation, float(np.abs(u[k] - reference).max()))
        gap = objective(u[k], u_nom[k], weights) - objective(reference, u_nom[k], weights)
        objective_gap = max(objective_gap, abs(float(gap)))
        assert gap <= 1e-9  # ours is never worse than the reference
    assert deviation < 1e-6
    assert objective_gap < 1e-6
    assert infeasible > n // 20 and infeasible < n - n // 5  # both kinds were exercised
    assert borderline <= n // 100
    return deviation


def test_solve_qp_batch_matches_a_reference_qp_solver():
    check_against_reference(seed=0, n=500)


@pytest.mark.slow
def test_solve_qp_batch_matches_a_reference_qp_solver_on_many_instances():
    check_against_reference(seed=1, n=10_000)


@given(st.integers(0, 2**32 - 1))
def test_solve_qp_batch_output_satisfies_the_constraints_and_the_box(seed):
    rng = np.random.default_rng(seed)
    u_nom, A, b, lower, upper, weights = random_instances(rng, 64)
    u, feasible = solve_qp_batch(u_nom, A, b, lower, upper, weights)
    assert ((u >= lower) & (u <= upper)).all()
    slack = normalised_slack(u, A, b, weights)
    tolerance = 10 * FEASIBILITY_TOLERANCE * (1.0 + np.sqrt(weights * np.maximum(lower**2, upper**2)).max())
    assert (slack[feasible] >= -tolerance).all()
    zero_rows = (np.abs(A).sum(axis=-1) == 0.0) & (b > 0.0)
    assert not feasible[zero_rows.any(axis=1)].any()


@given(st.integers(0, 2**32 - 1))
def test_solve_qp_batch_returns_a_safe_nominal_untouched(seed):
    rng = np.random.default_rng(seed)
    _, A, b, lower, upper, weights = random_instances(rng, 64)
    u_nom = rng.uniform(lower, upper, (64, 2))
    slack = rng.uniform(0.0, 2.0, b.shape)
    b = np.where(np.isfinite(b), np.einsum("nmk,nk->nm", A, u_nom) - slack, -np.inf)
    u, feasible = solve_qp_batch(u_nom, A, b, lower, upper, weights)
    assert feasible.all()
    assert np.array_equal(u, u_nom)


@given(
    st.tuples(st.floats(-2.0, 2.0), st.floats(-2.0, 2.0)),
    angles,
    st.floats(-1.0, 1.0),
    st.tuples(st.floats(0.1, 10.0), st.floats(0.1, 10.0)),
)
def test_solve_qp_batch_one_active_constraint_is_the_metric_projection(u_nom, angle, offset, weights):
    # u* = u_nom + (b - a · u_nom) W⁻¹ a / (aᵀ W⁻¹ a), when u_nom violates a · u >= b and the box
    # is far enough not to matter.
    u_nom, weights = np.array(u_nom), np.array(weights)
    a = np.array([math.cos(angle), math.sin(angle)])
    b = a @ u_nom + 0.5 + abs(offset)
    expected = u_nom + (b - a @ u_nom) * (a / weights) / (a @ (a / weights))
    u, feasible = solve_qp_batch([u_nom], [[a]], [[b]], [-100.0, -100.0], [100.0, 100.0], weights)
    assert feasible[0]
    assert u[0] == pytest.approx(expected, abs=1e-12)


def test_solve_qp_batch_vertex_of_two_constraints_closed_form():
    # u0 + u1 >= 2 and u0 - u1 >= 0 from u_nom = (0, 0): the vertex (1, 1).
    u, feasible = solve_qp_batch(
        [[0.0, 0.0]], [[[1.0, 1.0], [1.0, -1.0]]], [[2.0, 0.0]], [-5.0, -5.0], [5.0, 5.0], [1.0, 1.0]
    )
    assert feasible[0]
    assert u[0] == pytest.approx([1.0, 1.0], abs=1e-15)


def test_solve_qp_batch_without_rows_clips_to_the_box():
    u, feasible = solve_qp_batch(
        [[5.0, -0.5], [0.5, -9.0]], np.zeros((2, 0, 2)), np.zeros((2, 0)), [-1, -1], [1, 1], [1, 1]
    )
    assert feasible.all()
    assert u.tolist() == [[1.0, -0.5], [0.5, -1.0]]


def test_solve_qp_batch_infeasible_fallback_maximises_the_worst_slack():
    # u0 >= 1 and -u0 >= 1 cannot both hold; the worst slack min(u0 - 1, -u0 - 1) is greatest at
    # u0 = 0, along the whole segment u1 in [-2, 2]: the point nearest u_nom is (0, clip(u1_nom)).
    A = [[[1.0, 0.0], [-1.0, 0.0]], [[1.0, 0.0], [-1.0, 0.0]]]
    b = [[1.0, 1.0], [1.0, 1.0]]
    u, feasible = solve_qp_batch([[0.7, 0.4], [-3.0, 9.0]], A, b, [-2.0, -2.0], [2.0, 2.0], [1.0, 1.0])
    assert not feasible.any()
    assert u == pytest.approx(np.array([[0.0, 0.4], [0.0, 2.0]]), abs=1e-12)


def test_solve_qp_batch_infeasible_rows_beyond_the_box_fall_back_to_the_best_corner():
    # 2 u0 + u1 >= 10 cannot hold in [-1, 1]²: the corner (1, 1) comes closest.
    u, feasible = solve_qp_batch([[0.0, 0.0]], [[[2.0, 1.0]]], [[10.0]], [-1, -1], [1, 1], [1, 1])
    assert not feasible[0]
    assert u[0].tolist() == [1.0, 1.0]


def test_solve_qp_batch_zero_rows():
    # 0 · u >= b holds for b <= 0 (ignored) and never for b > 0 (fallback: u_nom clipped).
    zero = np.zeros((3, 1, 2))
    u, feasible = solve_qp_batch(
        [[0.5, 0.5], [0.5, 0.5], [3.0, 0.5]], zero, [[0.0], [1.0], [1.0]], [-1, -1], [1, 1], [1, 1]
    )
    assert feasible.tolist() == [True, False, False]
    assert u.tolist() == [[0.5, 0.5], [0.5, 0.5], [1.0, 0.5]]


@pytest.mark.parametrize(
    ("arguments", "name"),
    [
        ({"u_nom": [[math.nan, 0.0]]}, "u_nom"),
        ({"u_nom": [0.0, 0.0]}, "u_nom"),
        ({"A": [[[math.inf, 0.0]]]}, "A"),
        ({"A": [[[1.0, 0.0, 0.0]]]}, "A"),
        ({"b": [[math.nan]]}, "b"),
        ({"b": [[math.inf]]}, "b"),
        ({"b": [[0.0, 0.0]]}, "u_nom"),
        ({"lower": [-1.0, math.nan]}, "lower"),
        ({"upper": [1.0, math.inf]}, "upper"),
        ({"upper": [-2.0, 1.0]}, "upper"),
        ({"lower": [-1.0, -1.0, -1.0]}, "lower"),
        ({"weights": [1.0, 0.0]}, "weights"),
        ({"weights": [1.0, -1.0]}, "weights"),
    ],
)
def test_solve_qp_batch_rejects_bad_inputs_naming_them(arguments, name):
    problem = {
        "u_nom": [[0.0, 0.0]],
        "A": [[[1.0, 0.0]]],
        "b": [[0.0]],
        "lower": [-1.0, -1.0],
        "upper": [1.0, 1.0],
        "weights": [1.0, 1.0],
    }
    with pytest.raises(ValueError, match=re.escape(f"`{name}`")):
        solve_qp_batch(**{**problem, **arguments})


# --------------------------------------------------------------------------------------------
# The filter


def random_layouts(rng, n, m):
    states = np.column_stack([rng.uniform(-2.0, 2.0, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    u_nom = rng.uniform(-1.2, 1.2, (n, 2)) * [MAX_SPEED, MAX_TURN_RATE]
    centers = rng.uniform(-2.0, 2.0, (n, m, 2))
    rho = rng.uniform(0.1, 0.6, (n, m))
    padding = rng.random((n, m)) < 0.25
    centers[padding], rho[padding] = FAR, 0.0
    return states, u_nom, centers, rho


@given(st.integers(0, 2**32 - 1), st.integers(0, 6))
def test_filter_one_equals_filter_batch(seed, m):
    rng = np.random.default_rng(seed)
    states, u_nom, centers, rho = random_layouts(rng, 16, m)
    params = CBFParameters(lookahead=0.15, gamma=3.0, margin=0.02)
    u, feasible, barrier_min = filter_batch(states, u_nom, centers, rho, params, MAX_SPEED, MAX_TURN_RATE)
    for k in range(16):
        one = filter_one(states[k], u_nom[k], centers[k], rho[k], params, MAX_SPEED, MAX_TURN_RATE)
        assert one[0] == pytest.approx(u[k], abs=1e-7)
        assert one[1] == feasible[k]
        assert one[2] == pytest.approx(barrier_min[k], rel=1e-12, abs=1e-12)


@given(st.integers(0, 2**32 - 1))
def test_filter_batch_is_the_qp_in_the_lookahead_metric(seed):
    rng = np.random.default_rng(seed)
    states, u_nom, centers, rho = random_layouts(rng, 32, 4)
    params = CBFParameters(lookahead=0.2)
    u, feasible, barrier_min = filter_batch(states, u_nom, centers, rho, params, MAX_SPEED, MAX_TURN_RATE)
    A, b = barrier_constraints(states, centers, rho, params)
    bound = np.array([MAX_SPEED, MAX_TURN_RATE])
    expected, expected_feasible = solve_qp_batch(u_nom, A, b, -bound, bound, params.weights)
    assert u == pytest.approx(expected, abs=1e-9)
    assert feasible.tolist() == expected_feasible.tolist()
    h = barrier_batch(states, centers, rho, params.lookahead, params.margin)
    assert barrier_min.tolist() == h.min(axis=1).tolist()
    # u = 0 satisfies every constraint of a state in the safe set: the QP is feasible there.
    assert feasible[(h >= 0.0).all(axis=1)].all()


@given(st.integers(0, 2**32 - 1))
def test_filter_keeps_a_safe_nominal_input_untouched(seed):
    # Far from every obstacle (h large, so b = -γ h very negative), the nominal input is slack.
    rng = np.random.default_rng(seed)
    states, _, centers, rho = random_layouts(rng, 16, 3)
    centers = np.where(rho[..., None] > 0.0, centers + 100.0, centers)
    u_nom = rng.uniform(-1.0, 1.0, (16, 2)) * [MAX_SPEED, MAX_TURN_RATE]
    params = CBFParameters()
    u, feasible, _ = filter_batch(states, u_nom, centers, rho, params, MAX_SPEED, MAX_TURN_RATE)
    assert feasible.all() and np.array_equal(u, u_nom)
    one, ok, _ = filter_one(states[0], u_nom[0], centers[0], rho[0], params, MAX_SPEED, MAX_TURN_RATE)
    assert ok and np.array_equal(one, u_nom[0])


def test_filter_without_obstacles_clips_and_reports_infinite_barrier():
    params = CBFParameters()
    u, feasible, barrier_min = filter_batch(
        [[0.0, 0.0, 0.0]], [[5.0, 1.0]], np.zeros((1, 0, 2)), np.zeros((1, 0)), params, 3.0, 2.0
    )
    assert u.tolist() == [[3.0, 1.0]] and feasible.tolist() == [True] and barrier_min.tolist() == [math.inf]
    u, feasible, barrier_min = filter_one([0, 0, 0], [1.0, -5.0], [[FAR, FAR]], [0.0], params, 3.0, 2.0)
    assert u.tolist() == [1.0, -2.0] and feasible and barrier_min == math.inf


def test_filter_stops_a_robot_driving_at_an_obstacle():
    # Heading straight at the centre, h = 0: a = (2(l - d), 0) with d > l, so ḣ >= 0 asks v <= 0.
    params = CBFParameters(lookahead=0.1)
    rho = 0.5
    state = [-(rho + 0.2), 0.0, 0.0]  # p_l at distance rho + l from the centre
    u, feasible, barrier_min = filter_one(state, [2.0, 0.0], [[0.0, 0.0]], [rho], params, 3.0, 5.0)
    assert feasible and barrier_min == pytest.approx(0.0, abs=1e-15)
    assert u.tolist() == pytest.approx([0.0, 0.0], abs=1e-12)


def go_to_goal(states, goal):
    """A go-to-goal nominal law that drives straight at whatever lies on the way."""
    dx, dy = goal[0] - states[:, 0], goal[1] - states[:, 1]
    error = np.arctan2(dy, dx) - states[:, 2]
    error = np.arctan2(np.sin(error), np.cos(error))
    return np.column_stack([np.minimum(2.5, 2.0 * np.hypot(dx, dy)) * np.cos(error), 5.0 * error])


@pytest.mark.parametrize("margin", [0.0, 0.02])
def test_filter_closed_loop_keeps_the_barrier_and_the_safety_distance(margin):
    # The exact unicycle flow at dt = 0.005, robots sent through an obstacle (one dead on, the
    # others a little off the line): the barrier stays >= 0 (the sampling's O(dt²) dip per step
    # is not seen at this γ dt = 0.025), and the robots never come within ρ + μ.
    params = CBFParameters(lookahead=0.1, gamma=5.0, margin=margin)
    center, rho, goal, dt = np.array([0.0, 0.0]), 0.5, np.array([2.0, 0.0]), 0.005
    offsets = np.array([0.0, 0.05, -0.15, 0.3])
    states = np.column_stack([np.full(4, -2.0), offsets, np.zeros(4)])
    centers, radii = np.tile(center, (4, 1, 1)), np.full((4, 1), rho)
    lowest, closest, filtered = math.inf, math.inf, 0
    single = states[1].copy()
    for _ in range(2000):
        u_nom = go_to_goal(states, goal)
        u, feasible, barrier_min = filter_batch(
            states, u_nom, centers, radii, params, MAX_SPEED, MAX_TURN_RATE
        )
        assert feasible.all()
        filtered += int((u != u_nom).any())
        lowest = min(lowest, barrier_min.min())
        states = np.column_stack(flow(*states.T, u[:, 0], u[:, 1], dt))
        closest = min(closest, np.hypot(*(states[:, :2] - center).T).min())
        # The one-robot filter on the same loop, robot 1.
        u_one, ok, h_one = filter_one(
            single, go_to_goal(single[None], goal)[0], [center], [rho], params, 3.0, 6 * math.pi
        )
        assert ok
        lowest = min(lowest, h_one)
        single = np.array(flow(*single, u_one[0], u_one[1], dt))
        closest = min(closest, math.dist(single[:2], center))
    assert filtered > 100  # the filter did act
    assert lowest >= -1e-9  # observed: 0 up to rounding (the robot dead on stops at h = 0)
    assert closest > rho + margin
    assert np.hypot(*(states[1:, :2] - goal).T).max() < 0.1  # off the line, the robots got round
    assert math.dist(single[:2], goal) < 0.1


def test_filter_degenerate_inputs_raise_no_warning():
    params = CBFParameters(lookahead=0.1, margin=0.01)
    cases = [
        # Look-ahead point exactly at the centre: a = 0, b > 0 (infeasible, fallback).
        ([0.0, 0.0, 0.0], [[0.1, 0.0]], [0.5]),
        # Heading exactly at the centre: the ω coefficient is 0.
        ([-1.0, 0.0, 0.0], [[0.0, 0.0]], [0.5]),
        # Two obstacles on one line through the robot: parallel constraints.
        ([-1.0, 0.0, 0.0], [[0.0, 0.0], [1.5, 0.0]], [0.5, 0.5]),
        # Two identical obstacles: duplicated rows; padding; deep inside.
        ([0.3, 0.0, 1.0], [[0.0, 0.0], [0.0, 0.0], [FAR, FAR]], [0.5, 0.5, 0.0]),
        # Between two obstacles, inside both safety disks (infeasible, fallback with two rows).
        ([0.0, 0.0, 0.5], [[-0.3, 0.0], [0.3, 0.0]], [0.5, 0.5]),
        # Only padding.
        ([1.0, 2.0, 3.0], [[FAR, FAR], [FAR, FAR]], [0.0, 0.0]),
    ]
    with warnings.catch_warnings(), np.errstate(divide="raise", over="raise", invalid="raise"):
        warnings.simplefilter("error")
        for state, centers, rho in cases:
            for u_nom in ([0.0, 0.0], [3.0, 0.0], [-3.0, 6.0], [1e-300, -1e-300]):
                u, _, barrier_min = filter_one(state, u_nom, centers, rho, params, 3.0, 6.0)
                assert np.isfinite(u).all() and not math.isnan(barrier_min)
                batch = filter_batch([state], [u_nom], [centers], [rho], params, 3.0, 6.0)
                assert np.isfinite(batch[0]).all() and batch[0][0] == pytest.approx(u, abs=1e-9)
        # The solver alone: zero rows, -inf rows, parallel and anti-parallel rows, a flat box.
        A = np.array([[[0.0, 0.0], [1.0, 2.0], [2.0, 4.0], [-1.0, -2.0], [0.0, 0.0]]] * 3)
        b = np.array(
            [
                [0.0, 1.0, 2.0, -1.0, -np.inf],
                [0.0, 1.0, 2.0, -1.0 - 1e-13, -np.inf],
                [1.0, 1.0, 2.0, 0.0, -1.0],
            ]
        )
        for lower, upper in (([-1.0, -1.0], [1.0, 1.0]), ([0.5, -1.0], [0.5, 1.0]), ([0.0, 0.0], [0.0, 0.0])):
            u, _ = solve_qp_batch(np.zeros((3, 2)), A, b, lower, upper, [1.0, 1e-4])
            assert np.isfinite(u).all()


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        ({"params": 0.1}, "Expected `params` to be a CBFParameters, actually: 0.1"),
        ({"max_speed": 0.0}, "Expected `max_speed` to be positive and finite, actually: 0.0"),
        ({"max_turn_rate": math.inf}, "Expected `max_turn_rate` to be positive and finite, actually: inf"),
        ({"state": [0.0, math.nan, 0.0]}, "`state`"),
        ({"state": [0.0, 0.0]}, "`state`"),
        ({"u_nom": [0.0]}, "`u_nom`"),
        ({"centers": [[0.0, math.inf]]}, "`centers`"),
        ({"centers": [[0.0, 1.0, 2.0]]}, "`centers`"),
        ({"rho": [-0.5]}, "`rho`"),
    ],
)
def test_filter_rejects_bad_inputs_naming_them(arguments, message):
    problem = {
        "state": [0.0, 0.0, 0.0],
        "u_nom": [1.0, 0.0],
        "centers": [[1.0, 1.0]],
        "rho": [0.5],
        "params": CBFParameters(),
        "max_speed": 3.0,
        "max_turn_rate": 6.0,
    }
    problem.update(arguments)
    with pytest.raises(ValueError, match=re.escape(message)):
        filter_one(**problem)
    batch = {**problem, "states": [problem["state"]], "u_nom": [problem["u_nom"]]}
    batch.update(centers=[batch["centers"]], rho=[batch["rho"]])
    del batch["state"]
    with pytest.raises(ValueError, match=re.escape(message.replace("`state`", "`states`"))):
        filter_batch(**batch)
