r"""The exact geometry of one zero-order-hold step: the path's distance to an obstacle centre,
and the tube that a bounded disturbance can push the path into.

A shield that only checks where a step *ends* misses a step whose path enters a safety disk and
leaves it again (design note ``shield-soundness.md``, section 1). This module gives the minimum
over the *whole* step of the distance to each obstacle centre, in closed form, and a rigorous
bound on how far a bounded input disturbance can move the path (section 2); together they give a
certificate for one step.

Notation (the paper's, Section IV-A): position :math:`p = (x, y)`, heading :math:`θ`, inputs
:math:`v = u_1`, :math:`ω = u_2` held over :math:`[0, dt]`, obstacle centres
:math:`c_i = (ξ_i, ψ_i)` with safety distances :math:`ρ_i`;
:math:`h(α) = (\cos α, \sin α)`, :math:`n(α) = (-\sin α, \cos α)`. Without disturbance the path is

.. math::

    p(t) = p + v\,t\,\operatorname{sinc}(ωt/2)\, h(θ + ωt/2), \qquad t \in [0, dt]

(:func:`multigoal_env.dynamics.flow`): an arc of radius :math:`|v/ω|` about
:math:`p + (v/ω)\, n(θ)`, swept by :math:`ω\,dt` (possibly more than a turn), a segment when
:math:`ω = 0`, traversed backwards when :math:`v < 0`, a single point when :math:`v = 0`.

Minimum distance to a centre (exact)
------------------------------------
*Canonical frame.* Write :math:`d = c - p` in the robot's frame, :math:`a = d·h(θ)`,
:math:`b = d·n(θ)`. Driving backwards is driving forwards with the heading reversed, and a right
turn is a left turn seen in a mirror, so with :math:`σ_v = \operatorname{sign} v`,
:math:`σ_ω = \operatorname{sign} ω` (both +1 at 0) the substitution :math:`a ← σ_v a`,
:math:`b ← σ_v σ_ω b`, :math:`V = |v|\,dt`, :math:`Φ = |ω|\,dt` leaves every distance unchanged
and puts the path in a standard position: it starts at the origin heading along +x, has length
:math:`V`, turns left by :math:`Φ`, lies on the circle of radius :math:`R = V/Φ` about
:math:`o = (0, R)`, and ends at :math:`P_1 = V \operatorname{sinc}(Φ/2)\,(\cos\frac{Φ}{2}, \sin\frac{Φ}{2})`.

*Candidates.* :math:`|p(t) - c|` is smooth in :math:`t`, so its minimum over :math:`[0, dt]` is at
an end (:math:`|d|` or :math:`|c - P_1|`) or at an interior point where the path is tangent to a
circle about :math:`c`: on the arc's circle, that is the point nearest to :math:`c`,
:math:`q^* = o + R\,(c - o)/|c - o|` (the farthest point is a local maximum), whose distance is
:math:`g = \bigl||c - o| - R\bigr|`.

*The circle distance without cancellation.* With :math:`Y = Φa`, :math:`X = V - Φb` we have
:math:`Φ(c - o) = (Y, -X)`, and with :math:`H = |(Y, X)| = Φ|c - o|`, :math:`H^2 - V^2 =
Φ^2|d|^2 - 2ΦVb`, so

.. math::

    g = \frac{|H - V|}{Φ} = \frac{\bigl|Φ|d|^2 - 2Vb\bigr|}{H + V} .

The textbook form :math:`\bigl||c - o| - R\bigr|` subtracts two numbers of size :math:`R = v/ω`,
which is unbounded as :math:`ω → 0`; this one has no such subtraction. Its numerator's rounding
error is a few ulps of :math:`Φ|d|^2 + 2V|b|`, and :math:`Φ|d| ≤ H + V` (triangle inequality),
:math:`|b| ≤ |d|`, so ``g`` is accurate to a few ulps of :math:`|d|` *absolutely*, for every
:math:`ω`, including the limit :math:`ω = 0`, where it is :math:`|b|`, the distance to the line.

*Is* :math:`q^*` *on the arc?* If :math:`Φ ≥ 2π`, yes. Otherwise the arc is exactly the part of its
circle on the right of the directed chord :math:`P_0 → P_1`, whose direction is
:math:`u = (\cos\frac{Φ}{2}, \sin\frac{Φ}{2})`. So :math:`q^*` is on the arc iff
:math:`u × (q^* - P_0) ≤ 0`, which is (after multiplying by :math:`H/R > 0`)

.. math::

    \cos\tfrac{Φ}{2}\,(H - X) - \sin\tfrac{Φ}{2}\, Y ≤ 0 .

When :math:`X > 0`, substitute :math:`H - X = Y^2/(H + X)` and divide by
:math:`Φ^2 / (2(H + X)) > 0`:

.. math::

    a \,\bigl(2 \cos\tfrac{Φ}{2}\, a - \operatorname{sinc}\tfrac{Φ}{2}\,(H + X)\bigr) ≤ 0,

which at :math:`Φ = 0` reads :math:`0 ≤ a ≤ V`: the foot of the perpendicular lies on the segment.
When :math:`X ≤ 0` the first form has no cancellation (:math:`H - X` is a sum of non-negative
terms), and :math:`X ≤ 0` forces :math:`Φ > 0` whenever :math:`V > 0`. Both forms are the same
condition times a positive factor; every expression is continuous through :math:`ω = 0`, so there
is no threshold on :math:`ω` and no series. If :math:`V = 0` the robot turns on the spot, the path
is the point :math:`p`, and the distance is :math:`|d|`. Hence, exactly,

.. math::

    D(c) = \min_{t \in [0, dt]} |p(t) - c|
         = \min\bigl(|d|,\ |c - P_1|,\ g \text{ if } V > 0 \text{ and } q^* \text{ is on the arc}\bigr).

A misjudged membership near the arc's end (rounding) costs only second order, since ``g`` and the
end's distance agree to first order there. In floating point the result is within a few ulps of
:math:`\max(|c - p|, |v|\,dt)` of the true minimum; it is finite whenever :math:`|c - p|`, :math:`|v|\,dt` and
:math:`|ω|\,dt` stay below about 1e100 (every intermediate is at most a product of three of them;
``np.hypot``, which would lift this, is seven times slower than ``sqrt`` on arrays). Inputs with
:math:`|v|\,dt` or :math:`|ω|\,dt` subnormal (below 2.2e-308) stay finite but lose relative accuracy.

Disturbance tube (a bound)
--------------------------
*Claim.* Let :math:`d_v(t)`, :math:`d_ω(t)` be any measurable disturbances with
:math:`|d_v| ≤ D_v`, :math:`|d_ω| ≤ D_ω` (constant over the step, as the environment draws them,
or not), and :math:`p_d, θ_d` the disturbed solution from the same state. For every
:math:`t \in [0, dt]`,

.. math::

    |θ_d(t) - θ_n(t)| ≤ D_ω t, \qquad
    |p_d(t) - p_n(t)| ≤ r := \min\bigl(D_v\,dt + |v|\,D_ω\,dt^2/2,\ (2|v| + D_v)\,dt\bigr).

*Proof.* :math:`θ_d(s) - θ_n(s) = \int_0^s d_ω` has modulus at most :math:`D_ω s` (equality for a
constant corner disturbance). Then

.. math::

    p_d(t) - p_n(t) = \int_0^t \bigl[(v + d_v)\, h(θ_d(s)) - v\, h(θ_n(s))\bigr] ds
                    = \int_0^t d_v\, h(θ_d)\, ds + v \int_0^t \bigl[h(θ_d) - h(θ_n)\bigr] ds,

and :math:`|h(α) - h(β)| = 2|\sin\frac{α - β}{2}| ≤ |α - β|`, so the modulus is at most
:math:`D_v t + |v| D_ω t^2/2`. Independently, :math:`|p_d(t) - p| ≤ (|v| + D_v)t` and
:math:`|p_n(t) - p| ≤ |v| t`. Both bounds increase with :math:`t`; their values at :math:`dt`
bound every :math:`t ≤ dt`. The bound does not depend on :math:`ω` or :math:`θ`. ∎

The design note's :math:`D_v dt + (|v| + D_v) D_ω dt^2/2` splits the integrand the other way,
:math:`(v + d_v)(h(θ_d) - h(θ_n)) + d_v h(θ_n)`; it is also valid, and larger than ours by
:math:`D_v D_ω dt^2/2`. For small :math:`D_ω\,dt` the two terms of ours point along and across
the heading, so a corner of the disturbance box realises at least about :math:`r/\sqrt 2`: the
bound is tight within a factor :math:`\sqrt 2` there.

Certificate
-----------
For every :math:`t` and every obstacle, :math:`|p_d(t) - c_i| ≥ |p_n(t) - c_i| - r ≥ D(c_i) - r`.
Hence, if the robust clearance :math:`\min_i (D(c_i) - ρ_i) - r` is :math:`≥ 0`, no admissible
disturbance makes the step's path enter (the open interior of) any safety disk, at any instant of
the step. It certifies one step only: whether the next step can still be certified is the
recoverability question of the design note's section 3. What is exact: :func:`arc_min_distance`
and :func:`path_clearance` (up to rounding). What is a bound: :func:`disturbance_reach`, and so
:func:`robust_path_clearance` is a lower bound on the worst-case clearance. The value is computed
in floating point: a certificate that must hold despite rounding should ask for a margin of a
few ulps of the arena's size (1e-9 m is ample).

Padding
-------
The batched functions take the padded layout arrays of :class:`multigoal_env.scenario.LayoutBatch`.
A slot with :math:`ρ = 0` is padding (the rule of :meth:`LayoutBatch.scenario`; a real obstacle has
:math:`ρ > 0`) and contributes :math:`+∞`, so a robot without obstacles has clearance
:math:`+∞`, as in the one-robot functions.

What the tests check (``tests/multigoal_env/test_reach.py``): the closed form against dense
sampling of :func:`~multigoal_env.dynamics.flow` (never above any sample, below the sampled
minimum by at most the sampling resolution), hand-computed point-segment distances, arcs through
a centre, more than one turn, ``v < 0``, ``ω`` of 0 and 1e-12 (against the second-order expansion,
where the textbook form loses six digits); the tube bound at the corners of the disturbance box,
at interior points and for disturbances switching within the step, and that it is within a factor
2 of the worst sampled deviation; that a non-negative robust clearance keeps every sampled
disturbed path point out of every disk; batched equal to scalar, padding inert, no obstacles
giving ``inf``, finiteness; and the validation messages.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from multigoal_env.mathops import ARRAY, SCALAR, TWO_PI, Ops, ops_for
from multigoal_env.validation import non_negative, positive

__all__ = [
    "arc_min_distance",
    "disturbance_reach",
    "path_clearance",
    "path_clearance_batch",
    "robust_path_clearance",
    "robust_path_clearance_batch",
]

Rows = tuple[tuple[float, float, float, float], ...]

STANDING = 1e-150
"""A step shorter than this [m] stands: its path is its start. Below about 1e-154 m the squares
in the circle's closed form are subnormal and lose their precision (a robot at 7.6e-157 m/s was
put 1.8e-10 m closer to a centre 1 m away than it is)."""


# --- the elementwise kernels (no validation; one body for floats and arrays) -------------------


def _step_terms(ops: Ops, theta: Any, v: Any, omega: Any, dt: float) -> tuple:
    """What the distance to any centre needs from one robot's step, computed once per robot."""
    cos_theta, sin_theta = ops.cos_sin(theta)
    sign_v = ops.where(v < 0.0, -1.0, 1.0)
    sign_lateral = sign_v * ops.where(omega < 0.0, -1.0, 1.0)
    length = abs(v) * dt  # V
    turn = abs(omega) * dt  # Φ
    cos_half, sin_half, sinc_half = ops.cos_sin_sinc(0.5 * turn)
    chord = length * sinc_half
    moving = length > STANDING
    # A standing robot never uses the interior candidate; adding 1 to its denominator there keeps
    # the (discarded) quotient free of 0/0.
    denominator_pad = (length <= STANDING) * 1.0
    return (
        cos_theta * sign_v,
        sin_theta * sign_v,
        cos_theta * sign_lateral,
        sin_theta * sign_lateral,
        length,
        turn,
        cos_half,
        sin_half,
        sinc_half,
        chord * cos_half,
        chord * sin_half,
        moving,
        turn >= TWO_PI,
        denominator_pad,
    )


