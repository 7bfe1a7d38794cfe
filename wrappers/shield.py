r"""The shield core: what every supervisor wrapper does at a step, written once.

A shield wrapper stands between a nominal policy and the environment. At every step it reads the
nominal action exactly as the environment will apply it, decides with the switching rule of paper
eq. (9) (:func:`wrappers.supervisor.transition`) whether the nominal policy or the safe controller
acts, latches the safe controller on activation, and reports what it did in ``info``. The single
and the vector wrapper differ only in how the plant is read and how the controllers are evaluated
(plain floats for one robot, arrays for a batch); that difference lives in two small *plant
adapters* (:class:`SinglePlant`, :class:`BatchPlant`), and the decision sequence, the
bookkeeping and the ``info`` keys live in :class:`ShieldCore`.

The decision at time :math:`t_k`, robot by robot:

1. :math:`a^{nom}` = the nominal action as applied (validated, clipped, cast to the action
   space's dtype: the prediction below is made with exactly what the environment receives);
2. ``leaves`` = the state is outside :math:`X_2`, or (``trigger="predictive"``) the nominal action
   would take it outside :math:`X_2` by :math:`t_{k+1}` (exact zero-order-hold prediction);
3. the mode for the coming period from eq. (9), with the dwell time :math:`\tau_D`; under a
   declared disturbance bound the release set is :math:`X_1` of the obstacles grown by the
   certificate's reach (:func:`_grown`), the set the safe controller is also given; and a
   safe controller that *holds* (the optional ``holds`` of :class:`SafeController`; the default
   :class:`agents.ObstacleAvoider` has it) keeps mode 2 past that release while it says so: a
   departure from eq. (9), after which mode 2 ends in :math:`X_1`, after :math:`\tau_D`, once
   the activation is done. The shield trusts the controller to let go in bounded time (the
   avoider does, within :meth:`agents.ObstacleAvoider.hold_time`; its class notes say why it
   holds); a controller without ``holds`` gets eq. (9) exactly, with either trigger;
4. on (re-)activation, the safe controller latches; its *trigger state* is the state that left
   :math:`X_2`: the current one, or the predicted one if the current state is still inside;
5. the applied action: nominal in mode 1, the safe controller's in mode 2.

:class:`SafeController` is the protocol of the mode-2 controller (and :class:`BatchSafeController`
its batched form, for the vector wrapper); :func:`check_safe_controller` checks it once, at
construction, the same way for both wrappers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from agents.obstacle_avoider import ObstacleAvoider
from multigoal_env.dynamics import flow
from multigoal_env.mathops import ARRAY, SCALAR, ops_for
from multigoal_env.scenario import LayoutBatch
from multigoal_env.validation import non_negative
from wrappers.certificate import (
    REFINED_ACTIONS,
    SEARCH_ACTIONS,
    StepCertificate,
    resolve_bound,
    rounding_allowance,
)
from wrappers.shielding import SHIELD_STEP_KEYS, read_nominal, read_nominal_batch
from wrappers.supervisor import NOMINAL, SAFE, releases, transition

__all__ = [
    "INFO_KEYS",
    "STEP_INFO_KEYS",
    "TRIGGERS",
    "BatchPlant",
    "BatchSafeController",
    "Decision",
    "SafeController",
    "ShieldCore",
    "ShieldSettings",
    "SinglePlant",
    "check_safe_controller",
]

_SEARCH_ROWS = 1 << 16
"""Robot-actions per call of the batched search (:meth:`BatchPlant._search`)."""

CERTIFIED_SLACK = 1e-12
"""[m] A step is certified when its slack, less the layout's
:func:`~wrappers.certificate.rounding_allowance`, is at least this: the certificate and the
environment compute the step's path with the same closed form, and its end points to a few ulps
of the arena's coordinates, so that a certified step is never counted as a violation. (Without
speed disturbance a step with ``v = 0`` is certified whatever its slack: the robot does not
move.)"""

TRIGGERS = ("predictive", "reactive")
"""``"predictive"``: also switch when the nominal action would leave X2 within the step;
``"reactive"``: the paper's trigger, eq. (9), on the current state only (the same safe controller)."""

INFO_KEYS = ("supervisor_mode", "overridden", "switches", "switch_count", "dwell_time")
"""What a supervisor wrapper adds to ``info`` on every reset and step."""
STEP_INFO_KEYS = (*INFO_KEYS, *SHIELD_STEP_KEYS, "certified", "fallback")
"""What it adds on every step."""


@runtime_checkable
class SafeController(Protocol):
    """The mode-2 controller of a supervisor wrapper, for one robot.

    ``reset`` is called on every activation (the supervisor switching to mode 2), with the state
    that left X2 as ``trigger_state``; ``act`` gives the inputs ``(v, ω)`` [m/s, rad/s];
    ``dwell_time`` is the :math:`\\tau_D` that the controller needs on the scenario.
    :class:`agents.ObstacleAvoider` is the paper's.

    Optionally, ``holds(state, scenario, elapsed)``: whether the activation still needs mode 2
    ``elapsed`` seconds after it began, in the scenario ``reset`` and ``act`` are given (the grown
    one under a declared bound); the wrapper hands control back only once it is False (it must
    turn False within a bounded time, or mode 2 never ends). Without it, the release is eq. (9)'s.
    """

    def reset(self, state: Any, scenario: Any, *, trigger_state: Any = None) -> None: ...

    def act(self, state: Any, scenario: Any) -> tuple[float, float]: ...

    def dwell_time(self, scenario: Any) -> float: ...


