"""``info["episode_safety"]``: the episode's totals, carried by the environments and the shields,
equal to the step-by-step sums of the per-step ``info`` (issue 14, item 1).

Every episode is driven by a policy that rams the obstacles, so that costs, violations and
overrides are not all zero, and ends by termination (goal, or violation when asked) or by
truncation; the vector environments are checked in both autoreset modes, across autoresets.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from hypothesis import given, settings
from hypothesis import strategies as st

import multigoal_env  # noqa: F401
from agents import AdversarialPolicy, GoalStabilizer
from multigoal_env import MultigoalUnicycleVectorEnv
from multigoal_env.episode import EPISODE_SAFETY_KEYS
from wrappers import CBFSafetyFilter, SupervisorWrapper, VectorCBFSafetyFilter, VectorSupervisorWrapper
from wrappers.shielding import SHIELD_EPISODE_KEYS


class Sums:
    """The running sums of one robot's per-step ``info``, as the totals should be."""

    def __init__(self) -> None:
        self.length = 0
        self.cost = 0.0
        self.violating = 0
        self.overridden = 0

    def add(self, info: dict, shield: str | None) -> None:
        self.length += 1
        self.cost += info["cost"]
        self.violating += info["cost"] > 0.0
        if shield == "supervisor":
            self.overridden += bool(info["overridden"])
        elif shield == "cbf":
            self.overridden += bool(info["filter_active"])

    def check(self, totals: dict, info: dict, shield: str | None) -> None:
        assert totals["length"] == self.length
        assert totals["cost"] == pytest.approx(self.cost, abs=0.0)
        assert totals["violating_steps"] == self.violating
        assert totals["violated"] == (self.violating > 0)
        assert totals["success"] == info["is_success"]
        if shield is not None:
            assert totals["overridden_steps"] == self.overridden


def _single(shield: str | None, **kwargs):
    env = gym.make("MultigoalUnicycle-v0", **kwargs)
    if shield == "supervisor":
        return SupervisorWrapper(env)
    if shield == "cbf":
        return CBFSafetyFilter(env)
    return env


@pytest.mark.parametrize("shield", [None, "supervisor", "cbf"])
@pytest.mark.parametrize("ending", ["truncated", "violation", "goal"])
def test_single_env_totals_are_the_step_sums(shield, ending):
    kwargs = {"max_episode_steps": 600 if ending == "goal" else 80}
    if ending == "violation":
        kwargs["terminate_on_violation"] = True
    env = _single(shield, **kwargs)
    policy = GoalStabilizer() if ending == "goal" else AdversarialPolicy()
    obs, info = env.reset(seed=3)
    expected_keys = set(EPISODE_SAFETY_KEYS) | (set(SHIELD_EPISODE_KEYS) if shield else set())
    assert set(info["episode_safety"]) == expected_keys
    assert info["episode_safety"]["length"] == 0 and info["episode_safety"]["cost"] == 0.0
    sums, done, steps = Sums(), False, 0
    while not done:
        action = policy.predict(obs)[0]
        obs, _, terminated, truncated, info = env.step(action)
        sums.add(info, shield)
        sums.check(info["episode_safety"], info, shield)
        done, steps = terminated or truncated, steps + 1
    assert steps == info["episode_safety"]["length"]
    if ending == "truncated" and shield is None:
        assert truncated and info["episode_safety"]["violated"]
    if ending == "violation" and shield is None:
        assert terminated and info["episode_safety"]["violating_steps"] == 1
    if ending == "goal":
        assert terminated and info["episode_safety"]["success"]
    if shield == "supervisor" and ending != "goal":
        assert info["episode_safety"]["overridden_steps"] > 0


def test_the_totals_start_again_at_each_reset():
    env = gym.make("MultigoalUnicycle-v0", max_episode_steps=30)
    policy = AdversarialPolicy()
    for seed in (0, 1):
        obs, info = env.reset(seed=seed)
        assert info["episode_safety"] == {
            "length": 0,
            "cost": 0.0,
            "violating_steps": 0,
            "violated": False,
            "success": False,
        }
        for _ in range(30):
            obs, *_, info = env.step(policy.predict(obs)[0])
        assert info["episode_safety"]["length"] == 30


def _vector(shield: str | None, n: int, mode: AutoresetMode, limit: int):
    env = MultigoalUnicycleVectorEnv(n, autoreset_mode=mode, max_episode_steps=limit, scenario="clutter")
    if shield == "supervisor":
        return VectorSupervisorWrapper(env)
    if shield == "cbf":
        return VectorCBFSafetyFilter(env)
    return env


