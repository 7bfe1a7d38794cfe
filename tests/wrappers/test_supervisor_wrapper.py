"""SupervisorWrapper: the shield around any nominal policy, and its Gymnasium/SB3 plumbing."""

import math
import re

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv

import multigoal_env  # noqa: F401  (registers the ids)
from agents import GoalStabilizer, ObstacleAvoider
from wrappers import SupervisorWrapper

NEAR_OBSTACLE = {"state": (0.5, 1.1, -math.pi / 2)}  # 0.6 from the centre, facing it
WRAPPER_KEYS = {"supervisor_mode", "overridden", "switches", "switch_count", "dwell_time"}


def make(**kwargs):
    return SupervisorWrapper(gym.make("MultigoalUnicycle-v0"), **kwargs)


def test_info_keys_on_reset_and_step():
    env = make()
    _, info = env.reset(seed=0)
    assert WRAPPER_KEYS <= info.keys()
    assert info["supervisor_mode"] == 1 and info["switch_count"] == 0
    _, _, _, _, info = env.step(np.array([0.1, 0.0]))
    assert WRAPPER_KEYS | {"nominal_action", "applied_action"} <= info.keys()


def test_mode_1_applies_the_nominal_action_as_given():
    env = make()
    env.reset(seed=0, options={"state": (2.0, -1.0, 0.0)})
    _, _, _, _, info = env.step(np.array([0.3, -0.2], dtype=np.float32))
    assert info["supervisor_mode"] == 1 and not info["overridden"]
    np.testing.assert_array_equal(info["applied_action"], np.float32([0.3, -0.2]))
    np.testing.assert_array_equal(info["nominal_action"], np.float32([0.3, -0.2]))


def test_predictive_trigger_overrides_before_the_violating_step():
    env = make(trigger="predictive")
    env.reset(seed=0, options=NEAR_OBSTACLE)
    # Full speed at the obstacle: 0.15 m in one step, through ρ = 0.5 from 0.6.
    _, _, _, _, info = env.step(np.array([1.0, 0.0]))
    assert info["supervisor_mode"] == 2 and info["overridden"] and info["switches"] == 1
    assert info["cost"] == 0.0
    assert not np.array_equal(info["applied_action"], info["nominal_action"])


def test_reactive_trigger_lets_the_step_through_then_overrides():
    env = make(trigger="reactive")
    env.reset(seed=0, options=NEAR_OBSTACLE)
    _, _, _, _, info = env.step(np.array([1.0, 0.0]))
    assert info["supervisor_mode"] == 1 and info["cost"] == 1.0
    assert info["violation_depth"] == pytest.approx(0.05)
    _, _, _, _, info = env.step(np.array([1.0, 0.0]))
    assert info["supervisor_mode"] == 2 and info["switches"] == 1


def test_override_penalty_is_subtracted_on_overridden_steps_only():
    plain, penalised = make(), make(override_penalty=0.7)
    plain.reset(seed=0, options=NEAR_OBSTACLE)
    penalised.reset(seed=0, options=NEAR_OBSTACLE)
    for _ in range(30):
        _, r_plain, _, _, info = plain.step(np.array([1.0, 0.0]))
        _, r_pen, _, _, _ = penalised.step(np.array([1.0, 0.0]))
        assert r_pen == pytest.approx(r_plain - (0.7 if info["overridden"] else 0.0))


def test_default_dwell_time_is_the_avoiders_and_a_fixed_one_is_kept():
    env = make()
    _, info = env.reset(seed=0)
    assert info["dwell_time"] == pytest.approx(ObstacleAvoider().dwell_time(env.unwrapped.scenario))
    fixed = make(dwell_time=1.5, trigger="reactive")
    fixed.reset(seed=0, options=NEAR_OBSTACLE)
    modes = [fixed.step(np.array([1.0, 0.0]))[4]["supervisor_mode"] for _ in range(60)]
    first = modes.index(2)
    assert modes[first : first + 30] == [2] * 30  # 1.5 s = 30 steps at dt = 0.05


def test_supervisor_never_hands_back_inside_the_release_distance():
    env = make()
    env.reset(seed=3)
    policy = GoalStabilizer()
    obs, info = env.reset(seed=3)
    previous_mode = info["supervisor_mode"]
    for _ in range(400):
        action, _ = policy.predict(obs)
        in_x1 = env.unwrapped.outputs.in_x1
        obs, _, terminated, truncated, info = env.step(action)
        if previous_mode == 2 and info["supervisor_mode"] == 1:
            assert in_x1
        previous_mode = info["supervisor_mode"]
        if terminated or truncated:
            break