@runtime_checkable
class BatchSafeController(SafeController, Protocol):
    """A :class:`SafeController` that also acts for a batch of robots (the vector wrapper's).

    ``latch_batch(states, layouts, trigger_states)`` returns one latch row per robot,
    ``act_batch(states, latch, layouts)`` the inputs ``(v, ω)`` as arrays, ``dwell_times(layouts)`` one
    :math:`\\tau_D` per layout; optionally ``holds_batch(states, latch, layouts, elapsed)``:
    ``holds`` per robot, a bool array, asked for the robots released now (their rows of each
    argument, the layouts as ``act_batch`` sees them). A controller has both ``holds`` and
    ``holds_batch`` or neither (``TypeError`` otherwise, in either wrapper): with one alone it
    would hold in one wrapper and not in the other.
    """

    def latch_batch(self, states: np.ndarray, layouts: Any, trigger_states: np.ndarray) -> np.ndarray: ...

    def act_batch(
        self, states: np.ndarray, latch: np.ndarray, layouts: Any
    ) -> tuple[np.ndarray, np.ndarray]: ...

    def dwell_times(self, layouts: Any) -> np.ndarray: ...


_SINGLE_METHODS = ("reset", "act", "dwell_time")
_BATCH_METHODS = (*_SINGLE_METHODS, "latch_batch", "act_batch", "dwell_times")


def check_safe_controller(controller: Any, *, batched: bool) -> Any:
    """``controller`` if it has every method of the (batched) protocol, else ``TypeError``.

    :param controller: the candidate mode-2 controller.
    :param batched: check :class:`BatchSafeController` (the vector wrapper) instead of
        :class:`SafeController`.
    """
    required = _BATCH_METHODS if batched else _SINGLE_METHODS
    missing = [name for name in required if not callable(getattr(controller, name, None))]
    holds, holds_batch = (callable(getattr(controller, name, None)) for name in ("holds", "holds_batch"))
    if batched and holds:
        required = (*required, "holds_batch")  # else it would hold for one robot and not in a batch
        if not holds_batch:
            missing.append("holds_batch")
    if holds_batch and not holds:
        required = (*required, "holds")  # else it would hold in a batch and not for one robot
        missing.append("holds")
    if missing:
        protocol = "BatchSafeController" if batched else "SafeController"
        raise TypeError(
            f"Expected `safe_controller` to implement {protocol} ({', '.join(required)}), "
            f"actually: {type(controller).__name__} has no {', '.join(missing)}"
        )
    return controller


@dataclass(frozen=True)
class ShieldSettings:
    """What every supervisor wrapper takes, validated once.

    :param trigger: ``"predictive"`` or ``"reactive"`` (:data:`TRIGGERS`).
    :param dwell_time: :math:`\\tau_D` [s], or None for the safe controller's, derived per layout.
    :param override_penalty: subtracted from the reward on overridden steps.
    :param disturbance_bound: what the certificate guards against: ``"env"`` (the environment's
        own disturbance bound, zero without one), ``0`` (the nominal model) or ``(D_v, D_ω)``
        (:func:`wrappers.certificate.resolve_bound`).
    """

    trigger: str = "predictive"
    dwell_time: float | None = None
    override_penalty: float = 0.0
    disturbance_bound: Any = "env"

    def __post_init__(self) -> None:
        if self.trigger not in TRIGGERS:
            raise ValueError(f"Expected `trigger` in {TRIGGERS}, actually: {self.trigger!r}")
        object.__setattr__(self, "override_penalty", non_negative("override_penalty", self.override_penalty))
        if self.dwell_time is not None:
            object.__setattr__(self, "dwell_time", non_negative("dwell_time", self.dwell_time))
        resolve_bound(self.disturbance_bound, None)  # validated here; resolved against the env

    def certificate(self, base: Any) -> StepCertificate:
        """The step certificate for the environment ``base`` (its period, actuators, disturbance)."""
        scaling = base.action_scaling
        return StepCertificate(
            dt=base.dt,
            max_speed=scaling.max_speed,
            max_turn_rate=scaling.max_turn_rate,
            bound=resolve_bound(self.disturbance_bound, base.disturbance),
        )

    @property
    def predictive(self) -> bool:
        return self.trigger == "predictive"

    def speed_margin(self, certificate: StepCertificate) -> float:
        """The speed margin of the default avoider [m/s]: the declared :math:`D_v` when the
        shield certifies (the predictive trigger), so that a speed disturbance within the bound
        cannot slow it below the paper's law; 0 for the paper's reactive rule."""
        return certificate.bound.speed if self.predictive else 0.0

    def clearing_margin(self, certificate: StepCertificate) -> float:
        """The clearing margin of the default avoider [m]: the certificate's
        :attr:`~wrappers.certificate.StepCertificate.clearing_margin` when the shield certifies
        (the predictive trigger), 0 for the paper's reactive rule."""
        return certificate.clearing_margin if self.predictive else 0.0

    def default_avoider(self, certificate: StepCertificate) -> Any:
        """The default safe controller: an :class:`agents.ObstacleAvoider` with default gains and
        the margins of :meth:`speed_margin` and :meth:`clearing_margin`."""
        return ObstacleAvoider(
            speed_margin=self.speed_margin(certificate), clearing_margin=self.clearing_margin(certificate)
        )