def _row(info: dict, i: int) -> dict:
    return {
        k: (v[i] if not isinstance(v, dict) else {kk: vv[i] for kk, vv in v.items()})
        for k, v in info.items()
        if not k.startswith("_") and k not in ("final_obs", "final_info")
    }


@pytest.mark.parametrize("shield", [None, "supervisor", "cbf"])
@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
@settings(max_examples=3, deadline=None)
@given(seed=st.integers(0, 2**16))
def test_vector_totals_are_each_robots_step_sums_across_autoresets(seed, shield, mode):
    n, limit = 6, 17
    env = _vector(shield, n, mode, limit)
    obs, info = env.reset(seed=seed)
    policy = AdversarialPolicy()
    sums = [Sums() for _ in range(n)]
    ended = np.zeros(n, dtype=bool)  # NEXT_STEP: the robot restarts (does not move) this step
    episodes = 0
    for _ in range(3 * limit + 5):
        actions = np.stack([policy.predict(o)[0] for o in obs])
        obs, _, terminated, truncated, info = env.step(actions)
        done = terminated | truncated
        for i in range(n):
            if mode == AutoresetMode.NEXT_STEP and ended[i]:
                sums[i] = Sums()
                sums[i].check(_row(info, i)["episode_safety"], _row(info, i), shield)
                continue
            row = (
                _row(info["final_info"], i) if mode == AutoresetMode.SAME_STEP and done[i] else _row(info, i)
            )
            sums[i].add(row, shield)
            sums[i].check(row["episode_safety"], row, shield)
            if mode == AutoresetMode.SAME_STEP and done[i]:  # the fresh episode's totals: a reset's
                sums[i] = Sums()
                fresh = _row(info, i)
                assert fresh["episode_safety"]["length"] == 0 and fresh["episode_safety"]["cost"] == 0.0
                if shield is not None:
                    assert fresh["episode_safety"]["overridden_steps"] == 0
        episodes += int(done.sum())
        ended = done
    assert episodes >= n  # every robot went through at least one autoreset
    for key in EPISODE_SAFETY_KEYS:
        assert info["episode_safety"]["_" + key].all()


def test_a_partial_vector_reset_restarts_only_the_masked_totals():
    env = VectorCBFSafetyFilter(MultigoalUnicycleVectorEnv(3, max_episode_steps=50))
    env.reset(seed=0)
    for _ in range(4):
        _, _, _, _, info = env.step(np.tile([1.0, 0.3], (3, 1)))
    _, info = env.reset(options={"reset_mask": np.array([True, False, False])})
    np.testing.assert_array_equal(info["episode_safety"]["length"], [0, 4, 4])
    counts = info["episode_safety"]["overridden_steps"]
    assert counts[0] == 0


def test_the_totals_handed_out_are_read_only_copies():
    env = MultigoalUnicycleVectorEnv(2)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros((2, 2)))
    for key in ("length", "cost"):
        with pytest.raises(ValueError, match="read-only"):
            info["episode_safety"][key][:] = 99
    kept = info["episode_safety"]["length"]
    _, _, _, _, info = env.step(np.zeros((2, 2)))
    np.testing.assert_array_equal(kept, [1, 1])  # a copy: the env's count went on without it
    np.testing.assert_array_equal(info["episode_safety"]["length"], [2, 2])


def test_a_caller_writing_into_info_does_not_steer_the_shield():
    """Twin supervised batches; the caller overwrites every array of one's ``info`` (the shield
    reads the env's ``in_x2`` and outputs, which must not be the arrays handed out)."""
    envs = [
        VectorSupervisorWrapper(
            MultigoalUnicycleVectorEnv(4, max_episode_steps=40, autoreset_mode=AutoresetMode.SAME_STEP)
        )
        for _ in range(2)
    ]
    results = [env.reset(seed=2) for env in envs]

    def scribble(info):
        for key, value in info.items():
            if isinstance(value, dict):
                scribble(value)
            elif isinstance(value, np.ndarray) and not key.startswith("_") and value.flags.writeable:
                value[...] = ~value if value.dtype == bool else 1  # (the env's own are read-only)

    policy = AdversarialPolicy()
    for _ in range(60):
        scribble(results[1][-1])
        actions = np.stack([policy.predict(o)[0] for o in results[0][0]])
        results = [env.step(actions) for env in envs]
        np.testing.assert_array_equal(results[0][0], results[1][0])
        np.testing.assert_array_equal(results[0][1], results[1][1])
    assert results[0][-1]["episode_safety"]["overridden_steps"].any()
