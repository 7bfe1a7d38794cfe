"""The switching rule of eq. (9), on a toy system of its own: nothing here is a unicycle."""

import itertools
import math
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from multigoal_env.mathops import ARRAY, SCALAR
from wrappers.supervisor import NOMINAL, SAFE, Supervisor, transition


def toy(dwell_time=0.5):
    """x in R: X1 = {|x| <= 1}, X2 = {|x| < 2}."""
    return Supervisor(
        in_inner=lambda x: abs(x) <= 1.0, in_outer=lambda x: abs(x) < 2.0, dwell_time=dwell_time
    )


@pytest.mark.parametrize(("x0", "mode"), [(0.0, NOMINAL), (1.0, NOMINAL), (1.5, SAFE), (3.0, SAFE)])
def test_initial_mode_rule(x0, mode):
    sup = toy()
    assert sup.reset(x0, time=2.0) == mode
    assert sup.switching_instants == [(2.0, mode)]
    assert sup.engaged == (mode == SAFE)


def test_leaving_x2_switches_at_once_and_x1_releases_after_the_dwell():
    sup = toy(dwell_time=0.5)
    sup.reset(0.0)
    assert sup.update(1.9, time=0.1) == NOMINAL  # in the band: hysteresis keeps mode 1
    assert sup.update(2.0, time=0.2) == SAFE and sup.engaged  # |x| = 2 is outside X2
    assert sup.update(0.0, time=0.5) == SAFE  # in X1, but τ_D has not passed
    assert sup.update(1.5, time=0.8) == SAFE  # τ_D passed, but not in X1
    assert sup.update(1.0, time=0.9) == NOMINAL  # both
    assert sup.switch_count == 2
    assert sup.switching_instants == [(0.0, NOMINAL), (0.2, SAFE), (0.9, NOMINAL)]


def test_the_dwell_time_is_counted_from_the_switch():
    sup = toy(dwell_time=0.3)
    sup.reset(0.0)
    sup.update(5.0, time=1.0)
    assert sup.update(0.0, time=1.29) == SAFE
    assert sup.update(0.0, time=1.0 + 0.1 + 0.1 + 0.1) == NOMINAL  # 1.3 up to rounding


def test_band_keeps_mode_2_too():
    sup = toy(dwell_time=0.0)
    sup.reset(3.0)
    assert sup.update(1.5, time=1.0) == SAFE
    assert sup.update(0.5, time=1.1) == NOMINAL


def test_lookahead_triggers_mode_2_before_the_state_leaves():
    sup = toy()
    sup.reset(0.0)
    assert sup.update(1.8, time=0.1, lookahead=1.9) == NOMINAL
    assert sup.update(1.8, time=0.2, lookahead=2.1) == SAFE


def test_release_and_new_activation_at_one_instant():
    sup = toy(dwell_time=0.5)
    sup.reset(0.0)
    sup.update(2.5, time=0.0)
    assert sup.update(0.9, time=0.6, lookahead=2.2) == SAFE
    assert sup.engaged  # a new activation, to be latched
    assert sup.switch_count == 3
    assert sup.switching_instants[-2:] == [(0.6, NOMINAL), (0.6, SAFE)]
    assert sup.switch_time == 0.6  # the dwell restarts


def test_closed_loop_on_the_toy_system():
    """ẋ = u: the nominal input pushes out (u = 1), the safe one pulls in (u = -2x).

    The state never goes beyond one step past |x| = 2, and every stay in mode 2 lasts at least
    the dwell time.
    """
    dt, dwell = 0.01, 0.25
    sup = toy(dwell_time=dwell)
    x = 0.0
    sup.reset(x)
    for k in range(2000):
        mode = sup.update(x, time=k * dt)
        x += dt * (1.0 if mode == NOMINAL else -2.0 * x)
        assert abs(x) < 2.0 + dt
    instants = sup.switching_instants
    assert len(instants) > 10
    for (t_on, m_on), (t_off, _) in itertools.pairwise(instants):
        if m_on == SAFE:
            assert t_off - t_on >= dwell - 1e-9


@given(
    mode=st.sampled_from([NOMINAL, SAFE]),
    since=st.floats(0, 10),
    now=st.floats(0, 20),
    inner=st.booleans(),
    leaves=st.booleans(),
    dwell=st.floats(0, 5),
)
def test_transition_is_the_same_for_scalars_and_arrays(mode, since, now, inner, leaves, dwell):
    scalar = transition(mode, since, now, inner, leaves, dwell)
    array = transition(
        np.array([mode]),
        np.array([since]),
        np.array([now]),
        np.array([inner]),
        np.array([leaves]),
        dwell,
    )
    for a, b in zip(scalar, array):
        assert a == b[0]
    # A caller that names its kind of value (the shield core) gets the same decision.
    assert transition(mode, since, now, inner, leaves, dwell, ops=SCALAR) == scalar
    named = transition(
        np.array([mode]), np.array([since]), np.array([now]), np.array([inner]), np.array([leaves]),
        dwell, ops=ARRAY,
    )  # fmt: skip
    for a, b in zip(named, array):
        np.testing.assert_array_equal(a, b)
    if scalar.engaged:
        assert scalar.mode == SAFE
    if not inner:
        assert scalar.mode == SAFE or (mode == NOMINAL and not leaves)


@given(
    rows=st.lists(
        st.tuples(
            st.sampled_from([NOMINAL, SAFE]),
            st.floats(0, 10),
            st.floats(0, 20),
            st.booleans(),
            st.booleans(),
            st.floats(0, 5),
        ),
        min_size=1,
        max_size=40,
    ),
    clock=st.sampled_from(["array", "float"]),
)
def test_a_batch_decided_by_index_is_the_rule_robot_by_robot(rows, clock):
    # The batch form writes only the robots that switch (np.where over a batch costs several
    # times more); each robot's decision is the scalar rule's, with np.where's dtypes.
    from wrappers.supervisor import _by_index

    mode, since, now, inner, leaves, dwell = (np.array(column) for column in zip(*rows))
    if clock == "float":
        now = float(now[0])
    per_robot_now = np.broadcast_to(now, mode.shape)
    assert _by_index(mode, since, now, inner, leaves)  # the batch path is the one under test
    batch = transition(mode, since, now, inner, leaves, dwell)
    for i in range(len(mode)):
        robot = transition(
            int(mode[i]), float(since[i]), float(per_robot_now[i]), bool(inner[i]), bool(leaves[i]),
            float(dwell[i]),
        )  # fmt: skip
        assert tuple(value[i] for value in batch) == robot
    expected = [mode.dtype, np.float64, (np.array([True]) * 1 + np.array([False])).dtype, np.bool_]
    assert [value.dtype for value in batch] == expected
    assert batch.mode is not mode and batch.switch_time is not since  # new arrays, as np.where's
    assert not _by_index(mode.astype(bool), since, now, inner, leaves)  # modes are integers


@pytest.mark.parametrize("value", [-0.1, math.nan, math.inf, "1"])
def test_dwell_time_is_validated(value):
    with pytest.raises(
        ValueError,
        match=re.escape("Expected `dwell_time` to be non-negative and finite, actually:"),
    ):
        toy(dwell_time=value)


def test_predicates_must_be_callable():
    with pytest.raises(ValueError, match=re.escape("Expected `in_inner` to be callable, actually: 1")):
        Supervisor(in_inner=1, in_outer=lambda x: True, dwell_time=0.0)