class Decision:
    """What the core decided for one step (floats and bools, or arrays of them)."""

    __slots__ = ("applied", "certified", "fallback", "mode", "nominal", "overridden", "switches")

    def __init__(
        self,
        nominal: Any,
        applied: Any,
        mode: Any,
        overridden: Any,
        switches: Any,
        certified: Any,
        fallback: Any,
    ) -> None:
        self.nominal = nominal
        """The nominal action as the environment would apply it (clipped, action dtype)."""
        self.applied = applied
        """The action handed to the environment."""
        self.mode = mode
        """The mode for this step: 1 nominal, 2 safe."""
        self.overridden = overridden
        """The safe controller acted."""
        self.switches = switches
        """Switches decided at this step: 0, 1 or 2 (a release and a new activation)."""
        self.certified = certified
        """The applied action passed the step certificate (always, unless no action could)."""
        self.fallback = fallback
        """The certificate's fallback replaced the safe controller's action."""


class SinglePlant:
    """The plant adapter for one :class:`~multigoal_env.MultigoalUnicycleEnv`: plain floats."""

    batched = False

    def __init__(self, base: Any, controller: SafeController, certificate: StepCertificate) -> None:
        self.base = base
        self.controller = controller
        self.certificate = certificate
        self.dtype = base.action_space.dtype
        self.scaling = base.action_scaling
        self.certify = True
        """Whether applied actions are certified (the predictive trigger); set by the core."""
        holds = getattr(controller, "holds", None)
        self.holds = holds if callable(holds) else None
        """The safe controller's optional ``holds``, or None (eq. (9)'s release)."""
        self._view: tuple[Any, Any, float, float, float] = (None, None, 0.0, math.inf, 0.0)
        # (the scenario in force, the one the safe controller sees, the growth between them, the
        # scenario's smallest safety distance, and its rounding allowance)

    def zeros(self, dtype: type = float) -> Any:
        return dtype(0)

    def _safe_view(self) -> tuple[Any, Any, float, float, float]:
        """The scenario in force, as the safe controller sees it, the growth [m], the scenario's
        smallest safety distance [m] (``inf`` without obstacles), and its rounding allowance [m]
        (:func:`~wrappers.certificate.rounding_allowance`); cached."""
        scenario = self.base.scenario
        view = self._view
        if view[0] is not scenario:
            if self.certify:
                self.certificate.check_safety_distances(scenario.safety_distances, where="the scenario")
            batch = LayoutBatch.from_scenarios([scenario])
            layouts, growth = _grown(batch, self.certificate, self.certify)
            smallest = min((row[2] for row in scenario.rows), default=math.inf)
            step = _longest_step(self.base, self.certificate)
            rounding = float(rounding_allowance(batch.centers, batch.safety_distances, step)[0])
            if growth[0] > 0.0:
                safe = layouts.scenario(0, start=scenario.start, name=scenario.name)
                view = (scenario, safe, float(growth[0]), smallest, rounding)
            else:
                view = (scenario, scenario, 0.0, smallest, rounding)
            self._view = view
        return view

    @property
    def safe_scenario(self) -> Any:
        """The scenario the safe controller sees: the one in force, its obstacles grown by
        :meth:`~wrappers.certificate.StepCertificate.release_allowance` (:func:`_grown`)."""
        return self._safe_view()[1]

    def check(self) -> None:
        """At construction: the scenario in force, and a clutter source's least ``ρ``, are
        certifiable under the declared bound (``ValueError`` otherwise)."""
        _check_source(self.base, self.certificate)
        self._safe_view()

    def refresh(self, starting: Any) -> None:
        """Nothing to do: the safe view follows the scenario in force by itself."""

    def releasable(self, outputs: Any) -> bool:
        """In X1 of the grown scenario: the release set of eq. (9) as the shield applies it."""
        growth = self._safe_view()[2]
        return outputs.in_x1 if growth == 0.0 else outputs.release_margin >= growth

    def hold(self, release: bool, elapsed: float) -> bool:
        """``release``, unless the safe controller still ``holds`` mode 2, ``elapsed`` seconds into
        its activation (asked only at a release)."""
        if not release:
            return False
        held = self.holds(self.base.state, self.safe_scenario, elapsed)
        if not isinstance(held, (bool, np.bool_)):
            raise TypeError(
                "Expected `safe_controller.holds(state, scenario, elapsed)` to return a bool, "
                f"actually: {held!r}"
            )
        return not held

    def read(self, action: Any) -> np.ndarray:
        return read_nominal(action, self.dtype)

    def certified(self, action: np.ndarray, clearance: float = -math.inf) -> bool:
        """Whether the step under ``action`` (as the environment applies it) is certified.

        :param action: the action, as the environment receives it.
        :param clearance: the current clearance, if known: when the step is too short to use it
            up (:meth:`~wrappers.certificate.StepCertificate.slack_lower_bound`), the exact arc is
            not needed; the decision is the same.
        """
        a0, a1 = action.tolist()
        scaling = self.scaling
        v, omega = a0 * scaling.max_speed, a1 * scaling.max_turn_rate
        if not (math.isfinite(v) and math.isfinite(omega)):  # a safe controller's NaN
            return False
        certificate = self.certificate
        if certificate.stop_is_safe and v == 0.0:  # standing: the robot stays where it is
            return True
        _, _, _, smallest, rounding = self._safe_view()
        if certificate.slack_lower_bound(clearance, v, smallest) - rounding >= CERTIFIED_SLACK:
            return True
        base = self.base
        return certificate.slack(base.state, v, omega, base.scenario.rows) - rounding >= CERTIFIED_SLACK

    def rejects(self, nominal: np.ndarray, clearance: float, decides: bool = True) -> bool:
        """Whether the step under ``nominal`` fails the certificate (checked only if it ``decides``:
        False otherwise)."""
        return bool(decides) and not self.certified(nominal, clearance)

    @property
    def smallest_rho(self) -> float:
        """The smallest safety distance of the scenario in force [m] (``inf`` without obstacles)."""
        return self._safe_view()[3]

    def dwell_time(self, starting: bool, current: float) -> float:
        """:math:`\tau_D` for the episode starting now (``current`` if it is not starting): the
        controller's, a non-negative finite float (``ValueError`` otherwise: a NaN would never
        hand control back, and an array would be shared with ``info``)."""
        if not starting:
            return current
        return non_negative(
            "safe_controller.dwell_time(scenario)", self.controller.dwell_time(self.safe_scenario)
        )

    def latch(
        self, engaged: bool, states: Any, nominal: np.ndarray | None = None, in_x2: bool = False
    ) -> None:
        """Latch the safe controller on activation, at the state that left X2."""
        if engaged:
            base = self.base
            trigger = base.predict_state(nominal) if nominal is not None and in_x2 else states
            self.controller.reset(base.state, self.safe_scenario, trigger_state=trigger)

    def act(
        self, safe: bool, nominal: np.ndarray, clearance: float = -math.inf
    ) -> tuple[np.ndarray, bool, bool]:
        """The applied action, whether it is certified, whether the fallback acted."""
        if not safe:
            return nominal, True, False
        base = self.base
        action = self.scaling.to_action(*self.controller.act(base.state, self.safe_scenario))
        if not self.certify:
            return action, True, False
        if self.certified(action, clearance):
            return action, True, False
        action = self.scaling.to_action(*self.certificate.fallback(base.state, base.scenario.rows))
        if self.certified(action):
            return action, True, True
        stop = np.zeros(2, dtype=self.dtype)
        if self.certificate.stop_is_safe or self.certified(stop):
            return stop, True, True
        # Beyond the existence argument: search the action box for the step of largest slack,
        # on the coarse grid, then, if nothing there is certified, on the fine one.
        rows = base.scenario.rows
        for grid in (SEARCH_ACTIONS, REFINED_ACTIONS):
            slacks = [self._slack_of(a, rows) for a in grid]
            best = int(np.argmax(slacks))
            if slacks[best] >= CERTIFIED_SLACK:
                break
        return grid[best].astype(self.dtype), slacks[best] >= CERTIFIED_SLACK, True

    def _slack_of(self, action: np.ndarray, rows: Any) -> float:
        """The slack of the step under ``action``, less the rounding allowance."""
        a0, a1 = action.tolist()
        scaling = self.scaling
        v, omega = a0 * scaling.max_speed, a1 * scaling.max_turn_rate
        return self.certificate.slack(self.base.state, v, omega, rows) - self._safe_view()[4]


