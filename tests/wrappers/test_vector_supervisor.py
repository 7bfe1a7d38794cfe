"""The batched supervisor: the single wrapper's semantics, robot by robot."""

import re

import gymnasium as gym
import numpy as np
import pytest

import multigoal_env
from agents import GoalStabilizer
from multigoal_env import MultigoalUnicycleVectorEnv
from multigoal_env.observation import slot_index
from wrappers import SupervisorWrapper, VectorSupervisorWrapper

ENV_IDS = list(multigoal_env.ENV_IDS)


def adversarial(obs):
    """Full speed at the nearest obstacle: the first observed slot (ahead, left)."""
    ahead, left = obs[..., slot_index("obstacle_ahead")], obs[..., slot_index("obstacle_left")]
    turn = np.clip(np.arctan2(left, ahead) * 5.0 / (6 * np.pi), -1, 1)
    return np.stack([np.ones_like(turn), turn], axis=-1).astype(np.float32)


@pytest.mark.parametrize("trigger", ["predictive", "reactive"])
@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("policy", ["goal", "adversarial", "random"])
def test_same_modes_actions_and_switches_as_single_wrappers(env_id, trigger, policy):
    n, seed = 8, 8
    vec = VectorSupervisorWrapper(gym.make_vec(env_id, num_envs=n), trigger=trigger)
    singles = [SupervisorWrapper(gym.make(env_id), trigger=trigger) for _ in range(n)]
    obs, info = vec.reset(seed=seed)
    for i, env in enumerate(singles):
        _, single_info = env.reset(seed=seed + i)
        assert info["supervisor_mode"][i] == single_info["supervisor_mode"]
        assert info["dwell_time"][i] == pytest.approx(single_info["dwell_time"])
    rng = np.random.default_rng(3)
    goal = GoalStabilizer()
    alive = np.ones(n, dtype=bool)
    switched = 0
    for _ in range(200):
        if policy == "goal":
            actions = goal.predict(obs)[0]
        elif policy == "adversarial":
            actions = adversarial(obs)
        else:
            actions = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        obs, rewards, terminated, truncated, info = vec.step(actions)
        for i, env in enumerate(singles):
            if not alive[i]:
                continue
            _, r, term, trunc, s = env.step(actions[i])
            assert info["supervisor_mode"][i] == s["supervisor_mode"]
            assert info["switches"][i] == s["switches"]
            assert info["switch_count"][i] == s["switch_count"]
            assert info["overridden"][i] == s["overridden"]
            np.testing.assert_allclose(info["applied_action"][i], s["applied_action"], atol=1e-6)
            assert rewards[i] == pytest.approx(r, abs=1e-9)
            switched += s["switches"]
            alive[i] = not (term or trunc)
        if not alive.any():
            break
    assert switched > 0  # the comparison saw switches


def test_override_penalty_and_info_arrays():
    plain = VectorSupervisorWrapper(gym.make_vec("MultigoalUnicycle-v0", num_envs=4))
    penalised = VectorSupervisorWrapper(
        gym.make_vec("MultigoalUnicycle-v0", num_envs=4), override_penalty=0.3
    )
    for env in (plain, penalised):
        env.reset(seed=0)
    for _ in range(60):
        obs = plain.unwrapped._observe()
        actions = adversarial(obs)
        _, r_plain, _, _, info = plain.step(actions)
        _, r_pen, _, _, _ = penalised.step(actions)
        np.testing.assert_allclose(r_pen, r_plain - 0.3 * info["overridden"])
    assert info["nominal_action"].shape == (4, 2) and info["_supervisor_mode"].all()