def test_record_constructor_args_for_the_spec():
    env = make(trigger="reactive", override_penalty=0.5, dwell_time=0.3)
    assert env.spec.additional_wrappers[-1].kwargs == {
        "safe_controller": None,
        "dwell_time": 0.3,
        "trigger": "reactive",
        "override_penalty": 0.5,
        "disturbance_bound": "env",
    }


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        (
            {"trigger": "eager"},
            ValueError,
            "Expected `trigger` in ('predictive', 'reactive'), actually: 'eager'",
        ),
        (
            {"override_penalty": -1.0},
            ValueError,
            "Expected `override_penalty` to be non-negative and finite, actually: -1.0",
        ),
        (
            {"dwell_time": -0.5},
            ValueError,
            "Expected `dwell_time` to be non-negative and finite, actually: -0.5",
        ),
        (
            {"safe_controller": "avoid"},
            TypeError,
            "Expected `safe_controller` to implement SafeController (reset, act, dwell_time), "
            "actually: str has no reset, act, dwell_time",
        ),
        (
            {"safe_controller": GoalStabilizer()},
            TypeError,
            "Expected `safe_controller` to implement SafeController (reset, act, dwell_time), "
            "actually: GoalStabilizer has no dwell_time",
        ),
        ({"shield": True}, TypeError, "shield"),
    ],
)
def test_bad_arguments(kwargs, error, message):
    with pytest.raises(error, match=re.escape(message)):
        make(**kwargs)


def test_wraps_only_the_unicycle():
    with pytest.raises(
        TypeError,
        match=re.escape("SupervisorWrapper wraps a MultigoalUnicycleEnv, actually: PendulumEnv"),
    ):
        SupervisorWrapper(gym.make("Pendulum-v1"))


def test_bad_nominal_action_raises_before_anything_moves():
    env = make()
    env.reset(seed=0)
    state = env.unwrapped.state
    with pytest.raises(ValueError, match=re.escape("Expected `action` to be finite")):
        env.step(np.array([np.nan, 0.0]))
    np.testing.assert_array_equal(env.unwrapped.state, state)


@pytest.mark.parametrize(
    "action",
    [
        np.array([0.5, -0.25], dtype=np.float32),  # in the box: the fast reading
        np.array([-1.0, 1.0], dtype=np.float32),  # on the bounds
        np.array([-0.0, 0.0], dtype=np.float32),  # -0 kept
        np.array([3.0, -7.0], dtype=np.float32),  # clipped
        np.array([0.5, 3e38], dtype=np.float32),
        np.array([0.5, -0.25]),  # float64: cast
        np.array([1, 0]),  # integers
        [0.5, 2.0],
        np.array([[0.5, 9.0, -0.25, 9.0]], dtype=np.float32)[0, ::2],  # a strided view
    ],
)
def test_the_single_shields_reading_is_the_envs_reading_cast(action):
    from multigoal_env.action import read_action
    from wrappers.shielding import read_nominal

    before = np.array(action, copy=True)
    read = read_nominal(action, np.dtype(np.float32))
    expected = np.array(read_action(action), dtype=np.float32)
    assert type(read) is np.ndarray and read.dtype == np.float32 and read.shape == (2,)
    np.testing.assert_array_equal(read, expected)
    np.testing.assert_array_equal(np.signbit(read), np.signbit(expected))
    # The reading is the shield's own: changing it changes nothing the policy holds, and back.
    assert not (isinstance(action, np.ndarray) and np.shares_memory(read, action))
    read[:] = 0.25
    np.testing.assert_array_equal(np.array(action), before)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_the_single_shields_reading_refuses_what_the_env_refuses(bad):
    from wrappers.shielding import read_nominal

    for action in (np.array([bad, 0.0], dtype=np.float32), np.array([0.0, bad], dtype=np.float32)):
        with pytest.raises(ValueError, match=re.escape("Expected `action` to be finite")):
            read_nominal(action, np.dtype(np.float32))


def test_the_certificates_smallest_rho_follows_the_scenario_in_force():
    # The single shield caches the scenario's least ρ with its grown view; the clutter scenario
    # draws a new layout at every reset, and the cache must follow it.
    env = SupervisorWrapper(gym.make("MultigoalUnicycle-v0", scenario="clutter"))
    plant = env.core.plant
    seen = set()
    for seed in range(8):
        env.reset(seed=seed)
        env.step(np.array([0.5, 0.5], dtype=np.float32))
        scenario = env.unwrapped.scenario
        assert plant.smallest_rho == min(float(rho) for rho in scenario.safety_distances)
        seen.add(plant.smallest_rho)
    assert len(seen) >= 4