def _distance(ops: Ops, terms: tuple, x: Any, y: Any, cx: Any, cy: Any) -> Any:
    """``min_t |p(t) - c|`` over the step described by ``terms`` (see the module docstring)."""
    (
        along_cos,
        along_sin,
        lateral_cos,
        lateral_sin,
        length,
        turn,
        cos_half,
        sin_half,
        sinc_half,
        end_x,
        end_y,
        moving,
        full_turn,
        denominator_pad,
    ) = terms
    dx = cx - x
    dy = cy - y
    a = dx * along_cos + dy * along_sin
    b = dy * lateral_cos - dx * lateral_sin
    squared = dx * dx + dy * dy
    start = ops.sqrt(squared)
    ex = a - end_x
    ey = b - end_y
    end = ops.sqrt(ex * ex + ey * ey)
    nearest_end = ops.where(moving & (end < start), end, start)  # a robot that stands ends at its start
    big_y = turn * a
    big_x = length - turn * b
    big_h = ops.sqrt(big_y * big_y + big_x * big_x)
    circle = abs(turn * squared - 2.0 * length * b) / (big_h + length + denominator_pad)
    # Each form where it has no cancellation (boolean arithmetic: np.where on booleans is slow).
    on_arc = ((big_x > 0.0) & (a * (2.0 * cos_half * a - sinc_half * (big_h + big_x)) <= 0.0)) | (
        (big_x <= 0.0) & (cos_half * (big_h - big_x) - sin_half * big_y <= 0.0)
    )
    interior = moving & (full_turn | on_arc) & (circle < nearest_end)
    return ops.where(interior, circle, nearest_end)