def test_a_robot_that_restarts_starts_the_supervisor_afresh():
    vec = VectorSupervisorWrapper(MultigoalUnicycleVectorEnv(3, max_episode_steps=40))
    obs, _ = vec.reset(seed=0)
    for _ in range(41):
        obs, _, _, _, info = vec.step(adversarial(obs))
    fresh = vec.unwrapped.steps == 0  # truncated at 40 steps, restarted now (one may have ended sooner)
    assert fresh.sum() >= 2
    np.testing.assert_array_equal(info["switch_count"][fresh], 0)
    np.testing.assert_array_equal(info["supervisor_mode"][fresh], 1)
    np.testing.assert_array_equal(info["time"][fresh], 0.0)


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        (
            {"trigger": "soon"},
            ValueError,
            "Expected `trigger` in ('predictive', 'reactive'), actually: 'soon'",
        ),
        (
            {"dwell_time": -1.0},
            ValueError,
            "Expected `dwell_time` to be non-negative and finite, actually: -1.0",
        ),
        (
            {"override_penalty": float("nan")},
            ValueError,
            "Expected `override_penalty` to be non-negative and finite, actually: nan",
        ),
        (
            {"safe_controller": GoalStabilizer()},
            TypeError,
            "Expected `safe_controller` to implement BatchSafeController (reset, act, dwell_time, "
            "latch_batch, act_batch, dwell_times), actually: GoalStabilizer has no dwell_time, "
            "latch_batch, act_batch, dwell_times",
        ),
    ],
)
def test_bad_arguments(kwargs, error, message):
    with pytest.raises(error, match=re.escape(message)):
        VectorSupervisorWrapper(MultigoalUnicycleVectorEnv(2), **kwargs)


def test_wraps_only_the_native_vector_env():
    with pytest.raises(
        TypeError, match=re.escape("VectorSupervisorWrapper wraps a MultigoalUnicycleVectorEnv")
    ):
        VectorSupervisorWrapper(gym.make_vec("MultigoalUnicycle-v0", num_envs=2, vectorization_mode="sync"))


def test_the_grown_layouts_follow_every_robots_new_layout_across_autoresets():
    # refresh() grows only the layouts of the robots that start an episode: after every step the
    # growth and the grown layouts equal those grown afresh from all the layouts in force.
    from multigoal_env import UniformDisturbance
    from wrappers.shield import _grown

    env = VectorSupervisorWrapper(
        MultigoalUnicycleVectorEnv(
            32, scenario="clutter", disturbance=UniformDisturbance(0.3, 0.3), max_episode_steps=7
        )
    )
    env.reset(seed=3)
    plant, base = env.core.plant, env.unwrapped
    rng = np.random.default_rng(0)
    restarts = 0
    for k in range(30):
        if k == 3:  # stagger the episodes: half the robots start afresh now
            env.reset(options={"reset_mask": np.arange(32) % 2 == 0})
        _, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, (32, 2)))
        restarts += int(np.sum(terminated | truncated))
        layouts, growth = _grown(base.layouts, plant.certificate, True)
        np.testing.assert_array_equal(plant._growth, growth)
        np.testing.assert_array_equal(plant.safe_layouts.release_distances, layouts.release_distances)
        np.testing.assert_array_equal(plant.safe_layouts.centers, layouts.centers)
    assert restarts >= 64


@pytest.mark.parametrize(
    "actions",
    [
        np.array([[0.5, -0.25], [3.0, -7.0], [-0.0, 1.0]], dtype=np.float32),  # clipped, -0 kept
        np.array([[3e38, 3e38], [3e38, 0.0], [0.0, 0.0]], dtype=np.float32),  # the sum overflows
        np.array([[0.5, 0.5], [0.5, 0.5], [0.5, 0.5]]),  # float64: the env's reading, cast
        [[1, 0], [0, 1], [2, -2]],
    ],
)
def test_the_shields_reading_is_the_envs_reading_cast(actions):
    from wrappers.shielding import read_nominal_batch

    vec = MultigoalUnicycleVectorEnv(3)
    read = read_nominal_batch(vec, actions)
    expected = vec.read_actions(actions).astype(np.float32)
    assert read.dtype == np.float32
    np.testing.assert_array_equal(read, expected)
    np.testing.assert_array_equal(np.signbit(read), np.signbit(expected))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_the_shields_reading_refuses_what_the_env_refuses(bad):
    from wrappers.shielding import read_nominal_batch

    vec = MultigoalUnicycleVectorEnv(3)
    actions = np.zeros((3, 2), dtype=np.float32)
    actions[1, 0] = bad
    with pytest.raises(ValueError, match=re.escape("row 1 is")):
        read_nominal_batch(vec, actions)