class BatchPlant:
    """The plant adapter for a :class:`~multigoal_env.MultigoalUnicycleVectorEnv`: arrays."""

    batched = True

    def __init__(self, base: Any, controller: BatchSafeController, certificate: StepCertificate) -> None:
        self.base = base
        self.controller = controller
        self.certificate = certificate
        self.latch_rows: np.ndarray | None = None
        """Per robot: the safe controller's latch (whatever rows its ``latch_batch`` returns)."""
        self.dtype = base.single_action_space.dtype
        self.scaling = base.action_scaling
        self.certify = True
        """Whether applied actions are certified (the predictive trigger); set by the core."""
        holds = getattr(controller, "holds_batch", None)
        self.holds = holds if callable(holds) else None
        """The safe controller's optional ``holds_batch``, or None (eq. (9)'s release)."""
        self._growth: np.ndarray | None = None
        """Per robot, the growth of its obstacles for the safe controller [m]; None for none."""
        self._safe_layouts: Any = None
        layouts = base.layouts
        self._step = _longest_step(base, certificate)
        self._rounding = rounding_allowance(layouts.centers, layouts.safety_distances, self._step)
        """Per robot, its layout's :func:`~wrappers.certificate.rounding_allowance` [m]."""

    def zeros(self, dtype: type = float) -> np.ndarray:
        return np.zeros(self.base.num_envs, dtype=dtype)

    @property
    def safe_layouts(self) -> Any:
        """The layouts the safe controller sees (:func:`_grown`; the env's own without growth)."""
        return self.base.layouts if self._growth is None else self._safe_layouts

    def check(self) -> None:
        """At construction: the layouts in force, and a clutter source's least ``ρ``, are
        certifiable under the declared bound (``ValueError`` otherwise)."""
        _check_source(self.base, self.certificate)
        self.certificate.check_safety_distances(self.base.layouts.safety_distances, where="the layouts")

    def refresh(self, starting: np.ndarray) -> None:
        """Grow the layouts again for the robots that start an episode (and may have new ones):
        only theirs, unless the obstacle slots changed (then every robot's); and their rounding
        allowances."""
        if not self.certify or not np.any(starting):
            return
        base = self.base
        rows = np.flatnonzero(starting)
        layouts = base.layouts
        if len(rows) == base.num_envs:
            self._rounding = rounding_allowance(layouts.centers, layouts.safety_distances, self._step)
        else:
            centers, rho = layouts.centers[rows], layouts.safety_distances[rows]
            self._rounding[rows] = rounding_allowance(centers, rho, self._step)
        if self.certificate.bound.zero:
            return
        self.certificate.check_safety_distances(base.layouts.safety_distances[rows], where="the layouts")
        safe = self._safe_layouts
        if (
            self._growth is not None
            and len(rows) < base.num_envs
            and safe.centers.shape == base.layouts.centers.shape
        ):
            fresh, growth = _grown(_subset(base.layouts, rows), self.certificate, self.certify)
            self._growth[rows] = growth
            safe.goals[rows] = fresh.goals
            safe.centers[rows] = fresh.centers
            safe.safety_distances[rows] = fresh.safety_distances
            safe.release_distances[rows] = fresh.release_distances
            return
        layouts, growth = _grown(base.layouts, self.certificate, self.certify)
        if growth.any():
            self._safe_layouts, self._growth = layouts, growth
        else:
            self._safe_layouts, self._growth = None, None

    def releasable(self, outputs: Any) -> np.ndarray:
        """In X1 of the grown layouts: the release set of eq. (9) as the shield applies it."""
        return outputs.in_x1 if self._growth is None else outputs.release_margin >= self._growth

    def hold(self, release: np.ndarray, elapsed: np.ndarray) -> np.ndarray:
        """``release``, but False for the robots whose safe controller still ``holds`` mode 2,
        ``elapsed`` seconds into their activations (asked only of the robots released)."""
        rows = np.flatnonzero(release)
        if not len(rows) or self.latch_rows is None:
            return release
        layouts = _subset(self.safe_layouts, rows)
        held = self.holds(self.base.states[rows], self.latch_rows[rows], layouts, elapsed[rows])
        if not (isinstance(held, np.ndarray) and held.dtype == np.bool_ and held.shape == rows.shape):
            raise TypeError(
                "Expected `safe_controller.holds_batch(states, latch, layouts, elapsed)` to return a bool "
                f"array of shape {rows.shape}, actually: {held!r}"
            )
        if not held.any():
            return release
        release = release.copy()
        release[rows[held]] = False
        return release

    def read(self, actions: Any) -> np.ndarray:
        return read_nominal_batch(self.base, actions)

    def _slack(self, rows: np.ndarray, actions: np.ndarray, layouts: Any) -> np.ndarray:
        """The certificate's slack for ``rows`` (whose layouts are ``layouts``) under ``actions``,
        less their rounding allowances."""
        wide = actions.astype(np.float64)
        slack = self.certificate.slack_batch(
            self.base.states[rows],
            wide[:, 0] * self.scaling.max_speed,
            wide[:, 1] * self.scaling.max_turn_rate,
            layouts,
        )
        return slack - self._rounding[rows]

    def _search(self, rows: np.ndarray, layouts: Any, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For each of ``rows``, the action of ``grid`` of largest slack, and whether it is
        certified: robots against every action in one call (robot-major tiles), at most
        :data:`_SEARCH_ROWS` robot-actions a call, so that many robots searching the fine grid at
        once do not hold gigabytes."""
        n, k = len(rows), len(grid)
        found, slack_found = np.empty((n, 2), dtype=grid.dtype), np.empty(n)
        chunk = max(1, _SEARCH_ROWS // k)
        for first in range(0, n, chunk):
            part = np.arange(first, min(n, first + chunk))
            robot = np.repeat(part, k)
            slack = self._slack(rows[robot], np.tile(grid, (len(part), 1)), _subset(layouts, robot))
            slack = slack.reshape(len(part), k)
            best = np.argmax(slack, axis=1)
            found[part], slack_found[part] = grid[best], slack[np.arange(len(part)), best]
        return found, slack_found >= CERTIFIED_SLACK

    def _rejects(
        self,
        rows: np.ndarray,
        actions: np.ndarray,
        layouts: Any,
        clearance: np.ndarray | None,
        among: np.ndarray | None = None,
    ) -> np.ndarray:
        """Which of ``rows`` fail the certificate under ``actions``: the exact arc only for the
        robots whose step could use up their current ``clearance`` (the decision is the same),
        and, given ``among`` (a mask of ``rows``), only for those (the others: False)."""
        stop_is_safe = self.certificate.stop_is_safe  # then a robot that stands is certified
        if clearance is None:
            standing = stop_is_safe & (actions[:, 0] == 0.0)
            return ~((self._slack(rows, actions, layouts) >= CERTIFIED_SLACK) | standing)
        v = actions[:, 0].astype(np.float64) * self.scaling.max_speed
        smallest = math.inf  # the margin term needs the smallest safety distance only when robust
        if self.certificate.robust:
            rho = layouts.safety_distances
            smallest = np.min(np.where(rho > 0.0, rho, np.inf), axis=1, initial=np.inf)
        bound = self.certificate.slack_lower_bound(clearance, v, smallest) - self._rounding[rows]
        rejected = ~(bound >= CERTIFIED_SLACK)  # (a NaN bound is rejected)
        if among is not None:
            rejected &= among
        close = np.flatnonzero(rejected)
        if len(close):
            passed = self._slack(rows[close], actions[close], _subset(layouts, close)) >= CERTIFIED_SLACK
            if stop_is_safe:
                passed |= actions[close, 0] == 0.0
            rejected[close] = ~passed
        return rejected

    def rejects(
        self, nominal: np.ndarray, clearance: np.ndarray, decides: np.ndarray | None = None
    ) -> np.ndarray:
        """Which robots' steps under ``nominal`` fail the certificate, among those it ``decides``
        for (a mask; every robot by default; the others: False, not checked)."""
        return self._rejects(np.arange(len(nominal)), nominal, self.base.layouts, clearance, decides)

    def dwell_time(self, starting: np.ndarray, current: np.ndarray) -> np.ndarray:
        """:math:`\tau_D` per robot: the controller's for the robots ``starting`` an episode (for
        their layouts only: a few robots restart on most steps), ``current`` for the others."""
        rows = np.flatnonzero(starting)
        if len(rows) == len(current):
            return self.controller.dwell_times(self.safe_layouts)
        dwell = current.copy()
        if len(rows):
            dwell[rows] = self.controller.dwell_times(_subset(self.safe_layouts, rows))
        return dwell

    def latch(
        self,
        engaged: np.ndarray,
        states: np.ndarray,
        nominal: np.ndarray | None = None,
        in_x2: np.ndarray | None = None,
    ) -> None:
        """Latch the safe controller for the robots engaged now, at the states that left X2."""
        rows = np.flatnonzero(engaged)
        if len(rows):
            engaged_states = trigger = states[rows]
            if nominal is not None:
                predicted = self._predict(rows, nominal[rows])
                trigger = np.where(in_x2[rows, None], predicted, trigger)
            fresh = self.controller.latch_batch(engaged_states, _subset(self.safe_layouts, rows), trigger)
            if self.latch_rows is None or self.latch_rows.shape[1:] != fresh.shape[1:]:
                self.latch_rows = np.zeros((self.base.num_envs, *fresh.shape[1:]))
            self.latch_rows[rows] = fresh

    def _predict(self, rows: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """The nominal end states of ``rows`` under ``actions``, as the vector env predicts them."""
        base = self.base
        wide = actions.astype(np.float64)
        s = base.states[rows]
        x, y, theta = flow(
            s[:, 0],
            s[:, 1],
            s[:, 2],
            wide[:, 0] * self.scaling.max_speed,
            wide[:, 1] * self.scaling.max_turn_rate,
            base.dt,
        )
        return np.stack([x, y, ARRAY.wrap(theta)], axis=-1)

    def act(
        self, safe: np.ndarray, nominal: np.ndarray, clearance: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The applied actions, which are certified, where the fallback acted."""
        n = len(nominal)
        certified = np.ones(n, dtype=bool)
        fallback = np.zeros(n, dtype=bool)
        rows = np.flatnonzero(safe)
        if not len(rows):
            return nominal, certified, fallback
        base = self.base
        states = base.states[rows]
        layouts = _subset(base.layouts, rows)
        safe_layouts = layouts if self._growth is None else _subset(self._safe_layouts, rows)
        v, omega = self.controller.act_batch(states, self.latch_rows[rows], safe_layouts)
        applied = nominal.copy()
        candidate = self.scaling.to_action(v, omega)
        if self.certify:
            ok = ~self._rejects(rows, candidate, layouts, None if clearance is None else clearance[rows])
            ok &= np.isfinite(candidate).all(axis=1)  # a safe controller's NaN is never applied
            if not ok.all():
                bad = np.flatnonzero(~ok)
                bad_layouts = _subset(layouts, bad)
                bad_rows = rows[bad]
                v, omega = self.certificate.fallback_batch(states[bad], bad_layouts)
                retreat = self.scaling.to_action(v, omega)
                retreat_ok = ~self._rejects(bad_rows, retreat, bad_layouts, None)
                stop = np.zeros_like(retreat)
                if self.certificate.stop_is_safe:
                    stop_ok = np.ones(len(bad), dtype=bool)
                else:
                    stop_ok = self._slack(bad_rows, stop, bad_layouts) >= CERTIFIED_SLACK
                use_stop = ~retreat_ok & stop_ok
                replacement = np.where(use_stop[:, None], stop, retreat)
                lost = np.flatnonzero(~(retreat_ok | stop_ok))
                if len(lost):  # beyond the existence argument: the step of largest slack in the box
                    found, ok = self._search(bad_rows[lost], _subset(bad_layouts, lost), SEARCH_ACTIONS)
                    still = np.flatnonzero(~ok)
                    if len(still):  # nothing certified on the coarse grid: the fine one
                        lost_rows, lost_layouts = bad_rows[lost[still]], _subset(bad_layouts, lost[still])
                        found[still], ok[still] = self._search(lost_rows, lost_layouts, REFINED_ACTIONS)
                    replacement[lost] = found
                    retreat_ok[lost] = ok
                candidate[bad] = replacement
                fallback[bad_rows] = True
                certified[bad_rows] = retreat_ok | stop_ok
        applied[rows] = candidate
        return applied, certified, fallback