def _reach(ops: Ops, v: Any, dt: float, speed_bound: float, turn_bound: float) -> Any:
    speed = abs(v)
    integral = speed_bound * dt + speed * turn_bound * (0.5 * dt * dt)
    lengths = (2.0 * speed + speed_bound) * dt
    return ops.where(lengths < integral, lengths, integral)


# --- public entry points (validated) -----------------------------------------------------------


def arc_min_distance(x: Any, y: Any, theta: Any, v: Any, omega: Any, dt: float, cx: Any, cy: Any) -> Any:
    r"""The exact minimum over :math:`t \in [0, dt]` of :math:`|p(t) - c|`, elementwise.

    :param x: position at the start of the step [m].
    :param y: position at the start of the step [m].
    :param theta: heading at the start of the step [rad], any real value.
    :param v: forward speed held over the step [m/s]; negative drives backwards, 0 turns on the spot.
    :param omega: turn rate held over the step [rad/s]; any value, ``|ω|·dt`` may exceed 2π.
    :param dt: the step [s], > 0.
    :param cx: the point (obstacle centre) [m].
    :param cy: the point (obstacle centre) [m].

    All arguments but ``dt`` are floats or arrays that broadcast together; the result is a float
    if all are floats. The closed form and its accuracy are derived in the module docstring.

    >>> arc_min_distance(0.0, 0.0, 0.0, 1.0, 0.0, 2.0, 1.0, 0.5)  # segment (0,0)-(2,0)
    0.5
    >>> round(arc_min_distance(0.0, 0.0, 0.0, 1.0, 1.0, math.pi, 0.0, 1.0), 12)  # arc centre
    1.0
    """
    dt = positive("dt", dt)
    ops = ops_for(x, y, theta, v, omega, cx, cy)
    return _distance(ops, _step_terms(ops, theta, v, omega, dt), x, y, cx, cy)


