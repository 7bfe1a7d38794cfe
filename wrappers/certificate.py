r"""The step certificate: an action is applied only if the whole step under it is safe for every
disturbance within the declared bound, and ends where a certified action will exist again.

This module is the unicycle-specific half of the sound shield (design note
``shield-soundness.md``); :mod:`wrappers.shield` asks it, at every step, whether a candidate
action may be applied, and for the fallback action when neither the nominal policy's nor the safe
controller's may.

Setting
-------
State :math:`s = (p, θ)`, inputs :math:`(v, ω)` held over the step :math:`dt`, disturbance
:math:`|d_v| \le D_v`, :math:`|d_ω| \le D_ω` (:class:`DisturbanceBound`), obstacles
:math:`(c_k, ρ_k)`. For each obstacle, :math:`φ_k(s) \in [0, π/2]` is the angle between the
heading *axis* (the robot drives forwards or backwards) and the outward normal
:math:`n_k = (p - c_k)/|p - c_k|`.

The certificate
---------------
An action with inputs :math:`(v, ω)` is **certified** at :math:`s` when both hold:

(C1) *the path*: :func:`multigoal_env.reach.robust_path_clearance` :math:`\ge 0`: the exact
     minimum over the step's arc of :math:`|p(t) - c_k| - ρ_k`, less the tube radius
     :math:`r = D_v dt + |v| D_ω dt^2/2` that the disturbance can move the path by;
(C2) *recoverability*: with the nominal end state :math:`s^+ = (p^+, θ^+)`, for every obstacle,

     .. math::

         |p^+ - c_k| - ρ_k - r \;\ge\; M_k(\bar φ_k), \qquad
         \bar φ_k = \min\Bigl(\tfrac{π}{2},\; φ_k(s^+) + D_ω dt +
                    \arcsin\tfrac{r}{|p^+ - c_k| - r}\Bigr),

     an upper bound of :math:`φ_k` over every end state the disturbance allows (the heading
     moves by at most :math:`D_ω dt`, the normal by at most the angle the tube subtends).

The recovery margin is linear in the heading error,

.. math::

    M_k(φ) = M_0 + \frac{D_v}{Ω_k}\, φ, \qquad
    M_0 = D_v dt + (V_f + D_v) D_ω dt^2/2, \qquad
    Ω_k = ω_{\max} - D_ω - \arcsin\bigl(\min(1, D_v dt/ρ_k)\bigr)/dt,

with the fallback's retreat speed :math:`V_f = v_{\max}`. Without
speed disturbance (:math:`D_v = 0`) :math:`M \equiv 0` and (C2) is implied by (C1).

The fallback, and why a certified action always exists
------------------------------------------------------
The fallback :math:`F` retreats from the obstacle :math:`k^*` of least slack
:math:`|p - c_k| - ρ_k - M_k(φ_k)`: it turns the heading axis towards :math:`n_{k^*}` as fast as
it can without overshooting, :math:`ω = \operatorname{clip}(-e/dt, \pm ω_{\max})` (:math:`e` the
signed axis error), and drives along it, away from the obstacle, at :math:`V_f` once
:math:`φ \le φ_d` (:data:`DRIVE_ANGLE`); before that it stands (:math:`v = 0`). With
:math:`V(s) = |p - c| - ρ - M(φ)` for that obstacle:

* *turning* (:math:`φ > φ_d`, :math:`v = 0`): the robot moves by at most :math:`D_v dt`, so the
  clearance falls by at most :math:`D_v dt`. While the turn is saturated (:math:`φ \ge ω_{\max}
  dt`, the fallback turning at :math:`ω_{\max}`) the axis error falls by at least :math:`Ω dt`
  (the turn, less the disturbance, less the normal's rotation over a move of :math:`D_v dt`), so
  :math:`M` falls by at least :math:`D_v dt`: :math:`V` does not decrease. The path stays within
  :math:`D_v dt` of :math:`p`, and :math:`M \ge M_0 \ge D_v dt`: (C1) holds. *Not* so once the
  turn ends within the step (:math:`φ < ω_{\max} dt`: the fallback does not overshoot): the
  error then falls only to the disturbance's :math:`D_ω dt` and the normal's rotation, :math:`M`
  by :math:`D_v/Ω` times what is left of :math:`φ`, which can be less than the :math:`D_v dt`
  the disturbance takes from the clearance; on the edge :math:`V = 0` the fallback and standing
  still can then both fail (C2) (a red-team search found it at ``dt = 0.05``, :math:`D = 0.5`,
  :math:`φ = 0.6`: slacks -0.0098 and -0.0271 m), and the argument needs another action there.
* *driving* (:math:`φ \le φ_d`): the speed :math:`V_f + d_v \ge v_{\max} - D_v > 0` has a fixed
  sign, and the direction of motion is within :math:`φ_d + D_ω dt` plus the normal's rotation of
  :math:`n`, so the distance to :math:`c` grows along the whole step; (C1) holds since
  :math:`M_0 \ge r`. (C2) then holds when the clearance gained over the step,
  :math:`\ge (V_f - D_v)\,dt \cos(φ_d + D_ω dt + \text{rotation})`, outweighs the growth of
  :math:`M` by the slope times the heading error the step can leave: true when the step is short
  against the obstacle (small :math:`dt` or :math:`D`), *not* proven in general.

Where the fallback's step is not certified, the shield tries standing still, then every action of
:data:`SEARCH_ACTIONS` for the one of largest slack, then, if none of those is certified, every
action of the finer :data:`REFINED_ACTIONS`; if none is certified it applies the one of largest
slack and reports ``info["certified"] = False``.

What is checked at construction
-------------------------------
Since the argument above does not cover every state, the shields check, at construction (and at a
reset that draws a safety distance outside the range checked so far), that a certified action
exists where the argument needs one: :meth:`StepCertificate.check_recoverable` evaluates the
fallback, standing still and :data:`SEARCH_ACTIONS` (not the finer :data:`REFINED_ACTIONS`
the shield goes on to: a sufficient test) at the states of the edge of the recoverable set,
:math:`|p - c| - ρ = M(φ)`, and a few tube radii beyond it, at 181 headings from the outward
normal to the inward direction, for the least and the largest safety distance of the layout (or
of the range a scenario source declares). The certificate depends on the state only through the
distance to the obstacle and the heading from its normal, so these few hundred states
stand for every state on that edge; between the sampled headings, and between the two safety
distances, the verdict is assumed (in every sweep at ``dt <= 0.2`` it changed monotonically
with :math:`ρ`; at ``dt >= 0.5`` large safety distances can fail where small pass, hence both
ends). Where some state has no certified action the shield refuses the bound with a
``ValueError`` that names it, the state, and about the largest multiple of it that passes:
``dt = 1``, :math:`D = (1.9, 1.9)` on the paper scenario (where a red-team run had the fallback
step into the disk 0.025 m deep) passes only at about 0.32 of it; ``dt = 0.05``,
:math:`D = (1, 15)` at about 0.72. Every bound the tests and benchmarks declare (up to 1 at
``dt`` up to 0.2, on obstacles of ρ from 0.2 to 0.5 m) passes; smaller obstacles fail sooner (at
``dt = 0.05`` under :math:`D = 0.75`, ρ = 0.05 m does, just above
:meth:`StepCertificate.smallest_safety_distance`). This is a sampled check of one obstacle, not a
proof.

At :math:`D_v = 0`, :math:`M \equiv 0`, and standing still is certified in every safe state (a
stopped unicycle stays put): the shield then always has a certified action, and every applied step
is certified, for any layout and any ``dt``.

The argument needs :math:`Ω_k > 0` for every obstacle: a safety distance above
:meth:`StepCertificate.smallest_safety_distance`. The shields refuse, at construction (and at a
reset that draws a new layout), a layout or a scenario source below it, with a ``ValueError`` that
names the bound and the limit.

Several obstacles: (C1) and (C2) are checked against every obstacle; the fallback retreats from
the binding one. With the release disks disjoint, a robot inside one release disk is outside all
the others, so at small :math:`D` the retreat only meets the binding obstacle's margin; a layout
whose safety disks are closer than twice the largest margin plus a step is not covered by the
argument above, nor by the check, which looks at one obstacle. In the mouth of such a gap the
retreat from the nearer obstacle can break the other's margin while standing still loses
:math:`D_v dt` to the nearer one; slow steps can still pass there, which the coarse
:data:`SEARCH_ACTIONS` miss and the fine :data:`REFINED_ACTIONS` find (on
:func:`benchmarks.attacks.wall_layout`, where a reversing policy under the worst case of 1.0 at
``dt = 0.05`` reached such states, every step is then certified: the attack grid's wall cells,
and ``tests/wrappers/test_certificate.py``). That is what was measured, not a proof: a gap narrow
enough has no certified action at all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from multigoal_env.dynamics import flow
from multigoal_env.mathops import ARRAY, SCALAR, Ops
from multigoal_env.reach import path_clearance, path_clearance_batch
from multigoal_env.validation import is_real, non_negative, positive

__all__ = [
    "DRIVE_ANGLE",
    "REFINED_ACTIONS",
    "SEARCH_ACTIONS",
    "DisturbanceBound",
    "StepCertificate",
    "resolve_bound",
    "rounding_allowance",
]

DRIVE_ANGLE = math.pi / 8
"""[rad] :math:`φ_d`: the fallback drives once its heading axis is this close to the normal."""

_TINY = 1e-12
_HALF_PI = 0.5 * math.pi

_LEVELS = (-1.0, -0.5, -0.25, 0.0, 0.25, 0.5, 1.0)
SEARCH_ACTIONS = np.array(
    [(a0, a1) for a0 in _LEVELS for a1 in (-1.0, -0.5, 0.0, 0.5, 1.0)], dtype=np.float32
)
"""The normalised actions the shield searches, for the one of largest certificate slack, in the
states where neither the safe controller's action, the fallback nor standing still is certified
(``info["certified"]`` tells whether the one found passes); :meth:`StepCertificate.check_recoverable`
asks the same of them."""

REFINED_ACTIONS = np.array(
    [(a0, a1) for a0 in np.linspace(-1.0, 1.0, 41) for a1 in np.linspace(-1.0, 1.0, 21)],
    dtype=np.float32,
)
"""The finer grid (speed in steps of 0.05, turn rate in steps of 0.1, normalised; it holds
:data:`SEARCH_ACTIONS`) the shield searches where none of :data:`SEARCH_ACTIONS` is certified.