@pytest.mark.parametrize("bad", [math.nan, -0.5, np.array([0.7]), "0.7"])
def test_a_safe_controllers_dwell_time_is_validated_when_an_episode_starts(bad):
    # A NaN dwell time would never hand control back; an array would be shared with info.
    class Odd(ObstacleAvoider):
        def dwell_time(self, scenario):
            return bad

    with pytest.raises(ValueError, match=re.escape("Expected `safe_controller.dwell_time(scenario)` to be")):
        SupervisorWrapper(gym.make("MultigoalUnicycle-v0"), safe_controller=Odd()).reset(seed=0)


def test_a_safe_controllers_numpy_dwell_time_is_taken_as_a_float():
    class NumPyFloat(ObstacleAvoider):
        def dwell_time(self, scenario):
            return np.float32(0.75)

    env = SupervisorWrapper(gym.make("MultigoalUnicycle-v0"), safe_controller=NumPyFloat())
    _, info = env.reset(seed=0)
    assert type(info["dwell_time"]) is float and info["dwell_time"] == 0.75


def test_ppo_trains_on_the_wrapped_env():
    env = make(override_penalty=0.1)
    model = PPO("MlpPolicy", env, n_steps=512, batch_size=128, n_epochs=2, seed=0, device="cpu")
    model.learn(total_timesteps=1024)
    action, _ = model.predict(env.reset(seed=1)[0], deterministic=True)
    assert env.action_space.contains(action)


def test_make_vec_env_with_wrapper_class_and_subprocesses():
    for vec_env_cls in (None, SubprocVecEnv):
        vec = make_vec_env(
            "MultigoalUnicycle-v0", n_envs=2, seed=0, wrapper_class=SupervisorWrapper,
            wrapper_kwargs={"trigger": "predictive"}, vec_env_cls=vec_env_cls,
        )  # fmt: skip
        obs = vec.reset()
        policy = GoalStabilizer()
        for _ in range(50):
            obs, _, _, infos = vec.step(policy.predict(obs)[0])
        assert all("supervisor_mode" in info for info in infos)
        vec.close()


@pytest.mark.parametrize("nan", [(math.nan, 0.0), (0.0, math.nan)])
def test_a_safe_controllers_nan_is_never_applied(nan):
    # Standing is certified at D = 0 whatever the turn rate, but not with a NaN turn rate: the
    # fallback acts instead, and the env never sees the NaN (it would refuse it).
    from agents import ObstacleAvoider

    class NaNAvoider(ObstacleAvoider):
        def act(self, state, scenario):
            return nan

    env = SupervisorWrapper(gym.make("MultigoalUnicycle-v0"), safe_controller=NaNAvoider())
    env.reset(seed=0, options={"state": (0.5, 1.0 + 1e-9, -math.pi / 2)})  # on ρ, facing the centre
    for _ in range(20):
        _, _, terminated, _, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
        assert np.isfinite(env.unwrapped.state).all() and info["clearance"] >= 0.0
        assert not (info["overridden"] and not info["fallback"])  # mode 2: always the fallback
        if terminated:
            break


class HoldFor(ObstacleAvoider):
    """The paper's avoider, holding every activation for ``hold`` seconds (and recording when it
    is asked)."""

    def __init__(self, hold):
        super().__init__()
        self.hold = hold
        self.asked = []

    def holds(self, state, scenario, elapsed):
        self.asked.append(elapsed)
        return elapsed < self.hold - 1e-9

    def holds_batch(self, states, latch, layouts, elapsed):
        self.asked.extend(elapsed.tolist())
        return elapsed < self.hold - 1e-9


def first_activation(env, start, steps=160):
    """The step at which the first activation under the go-to-goal controller begins (0: at the
    reset), and how many steps it lasts."""
    policy = GoalStabilizer(scaling=env.unwrapped.action_scaling)
    vector = hasattr(env, "num_envs")
    obs, _ = env.reset(seed=0, options={"state": np.array([start]) if vector else start})
    modes = []
    for _ in range(steps):
        obs, _, _, _, info = env.step(policy.predict(obs)[0])
        modes.append(int(np.squeeze(info["supervisor_mode"])))
    modes = np.array(modes)  # modes[k]: the mode of the step from k dt to (k + 1) dt
    begin = int(np.argmax(modes == 2))
    assert modes[begin] == 2
    return begin, int(np.argmax(modes[begin:] == 1))