def _longest_step(base: Any, certificate: StepCertificate) -> float:
    """[m] The longest step a robot of ``base`` takes: full speed and the speed disturbance."""
    return (base.action_scaling.max_speed + certificate.bound.speed) * base.dt


def _check_source(base: Any, certificate: StepCertificate) -> None:
    """A scenario source that declares its least safety distance (a clutter generator's
    ``safety_distance = (ρ_min, ρ_max)``) is checked once, before any layout is drawn."""
    declared = getattr(base.scenario_source, "safety_distance", None)
    if isinstance(declared, tuple) and len(declared) == 2:
        certificate.check_safety_distances(np.array(declared), where="the scenario source")


def _grown(
    layouts: LayoutBatch, certificate: StepCertificate, certify: bool
) -> tuple[LayoutBatch, np.ndarray]:
    """The layouts the safe controller sees, and the growth per layout [m].

    Every obstacle grows (ρ and R alike) by the certificate's
    :meth:`~wrappers.certificate.StepCertificate.release_allowance`, within the layout's
    :meth:`~multigoal_env.scenario.LayoutBatch.growth_room` (the goal stays in X1, the release
    disks stay disjoint): the avoider's target B and its push-out lie beyond the grown release
    circle, and the shield hands control back only there. Nothing grows without a declared
    bound, or when the shield does not certify (the reactive trigger: the paper's sets).
    """
    n = len(layouts.goals)
    rho = layouts.safety_distances
    if not certify or certificate.bound.zero or rho.shape[1] == 0:
        return layouts, np.zeros(n)
    smallest = np.min(np.where(rho > 0.0, rho, np.inf), axis=1, initial=np.inf)
    real = np.isfinite(smallest)
    allowance = certificate.release_allowance(np.where(real, smallest, 1.0))
    growth = np.where(real, np.minimum(allowance, layouts.growth_room()), 0.0)
    return layouts.grown(growth), growth