Between two obstacles a certified action can need a speed the coarse levels miss: on a wall of
safety disks 0.25 m apart under ``WorstCaseDisturbance(1.0)`` at ``dt = 0.05``, a reversing
policy led the robot into the mouth of a gap (clearances 0.11 and 0.20 m, the heading along the
wall), where the fallback's full-speed retreat from the nearer obstacle breaks the other's margin,
standing still loses :math:`D_v dt` to the nearer one, and every coarse action failed; slow
forward steps (a third of full speed or less, turning at under half the full rate) there pass
with 1 to 2 cm of slack (``tests/wrappers/test_certificate.py``).
:meth:`StepCertificate.check_recoverable` asks only the coarse set, so that it accepts exactly the
bounds it accepted before the fine grid: a sufficient test (at ``dt = 0.5`` the fine grid has
certified actions at the state it names for :math:`D = (1, 1)`, which it still refuses; at such
periods the recovery margin outgrows the starts, and the refusal is the safer answer)."""

RECOVERY_HEADINGS = 181
"""Headings (from the outward normal, 0 to π) at which :meth:`StepCertificate.unrecoverable_state`
looks for a certified action."""

RECOVERY_DEPTHS = (0.0, 0.5, 1.0, 2.0)
"""Clearances beyond the edge of the recoverable set at which it looks, in tube radii
:math:`r(v_{\\max})`."""

_RECOVERY_SLACK = -1e-12
"""[m] The slack an action must have there to count as certified: on the edge itself the best
slack is exactly 0 without turn-rate disturbance (there :math:`M_0 = r`, and (C1) is tight at
the start of a step straight out), and it is only rounding of that 0 that this tolerates (the
states a certified step leads to lie at least the shield's threshold beyond the edge, where
the slack is that much larger); the bounds refused fall short by tenths of a metre."""

_RECOVERY: dict[tuple[float, ...], tuple[float, float] | None] = {}
"""What :meth:`StepCertificate.unrecoverable_state` found, by plant, bound and safety distance."""

ROUNDING_ULPS = 64.0
"""How many units in the last place of the arena's coordinates :func:`rounding_allowance` allows."""


