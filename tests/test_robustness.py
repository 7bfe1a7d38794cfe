"""The supervisor as a shield where nobody looked: adversaries, random policies, random layouts,
random states; and the plumbing: pickling, subprocesses, long runs."""

import math
import pickle

import cloudpickle
import gymnasium as gym
import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from agents import AdversarialPolicy, GoalStabilizer, ObstacleAvoider, RandomPolicy, evaluate
from agents.obstacle_avoider import outward_target, target_point
from multigoal_env import ClutterGenerator, MultigoalUnicycleEnv, MultigoalUnicycleVectorEnv
from wrappers import SupervisorWrapper, VectorSupervisorWrapper

EPISODES = 1000  # per (policy, scenario): 4000 in all


@pytest.mark.parametrize("scenario", ["paper", "clutter"])
@pytest.mark.parametrize("policy", [AdversarialPolicy(), RandomPolicy(seed=0)], ids=["adversarial", "random"])
def test_predictive_shield_holds_against_any_nominal_policy(policy, scenario):
    result = evaluate(policy, scenario=scenario, episodes=EPISODES, seed=7_000_000, supervised=True)
    s = result.summary
    assert s.episodes == EPISODES
    assert s.failure.k == 0, f"{s.failure.k} episodes violated, worst depth {s.max_violation_depth}"
    assert s.min_clearance >= 0.0
    assert s.overridden_share > 0.0  # the supervisor did have to act


@pytest.mark.parametrize("scenario", ["paper", "clutter"])
def test_reactive_shield_lets_through_at_most_one_step(scenario):
    result = evaluate(
        AdversarialPolicy(),
        scenario=scenario,
        episodes=EPISODES,
        seed=7_000_000,
        supervised=True,
        trigger="reactive",
    )
    assert 0.0 < result.summary.max_violation_depth <= 3.0 * 0.05  # max_speed · dt


def test_without_the_shield_the_adversary_does_violate():
    assert evaluate(AdversarialPolicy(), episodes=100, seed=7_000_000).summary.failure.value > 0.9


layouts = st.integers(0, 2**31 - 1).map(lambda s: ClutterGenerator().sample(np.random.default_rng(s)))
unit = st.floats(0.0, 1.0)
angles = st.floats(-math.pi, math.pi, allow_nan=False)


@given(scenario=layouts, u=unit, w=unit, theta=angles, a_theta=angles)
def test_both_controllers_are_finite_and_in_bounds_anywhere(scenario, u, w, theta, a_theta):
    # Any point of the arena (inside obstacles too), any heading, any activation point.
    x, y = -3.5 + 7.0 * u, -3.5 + 7.0 * w
    env = MultigoalUnicycleEnv(scenario=scenario)
    for controller in (GoalStabilizer(), ObstacleAvoider()):
        controller.reset((x + math.cos(a_theta), y + math.sin(a_theta), 0.0), scenario)
        v, omega = controller.act((x, y, theta), scenario)
        assert math.isfinite(v) and math.isfinite(omega)
        action = env.action_scaling.to_action(v, omega)
        assert env.action_space.contains(action)


@given(scenario=layouts, data=st.data())
def test_target_point_lies_out_at_the_release_distance_on_the_activation_side(scenario, data):
    assume(scenario.obstacles)
    obstacle = scenario.obstacles[data.draw(st.integers(0, len(scenario.obstacles) - 1))]
    (cx, cy), rho, big_r = obstacle.center, obstacle.safety_distance, obstacle.release_distance
    bearing, depth = data.draw(angles), data.draw(st.floats(0.0, 0.9))
    a = np.array([cx, cy]) + rho * (1.0 - depth) * np.array([math.cos(bearing), math.sin(bearing)])
    g = np.array(scenario.goal)
    avoider = ObstacleAvoider()
    distance = avoider.target_distance(rho * (1.0 - depth), rho, big_r)
    assert distance == pytest.approx(big_r + avoider.margin * (big_r - rho))
    b = np.array(target_point(tuple(a), tuple(g), (cx, cy), distance))
    # On the circle about the goal through A, at the target distance, on A's side of goal-c.
    assert np.linalg.norm(b - g) == pytest.approx(np.linalg.norm(a - g), abs=1e-9)
    assert np.linalg.norm(b - (cx, cy)) == pytest.approx(distance, abs=1e-9)
    u = np.array([cx, cy]) - g
    side_a = u[0] * (a - g)[1] - u[1] * (a - g)[0]
    side_b = u[0] * (b - g)[1] - u[1] * (b - g)[0]
    assert side_a * side_b >= -1e-12
    # The latched target (turned outwards when the chord runs along the obstacle) keeps the
    # target distance.
    turned = np.array(outward_target(tuple(a), (cx, cy), tuple(b), distance, min_angle=avoider.min_angle))
    assert np.linalg.norm(turned - (cx, cy)) == pytest.approx(distance, abs=1e-9)


@given(scenario=layouts, u=unit, w=unit, theta=angles, a0=st.floats(-5, 5), a1=st.floats(-5, 5))
def test_supervised_step_is_finite_and_in_bounds_from_any_safe_state(scenario, u, w, theta, a0, a1):
    env = SupervisorWrapper(MultigoalUnicycleEnv(scenario=scenario))
    state = (-3.5 + 7.0 * u, -3.5 + 7.0 * w, theta)
    assume(not env.unwrapped.outputs_at(state).violation)
    obs, _ = env.reset(seed=0, options={"state": state})
    for _ in range(3):
        obs, reward, _, _, info = env.step(np.array([a0, a1]))
        assert np.all(np.isfinite(obs)) and math.isfinite(reward)
        assert env.action_space.contains(info["applied_action"])
        assert env.observation_space.contains(obs)


def step_both(env, steps=40):
    rng = np.random.default_rng(0)
    out = []
    for _ in range(steps):
        actions = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        out.append(env.step(actions)[:2])
    return out


@pytest.mark.parametrize("dumps", [pickle.dumps, cloudpickle.dumps], ids=["pickle", "cloudpickle"])
@pytest.mark.parametrize(
    "make",
    [
        lambda: SupervisorWrapper(gym.make("MultigoalUnicycleClutter-v0")),
        lambda: VectorSupervisorWrapper(MultigoalUnicycleVectorEnv(4, scenario="clutter")),
    ],
    ids=["single", "vector"],
)
def test_env_and_wrapper_survive_pickling_mid_episode(make, dumps):
    env = make()
    env.reset(seed=3)
    step_both(env, 10)
    copy = pickle.loads(dumps(env))
    for (obs_a, r_a), (obs_b, r_b) in zip(step_both(env), step_both(copy)):
        np.testing.assert_array_equal(obs_a, obs_b)
        np.testing.assert_array_equal(r_a, r_b)


@pytest.mark.slow
def test_a_long_supervised_batch_stays_finite_with_flat_memory():
    import tracemalloc

    env = VectorSupervisorWrapper(MultigoalUnicycleVectorEnv(256, scenario="clutter", max_episode_steps=300))
    env.reset(seed=0)
    policy = AdversarialPolicy()
    obs = env.unwrapped._observe()
    tracemalloc.start()
    try:
        marks = []
        for k in range(800):  # 204,800 supervised robot-steps, about 680 episodes
            obs, rewards, _, _, info = env.step(policy.predict(obs)[0])
            assert np.all(np.isfinite(obs)) and np.all(np.isfinite(rewards))
            if k % 200 == 199:
                marks.append(tracemalloc.get_traced_memory()[0])
    finally:
        tracemalloc.stop()
    assert max(marks) - min(marks) < 256 * 1024, marks  # no growth beyond noise