def path_clearance(
    x: float, y: float, theta: float, v: float, omega: float, dt: float, obstacles: Rows
) -> float:
    """``min_i (D(c_i) - ρ_i)`` for one robot, in plain floats: the step's path clearance.

    :param x: as in :func:`arc_min_distance`, floats.
    :param y: as in :func:`arc_min_distance`, floats.
    :param theta: as in :func:`arc_min_distance`, floats.
    :param v: as in :func:`arc_min_distance`, floats.
    :param omega: as in :func:`arc_min_distance`, floats.
    :param dt: as in :func:`arc_min_distance`, floats.
    :param obstacles: rows ``(ξ_i, ψ_i, ρ_i, R_i)`` (``Scenario.rows``); ``R_i`` is not used.

    :returns: The clearance [m]: negative iff the undisturbed path of the step enters some safety disk
        (up to rounding); ``inf`` without obstacles.
    """
    dt = positive("dt", dt)
    return _path_clearance(x, y, theta, v, omega, dt, obstacles)


def _path_clearance(
    x: float, y: float, theta: float, v: float, omega: float, dt: float, obstacles: Rows
) -> float:
    terms = _step_terms(SCALAR, theta, v, omega, dt)
    clearance = math.inf
    for cx, cy, rho, _ in obstacles:
        value = _distance(SCALAR, terms, x, y, cx, cy) - rho
        if value < clearance:
            clearance = value
    return clearance