def _subset(layouts: Any, rows: np.ndarray) -> Any:
    """The layouts of ``rows`` of a :class:`~multigoal_env.scenario.LayoutBatch`."""
    return type(layouts)(
        layouts.goals[rows],
        layouts.centers[rows],
        layouts.safety_distances[rows],
        layouts.release_distances[rows],
    )


class ShieldCore:
    """Eq. (9) around a plant adapter: the mode, the clock, the count, and the decision.

    The state is held as the adapter's kind of value: floats for :class:`SinglePlant`, arrays of
    one entry per robot for :class:`BatchPlant`. Both wrappers call :meth:`start` for robots that
    start an episode and :meth:`decide` before every environment step.

    :param plant: the plant adapter.
    :param settings: the validated wrapper settings.
    """

    def __init__(self, plant: SinglePlant | BatchPlant, settings: ShieldSettings) -> None:
        self.plant = plant
        self.settings = settings
        self._predictive = settings.predictive
        self._ops = ARRAY if plant.batched else SCALAR
        plant.certify = settings.predictive
        if settings.predictive:
            plant.check()
        self.mode: Any = plant.zeros(int) + NOMINAL
        """The mode for the coming step: 1 nominal, 2 safe (per robot for a batch)."""
        self.switch_time: Any = plant.zeros()
        """The time ``t_j`` of the last switch [s]."""
        self.switch_count: Any = plant.zeros(int)
        """Switches since the episode started."""
        self.overridden_steps: Any = plant.zeros(int)
        """Steps in mode 2 since the episode started (the safe controller's action applied)."""
        self.dwell_time: Any = plant.zeros() + (0.0 if settings.dwell_time is None else settings.dwell_time)
        """:math:`\\tau_D` in force [s]."""

    def start(self, starting: Any, outputs: Any, time: Any, states: Any) -> None:
        """The initial-mode rule of eq. (9) for the robots that start an episode now.

        Mode 1 in X1; mode 2, with the safe controller latched at ``states``, otherwise.

        :param starting: ``True`` for one robot; a mask of the robots for a batch.
        :param outputs: the current :class:`~multigoal_env.outputs.SafetyOutputs`.
        :param time: now [s] (per robot for a batch).
        :param states: the current state(s) ``(x, y, θ)``.
        """
        where = ops_for(starting).where
        self.plant.refresh(starting)
        if self.settings.dwell_time is None:
            self.dwell_time = self.plant.dwell_time(starting, self.dwell_time)
        in_x1 = self.plant.releasable(outputs)
        self.mode = where(starting, where(in_x1, NOMINAL, SAFE), self.mode)
        self.switch_time = where(starting, time, self.switch_time)
        self.switch_count = where(starting, 0, self.switch_count)
        self.overridden_steps = where(starting, 0, self.overridden_steps)
        self.plant.latch(starting & (in_x1 ^ True), states)

    def decide(self, action: Any, outputs: Any, time: Any, states: Any) -> Decision:
        """The action to apply for the step starting now.

        :param action: the nominal action(s), as the policy gave them.
        :param outputs: the current :class:`~multigoal_env.outputs.SafetyOutputs`.
        :param time: now [s] (per robot for a batch).
        :param states: the current state(s) ``(x, y, θ)``.
        """
        plant = self.plant
        nominal = plant.read(action)
        in_x2 = outputs.in_x2
        leaves = in_x2 ^ True  # not in X2 (for a bool or a bool array)
        releasable = plant.releasable(outputs)
        release = releases(self.mode, self.switch_time, time, releasable, self.dwell_time)
        if plant.holds is not None:  # the safe controller keeps mode 2 while it holds
            release = plant.hold(release, time - self.switch_time)
        predictive = self._predictive
        if predictive:
            # The nominal step's certificate decides only where the nominal action may act (mode 1
            # after this instant's release) and the state itself is in X2: only there is it checked.
            decides = in_x2 & ((self.mode == NOMINAL) | release)
            leaves = leaves | plant.rejects(nominal, outputs.clearance, decides)
        step = transition(
            self.mode,
            self.switch_time,
            time,
            releasable,
            leaves,
            self.dwell_time,
            release=release,
            ops=self._ops,
        )
        self.mode, self.switch_time = step.mode, step.switch_time
        self.switch_count = self.switch_count + step.switches
        # The state that left X2: the predicted one while the current one is inside (predictive).
        plant.latch(step.engaged, states, nominal if predictive else None, in_x2)
        overridden = step.mode == SAFE
        self.overridden_steps = self.overridden_steps + overridden
        applied, certified, fallback = plant.act(overridden, nominal, outputs.clearance)
        return Decision(nominal, applied, step.mode, overridden, step.switches, certified, fallback)

    def info(self, *, switches: Any, overridden: Any) -> dict[str, Any]:
        """The :data:`INFO_KEYS` entries (copies of the core's arrays for a batch)."""
        return {
            "supervisor_mode": _copy(self.mode),
            "overridden": overridden,
            "switches": switches,
            "switch_count": _copy(self.switch_count),
            "dwell_time": _copy(self.dwell_time),
        }

    def step_info(self, decision: Decision, into: dict[str, Any] | None = None) -> dict[str, Any]:
        """The :data:`STEP_INFO_KEYS` entries for ``decision`` (written into ``into`` if given:
        the single wrapper's hot path, one dict fewer per step, whose values are plain floats
        and ints, handed out as they are)."""
        if into is None:
            info = self.info(switches=decision.switches, overridden=decision.overridden)
        else:
            info = into  # the single wrapper: floats, nothing to copy
            info["supervisor_mode"] = self.mode
            info["overridden"] = decision.overridden
            info["switches"] = decision.switches
            info["switch_count"] = self.switch_count
            info["dwell_time"] = self.dwell_time
        info["nominal_action"] = decision.nominal
        applied = decision.applied
        info["applied_action"] = applied.copy() if applied is decision.nominal else applied
        info["certified"] = decision.certified
        info["fallback"] = decision.fallback
        return info

    def penalise(self, reward: Any, overridden: Any) -> Any:
        """The reward less ``override_penalty`` on overridden steps."""
        penalty = self.settings.override_penalty
        if not penalty:
            return reward
        return reward - penalty * overridden


def _copy(value: Any) -> Any:
    return value.copy() if isinstance(value, np.ndarray) else value