def rounding_allowance(centers: np.ndarray, rho: np.ndarray, step: float = 0.0) -> np.ndarray:
    r"""[m] Per layout, what the slack of a certified step must exceed for the environment's own
    arithmetic, in absolute coordinates, to count it outside every safety disk.

    The environment moves the robot in absolute coordinates, where a position :math:`p` rounds by
    up to an ulp of :math:`|p|` (:math:`2.2\cdot 10^{-16}|p|`); the certificate's exact slack is
    computed apart from it. Near the origin both agree to picometres, but an arena at
    :math:`10^5` m rounds positions by :math:`1.5\cdot 10^{-11}` m: a step certified with a
    slack of :math:`10^{-12}` was then counted as a violation, :math:`2\cdot 10^{-12}` m deep
    (a red-team search found 136 of 2,614 such steps at :math:`10^5` m, up to
    :math:`6\cdot 10^{-10}` m deep at :math:`10^7` m). The slack can be small only where the
    step passes near a safety disk, where :math:`|p| \le |c_k|_1 + ρ_k` plus a step, and the
    step's own increment rounds by an ulp of its length, so the allowance is
    :data:`ROUNDING_ULPS` ulps of :math:`\max_k (|c_k|_1 + ρ_k) + 2\,\text{step} + 1` m: about
    :math:`2\cdot 10^{-14}` m on the paper scenario, :math:`1.4\cdot 10^{-9}` m at
    :math:`10^5` m. (A red-team run with 1e5 m steps, ``max_speed = 2e6`` at ``dt = 0.05``,
    had 51 of 2,558 certified steps counted as violations without the step's term.)

    :param centers: ``(n, m, 2)`` obstacle centres (padding slots, with ``ρ = 0``, are left out).
    :param rho: ``(n, m)`` safety distances.
    :param step: the longest step [m]: :math:`(v_{\max} + D_v)\,dt`.
    """
    size = np.abs(centers[..., 0]) + np.abs(centers[..., 1]) + rho
    scale = np.max(np.where(rho > 0.0, size, 0.0), axis=-1, initial=0.0) + 2.0 * step + 1.0
    return ROUNDING_ULPS * np.finfo(np.float64).eps * scale