def path_clearance_batch(
    x: Any,
    y: Any,
    theta: Any,
    v: Any,
    omega: Any,
    dt: float,
    centers: np.ndarray,
    safety_distances: np.ndarray,
    *,
    check: bool = True,
) -> np.ndarray:
    """:func:`path_clearance` for ``n`` robots with padded layouts.

    :param x: arrays ``(n,)`` (or floats, broadcast to ``n``).
    :param y: arrays ``(n,)`` (or floats, broadcast to ``n``).
    :param theta: arrays ``(n,)`` (or floats, broadcast to ``n``).
    :param v: arrays ``(n,)`` (or floats, broadcast to ``n``).
    :param omega: arrays ``(n,)`` (or floats, broadcast to ``n``).
    :param dt: the step [s], > 0.
    :param centers: ``(n, m, 2)`` obstacle centres [m] (``LayoutBatch.centers``).
    :param safety_distances: ``(n, m)`` [m]; a slot with ``ρ = 0`` is padding and is ignored.
    :param check: validate the arguments; callers inside the package that pass float arrays of
        the right shapes (the environment, the shield) skip it on their hot paths.

    :returns: ``(n,)`` clearances [m]; ``inf`` for a robot without (real) obstacles.
    """
    if check:
        dt = positive("dt", dt)
        x, y, theta, v, omega, centers, safety_distances = _check_batch(
            x, y, theta, v, omega, centers, safety_distances
        )
    return _path_clearance_batch(x, y, theta, v, omega, dt, centers, safety_distances)


def _check_batch(x, y, theta, v, omega, centers, safety_distances):
    centers = np.asarray(centers, dtype=np.float64)
    safety_distances = np.asarray(safety_distances, dtype=np.float64)
    if centers.ndim != 3 or centers.shape[2] != 2:
        raise ValueError(f"Expected `centers` of shape (n, m, 2), actually: {centers.shape}")
    if safety_distances.shape != centers.shape[:2]:
        raise ValueError(
            f"Expected `safety_distances` of shape {centers.shape[:2]} (that of `centers` without its "
            f"last axis), actually: {safety_distances.shape}"
        )
    n = centers.shape[0]
    state = []
    for name, value in (("x", x), ("y", y), ("theta", theta), ("v", v), ("omega", omega)):
        value = np.asarray(value, dtype=np.float64)
        try:
            state.append(np.broadcast_to(value, (n,)))
        except ValueError:
            raise ValueError(
                f"Expected `{name}` of shape ({n},) or a float, actually: {value.shape}"
            ) from None
    return (*state, centers, safety_distances)


