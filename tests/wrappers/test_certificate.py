"""The step certificate: what it accepts, what it refuses, and its fallback."""

import math
import re

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import multigoal_env  # (registers the ids)
from benchmarks.attacks import wall_layout
from multigoal_env import (
    MultigoalUnicycleEnv,
    MultigoalUnicycleVectorEnv,
    Obstacle,
    Scenario,
    UniformDisturbance,
    paper_scenario,
)
from multigoal_env.dynamics import flow
from wrappers import SupervisorWrapper, VectorSupervisorWrapper
from wrappers.certificate import DisturbanceBound, StepCertificate, resolve_bound

PAPER = paper_scenario()
ROWS = PAPER.rows
angles = st.floats(-math.pi, math.pi, allow_nan=False)


def certificate(dt=0.05, speed=0.0, turn_rate=0.0):
    bound = DisturbanceBound(speed=speed, turn_rate=turn_rate)
    return StepCertificate(dt=dt, max_speed=3.0, max_turn_rate=6 * math.pi, bound=bound)


def test_a_step_that_crosses_a_disk_and_leaves_it_is_refused():
    # At dt = 0.2 and 3 m/s the step is a 0.6 m chord; on the line 0.42 below the centre it
    # starts and ends 0.516 from it (outside ρ = 0.5) and passes 0.42 from it (inside).
    cert = certificate(dt=0.2)
    start = (0.2, 0.08, 0.0)
    end = flow(*start, 3.0, 0.0, 0.2)
    assert math.dist(start[:2], (0.5, 0.5)) > 0.5 and math.dist(end[:2], (0.5, 0.5)) > 0.5
    assert cert.slack(start, 3.0, 0.0, ROWS) == pytest.approx(0.42 - 0.5)
    # The same step backwards, away from the disk, is certified.
    assert cert.slack(start, -3.0, 0.0, ROWS) == pytest.approx(math.dist(start[:2], (0.5, 0.5)) - 0.5)


@given(x=st.floats(-2, 3), y=st.floats(-2, 3), theta=angles, w=st.floats(-1, 1))
def test_at_d_0_standing_still_is_certified_in_every_safe_state(x, y, theta, w):
    assume(math.hypot(x - 0.5, y - 0.5) >= 0.5)
    cert = certificate(dt=0.2)
    assert cert.stop_is_safe  # the shield certifies standing at D = 0 (it stays where it is) ...
    # ... and its slack is the start's clearance: on the circle, 0 to the rounding of a distance
    # (the rotated end point of the closed form was 5.6e-17 inside at (0, 0.5, 3)).
    slack = cert.slack((x, y, theta), 0.0, w * 6 * math.pi, ROWS)
    assert slack == pytest.approx(math.hypot(x - 0.5, y - 0.5) - 0.5, abs=1e-15)
    assert cert.slack((0.0, 0.5, 3.0), 0.0, 0.0, ROWS) == 0.0


@settings(max_examples=60, deadline=None)
@given(x=st.floats(-1.5, 2.5), y=st.floats(-1.5, 2.5), theta=angles, a0=st.floats(-1, 1), a1=st.floats(-1, 1))
def test_a_certified_step_stays_out_for_every_disturbance_in_the_bound(x, y, theta, a0, a1):
    d_v, d_w, dt = 0.5, 0.5, 0.05
    cert = certificate(dt=dt, speed=d_v, turn_rate=d_w)
    v, w = 3.0 * a0, 6 * math.pi * a1
    assume(cert.slack((x, y, theta), v, w, ROWS) >= 0.0)
    times = np.linspace(0.0, dt, 101)
    for e_v in (-d_v, 0.0, d_v):
        for e_w in (-d_w, 0.0, d_w):
            ones = np.ones_like(times)
            px, py, _ = flow(x * ones, y * ones, theta * ones, (v + e_v) * ones, (w + e_w) * ones, times)
            assert np.min(np.hypot(px - 0.5, py - 0.5)) >= 0.5 - 1e-12


@pytest.mark.parametrize(
    ("bound", "expected"),
    [(0, (0.0, 0.0)), ((0.25, 0.5), (0.25, 0.5)), ("env", (0.3, 0.1))],
)
def test_bound_resolution(bound, expected):
    got = resolve_bound(bound, UniformDisturbance(speed=0.3, turn_rate=0.1))
    assert (got.speed, got.turn_rate) == expected
    assert resolve_bound("env", None).zero