@dataclass(frozen=True)
class DisturbanceBound:
    """The declared disturbance bound :math:`D = (D_v, D_ω)` of Theorem 1.

    :param speed: :math:`D_v`, the bound of :math:`|d_v|` [m/s].
    :param turn_rate: :math:`D_ω`, the bound of :math:`|d_ω|` [rad/s].
    """

    speed: float = 0.0
    turn_rate: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "speed", non_negative("disturbance_bound.speed", self.speed))
        object.__setattr__(self, "turn_rate", non_negative("disturbance_bound.turn_rate", self.turn_rate))

    @property
    def zero(self) -> bool:
        return self.speed == 0.0 and self.turn_rate == 0.0


def resolve_bound(disturbance_bound: Any, env_disturbance: Any) -> DisturbanceBound:
    """The bound a shield declares: ``"env"``, ``0``, ``(D_v, D_ω)`` or a :class:`DisturbanceBound`.

    :param disturbance_bound: ``"env"`` takes the bound of the environment's own disturbance
        model (``(speed, turn_rate)``; zero when it has none); ``0`` is the nominal model; a pair
        declares it explicitly.
    :param env_disturbance: the environment's disturbance model, or None.
    """
    if isinstance(disturbance_bound, DisturbanceBound):
        return disturbance_bound
    if isinstance(disturbance_bound, str):
        if disturbance_bound != "env":
            raise ValueError(
                f'Expected `disturbance_bound` to be "env", 0 or a pair (D_v, D_ω), actually: '
                f"{disturbance_bound!r}"
            )
        if env_disturbance is None:
            return DisturbanceBound()
        return DisturbanceBound(speed=env_disturbance.speed, turn_rate=env_disturbance.turn_rate)
    if is_real(disturbance_bound) and disturbance_bound == 0:
        return DisturbanceBound()
    if isinstance(disturbance_bound, (tuple, list)) and len(disturbance_bound) == 2:
        speed, turn_rate = disturbance_bound
        return DisturbanceBound(speed=speed, turn_rate=turn_rate)
    raise ValueError(
        f'Expected `disturbance_bound` to be "env", 0 or a pair (D_v, D_ω), actually: {disturbance_bound!r}'
    )


def _minimum(ops: Ops, a: Any, b: Any) -> Any:
    return ops.where(a < b, a, b)


def _asin_clipped(ops: Ops, x: Any) -> Any:
    """:math:`\\arcsin(\\min(1, x))` for ``x >= 0``, through atan2 (the primitives have no asin)."""
    x = _minimum(ops, x, 1.0)
    return ops.atan2(x, ops.sqrt(ops.maximum(1.0 - x * x, 0.0)))


def _axis_error(ops: Ops, x: Any, y: Any, theta: Any, cx: Any, cy: Any) -> tuple[Any, Any, Any]:
    """The signed error ``e`` of the heading axis from the outward normal, in ``[-π/2, π/2]``,
    whether the axis points forwards (drive with ``v > 0``), and the distance ``|p - c|``."""
    dx, dy = x - cx, y - cy
    distance = ops.hypot(dx, dy)
    error = ops.wrap(theta - ops.atan2(dy, dx))
    forward = abs(error) <= _HALF_PI
    axis = ops.where(forward, error, ops.wrap(error + math.pi))
    return axis, forward, distance