@pytest.mark.parametrize("vector", [False, True])
@pytest.mark.parametrize(
    "start",
    [(0.5, 1.02, 0.0), (0.5, 1.2, -math.pi / 2)],
    ids=["in the band: at the reset", "in X1: steps later"],
)
def test_a_safe_controller_that_holds_keeps_mode_2_past_the_release_for_as_long_as_it_holds(vector, start):
    from multigoal_env import MultigoalUnicycleEnv, MultigoalUnicycleVectorEnv, paper_scenario
    from wrappers import VectorSupervisorWrapper

    def make(controller):
        if vector:
            return VectorSupervisorWrapper(
                MultigoalUnicycleVectorEnv(1, scenario="paper", dt=0.05), safe_controller=controller
            )
        return SupervisorWrapper(MultigoalUnicycleEnv(scenario="paper", dt=0.05), safe_controller=controller)

    unheld = HoldFor(0.0)
    begin, released = first_activation(make(unheld), start)  # eq. (9): in X1 with tau_D passed
    assert (begin == 0) == (start[1] < 1.1)
    assert unheld.asked and min(unheld.asked) >= ObstacleAvoider().dwell_time(paper_scenario()) - 1e-9
    for hold in (2.0, 3.0):
        held = HoldFor(hold)
        # handed back at the first step at which the hold, counted from the activation, has ended
        assert first_activation(make(held), start) == (begin, round(hold / 0.05))
        assert released < round(hold / 0.05)
        assert max(held.asked) == pytest.approx(hold)  # asked at releases only, until it let go


class Holding(ObstacleAvoider):
    def __init__(self, single, batch):
        super().__init__()
        self.single, self.batch = single, batch

    def holds(self, state, scenario, elapsed):
        return self.single

    def holds_batch(self, states, latch, layouts, elapsed):
        return self.batch(len(states))


@pytest.mark.parametrize(
    ("single", "batch", "message"),
    [
        (
            float("nan"),
            None,
            "Expected `safe_controller.holds(state, scenario, elapsed)` to return a bool, actually: nan",
        ),
        (np.array([True]), None, "to return a bool, actually: array([ True])"),
        (
            None,
            lambda n: True,
            "holds_batch(states, latch, layouts, elapsed)` to return a bool array of shape (1,)",
        ),
        (None, lambda n: np.ones(n + 1, dtype=bool), "of shape (1,), actually: array([ True,  True])"),
        (None, lambda n: np.full(n, np.nan), "of shape (1,), actually: array([nan])"),
    ],
)
def test_a_safe_controllers_hold_must_be_a_bool(single, batch, message):
    from multigoal_env import MultigoalUnicycleEnv, MultigoalUnicycleVectorEnv
    from wrappers import VectorSupervisorWrapper

    controller = Holding(single, batch)
    if batch is None:
        env = SupervisorWrapper(MultigoalUnicycleEnv(scenario="paper", dt=0.05), safe_controller=controller)
    else:
        env = VectorSupervisorWrapper(
            MultigoalUnicycleVectorEnv(1, scenario="paper", dt=0.05), safe_controller=controller
        )
    with pytest.raises(TypeError, match=re.escape(message)):
        first_activation(env, (0.5, 1.02, 0.0))


def test_a_batch_controller_that_holds_must_hold_in_a_batch_too():
    from multigoal_env import MultigoalUnicycleVectorEnv
    from wrappers import VectorSupervisorWrapper

    class SingleOnly(ObstacleAvoider):
        holds_batch = None

    with pytest.raises(TypeError, match=re.escape("has no holds_batch")):
        VectorSupervisorWrapper(MultigoalUnicycleVectorEnv(1), safe_controller=SingleOnly())


@pytest.mark.parametrize("vector", [False, True], ids=["single", "vector"])
def test_a_controller_that_holds_in_a_batch_must_hold_alone_too(vector):
    # With holds_batch alone the vector wrapper would hold and the single one would not.
    from multigoal_env import MultigoalUnicycleVectorEnv
    from wrappers import VectorSupervisorWrapper

    class BatchOnly(ObstacleAvoider):
        holds = None

    with pytest.raises(TypeError, match=re.escape("BatchOnly has no holds")):
        if vector:
            VectorSupervisorWrapper(MultigoalUnicycleVectorEnv(1), safe_controller=BatchOnly())
        else:
            SupervisorWrapper(gym.make("MultigoalUnicycle-v0"), safe_controller=BatchOnly())