def test_a_wrapper_between_the_shield_and_the_env_still_sees_every_step():
    # The shield steps the base env directly (no second reading) only when it wraps it itself;
    # a wrapper in between (here Gymnasium's episode statistics) is stepped as before.
    def make():
        return gym.make_vec("MultigoalUnicycle-v0", num_envs=4, max_episode_steps=50)

    inner = gym.wrappers.vector.RecordEpisodeStatistics(make())
    shielded = VectorSupervisorWrapper(inner)
    twin = VectorSupervisorWrapper(make())
    shielded.reset(seed=2)
    twin.reset(seed=2)
    rng = np.random.default_rng(5)
    ended = 0
    for _ in range(300):
        actions = rng.uniform(-1, 1, (4, 2)).astype(np.float32)
        a, b = shielded.step(actions), twin.step(actions)
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[4]["applied_action"], b[4]["applied_action"])
        ended += int(np.sum(a[2] | a[3]))
    assert ended > 0 and len(inner.return_queue) == ended


def test_each_robots_dwell_time_follows_its_layout_across_autoresets():
    # tau_D is the avoider's for the robot's own layout; only the robots that restart get theirs
    # anew (the clutter scenario redraws a layout at every reset).
    env = VectorSupervisorWrapper(
        gym.make_vec("MultigoalUnicycle-v0", num_envs=6, scenario="clutter", max_episode_steps=7)
    )
    env.reset(seed=3)
    base, avoider = env.unwrapped, env.safe_controller
    rng = np.random.default_rng(0)
    changed, before = 0, None
    for k in range(30):
        if k == 3:  # two robots start anew: from now on the robots restart at different steps
            env.reset(options={"reset_mask": np.array([True, False, True, False, False, False])})
        expected = np.array([avoider.dwell_time(base.scenario(i)) for i in range(base.num_envs)])
        np.testing.assert_allclose(env.dwell_time, expected, rtol=0, atol=1e-12)
        if before is not None:
            changed += int(np.sum(np.abs(expected - before) > 1e-9))
        before = expected
        env.step(rng.uniform(-1, 1, (6, 2)).astype(np.float32))
    assert changed >= 3  # robots restarted into layouts of another dwell time


@pytest.mark.filterwarnings("ignore::PendingDeprecationWarning")  # np.matrix, on purpose
@pytest.mark.parametrize("kind", ["masked", "matrix"])
def test_array_subclasses_are_read_as_the_env_reads_them(kind):
    # A masked array's mask would hide a robot from the certificate (its rejection masked away
    # while the data under the mask is applied); a matrix's columns broadcast. Both are read as
    # the env reads them: the plain data.
    from wrappers.shielding import read_nominal_batch

    data = np.array([[1.0, 0.2], [0.5, -0.5], [-2.0, 0.0]], dtype=np.float32)
    actions = np.ma.masked_array(data, mask=[[True, False], [False, False], [False, False]])
    if kind == "matrix":
        actions = np.asmatrix(data)
    vec = MultigoalUnicycleVectorEnv(3)
    read = read_nominal_batch(vec, actions)
    assert type(read) is np.ndarray and read.shape == (3, 2)
    np.testing.assert_array_equal(read, vec.read_actions(data).astype(np.float32))


def test_a_masked_action_does_not_hide_a_robot_from_the_shield():
    env = VectorSupervisorWrapper(MultigoalUnicycleVectorEnv(8, scenario="clutter"))
    obs, _ = env.reset(seed=1)
    for _ in range(60):
        action = adversarial(obs)
        mask = np.zeros_like(action, dtype=bool)
        mask[0, 0] = True
        obs, _, _, _, info = env.step(np.ma.masked_array(action, mask=mask))
        assert info["clearance"].min() >= 0.0 and info["certified"].all()


class _NaNAvoider:
    """The default avoider, with a NaN speed (or a NaN turn rate at rest) for robot 0."""

    def __init__(self, which):
        from agents import ObstacleAvoider

        self.inner, self.which = ObstacleAvoider(), which

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def act_batch(self, states, latch, layouts=None):
        v, omega = self.inner.act_batch(states, latch, layouts)
        v, omega = v.copy(), omega.copy()
        if self.which == "v":
            v[0] = np.nan
        else:
            v[0], omega[0] = 0.0, np.nan  # standing, which D = 0 certifies: not with a NaN turn
        return v, omega