class StepCertificate:
    """The certificate (C1)–(C2) and the fallback for one plant and one declared bound.

    :param dt: the control period [s].
    :param max_speed: :math:`v_{\\max}` [m/s].
    :param max_turn_rate: :math:`ω_{\\max}` [rad/s].
    :param bound: the declared disturbance bound.
    :raises ValueError: when the bound reaches the actuators' authority (:math:`D_v \\ge
        v_{\\max}` or :math:`D_ω \\ge ω_{\\max}`): no action can then be certified.
    """

    def __init__(self, *, dt: float, max_speed: float, max_turn_rate: float, bound: DisturbanceBound) -> None:
        self.dt = positive("dt", dt)
        self.max_speed = positive("max_speed", max_speed)
        self.max_turn_rate = positive("max_turn_rate", max_turn_rate)
        self.bound = bound
        if bound.speed >= self.max_speed:
            raise ValueError(
                f"Expected `disturbance_bound` speed D_v = {bound.speed:g} below the speed authority "
                f"max_speed = {self.max_speed:g} m/s: no action can be certified against it"
            )
        if bound.turn_rate >= self.max_turn_rate:
            raise ValueError(
                f"Expected `disturbance_bound` turn rate D_ω = {bound.turn_rate:g} below the turn "
                f"authority max_turn_rate = {self.max_turn_rate:g} rad/s: no action can be certified "
                "against it"
            )
        d_v, d_w = bound.speed, bound.turn_rate
        self.retreat_speed = self.max_speed
        """:math:`V_f` [m/s]: the fallback's speed once aligned."""
        self.base_margin = d_v * dt + (self.retreat_speed + d_v) * d_w * 0.5 * dt * dt
        """:math:`M_0` [m]."""
        self.robust = d_v > 0.0
        """Whether (C2) is needed: only a speed disturbance moves a robot that stands."""
        self.stop_is_safe = d_v == 0.0
        """Without speed disturbance a robot that stands (``v = 0``) stays put: standing is then
        certified in every safe state, whatever the turn rate."""
        self._turn_reach = d_w * 0.5 * self.dt * self.dt
        """:math:`D_ω\\,dt^2/2` [s], the tube radius per unit speed (:meth:`_reach`)."""
        self._speed_reach = d_v * self.dt
        """:math:`D_v\\,dt` [m], the tube radius at rest (:meth:`_reach`)."""
        self._lower_rate = self.dt + self._turn_reach
        """[s] The lower bound's loss per unit speed: the path's :math:`|v|\\,dt` and the tube's."""
        self._recoverable_range: tuple[float, float] | None = None
        """The safety distances :meth:`check_recoverable` has passed, ``(least, largest)``."""

    def __repr__(self) -> str:
        b = self.bound
        return f"StepCertificate(dt={self.dt:g}, D_v={b.speed:g}, D_ω={b.turn_rate:g})"

    # ------------------------------------------------------------------------------------------
    # Elementwise pieces

    def turn_authority(self, rho: Any) -> Any:
        """:math:`Ω_k` [rad/s] for safety distances ``rho``: the least turn towards the normal."""
        ops = SCALAR if not isinstance(rho, np.ndarray) else ARRAY
        dt, d_v = self.dt, self.bound.speed
        return (
            self.max_turn_rate
            - self.bound.turn_rate
            - _asin_clipped(ops, d_v * dt / ops.maximum(rho, _TINY)) / dt
        )

    def smallest_safety_distance(self) -> float:
        r"""The least safety distance the certificate covers [m]: :math:`Ω(ρ) > 0` exactly for
        :math:`ρ` above it.

        :math:`Ω = ω_{\max} - D_ω - \arcsin(\min(1, D_v dt/ρ))/dt` is the turn towards the
        normal that the fallback is sure of; with :math:`A = ω_{\max} - D_ω` it is positive for
        every :math:`ρ` when :math:`A\,dt > π/2`, and otherwise exactly when
        :math:`ρ > D_v\,dt / \sin(A\,dt)`. Below it the speed disturbance turns the normal as
        fast as the robot can turn, the recovery margin has no finite value, and no action can be
        certified anywhere near the obstacle: :meth:`check_safety_distances` refuses such a layout.
        0 without speed disturbance.
        """
        if not self.robust:
            return 0.0
        turn = (self.max_turn_rate - self.bound.turn_rate) * self.dt
        if turn > _HALF_PI:
            return 0.0
        return self.bound.speed * self.dt / math.sin(turn)

    def check_safety_distances(self, rho: Any, *, where: str) -> None:
        """``ValueError`` if a safety distance ``rho`` (0: a padding slot) is not above
        :meth:`smallest_safety_distance`.

        :param rho: safety distances, any shape [m].
        :param where: what holds them, for the message.
        """
        limit = self.smallest_safety_distance()
        rho = np.asarray(rho, dtype=np.float64)
        real = rho[rho > 0.0]
        if limit > 0.0 and real.size and real.min() <= limit:
            b = self.bound
            raise ValueError(
                f"Expected every safety distance of {where} above {limit:.4g} m, the least that "
                f"`disturbance_bound` (D_v = {b.speed:g} m/s, D_ω = {b.turn_rate:g} rad/s) leaves "
                f"certifiable at dt = {self.dt:g} s with max_turn_rate = {self.max_turn_rate:g} "
                f"rad/s, actually: rho = {real.min():g} m (below it the speed disturbance turns the "
                "obstacle's normal faster than the robot can turn away, and no action can be "
                "certified near it)"
            )
        self.check_recoverable(rho, where=where)

    def unrecoverable_state(self, rho: float) -> tuple[float, float] | None:
        """A state near an obstacle of safety distance ``rho`` from which no action of the check
        (the fallback, standing still, :data:`SEARCH_ACTIONS`) is certified, as
        ``(clearance [m], heading from the outward normal [rad])``; None if there is none.

        The states are those of the edge of the recoverable set, :math:`|p - c| - ρ = M(φ)`, and
        a few tube radii beyond it (:data:`RECOVERY_DEPTHS`), at :data:`RECOVERY_HEADINGS`
        headings from the outward normal round to the inward direction: every state a certified
        step can leave the robot in lies on or beyond that edge (by (C2)), and the certificate is
        invariant under rotations and translations, and under the reflection about the normal. A
        sampled check, cached (the module notes: *What is checked at construction*). None without
        speed disturbance, where standing still is certified everywhere.
        """
        if self.stop_is_safe:
            return None
        b = self.bound
        key = (self.dt, self.max_speed, self.max_turn_rate, b.speed, b.turn_rate, float(rho))
        if key not in _RECOVERY:
            _RECOVERY[key] = self._search_unrecoverable(float(rho))
        return _RECOVERY[key]

    def _search_unrecoverable(self, rho: float) -> tuple[float, float] | None:
        from multigoal_env.scenario import LayoutBatch

        heading = np.linspace(0.0, math.pi, RECOVERY_HEADINGS)
        axis = np.minimum(heading, math.pi - heading)
        reach = self._reach(self.max_speed)
        clearance = np.concatenate([self.margin(axis, rho) + k * reach for k in RECOVERY_DEPTHS])
        heading = np.tile(heading, len(RECOVERY_DEPTHS))
        n = len(heading)
        # The obstacle at the origin, the robot on the +x axis: the outward normal is +x.
        states = np.stack([rho + clearance, np.zeros(n), heading], axis=1)
        one = LayoutBatch(np.zeros((n, 2)), np.zeros((n, 1, 2)), np.full((n, 1), rho), np.full((n, 1), rho))
        v, omega = self.fallback_batch(states, one)
        inputs = [(v, omega), (np.zeros(n), np.zeros(n))]
        for a0, a1 in SEARCH_ACTIONS.astype(np.float64):
            inputs.append((np.full(n, a0 * self.max_speed), np.full(n, a1 * self.max_turn_rate)))
        k = len(inputs)
        tiled = LayoutBatch(
            np.zeros((k * n, 2)), np.zeros((k * n, 1, 2)), np.full((k * n, 1), rho), np.full((k * n, 1), rho)
        )
        speeds = np.concatenate([speed for speed, _ in inputs])
        turns = np.concatenate([turn for _, turn in inputs])
        slack = self.slack_batch(np.tile(states, (k, 1)), speeds, turns, tiled).reshape(k, n)
        lost = np.flatnonzero(~(slack.max(axis=0) >= _RECOVERY_SLACK))
        if not len(lost):
            return None
        first = int(lost[0])
        return float(clearance[first]), float(heading[first])

    def check_recoverable(self, rho: Any, *, where: str) -> None:
        """``ValueError`` if, near an obstacle of one of the safety distances ``rho`` (0: a padding
        slot), some state that a certified step can lead to has no certified action
        (:meth:`unrecoverable_state`): the declared bound is then beyond what the actuators can
        recover from at this ``dt``, and the shield could not always apply a certified step.

        The least and the largest safety distance are checked, once each (the range passed so far
        is kept: a layout within it is not checked again); the error names the bound, the state,
        and about the largest multiple of the bound that passes there. Nothing to check without
        speed disturbance.

        :param rho: safety distances, any shape [m].
        :param where: what holds them, for the message.
        """
        if self.stop_is_safe:
            return
        rho = np.asarray(rho, dtype=np.float64)
        real = rho[rho > 0.0]
        if not real.size:
            return
        passed = self._recoverable_range
        for value in (float(real.min()), float(real.max())):
            if passed is not None and passed[0] <= value <= passed[1]:
                continue
            state = self.unrecoverable_state(value)
            if state is not None:
                raise ValueError(self._unrecoverable_message(value, state, where))
            passed = (value, value) if passed is None else (min(passed[0], value), max(passed[1], value))
        self._recoverable_range = passed

    def _unrecoverable_message(self, rho: float, state: tuple[float, float], where: str) -> str:
        b = self.bound
        low, high = 0.0, 1.0  # about the largest multiple of the bound that passes, by bisection
        for _ in range(10):
            scale = 0.5 * (low + high)
            scaled = StepCertificate(
                dt=self.dt,
                max_speed=self.max_speed,
                max_turn_rate=self.max_turn_rate,
                bound=DisturbanceBound(speed=b.speed * scale, turn_rate=b.turn_rate * scale),
            )
            ok = scaled.smallest_safety_distance() < rho and scaled.unrecoverable_state(rho) is None
            low, high = (scale, high) if ok else (low, scale)
        clearance, heading = state
        return (
            'Expected a disturbance bound (`disturbance_bound`; under the default "env", the '
            f"env's disturbance model's) the actuators can recover from at dt = {self.dt:g} s "
            f"(max_speed = {self.max_speed:g} m/s, max_turn_rate = {self.max_turn_rate:g} rad/s), "
            f"actually: D_v = {b.speed:g} m/s, D_ω = {b.turn_rate:g} rad/s. Near an obstacle of "
            f"{where} with safety distance rho = {rho:g} m, at clearance {clearance:.4g} m with "
            f"the heading {heading:.3g} rad from its outward normal (a state a certified step can "
            "lead to), none of the fallback, standing still and the coarse search grid is certified. "
            f"About the largest multiple of this bound that passes there: {low:.3g} "
            f"(D_v = {b.speed * low:.3g} m/s, D_ω = {b.turn_rate * low:.3g} rad/s); lower the "
            "bound, or dt"
        )

    def margin(self, phi: Any, rho: Any) -> Any:
        """:math:`M_k(φ)` [m]."""
        if not self.robust:
            return 0.0 * phi
        # Ω ≤ 0 (a safety distance too small for the turn authority at this dt): no finite margin.
        authority = self.turn_authority(rho)
        authority = authority * (authority > 0.0) + 1e-12
        return self.base_margin + self.bound.speed / authority * phi

    def _end_slack(
        self, ops: Ops, x1: Any, y1: Any, theta1: Any, reach: Any, cx: Any, cy: Any, rho: Any
    ) -> Any:
        """(C2) for one obstacle: ``|p⁺ - c| - ρ - r - M(φ̄)``, elementwise."""
        axis, _, distance = _axis_error(ops, x1, y1, theta1, cx, cy)
        subtended = _asin_clipped(ops, reach / ops.maximum(distance - reach, _TINY))
        phi = _minimum(ops, abs(axis) + self.bound.turn_rate * self.dt + subtended, _HALF_PI)
        return distance - rho - reach - self.margin(phi, rho)

    def slack_lower_bound(self, clearance: Any, v: Any, smallest_rho: Any) -> Any:
        """A lower bound of :meth:`slack` from the current clearance alone, elementwise.

        The step's path stays within :math:`|v|\\,dt` of the start and the disturbance moves it by
        at most the tube radius :math:`r`, so the path and end clearances are at least
        ``clearance - |v| dt - r``; the end margin is at most :math:`M(π/2)` of the smallest
        obstacle. When this bound passes, the certificate passes; the shield then skips the
        exact arc.

        :param clearance: the current clearance ``min_k |p - c_k| - ρ_k`` [m].
        :param v: the step's forward speed [m/s].
        :param smallest_rho: the smallest safety distance of the layout [m] (``inf`` without
            obstacles).
        """
        bound = clearance - (abs(v) * self._lower_rate + self._speed_reach)
        if self.robust:
            bound = bound - self.margin(_HALF_PI, smallest_rho)
        return bound

    def release_allowance(self, smallest_rho: Any) -> Any:
        r"""How far beyond the release circle the shield hands control back [m], elementwise.

        Under a declared bound the certificate rejects a step that ends closer than
        :math:`r + M(\bar φ)` to a safety disk, which may reach past the release circle
        :math:`R`: a robot handed back on it would be taken over again at once, and each such
        activation would move it a hair outwards (a livelock, measured under a constant bias).
        The shield therefore grows every obstacle (its ρ and R alike) by
        :math:`r(v_{\max}) + M(π/2)` of the smallest safety distance, for its safe controller
        and its release test, so that the hysteresis band lies beyond the certificate's reach
        as it does in the nominal model (where the allowance is 0).

        :param smallest_rho: the smallest safety distance of the layout [m].
        """
        return self._reach(self.max_speed) + self.margin(_HALF_PI, smallest_rho)

    @property
    def clearing_margin(self) -> float:
        r"""[m] How far from a safety disk a certified step's end must at least stay, at full
        speed: the tube :math:`r(v_{\max})` and the recovery margin :math:`M_0` (0 without a
        declared bound; the tube alone without a speed bound, where (C2) is not needed). The
        shield's default avoider makes the way from a far B to the goal clear the release disk by
        this much more (``ObstacleAvoider(clearing_margin=...)``)."""
        return self._reach(self.max_speed) + (self.base_margin if self.robust else 0.0)

    def _reach(self, v: Any) -> Any:
        """The tube radius :math:`r(v) = D_v\\,dt + |v|\\,D_ω\\,dt^2/2` [m], elementwise."""
        return self._speed_reach + abs(v) * self._turn_reach

    # ------------------------------------------------------------------------------------------
    # One robot, plain floats

    def slack(self, state: Any, v: float, omega: float, rows: Any, end: Any = None) -> float:
        """The certificate's slack [m] for inputs ``(v, ω)`` at ``state``: certified iff ``>= 0``.

        :param state: ``(x, y, θ)``.
        :param v: forward speed [m/s].
        :param omega: turn rate [rad/s].
        :param rows: the obstacles ``(ξ, ψ, ρ, R)`` (``Scenario.rows``).
        :param end: the nominal end state, if already computed.
        """
        x, y, theta = float(state[0]), float(state[1]), float(state[2])
        reach = self._reach(v)
        slack = path_clearance(x, y, theta, v, omega, self.dt, rows) - reach
        if self.robust and rows:
            if end is None:
                end = flow(x, y, theta, v, omega, self.dt)
            x1, y1, theta1 = end
            for cx, cy, rho, _ in rows:
                value = self._end_slack(SCALAR, x1, y1, theta1, reach, cx, cy, rho)
                if value < slack:
                    slack = value
        return slack

    def fallback(self, state: Any, rows: Any) -> tuple[float, float]:
        """The fallback inputs ``(v, ω)`` at ``state``: retreat from the binding obstacle."""
        x, y, theta = float(state[0]), float(state[1]), float(state[2])
        best = None
        for cx, cy, rho, _ in rows:
            axis, forward, distance = _axis_error(SCALAR, x, y, theta, cx, cy)
            value = distance - rho - self.margin(abs(axis), rho)
            if best is None or value < best[0]:
                best = (value, axis, forward)
        if best is None:
            return 0.0, 0.0
        _, axis, forward = best
        return self._retreat(SCALAR, axis, forward)

    def _retreat(self, ops: Ops, axis: Any, forward: Any) -> tuple[Any, Any]:
        omega = ops.clip(-axis / self.dt, -self.max_turn_rate, self.max_turn_rate)
        speed = ops.where(forward, self.retreat_speed, -self.retreat_speed)
        return ops.where(abs(axis) <= DRIVE_ANGLE, speed, 0.0), omega

    # ------------------------------------------------------------------------------------------
    # A batch of robots, arrays

    def slack_batch(
        self,
        states: np.ndarray,
        v: np.ndarray,
        omega: np.ndarray,
        layouts: Any,
        end: np.ndarray | None = None,
    ) -> np.ndarray:
        """:meth:`slack` for ``n`` robots with padded layouts (padding slots have ``ρ = 0``).

        :param end: the nominal end states ``(n, 3)``, if already predicted.
        """
        x, y, theta = states[:, 0], states[:, 1], states[:, 2]
        centers, rho = layouts.centers, layouts.safety_distances
        reach = self._reach(v)
        slack = path_clearance_batch(x, y, theta, v, omega, self.dt, centers, rho, check=False) - reach
        if self.robust and rho.shape[1]:
            if end is None:
                x1, y1, theta1 = flow(x, y, theta, v, omega, self.dt)
            else:
                x1, y1, theta1 = end[:, 0], end[:, 1], end[:, 2]
            for j in range(rho.shape[1]):
                value = self._end_slack(
                    ARRAY, x1, y1, theta1, reach, centers[:, j, 0], centers[:, j, 1], rho[:, j]
                )
                np.minimum(slack, np.where(rho[:, j] > 0.0, value, np.inf), out=slack)
        return slack

    def fallback_batch(self, states: np.ndarray, layouts: Any) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`fallback` for ``n`` robots."""
        x, y, theta = states[:, 0], states[:, 1], states[:, 2]
        centers, rho = layouts.centers, layouts.safety_distances
        n, m = rho.shape
        if m == 0:
            return np.zeros(n), np.zeros(n)
        best = np.full(n, np.inf)
        best_axis = np.zeros(n)
        best_forward = np.ones(n, dtype=bool)
        for j in range(m):
            axis, forward, distance = _axis_error(ARRAY, x, y, theta, centers[:, j, 0], centers[:, j, 1])
            value = np.where(
                rho[:, j] > 0.0, distance - rho[:, j] - self.margin(np.abs(axis), rho[:, j]), np.inf
            )
            better = value < best
            best = np.where(better, value, best)
            best_axis = np.where(better, axis, best_axis)
            best_forward = np.where(better, forward, best_forward)
        return self._retreat(ARRAY, best_axis, best_forward)
