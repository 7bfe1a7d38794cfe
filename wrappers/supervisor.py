r"""The switching supervisor of paper eq. (9): two controllers, two nested sets, a dwell time.

Nothing here knows the plant. The supervisor is given two predicates on whatever the caller calls
a state: membership of the inner set :math:`X_1` and of the outer set :math:`X_2 \supset X_1`.
Mode 1 is the nominal controller, mode 2 the stabilising one.

.. math::

    i(t_0) = \begin{cases} 1 & x(t_0) \in X_1 \\ 2 & \text{otherwise} \end{cases}
    \qquad
    t_{j+1} = \begin{cases}
        \inf\{t \ge t_j : x(t) \notin X_2\} & i(t_j) = 1 \\
        \inf\{t \ge t_j + \tau_D : x(t) \in X_1\} & i(t_j) = 2
    \end{cases}

Mode 1 hands over at once when the state leaves :math:`X_2` (no dwell); mode 2 keeps control for
at least :math:`\tau_D` and until the state is back in :math:`X_1`. Between the two sets the mode
does not change: the hysteresis.

**Discrete time.** A sampled implementation sees the state only at the decision instants, so the
state may leave :math:`X_2` within a period, between two looks. :meth:`Supervisor.update` may
therefore be given a *look-ahead*: the state the nominal input would reach by the next instant.
In mode 1 a look-ahead outside :math:`X_2` switches to mode 2 before the period, just as the state
itself would (the "predictive" trigger; without look-ahead, the paper's "reactive" rule). A
release to mode 1 and a new switch to mode 2 may fall on the same instant (the look-ahead leaves
:math:`X_2` as soon as mode 1 would act): both are switching instants, and the second is a new
activation of the stabilising controller.

:func:`transition` is the rule itself, elementwise, for one system (floats and bools) or for a
batch (arrays); :class:`Supervisor` wraps it with the predicates, the clock and the record.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Generic, NamedTuple, TypeVar

import numpy as np

from multigoal_env.mathops import Ops, ops_for
from multigoal_env.validation import non_negative

__all__ = ["NOMINAL", "SAFE", "Supervisor", "Transition", "releases", "transition"]

NOMINAL = 1
"""Mode 1: the nominal controller acts."""
SAFE = 2
"""Mode 2: the stabilising (safe) controller acts."""

TIME_TOLERANCE = 1e-9
"""[s] ``t >= t_j + τ_D`` is decided with this slack, so that a dwell time of a whole number of
periods is not lost to rounding in ``k · dt``."""

State = TypeVar("State")


class Transition(NamedTuple):
    """The outcome of one decision (floats and bools, or arrays of them)."""

    mode: Any
    """The mode for the coming period."""
    switch_time: Any
    """The time of the last switch ``t_j``."""
    switches: Any
    """Switches at this instant: 0, 1, or 2 (a release and a new activation together)."""
    engaged: Any
    """Whether mode 2 was (re-)entered at this instant: a new activation to latch."""


def releases(mode: Any, switch_time: Any, time: Any, in_inner: Any, dwell_time: Any) -> Any:
    """Whether mode 2 hands control back at ``time``: in :math:`X_1`, with :math:`\\tau_D` passed
    since ``t_j`` (elementwise; the arguments are those of :func:`transition`)."""
    return (mode == SAFE) & in_inner & (time >= switch_time + dwell_time - TIME_TOLERANCE)


def transition(
    mode: Any,
    switch_time: Any,
    time: Any,
    in_inner: Any,
    leaves_outer: Any,
    dwell_time: Any,
    *,
    release: Any = None,
    ops: Ops | None = None,
) -> Transition:
    """One decision of eq. (9) at ``time``, elementwise.

    Args:
        mode: the current mode, :data:`NOMINAL` or :data:`SAFE`.
        switch_time: the time ``t_j`` of the last switch.
        time: now.
        in_inner: whether the state is in :math:`X_1`.
        leaves_outer: whether the state, or its look-ahead, is outside :math:`X_2`. It decides
            only where the mode is :data:`NOMINAL` after the release: elsewhere any value will do.
        dwell_time: :math:`\\tau_D`.
        release: :func:`releases` of the same arguments, if the caller has it already.
        ops: :data:`~multigoal_env.mathops.SCALAR` or :data:`~multigoal_env.mathops.ARRAY`, if
            the caller knows which its values need (:func:`~multigoal_env.mathops.ops_for` of
            them otherwise).
    """
    if release is None:
        release = releases(mode, switch_time, time, in_inner, dwell_time)
    if _by_index(mode, switch_time, time, release, leaves_outer):
        return _transition_by_index(mode, switch_time, time, leaves_outer, release)
    if ops is None:
        ops = ops_for(mode, switch_time, time, in_inner, leaves_outer, dwell_time)
    mode = ops.where(release, NOMINAL, mode)
    engage = (mode == NOMINAL) & leaves_outer
    return Transition(
        ops.where(engage, SAFE, mode),
        ops.where(release | engage, time, switch_time),
        release * 1 + engage,
        engage,
    )


def _by_index(mode: Any, switch_time: Any, time: Any, release: Any, leaves_outer: Any) -> bool:
    """Whether :func:`transition`'s batch may be decided by index: one shape of arrays, the
    clock in float64 (so that writing ``time`` into a copy of ``switch_time`` is ``np.where``'s
    value and dtype), the modes integers, the masks boolean."""
    if not (type(mode) is np.ndarray and type(switch_time) is np.ndarray and type(release) is np.ndarray):
        return False
    shape = mode.shape
    return (
        mode.ndim == 1
        and mode.dtype.kind in "iu"
        and switch_time.shape == shape
        and switch_time.dtype == np.float64
        and release.shape == shape
        and release.dtype == np.bool_
        and type(leaves_outer) is np.ndarray
        and leaves_outer.shape == shape
        and leaves_outer.dtype == np.bool_
        and (
            type(time) is float
            or (type(time) is np.ndarray and time.shape == shape and time.dtype == np.float64)
        )
    )


def _transition_by_index(
    mode: np.ndarray, switch_time: np.ndarray, time: Any, leaves_outer: np.ndarray, release: np.ndarray
) -> Transition:
    """:func:`transition`'s elementwise rule for a batch, written at the few robots that switch:
    the same values and dtypes as its ``np.where`` form (a batch's switches are sparse, and
    ``np.where`` over every robot costs several times the indexing)."""
    mode = mode.copy()
    mode[release] = NOMINAL
    engage = (mode == NOMINAL) & leaves_outer
    mode[engage] = SAFE
    switched = np.flatnonzero(release | engage)
    switch_time = switch_time.copy()
    switch_time[switched] = time if type(time) is float else time[switched]
    switches = release.astype(np.int_)  # the dtype of ``release * 1``
    switches += engage
    return Transition(mode, switch_time, switches, engage)


class Supervisor(Generic[State]):
    """The supervisor of eq. (9) for one system, with its record of switches.

    :param in_inner: ``state -> bool``, membership of :math:`X_1`.
    :param in_outer: ``state -> bool``, membership of :math:`X_2` (a superset of :math:`X_1`).
    :param dwell_time: :math:`\\tau_D \\ge 0` [time units of the caller].

    >>> sup = Supervisor(in_inner=lambda s: abs(s) <= 1, in_outer=lambda s: abs(s) < 2,
    ...                  dwell_time=0.5)
    >>> sup.reset(0.0), sup.update(2.5, time=0.1), sup.update(0.5, time=0.3)
    (1, 2, 2)
    >>> sup.update(0.5, time=0.6), sup.switch_count
    (1, 2)
    """

    def __init__(
        self,
        *,
        in_inner: Callable[[State], bool],
        in_outer: Callable[[State], bool],
        dwell_time: float,
    ) -> None:
        if not callable(in_inner):
            raise ValueError(f"Expected `in_inner` to be callable, actually: {in_inner!r}")
        if not callable(in_outer):
            raise ValueError(f"Expected `in_outer` to be callable, actually: {in_outer!r}")
        self.in_inner = in_inner
        self.in_outer = in_outer
        self.dwell_time = dwell_time
        self.mode = NOMINAL
        self.switch_time = 0.0
        self.switch_count = 0
        self.engaged = False
        self.switching_instants: list[tuple[float, int]] = []
        """``(t_j, i(t_j))`` for every switch since the reset, the reset itself first."""

    @property
    def dwell_time(self) -> float:
        """:math:`\\tau_D`; may be changed between episodes."""
        return self._dwell_time

    @dwell_time.setter
    def dwell_time(self, value: float) -> None:
        self._dwell_time = non_negative("dwell_time", value)

    def reset(self, state: State, time: float = 0.0) -> int:
        """The initial mode: 1 in :math:`X_1`, else 2. Clears the record."""
        self.mode = NOMINAL if self.in_inner(state) else SAFE
        self.switch_time = float(time)
        self.switch_count = 0
        self.engaged = self.mode == SAFE
        self.switching_instants = [(self.switch_time, self.mode)]
        return self.mode

    def update(self, state: State, time: float, lookahead: State | None = None) -> int:
        """The mode for the period starting at ``time``, at ``state``.

        ``lookahead``, when given, is the state the nominal input would reach by the next
        instant; in mode 1 it triggers mode 2 as the state itself would (the predictive rule).
        """
        leaves = not self.in_outer(state) or (lookahead is not None and not self.in_outer(lookahead))
        step = transition(
            self.mode, self.switch_time, float(time), bool(self.in_inner(state)), leaves,
            self._dwell_time,
        )  # fmt: skip
        if step.switches:
            if step.switches == 2:
                self.switching_instants.append((float(time), NOMINAL))
            self.switching_instants.append((float(time), step.mode))
        self.mode, self.switch_time = step.mode, step.switch_time
        self.switch_count += step.switches
        self.engaged = step.engaged
        return self.mode