def _path_clearance_batch(x, y, theta, v, omega, dt, centers, safety_distances) -> np.ndarray:
    n, m = safety_distances.shape
    clearance = np.full(n, np.inf)
    if m == 0 or n == 0:
        return clearance
    terms = _step_terms(ARRAY, theta, v, omega, dt)
    for j in range(m):
        rho = safety_distances[:, j]
        value = _distance(ARRAY, terms, x, y, centers[:, j, 0], centers[:, j, 1]) - rho
        np.minimum(clearance, np.where(rho > 0.0, value, np.inf), out=clearance)
    return clearance


def disturbance_reach(v: Any, omega: Any, dt: float, speed_bound: float, turn_bound: float) -> Any:
    r"""A rigorous radius of the tube about the nominal path that a bounded disturbance allows.

    For every disturbance with :math:`|d_v| ≤` ``speed_bound`` and :math:`|d_ω| ≤` ``turn_bound``
    (constant over the step or not) and every :math:`t \in [0, dt]`,
    :math:`|p_d(t) - p_n(t)| ≤ r`, with (derived in the module docstring)

    .. math::

        r = \min\bigl(D_v\,dt + |v|\,D_ω\,dt^2/2,\ (2|v| + D_v)\,dt\bigr);

    the heading deviates by at most :math:`D_ω t`. ``r`` does not depend on ``omega`` (accepted so
    that a caller can pass the action as it is) nor on the state.

    :param v: nominal forward speed [m/s], float or array.
    :param omega: nominal turn rate [rad/s], float or array (unused).
    :param dt: the step [s], > 0.
    :param speed_bound: ``D_v`` [m/s], >= 0.
    :param turn_bound: ``D_ω`` [rad/s], >= 0.

    >>> disturbance_reach(2.0, 0.0, 0.5, 0.1, 0.4)  # 0.1·0.5 + 2·0.4·0.25/2
    0.15000000000000002
    """
    dt = positive("dt", dt)
    speed_bound = non_negative("speed_bound", speed_bound)
    turn_bound = non_negative("turn_bound", turn_bound)
    return _reach(ops_for(v, omega), v, dt, speed_bound, turn_bound)


def robust_path_clearance(
    x: float,
    y: float,
    theta: float,
    v: float,
    omega: float,
    dt: float,
    obstacles: Rows,
    *,
    speed_bound: float,
    turn_bound: float,
) -> float:
    """The certificate for one robot: :func:`path_clearance` minus :func:`disturbance_reach`.

    If it is ``>= 0``, no disturbance within the bounds makes the step's path enter any safety
    disk at any instant of the step (see the module docstring; ``inf`` without obstacles).
    """
    dt = positive("dt", dt)
    speed_bound = non_negative("speed_bound", speed_bound)
    turn_bound = non_negative("turn_bound", turn_bound)
    return _path_clearance(x, y, theta, v, omega, dt, obstacles) - _reach(
        SCALAR, v, dt, speed_bound, turn_bound
    )


def robust_path_clearance_batch(
    x: Any,
    y: Any,
    theta: Any,
    v: Any,
    omega: Any,
    dt: float,
    centers: np.ndarray,
    safety_distances: np.ndarray,
    *,
    speed_bound: float,
    turn_bound: float,
) -> np.ndarray:
    """:func:`robust_path_clearance` for ``n`` robots (arguments of :func:`path_clearance_batch`)."""
    dt = positive("dt", dt)
    speed_bound = non_negative("speed_bound", speed_bound)
    turn_bound = non_negative("turn_bound", turn_bound)
    x, y, theta, v, omega, centers, safety_distances = _check_batch(
        x, y, theta, v, omega, centers, safety_distances
    )
    clearance = _path_clearance_batch(x, y, theta, v, omega, dt, centers, safety_distances)
    return clearance - _reach(ARRAY, v, dt, speed_bound, turn_bound)