@pytest.mark.parametrize(
    ("bound", "message"),
    [
        ("worst", "Expected `disturbance_bound` to be \"env\", 0 or a pair (D_v, D_ω), actually: 'worst'"),
        ((-1.0, 0.0), "Expected `disturbance_bound.speed` to be non-negative and finite, actually: -1.0"),
        (
            (0.0, math.nan),
            "Expected `disturbance_bound.turn_rate` to be non-negative and finite, actually: nan",
        ),
        ((1.0, 2.0, 3.0), "Expected `disturbance_bound` to be"),
    ],
)
def test_bad_bounds_are_refused_with_their_name(bound, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        SupervisorWrapper(gym.make("MultigoalUnicycle-v0"), disturbance_bound=bound)


def test_a_bound_beyond_the_actuators_is_refused_at_construction():
    with pytest.raises(ValueError, match=re.escape("D_v = 3 below the speed authority max_speed = 3 m/s")):
        SupervisorWrapper(gym.make("MultigoalUnicycle-v0"), disturbance_bound=(3.0, 0.0))
    with pytest.raises(ValueError, match=re.escape("D_ω = 20 below the turn authority")):
        VectorSupervisorWrapper(
            gym.make_vec("MultigoalUnicycle-v0", num_envs=2), disturbance_bound=(0.0, 20.0)
        )


def test_an_action_wrapper_inside_the_shield_is_refused():
    inner = gym.wrappers.RescaleAction(gym.make("MultigoalUnicycle-v0"), -0.5, 0.5)
    with pytest.raises(TypeError, match=re.escape("RescaleAction transforms them on the way down")):
        SupervisorWrapper(inner)
    # Outside the shield it is fine: the shield then sees the actions the env applies.
    gym.wrappers.RescaleAction(SupervisorWrapper(gym.make("MultigoalUnicycle-v0")), -0.5, 0.5)


def run_supervised(env, policy, steps):
    obs, info = env.reset(seed=0)
    infos = [info]
    for _ in range(steps):
        obs, _, terminated, truncated, info = env.step(policy(obs))
        infos.append(info)
        if terminated or truncated:
            break
    return infos


def test_the_freeze_start_of_the_issue_now_ends_in_x1_and_at_the_goal():
    # ω saturates near B, the last step curves back inside R: it used to stop there for ever.
    from agents import GoalStabilizer

    env = SupervisorWrapper(MultigoalUnicycleEnv(scenario="paper"))
    policy = GoalStabilizer()
    obs, info = env.reset(seed=0, options={"state": (1.0132, 0.3926, -0.6465)})
    for _ in range(600):
        obs, _, terminated, _, info = env.step(policy.predict(obs)[0])
        assert info["clearance"] >= 0.0
        if terminated:
            break
    assert terminated


def test_two_close_obstacles_the_avoider_does_not_push_into_the_second():
    # ρ = 0.3, R = 0.33, centres 0.67 apart: the layout of the issue.
    layout = Scenario(obstacles=(Obstacle((0.0, 1.0), 0.3, 0.33), Obstacle((0.67, 1.0), 0.3, 0.33)))
    env = SupervisorWrapper(MultigoalUnicycleEnv(scenario=layout, dt=0.05))
    obs, info = env.reset(seed=0, options={"state": (0.0, 0.69, 0.0)})  # below the first, facing east
    for _ in range(200):
        obs, _, _, _, info = env.step(np.array([1.0, 0.0], dtype=np.float32))  # ram east
        assert info["clearance"] >= 0.0 and info["certified"]


@settings(max_examples=200, deadline=None)
@given(
    x=st.floats(-1.5, 2.5),
    y=st.floats(-1.5, 2.5),
    theta=angles,
    a0=st.floats(-1, 1),
    a1=st.floats(-1, 1),
    d=st.sampled_from([0.0, 0.25, 1.0]),
    dt=st.sampled_from([0.005, 0.05, 0.2]),
)
def test_the_cheap_lower_bound_never_exceeds_the_exact_slack(x, y, theta, a0, a1, d, dt):
    # The shield skips the exact arc when the bound passes; that is sound only if bound <= slack.
    clearance = math.hypot(x - 0.5, y - 0.5) - 0.5
    assume(clearance >= 0.0)
    cert = certificate(dt=dt, speed=d, turn_rate=d)
    v, w = 3.0 * a0, 6 * math.pi * a1
    assert cert.slack_lower_bound(clearance, v, 0.5) <= cert.slack((x, y, theta), v, w, ROWS) + 1e-12


def test_the_release_allowance_is_the_tube_and_the_widest_margin():
    assert certificate().release_allowance(0.5) == 0.0
    c = certificate(dt=0.05, speed=0.5, turn_rate=0.5)
    expected = c.bound.speed * c.dt + 3.0 * c.bound.turn_rate * 0.5 * c.dt**2 + c.margin(math.pi / 2, 0.5)
    assert c.release_allowance(0.5) == pytest.approx(expected)


def test_under_a_declared_bound_control_goes_back_only_beyond_the_grown_release_circle():
    # In X1 but within the growth of the release circle: a robot does not leave mode 2 there.
    env = SupervisorWrapper(MultigoalUnicycleEnv(scenario="paper", disturbance=UniformDisturbance(0.5, 0.5)))
    env.reset(seed=0)
    plant = env.core.plant
    safe = plant.safe_scenario
    growth = safe.release_distances[0] - PAPER.release_distances[0]
    assert growth == pytest.approx(min(c_allowance(env), 0.5 * (math.sqrt(0.5) - 0.55)))
    centre = np.array(PAPER.obstacles[0].center)
    for distance, releasable in ((0.55 + 0.5 * growth, False), (0.55 + 1.01 * growth, True)):
        state = (*(centre + distance * np.array([1.0, 0.0])), 0.0)
        assert bool(plant.releasable(env.unwrapped.outputs_at(state))) is releasable
    nominal = SupervisorWrapper(MultigoalUnicycleEnv(scenario="paper"))
    nominal.reset(seed=0)
    assert nominal.core.plant.safe_scenario is nominal.unwrapped.scenario


def c_allowance(env):
    return env.core.plant.certificate.release_allowance(0.5)


def test_the_smallest_certifiable_safety_distance_is_where_the_turn_authority_vanishes():
    c = certificate(dt=0.05, speed=0.5, turn_rate=0.5)
    limit = c.smallest_safety_distance()
    assert limit == pytest.approx(0.5 * 0.05 / math.sin((6 * math.pi - 0.5) * 0.05))
    assert c.turn_authority(limit * 1.001) > 0.0 >= c.turn_authority(limit * 0.999)
    assert certificate(dt=0.05).smallest_safety_distance() == 0.0  # no speed disturbance
    assert certificate(dt=0.2, speed=1.0, turn_rate=1.0).smallest_safety_distance() == 0.0  # A dt > π/2


def test_a_layout_below_the_certifiable_safety_distance_is_refused_at_construction():
    from multigoal_env import ClutterGenerator, MultigoalUnicycleVectorEnv

    # One thin obstacle under D = 0.5: the shield used to take over every step, uncertified.
    thin = Scenario(obstacles=(Obstacle((1.0, 1.0), 0.02, 0.022),))
    disturbance = UniformDisturbance(speed=0.5, turn_rate=0.5)
    message = "Expected every safety distance of the scenario above 0.03148 m"
    with pytest.raises(ValueError, match=re.escape(message)):
        SupervisorWrapper(MultigoalUnicycleEnv(scenario=thin, disturbance=disturbance))
    with pytest.raises(ValueError, match=re.escape("of the layouts above 0.03148 m")):
        VectorSupervisorWrapper(MultigoalUnicycleVectorEnv(2, scenario=thin, disturbance=disturbance))
    source = ClutterGenerator(safety_distance=(0.02, 0.3))
    with pytest.raises(ValueError, match=re.escape("of the scenario source above")):
        SupervisorWrapper(MultigoalUnicycleEnv(scenario=source, disturbance=disturbance))
    # The paper's reactive rule certifies nothing; the nominal model needs no turn authority.
    SupervisorWrapper(MultigoalUnicycleEnv(scenario=thin, disturbance=disturbance), trigger="reactive")
    SupervisorWrapper(MultigoalUnicycleEnv(scenario=thin, disturbance=disturbance), disturbance_bound=0)


def _edge_actions(cert, scenario, rng, count):
    """Starts just outside the paper-sized obstacle of ``scenario``, heading at it, and float32
    nominal actions whose certificate slack lies just above the old threshold (1e-12 to 3e-11 m):
    steps that end a hair outside the safety circle, as the certificate computes them."""
    ((cx, cy, rho, _),) = scenario.rows
    found = []
    while len(found) < count:
        bearing, d0 = rng.uniform(0, 2 * math.pi), rng.uniform(0.56, 0.6)
        state = (
            cx + d0 * math.cos(bearing),
            cy + d0 * math.sin(bearing),
            bearing + math.pi + rng.uniform(-0.05, 0.05),
        )

        def slack(a0, a1, state=state):
            return cert.slack(state, float(a0) * 3.0, float(a1) * 6 * math.pi, scenario.rows)

        lo, hi = np.float32(0.0), np.float32(1.0)
        if slack(hi, 0.0) >= 0:
            continue
        for _ in range(60):  # the speed at which the straight step lands on the circle
            mid = np.float32(0.5 * (float(lo) + float(hi)))
            if mid in (lo, hi):
                break
            lo, hi = (mid, hi) if slack(mid, 0.0) >= 0 else (lo, mid)
        for a1 in np.float32(np.geomspace(1e-9, 3e-3, 120)):  # a hair of turn lifts it off
            for a0 in (hi, lo):
                for sign in (1, -1):
                    if 1e-12 <= slack(a0, sign * a1) <= 3e-11:
                        found.append((state, np.array([a0, sign * a1], dtype=np.float32)))
                        break
                else:
                    continue
                break
            else:
                continue
            break
    return found


@pytest.mark.parametrize("offset", [1e5, 1e7])
def test_a_certified_step_is_not_a_violation_in_an_arena_far_from_the_origin(offset):
    # The env moves the robot in absolute coordinates, rounding positions by an ulp of |p| (1.5e-11
    # m at 1e5 m): with a fixed 1e-12 m threshold, steps certified by a hair were counted as
    # violations 2e-12 m deep (136 of 2,614 at 1e5 m, up to 6e-10 m deep at 1e7 m). The threshold
    # now grows with the arena's coordinates (rounding_allowance): none is, single or batched.
    obstacle = Obstacle((offset + 0.5, offset + 0.5), 0.5, 0.55)
    scenario = Scenario(obstacles=(obstacle,), goal=(offset - 2.0, offset - 2.0), start=None, name="far")
    env = SupervisorWrapper(MultigoalUnicycleEnv(scenario=scenario))
    vector = VectorSupervisorWrapper(MultigoalUnicycleVectorEnv(1, scenario=scenario))
    cert = env.core.plant.certificate
    cases = _edge_actions(cert, scenario, np.random.default_rng(0), 25)
    for state, action in cases:
        env.reset(options={"state": state})
        vector.reset(options={"state": [state]})
        _, _, _, _, info = env.step(action)
        assert info["cost"] == 0.0 and info["violation_depth"] == 0.0, (state, action, info["clearance"])
        _, _, _, _, batch = vector.step(action[None])
        assert batch["cost"][0] == 0.0 and batch["violation_depth"][0] == 0.0, (state, action)


def test_the_rounding_allowance_grows_with_the_arena():
    from wrappers.certificate import rounding_allowance

    centers = np.array([[[0.5, 0.5], [1e9, 1e9]], [[1e5, -1e5], [0.0, 0.0]]])
    rho = np.array([[0.5, 0.0], [0.5, 0.3]])  # the first layout's second slot is padding
    allowance = rounding_allowance(centers, rho)
    eps = np.finfo(np.float64).eps
    np.testing.assert_allclose(allowance, [64 * eps * 2.5, 64 * eps * (2e5 + 1.5)])
    assert allowance[0] < 1e-13 and 1e-9 < allowance[1] < 1e-8
    # A long step rounds by an ulp of its length: twice the longest step counts too.
    np.testing.assert_allclose(rounding_allowance(centers, rho, 1e5), allowance + 64 * eps * 2e5)


@pytest.mark.parametrize(
    ("dt", "bound", "multiple"),
    [(1.0, (1.9, 1.9), "0.316"), (0.05, (1.0, 15.0), "0.724"), (0.5, (1.0, 1.0), "0.772")],
)
def test_a_bound_the_actuators_cannot_recover_from_is_refused_at_construction(dt, bound, multiple):
    # dt = 1, D = 1.9 was accepted and the fallback stepped 0.025 m into the paper's disk (a
    # red-team run, WorstCaseDisturbance); now no shield is built, single or batched, and the
    # error names the bound, a state with no certified action, and a multiple that passes.
    message = f"actually: D_v = {bound[0]:g} m/s, D_ω = {bound[1]:g} rad/s. Near an obstacle of"
    with pytest.raises(ValueError, match=re.escape(message)) as error:
        SupervisorWrapper(gym.make("MultigoalUnicycle-v0", dt=dt), disturbance_bound=bound)
    assert f"About the largest multiple of this bound that passes there: {multiple}" in str(error.value)
    with pytest.raises(ValueError, match=re.escape(message)):
        VectorSupervisorWrapper(
            gym.make_vec("MultigoalUnicycle-v0", num_envs=2, dt=dt), disturbance_bound=bound
        )
    disturbance = multigoal_env.WorstCaseDisturbance(speed=bound[0], turn_rate=bound[1])
    with pytest.raises(ValueError, match=re.escape(message)):  # the env's own bound, "env"
        SupervisorWrapper(gym.make("MultigoalUnicycle-v0", dt=dt, disturbance=disturbance))


def _best_slack(cert, state, rho):
    """The largest slack, at ``state`` near an obstacle of safety distance ``rho`` at the origin,
    over the actions the shield tries: the fallback, standing still, the searched ones."""
    from wrappers.certificate import SEARCH_ACTIONS

    rows = ((0.0, 0.0, rho, rho),)
    inputs = [cert.fallback(state, rows), (0.0, 0.0)]
    inputs += [(float(a0) * cert.max_speed, float(a1) * cert.max_turn_rate) for a0, a1 in SEARCH_ACTIONS]
    return max(cert.slack(state, v, omega, rows) for v, omega in inputs)


@pytest.mark.parametrize(("dt", "bound"), [(1.0, (1.9, 1.9)), (0.05, (1.0, 15.0)), (0.5, (1.0, 1.0))])
def test_the_state_named_has_no_certified_action(dt, bound):
    cert = StepCertificate(dt=dt, max_speed=3.0, max_turn_rate=6 * math.pi, bound=DisturbanceBound(*bound))
    clearance, heading = cert.unrecoverable_state(0.5)
    assert _best_slack(cert, (0.5 + clearance, 0.0, heading), 0.5) < 1e-9


@pytest.mark.parametrize("dt", [0.005, 0.05, 0.2])
@pytest.mark.parametrize("level", [0.25, 0.5, 1.0])
@pytest.mark.parametrize("rho", [0.2, 0.45, 0.5])  # the clutter range's ends, the paper's obstacle
def test_the_bounds_the_benchmarks_declare_are_recoverable(dt, level, rho):
    cert = StepCertificate(
        dt=dt, max_speed=3.0, max_turn_rate=6 * math.pi, bound=DisturbanceBound(level, level)
    )
    assert cert.unrecoverable_state(rho) is None
    # The check is not vacuous there: states off its grid, on the edge of the recoverable set,
    # have a certified action too.
    rng = np.random.default_rng(int(100 * dt + 10 * level))
    for heading in rng.uniform(0.0, math.pi, 20):
        axis = min(heading, math.pi - heading)
        state = (rho + float(cert.margin(axis, rho)), 0.0, float(heading))
        assert _best_slack(cert, state, rho) >= 1e-9, heading


def test_the_turning_argument_fails_where_the_turn_ends_within_the_step():
    # The docstring's correction: at dt = 0.05 under D = 0.5, on the edge V = 0 with the axis 0.6
    # rad off the normal (below ω_max dt = 0.94: the fallback's turn ends within the step), the
    # fallback and standing still both fail (C2); a searched action is certified.
    cert = StepCertificate(
        dt=0.05, max_speed=3.0, max_turn_rate=6 * math.pi, bound=DisturbanceBound(0.5, 0.5)
    )
    rho, phi = 0.5, 0.6
    state = (rho + float(cert.margin(phi, rho)) + 1e-6, 0.0, phi)
    rows = ((0.0, 0.0, rho, rho),)
    assert cert.slack(state, *cert.fallback(state, rows), rows) < 0.0
    assert cert.slack(state, 0.0, 0.0, rows) < 0.0
    assert _best_slack(cert, state, rho) > 0.0


def test_a_safety_distance_outside_the_range_checked_is_checked_when_it_comes():
    # At dt = 0.05 under D = 1 a safety distance of 0.2 m is recoverable and one of 0.05 m is not
    # (the speed disturbance turns the normal nearly as fast as the robot can turn).
    cert = StepCertificate(
        dt=0.05, max_speed=3.0, max_turn_rate=6 * math.pi, bound=DisturbanceBound(1.0, 1.0)
    )
    cert.check_recoverable(np.array([[0.2, 0.0], [0.45, 0.3]]), where="the layouts")
    cert.check_recoverable(np.array([0.3]), where="the layouts")  # within the range: not checked again
    with pytest.raises(
        ValueError, match=re.escape("Near an obstacle of the layouts with safety distance rho = 0.05 m")
    ):
        cert.check_recoverable(np.array([0.05, 0.3]), where="the layouts")


def test_a_long_step_certified_is_not_a_violation():
    # Steps of 1e5 m (max_speed 2e6 m/s at dt 0.05, within the validated per-step limit) from
    # far away, landing 1e-12 to 3e-11 m outside the paper's disk: the increment rounds by an
    # ulp of its length, and 51 of 2,558 certified steps were counted as violations before the
    # allowance took the step's length in.
    length = 1e5
    env = SupervisorWrapper(MultigoalUnicycleEnv(max_speed=length / 0.05))
    ((cx, cy, rho, _),) = env.unwrapped.scenario.rows
    rng = np.random.default_rng(0)
    stepped = 0
    for seed in range(300):
        heading = rng.uniform(-math.pi, math.pi)
        d, n = (
            np.array([math.cos(heading), math.sin(heading)]),
            np.array([-math.sin(heading), math.cos(heading)]),
        )
        clearance, lateral = rng.uniform(1e-12, 3e-11), rng.uniform(-0.3, 0.3)
        end = np.array([cx, cy]) - math.sqrt((rho + clearance) ** 2 - lateral**2) * d + lateral * n
        start = end - length * d
        env.reset(seed=seed, options={"state": (start[0], start[1], heading)})
        _, _, _, _, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
        stepped += 1
        assert not (info["certified"] and info["cost"] == 1.0), (start, heading, info["clearance"])
    assert stepped == 300


@pytest.mark.parametrize("dt", [0.05, 0.2])
@pytest.mark.parametrize("speed", [1e-6, 0.1, 0.5, 1.0])
def test_a_speed_only_bound_is_recoverable(dt, speed):
    # Without turn-rate disturbance the best slack on the edge of the recoverable set is exactly 0
    # (M_0 = r, (C1) tight at the start of a step straight out): the check refused every such
    # bound, however small, until it tolerated rounding of that 0 (a review caught it).
    cert = StepCertificate(
        dt=dt, max_speed=3.0, max_turn_rate=6 * math.pi, bound=DisturbanceBound(speed, 0.0)
    )
    assert cert.unrecoverable_state(0.5) is None
    env = gym.make("MultigoalUnicycle-v0", dt=dt, disturbance=UniformDisturbance(speed=speed, turn_rate=0.0))
    SupervisorWrapper(env)  # the env's own bound, "env"


# ------------------------------------------------------------------------------------------------
# Between two obstacles: the fine search grid (on benchmarks.attacks.wall_layout: four safety
# disks of ρ = 0.3 in a row, 0.25 m apart)


def test_the_fine_grid_holds_the_coarse_one():
    from wrappers.certificate import REFINED_ACTIONS, SEARCH_ACTIONS

    assert REFINED_ACTIONS.dtype == SEARCH_ACTIONS.dtype == np.float32
    assert set(map(tuple, SEARCH_ACTIONS.tolist())) <= set(map(tuple, REFINED_ACTIONS.tolist()))
    assert len(REFINED_ACTIONS) == 41 * 21 and np.abs(REFINED_ACTIONS).max() == 1.0


def test_in_the_mouth_of_a_gap_only_the_fine_grid_has_a_certified_action():
    # Where a reversing policy under the worst-case disturbance of 1.0 at dt = 0.05 had led the
    # robot (a red-team trace): clearances 0.106 and 0.200 m, the heading along the wall.
    from wrappers.certificate import REFINED_ACTIONS, SEARCH_ACTIONS

    cert = certificate(dt=0.05, speed=1.0, turn_rate=1.0)
    rows, state = wall_layout().rows, (0.05, 1.155, -3.06)
    clearances = [math.hypot(state[0] - cx, state[1] - cy) - rho for cx, cy, rho, _ in rows]
    assert sorted(clearances)[:2] == pytest.approx([0.106, 0.200], abs=1e-3)

    def slack(action):
        return cert.slack(state, float(action[0]) * 3.0, float(action[1]) * 6 * math.pi, rows)

    assert cert.slack(state, *cert.fallback(state, rows), rows) < -0.01  # the retreat breaks the other
    assert cert.slack(state, 0.0, 0.0, rows) < -0.04  # standing: D_v dt towards the nearer one
    assert max(slack(a) for a in SEARCH_ACTIONS) < -0.001
    fine = [slack(a) for a in REFINED_ACTIONS]
    assert max(fine) > 0.01  # slow forward steps
    best = REFINED_ACTIONS[int(np.argmax(fine))]
    assert 0.0 < best[0] <= 0.25 and abs(best[1]) <= 0.5


def _wall_run(shield_module, monkeypatch, coarse_only):
    if coarse_only:  # the mutant: the search stops at the coarse grid
        monkeypatch.setattr(shield_module, "REFINED_ACTIONS", shield_module.SEARCH_ACTIONS)
    from agents import ReversingPolicy
    from agents.rollout import evaluate

    return evaluate(
        ReversingPolicy(),
        scenario=wall_layout(),
        episodes=12,
        seed=0,
        supervised=True,
        disturbance=multigoal_env.WorstCaseDisturbance(speed=1.0, turn_rate=1.0),
        max_episode_steps=400,
        env_kwargs={"dt": 0.05},
    ).stats


@pytest.mark.parametrize("coarse_only", [False, True])
def test_a_reversing_policy_at_a_closed_wall_gets_only_certified_steps(monkeypatch, coarse_only):
    # The batched shield: before the fine grid, 323 steps of 8 of these 12 episodes had no
    # certified action (none violated); the mutant that stops at the coarse grid must show them.
    import wrappers.shield as shield_module

    stats = _wall_run(shield_module, monkeypatch, coarse_only)
    assert not (stats.violating_steps > 0).any()
    if coarse_only:
        assert (stats.uncertified_steps > 0).sum() >= 4
    else:
        assert stats.uncertified_steps.sum() == 0


@pytest.mark.parametrize("coarse_only", [False, True])
def test_the_single_shield_also_searches_the_fine_grid(monkeypatch, coarse_only):
    import wrappers.shield as shield_module
    from agents import ReversingPolicy

    if coarse_only:
        monkeypatch.setattr(shield_module, "REFINED_ACTIONS", shield_module.SEARCH_ACTIONS)
    disturbance = multigoal_env.WorstCaseDisturbance(speed=1.0, turn_rate=1.0)
    env = SupervisorWrapper(
        gym.make("MultigoalUnicycle-v0", scenario=wall_layout(), dt=0.05, disturbance=disturbance)
    )
    policy, uncertified = ReversingPolicy(), 0
    for seed in (1, 3):  # the trace's episodes that reached the mouth of a gap first
        obs, _ = env.reset(seed=seed)
        for _ in range(300):
            obs, _, terminated, truncated, info = env.step(policy.predict(obs, deterministic=True)[0])
            assert info["cost"] == 0.0
            uncertified += not info["certified"]
            if terminated or truncated:
                break
    assert (uncertified > 0) if coarse_only else uncertified == 0


def test_the_batched_search_in_chunks_finds_what_one_call_finds(monkeypatch):
    import wrappers.shield as shield_module
    from wrappers.certificate import REFINED_ACTIONS

    disturbance = multigoal_env.WorstCaseDisturbance(speed=1.0, turn_rate=1.0)
    env = VectorSupervisorWrapper(
        MultigoalUnicycleVectorEnv(5, scenario=wall_layout(), dt=0.05, disturbance=disturbance)
    )
    states = np.array([(0.05, 1.155, -3.06), (0.8026, 1.174, -0.0669), (-0.0493, 1.1638, -0.0858)] * 2)[:5]
    states[3:, 1] += 0.3  # two farther from the wall
    env.reset(seed=0, options={"state": states})
    plant, rows = env.core.plant, np.arange(5)
    layouts = shield_module._subset(env.unwrapped.layouts, rows)
    whole = plant._search(rows, layouts, REFINED_ACTIONS)
    monkeypatch.setattr(shield_module, "_SEARCH_ROWS", 2 * len(REFINED_ACTIONS) + 1)  # chunks of 2
    parts = plant._search(rows, layouts, REFINED_ACTIONS)
    np.testing.assert_array_equal(parts[0], whole[0])
    np.testing.assert_array_equal(parts[1], whole[1])
    assert whole[1].all()  # the mouths of the gaps included