@pytest.mark.parametrize("which", ["v", "omega"])
def test_a_safe_controllers_nan_is_never_applied(which):
    env = VectorSupervisorWrapper(
        MultigoalUnicycleVectorEnv(8, scenario="clutter"), safe_controller=_NaNAvoider(which)
    )
    obs, _ = env.reset(seed=1)
    fell_back = 0
    for _ in range(60):
        obs, _, _, _, info = env.step(adversarial(obs))
        assert np.isfinite(env.unwrapped.states).all() and np.isfinite(info["applied_action"]).all()
        assert info["clearance"].min() >= 0.0
        fell_back += int(info["fallback"][0])
    assert fell_back > 0


def test_a_validated_step_still_refuses_a_nan():
    vec = MultigoalUnicycleVectorEnv(2)
    vec.reset(seed=0)
    states = vec.states.copy()
    with pytest.raises(ValueError, match=re.escape("Expected `actions` to be finite, actually: row 1 is")):
        vec.step(np.array([[0.0, 0.0], [np.nan, 0.0]], dtype=np.float32), validated=True)
    np.testing.assert_array_equal(vec.states, states)


def test_a_subclass_with_its_own_step_is_stepped_through_it():
    class Logged(MultigoalUnicycleVectorEnv):
        calls = 0

        def step(self, actions):
            Logged.calls += 1
            return super().step(actions)

    env = VectorSupervisorWrapper(Logged(3))
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.zeros((3, 2), dtype=np.float32))
    assert Logged.calls == 5


@pytest.mark.parametrize("vector", [True, False])
def test_the_nominal_step_is_certified_only_where_it_may_act_and_nothing_else_changes(monkeypatch, vector):
    """The core checks the nominal step only where the mode is 1 after this instant's release and
    the state is in X2 (elsewhere the nominal action cannot act): the same decisions, step by step,
    as checking it for every robot, with fewer checks. A mutant that leaves out the robots released
    at this instant changes them."""
    import wrappers.shield as shield

    plant = shield.BatchPlant if vector else shield.SinglePlant
    original = plant.rejects
    skipped = []

    def everywhere(core):
        def rejects(self, nominal, clearance, decides=True):
            skipped.append(np.sum(~np.asarray(decides)))
            return original(self, nominal, clearance)

        return rejects

    def without_releases(core):
        def rejects(self, nominal, clearance, decides=True):
            return original(self, nominal, clearance, np.asarray(decides) & (np.asarray(core.mode) == 1))

        return rejects

    def run(patch=None):
        if vector:
            env = VectorSupervisorWrapper(MultigoalUnicycleVectorEnv(num_envs=16, scenario="clutter", dt=0.2))
        else:
            env = SupervisorWrapper(gym.make("MultigoalUnicycle-v0", scenario="clutter", dt=0.2))
        if patch is not None:
            monkeypatch.setattr(plant, "rejects", patch(env.core))
        obs, _ = env.reset(seed=5)
        rng = np.random.default_rng(0)
        applied, modes = [], []
        for _ in range(300):  # at the nearest obstacle half the time, at random otherwise
            action = adversarial(obs) if rng.random() < 0.5 else rng.uniform(-1, 1, (*obs.shape[:-1], 2))
            obs, _, terminated, truncated, info = env.step(action.astype(np.float32))
            if not vector and (terminated or truncated):
                obs, _ = env.reset()
            applied.append(np.array(info["applied_action"]))
            modes.append(np.array(info["supervisor_mode"]))
        monkeypatch.undo()
        return np.array(applied), np.array(modes)

    shipped = run()
    for mine, theirs in zip(shipped, run(everywhere)):
        np.testing.assert_array_equal(mine, theirs)
    assert sum(skipped) > 0  # robots in mode 2 were left unchecked
    mutant = run(without_releases)
    assert not all(np.array_equal(mine, theirs) for mine, theirs in zip(shipped, mutant))
