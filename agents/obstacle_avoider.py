r"""Controller 2: away from an obstacle without moving away from the goal (paper, "Task 2")."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from agents.policy import AnalyticPolicy, Point, Pose, check_fraction, check_gain
from agents.way_planner import corner_depth, plan_way
from multigoal_env.action import ActionScaling
from multigoal_env.mathops import ops_for
from multigoal_env.observation import ObservedState
from multigoal_env.scenario import LayoutBatch
from multigoal_env.validation import is_real, non_negative

__all__ = ["ObstacleAvoider", "obstacle_avoider_law", "outward_target", "target_point"]

_TINY = 1e-12
_WAYPOINTS = 12
"""The most waypoints of a planned way round a cluster that a latch row keeps (B and 11 more;
:meth:`ObstacleAvoider._round_the_cluster`)."""
_WAY_SHARES = (1.0, 0.75)
"""The radii a way round a cluster is planned about, tried in turn until one leaves a way:
:math:`R + m` plus these shares of the way radius's excess over it (the way radius itself first).
Under a bias the certificate passes no gap much narrower than the way radii leave (with half the
excess, 13 of the 288 starts of the third clutter layout ended up to 1.55 m from the goal at
``dt = 0.2`` under 0.5); with the way radius alone, a robot in a pocket between three obstacles
found no way (4 short of the goal under a uniform 0.5, 5 beyond the controller alone's 0.5 m
under a bias); with three quarters, none. Where neither leaves a way, the way of the widest
berth (:func:`_widest_way`)."""
_BISECTIONS = 12
"""The bisection steps of the widest common berth that leaves a way round a cluster, beyond the
safety disks as the avoider sees them, up to the largest excess of the radii of the last of
:data:`_WAY_SHARES` over them (to 1/4096 of it, about 0.1 mm in clutter; :func:`_widest_way`)."""
_LATCH = 7
"""The columns of a latch row without a planned way: ``(c, A, B, active)``."""
_TANGENT = 0.999
"""The largest share of the goal's distance from c that the way from a far B to the goal is
made to clear (:meth:`ObstacleAvoider.latch_distance`)."""


def target_point(a: Point, goal: Point, center: Point, distance: Any, *, flip: Any = False) -> Point:
    r"""The target point B for the activation point A, elementwise (floats or arrays).

    B lies on the circle about the goal through A (so the chord A→B never increases ``y1``), at
    ``distance`` from the obstacle centre c, on the side of the line goal–c where A is (the
    paper's sign rule); on the line itself, on its left (seen from the goal towards c). It is the
    intersection of two circles, computed in the stable form: with :math:`u` the unit vector from
    the goal to c at distance :math:`d`, and :math:`r = |A - g|`,

    .. math::

        a = \frac{r^2 - \text{distance}^2 + d^2}{2d}, \qquad
        B = g + a\,u \pm \sqrt{(r - a)(r + a)}\; u^\perp .

    When the circles do not meet (possible only under disturbances, or for an activation point
    farther than ``distance`` from c on the far side), :math:`a` is clipped to :math:`[-r, r]`:
    B is then the point of the circle about the goal nearest to meeting the other, on the line
    goal–c, never NaN.

    :param a: the activation point A [m].
    :param goal: the goal g [m].
    :param center: the obstacle centre c [m].
    :param distance: the distance of B from c [m].
    :param flip: take the intersection on the *other* side of the line goal–c (for a layout where
        A's side is blocked by another obstacle); a bool or a bool array.
    """
    (a_x, a_y), (goal_x, goal_y), (c_x, c_y) = a, goal, center
    ops = ops_for(a_x, a_y, goal_x, goal_y, c_x, c_y, distance)
    u_x, u_y = c_x - goal_x, c_y - goal_y
    d = ops.maximum(ops.hypot(u_x, u_y), _TINY)
    u_x, u_y = u_x / d, u_y / d
    rel_x, rel_y = a_x - goal_x, a_y - goal_y
    r = ops.hypot(rel_x, rel_y)
    a = ops.clip((r * r - distance * distance + d * d) / (2.0 * d), -r, r)
    h = ops.sqrt(ops.maximum((r - a) * (r + a), 0.0))
    side = ops.where(u_x * rel_y - u_y * rel_x >= 0.0, 1.0, -1.0)
    side = ops.where(flip, -side, side)
    return goal_x + a * u_x - side * h * u_y, goal_y + a * u_y + side * h * u_x


def outward_target(a: Point, center: Point, b: Point, distance: Any, *, min_angle: float) -> Point:
    r"""B, or a replacement at ``distance`` from c if A→B does not head out steeply enough.

    Along the segment A→B the distance to c grows monotonically exactly when A→B makes an
    angle below :math:`\pi/2` with the outward normal :math:`n_A = (A - c)/|A - c|`; a robot
    heading within :math:`\varepsilon\pi` of A→B keeps the distance growing if that angle is at
    most :math:`\pi/2 - \beta` with :math:`\beta > \varepsilon\pi`. When it is not (A close to
    the point of the obstacle farthest from the goal, where the circle about the goal runs along
    the obstacle), the direction is turned towards :math:`n_A` to exactly
    :math:`\pi/2 - \beta`, on the side of B, and B moved along it to ``distance`` from c.
    :param a: the activation point A [m].
    :param center: the obstacle centre c [m].
    :param b: the target point B of :func:`target_point` [m].
    :param distance: the distance of the target from c [m].
    :param min_angle: :math:`\beta` [rad].
    """
    (a_x, a_y), (c_x, c_y), (b_x, b_y) = a, center, b
    ops = ops_for(a_x, a_y, c_x, c_y, b_x, b_y, distance)
    n_x, n_y = a_x - c_x, a_y - c_y
    d_a = ops.maximum(ops.hypot(n_x, n_y), _TINY)
    n_x, n_y = n_x / d_a, n_y / d_a
    u_x, u_y = b_x - a_x, b_y - a_y
    u_len = ops.maximum(ops.hypot(u_x, u_y), _TINY)
    steep_enough = (u_x * n_x + u_y * n_y) >= u_len * math.sin(min_angle)
    if not ops.any(steep_enough ^ True):
        return b_x, b_y
    # Rotate n_A by ±(π/2 - β), towards B's side of the normal line: cos = sin β, sin = ±cos β.
    side = ops.where(n_x * u_y - n_y * u_x >= 0.0, 1.0, -1.0)
    along, across = math.sin(min_angle), side * math.cos(min_angle)
    w_x = n_x * along - n_y * across
    w_y = n_x * across + n_y * along
    # The exit of the ray A + s w from the circle of radius `distance` about c (s > 0).
    half_b = d_a * (w_x * n_x + w_y * n_y)
    s = -half_b + ops.sqrt(ops.maximum(half_b * half_b + distance * distance - d_a * d_a, 0.0))
    return ops.where(steep_enough, b_x, a_x + s * w_x), ops.where(steep_enough, b_y, a_y + s * w_y)


def clearing_distance(a: Point, goal: Point, center: Point, reach: Any, *, min_angle: float) -> Any:
    r"""How far from c the target must lie, on the circle about the goal through A, for the straight
    way from it to the goal to clear the disk of radius ``reach`` about c (elementwise).

    With :math:`d = |c - g|` and :math:`r = |A - g|`, the ray from the goal at an angle
    :math:`\varphi` from :math:`c - g` misses the disk exactly when
    :math:`\varphi \ge \arcsin(\text{reach}/d)`; the point of the circle at
    :math:`\varphi^* = \arcsin(\text{reach}/d) + \beta` (a margin :math:`\beta`) lies at

    .. math::

        \sqrt{r^2 + d^2 - 2 r d \cos\varphi^*}

    from c, and every point of the circle farther from c than that is clear too (the distance
    grows with :math:`\varphi`). 0 when the circle lies within :math:`d - \text{reach}` of the
    goal (every way from it is clear), and when the goal itself lies within ``reach`` of c (none
    is).

    :param a: the activation point A [m].
    :param goal: the goal g [m].
    :param center: the obstacle centre c [m].
    :param reach: the radius to clear [m] (the target distance :math:`R^*`).
    :param min_angle: :math:`\beta` [rad].
    """
    (a_x, a_y), (goal_x, goal_y), (c_x, c_y) = a, goal, center
    ops = ops_for(a_x, a_y, goal_x, goal_y, c_x, c_y, reach)
    d = ops.maximum(ops.hypot(c_x - goal_x, c_y - goal_y), _TINY)
    r = ops.hypot(a_x - goal_x, a_y - goal_y)
    angle = ops.asin(ops.clip(reach / d, 0.0, 1.0)) + min_angle
    distance = ops.sqrt(ops.maximum(r * r + d * d - 2.0 * r * d * ops.cos(angle), 0.0))
    # A goal within `reach` of c (R < |g - c| < R + m): no straight way clears; the paper's B.
    return ops.where((r > d - reach) & (d > reach), distance, 0.0)


def obstacle_avoider_law(
    pose: Pose,
    center: Point,
    activation: Point,
    target: Point,
    *,
    k2: float,
    epsilon: float,
    exit_center: Point | None = None,
    in_release_set: Any = True,
    speed_margin: float = 0.0,
    leg_epsilon: Any = None,
) -> tuple[Any, Any]:
    """The avoidance law towards the latched B, elementwise. See :class:`ObstacleAvoider`.

    :param pose: ``(x, y, θ)`` [m, m, rad].
    :param center: the latched obstacle centre c [m].
    :param activation: the activation point A [m].
    :param target: the target point B [m].
    :param k2: gain :math:`k_2` [1/s].
    :param epsilon: :math:`\\varepsilon`, the heading tolerance as a fraction of π.
    :param exit_center: the centre of the release disk the robot is in (the one of least
        :math:`|p - c_k| - R_k`), for the push-out past B; the latched centre by default.
    :param in_release_set: whether the robot is in X1 (every :math:`|p - c_k| \\ge R_k`).
    :param speed_margin: added to the speed law while driving [m/s] (see :class:`ObstacleAvoider`).
    :param leg_epsilon: the heading tolerance on the way to ``target`` (elementwise), ``epsilon``
        by default: the avoider's ``way_epsilon`` on the legs after B of a planned way; the push
        out of a release disk past the way's end keeps ``epsilon``.
    """
    exit_center = center if exit_center is None else exit_center
    leg_epsilon = epsilon if leg_epsilon is None else leg_epsilon
    v_b, omega_b, en_route = _toward_target(pose, center, activation, target, k2, leg_epsilon, speed_margin)
    v_out, omega_out = _out_of_disk(pose, exit_center, k2, epsilon, speed_margin)
    ops = ops_for(v_b, v_out, in_release_set)
    # Past B: at rest in X1; outside it, straight out of the release disk the robot is in.
    push = in_release_set ^ True
    v = ops.where(en_route, v_b, ops.where(push, v_out, 0.0))
    omega = ops.where(en_route, omega_b, ops.where(push, omega_out, 0.0))
    return v, omega


def _toward_target(pose: Pose, c: Point, a: Point, b: Point, k2: float, epsilon: Any, margin: float) -> tuple:
    """The law's way to B from the latched c, A and B, ``(v, ω)``, and whether the robot is still
    on it (not yet past the line through B perpendicular to A→B), elementwise; ``margin`` is the
    speed margin."""
    (x, y, theta), (c_x, c_y), (a_x, a_y), (b_x, b_y) = pose, c, a, b
    ops = ops_for(x, y, theta, c_x, c_y, a_x, a_y, b_x, b_y)
    to_b_x, to_b_y = b_x - x, b_y - y
    alpha = ops.wrap(ops.atan2(to_b_y, to_b_x) - theta)
    en_route = to_b_x * (b_x - a_x) + to_b_y * (b_y - a_y) > 0.0
    v_b = ops.where(abs(alpha) <= epsilon * math.pi, ops.hypot(x - c_x, y - c_y) + margin, 0.0)
    omega_b = k2 * alpha + ops.sin(alpha) * v_b / ops.maximum(ops.hypot(to_b_x, to_b_y), _TINY)
    return v_b, omega_b, en_route


def _out_of_disk(
    pose: Pose, exit_center: Point, k2: float, epsilon: float, speed_margin: float
) -> tuple[Any, Any]:
    """The law past B outside X1, ``(v, ω)``: straight out from ``exit_center``, elementwise."""
    (x, y, theta), (e_x, e_y) = pose, exit_center
    ops = ops_for(x, y, theta, e_x, e_y)
    out_x, out_y = x - e_x, y - e_y
    alpha_out = ops.wrap(ops.atan2(out_y, out_x) - theta)
    v_out = ops.where(abs(alpha_out) <= epsilon * math.pi, ops.hypot(out_x, out_y) + speed_margin, 0.0)
    return v_out, k2 * alpha_out


def _segment_distance(p: Point, q: Point, c: Point) -> Any:
    """The distance from ``c`` to the segment ``p``–``q``, elementwise."""
    (p_x, p_y), (q_x, q_y), (c_x, c_y) = p, q, c
    ops = ops_for(p_x, p_y, q_x, q_y, c_x, c_y)
    u_x, u_y = q_x - p_x, q_y - p_y
    w_x, w_y = c_x - p_x, c_y - p_y
    length2 = u_x * u_x + u_y * u_y
    t = ops.clip((w_x * u_x + w_y * u_y) / ops.maximum(length2, _TINY), 0.0, 1.0)
    return ops.hypot(w_x - t * u_x, w_y - t * u_y)


class ObstacleAvoider(AnalyticPolicy):
    r"""The paper's obstacle-avoidance controller :math:`u_2`, towards a latched target point B.

    At activation (:meth:`reset`, called by the supervisor when it switches to this controller)
    it latches the obstacle :math:`(c, ρ, R)` of smallest clearance, the activation point A and
    the target point B (:func:`target_point`): on the circle about the goal through A, at the
    target distance :math:`R^* = \max(R, |A - c|) + m` from c, on A's side of the line goal–c.
    Then, with :math:`\theta_g = \operatorname{atan2}(B - p)` and
    :math:`\alpha = \operatorname{wrap}(\theta_g - \theta)`:

    .. math::

        v = \begin{cases} |p - c| & |\alpha| \le \varepsilon\pi \\ 0 & \text{otherwise}
        \end{cases} \qquad
        \omega = k_2 \alpha + \begin{cases} \sin(\alpha)\, v / |B - p| &
        |\alpha| \le \varepsilon\pi \\ 0 & \text{otherwise.} \end{cases}

    Since :math:`\dot\alpha = \sin(\alpha)\, v / |B - p| - \omega`, the closed loop is
    :math:`\dot\alpha = -k_2 \alpha`; while aligned, :math:`y_2` decreases and, A and B lying on
    one circle about the goal, :math:`y_1` does not increase (the paper's condition (15)).

    Departures from the printed paper, each needed for the stated property to hold:

    * **Feed-forward term (erratum).** The paper prints
      :math:`\sin(\alpha)\sqrt{(x_B - x)^2 + (y_B - y)^2}\, y_2^{-1}`; its own
      :math:`\alpha`-dynamics need :math:`\sin(\alpha)\, v / |B - p|` for
      :math:`\dot\alpha = -k_2\alpha`. This class implements the derived term.
    * **No livelock at B, and every activation ends in X1.** The paper puts B exactly on the
      release circle, where rounding can leave the robot a hair inside it, never in X1, circling
      B for ever. Here B lies a margin :math:`m` beyond (``margin`` times :math:`R - ρ`). Once the
      robot has crossed the line through B perpendicular to A→B it rests if it is in X1, and
      otherwise (a last step that curved back inside R under ω saturation, a disturbance, a
      large ``dt``) drives straight out of the release disk it is in (the one of least
      :math:`|p - c_k| - R_k`; release disks are disjoint, so there is at most one), with the
      same speed law and :math:`\omega = k_2 \alpha_{out}`, until it is in X1. It never rests
      outside X1.
    * **An activation lasts while its obstacle is in the way (and B is ahead, and in time).**
      The paper hands control back as soon as the robot is in X1 with :math:`\tau_D` passed,
      wherever it is on its way to B. With a B far round the obstacle (below), that is long
      before B: behind a clutter obstacle, under a constant bias of 0.5 at ``dt = 0.05``, the
      go-to-goal step was refused again a few steps after each hand-back, and each new
      activation latched a B from where the last one had left the robot: about 280 switches in
      120 s, 2.08 m from the goal (alone: 0.50). :meth:`holds` asks the supervisor to keep mode
      2 while the straight way from the robot to the goal still passes within
      :meth:`way_radius` of the latched centre (the radius that the way from a far B clears),
      the robot is on its way to B (short of the line through B perpendicular to A→B), and for
      at most :meth:`hold_time`, the time the law needs along the chord. That bound is what
      makes every activation end: one that cannot reach B (the certificate's fallback acting, a
      turn-rate disturbance beyond :math:`k_2\varepsilon\pi`) holds no longer than that, and
      ends at the first release after it (in X1, with :math:`\tau_D` passed), as the paper's
      does. The first condition keeps the paper's release where the obstacle no longer stands
      between the robot and the goal: holding to B regardless, at ``dt = 0.2`` under a
      bias of 0.5 on the paper scenario, took robots next to the goal (in the zone the
      certificate keeps from the disk) round to a B square round it again and again, and 25 of
      the 576 band starts ended up to 0.70 m from the goal (alone: 0.50).
    * **An activation beyond R makes progress.** An activation point already beyond
      :math:`R + m` (predictive triggering at a large ``dt``, disturbances) gets B beyond A, and
      at least as far from c as the point of the circle about the goal from which the straight
      way to the goal clears the release disk (:meth:`latch_distance`, :func:`clearing_distance`;
      behind the obstacle turned outwards, off that circle, so that ``y1`` grows there: up to
      0.41 m on the paper scenario without a declared bound, more with one, where the grown disk
      and the clearing margin put B farther out). If its chord runs through another obstacle's
      release disk, the B of that release disk's own clearing distance is tried (with a
      clearing margin), then the paper's short step, with its fallbacks (after the way on from
      B, below).
      With B only a margin beyond A, a robot behind the obstacle was handed back a hair further
      round each time, and the go-to-goal controller's next step was refused again: at
      ``dt = 0.2`` under a constant bias of 0.25, whose drift while the robot turned in place
      undid that hair, 130 of the 576 band starts of ``python -m benchmarks.liveness`` ended up to
      1.64 m from the goal, where the controller alone ends within 0.25 m; now none does. With a
      ``clearing_margin`` (what the supervisor wrappers give their default avoider under a
      declared bound) that way clears the certificate's reach too, up to the tangent limit when
      the goal lies within it (:meth:`latch_distance`; at a bias of 0.5 runs ended 1.13 m away
      without it, within 0.5 m as alone with it), and every activation gets that B, not only
      those beyond :math:`R + m`: with the paper's B a margin beyond the release circle, a robot
      between two clutter obstacles at ``dt = 0.05`` under a bias of 0.5 was handed back a hair
      further round each time, the bias undid it, and runs of ``python -m benchmarks.liveness
      --scenario clutter --seconds 120`` ended up to 1.18 m from the goal (alone: 0.50); now
      every run ends within 0.50 m there. Without a clearing margin the paper's B stands
      within :math:`R + m`.
    * **The way on from B (under a declared bound).** From B the go-to-goal controller heads
      straight for the goal. With a ``clearing_margin``, where that way from the B on A's side
      (the far B of :meth:`latch_distance`) passes within :meth:`way_radius` of
      another obstacle (a gap narrower than the ways the certificate's reach asks of both
      obstacles: each step refused there, the robot went from one obstacle's avoider to the
      other's), B is the far B of the other side of the line goal–c instead (at
      :meth:`latch_distance`'s clearing distance, turned outwards as every B is: the robot goes
      round the obstacle the other way), if the way from there keeps more room from the other
      obstacles (the least, over them, of its distance from their way radii) and its chord A→B
      enters no other release disk; otherwise B is as below. In clutter at
      ``dt = 0.2`` under a uniform disturbance of 0.5, 91 of the 768 starts of ``python -m
      benchmarks.liveness --scenario clutter --seconds 120`` were short of the goal at the end
      without it, 4 with it (6 once every activation got the far B, above); under a bias of 0.5,
      runs ended up to 3.57 m from the goal, 1.65 m with it (2.02 m then; alone: 0.50). The runs
      left short entered the gap before an activation: from inside it the other side's far B is
      mostly turned outwards into the other obstacle's release disk, or its way has less room;
      the way round a cluster (next) takes them round. Without a declared bound nothing changes.
    * **The way round a cluster (under a declared bound).** Where the way on from the B of the
      rules above is still walled by another obstacle (the gap closed on both sides of the
      latched obstacle), or by the latched obstacle itself (a B that fell back to the paper's
      short step, or that was turned outwards, in a layout of two or more), a single B about it
      cannot lead on to the goal. B is then the first
      waypoint of the shortest way from A to the goal round every obstacle's
      :meth:`way_radius` (:func:`agents.way_planner.plan_way`: a visibility graph on the
      polygons circumscribed about those disks; from A, which may lie within them, no segment
      goes deeper), and the latch row keeps up to :data:`_WAYPOINTS` of the way. The law drives
      leg by leg: towards the end of the leg nearest to the robot, the next once the robot is
      past the line through that end perpendicular to the leg (a function of the position, so
      the batch needs no state beyond the latch); past the last waypoint it is past B. The
      activation holds (:meth:`holds`) while the straight way from the robot to the goal passes
      within the way radius of *any* obstacle, short of the last waypoint, for at most
      :meth:`hold_time` of the whole way (each leg with its turn). Where no berth of
      :data:`_WAY_SHARES` leaves a way (every gap into a ringed goal narrower than they keep),
      the way is the one of the widest common berth that leaves one (:func:`_widest_way`): the
      way of the widest bottleneck, through its narrowest gap in the middle, where the
      certificate's steps have the most room (a heuristic: B is the goal where that way is
      straight). On the 25-layout scan's seed 20 (the goal ringed by three obstacles whose safety
      disks leave gaps of 0.37, 0.50 and 0.73 m, the widest opening onto a pocket that a fourth
      closes with gaps of 0.49 and 0.61 m: the way's bottleneck is the pocket's 0.61 m gap), at
      ``dt = 0.2`` under a uniform 0.5, 82 of the 288 runs reached the goal before, all 288 with
      it. In clutter at ``dt = 0.2``
      under 0.5, the 6 runs of ``python -m benchmarks.liveness --scenario clutter --seconds
      120`` short of the goal under a uniform disturbance reached it, and the 15 that ended
      beyond the controller alone's 0.50 m under a bias (up to 2.02 m) ended within it (the
      README has the whole table). A way is planned only for those activations (a few
      milliseconds each), never about a single obstacle; without a declared bound the latch
      rows are the 7 columns ``(c, A, B, active)`` and nothing changes.
    * **Turning through a waypoint (on a way round a cluster).** On the legs after B the robot
      drives while :math:`|\alpha| \le` ``way_epsilon`` :math:`\pi` (:math:`\pi/4` by default),
      not only within the paper's :math:`\varepsilon\pi`; on the chord A→B the law is the
      paper's. A way round the polygons of :func:`agents.way_planner.plan_way` turns by
      :math:`2\pi/16` at each vertex (more between two obstacles): with the paper's
      :math:`\varepsilon = 1/24` the robot stood to turn at every one, and standing, a constant
      speed disturbance moves it :math:`D_v\,dt` along its heading: under a negative bias, back
      across the line that had ended the leg, onto the leg before, which it then drove again.
      Driving, its speed is at least :math:`|p - c| > 0` whatever the disturbance (the speed
      margin), the distance to the leg's end falls at :math:`v\cos\alpha > 0`, and the closed
      loop is still :math:`\dot\alpha = -k_2\alpha`, so :meth:`hold_time` still holds. On the
      25-layout scan's seed 20 at ``dt = 0.2`` under a bias of 0.5 (``python -m
      benchmarks.liveness --scenario clutter --layouts 1 --first-layout 20 --dt 0.2 --bound 0.5
      --models bias --seconds 120``), with the widest way backed off (:func:`_widest_way`), the
      runs end at most 1.41 m from the goal, 2.82 m before (alone: 0.500); counted over the same
      runs' final distances, all but one end within alone's 0.500 m: 225 of 288 before, 265 with
      the backed-off way alone and 254 with this alone (``tests/wrappers/test_liveness.py`` has
      three of them and both mutants).
    * **Every obstacle is seen.** If the segment A→B passes through the release disk of another
      obstacle (a tight layout, where the paper's construction does not apply), B is taken on the
      other side of the line goal–c, and if that is blocked too, straight out from c at
      :math:`R^*` (condition (15) then gives way to safety). The certificate of
      :mod:`wrappers.certificate` checks every step the avoider takes, whatever B is.
    * **Speed under a declared disturbance.** With ``speed_margin`` :math:`= D_v` (what the
      supervisor wrappers give their default avoider under a declared bound), the speed law is
      :math:`v = |p - c| + D_v` while aligned: whatever the speed disturbance, the robot moves at
      least at the paper's :math:`|p - c|`, so the dwell time and the progress towards B still
      hold. (With the paper's law, a constant bias of 0.5 m/s left it crawling at 0.1 m/s, and 30
      of 576 band starts ended 1.4 m from the goal, measured with ``python -m
      benchmarks.liveness``.) 0 by default: the paper's law.
    * **Singular points.** :math:`|B - p| \to 0` is floored in the feed-forward term; on the line
      goal–c (the paper's footnote 3) B is taken on the left; with no obstacle the law is
      :math:`(0, 0)`. Outputs are finite everywhere.

    :param k2: gain :math:`k_2 > 0` of the heading error [1/s].
    :param epsilon: :math:`\varepsilon \in (0, 0.5)`: the robot drives only while
        :math:`|\alpha| \le \varepsilon\pi`.
    :param margin: :math:`m / (R - ρ)`, the margin of B beyond the release distance, in
        ``(0, 1]``.
    :param scaling: the environment's action scaling, for :meth:`predict`.
    :param speed_margin: added to the speed law while driving [m/s], >= 0 (0: the paper's law).
    :param clearing_margin: how much wider than :math:`R + m` the way from a far B to the goal
        must clear the obstacle [m], >= 0 (:meth:`latch_distance`; 0: the release disk's own).
    :param way_epsilon: the heading tolerance, as a fraction of π, on the legs after B of a way
        round a cluster, in ``[epsilon, 0.5)`` (the class notes: *turning through a waypoint*;
        ``epsilon``: the paper's tolerance there too). Only a ``clearing_margin`` plans such ways.
    """

    def __init__(
        self,
        k2: float = 5.0,
        epsilon: float = 1.0 / 24.0,
        *,
        margin: float = 0.1,
        scaling: ActionScaling | None = None,
        speed_margin: float = 0.0,
        clearing_margin: float = 0.0,
        way_epsilon: float = 0.25,
    ) -> None:
        super().__init__(scaling=scaling)
        self.k2 = check_gain("k2", k2)
        self.epsilon = check_fraction("epsilon", epsilon)
        self.way_epsilon = check_fraction("way_epsilon", way_epsilon)
        if self.way_epsilon < self.epsilon:
            raise ValueError(
                f"Expected `way_epsilon` >= `epsilon` ({self.epsilon!r}), actually: {way_epsilon!r}"
            )
        if not (is_real(margin) and 0.0 < margin <= 1.0):
            raise ValueError(f"Expected `margin` in (0, 1], actually: {margin!r}")
        self.margin = float(margin)
        self.speed_margin = non_negative("speed_margin", speed_margin)
        self.clearing_margin = non_negative("clearing_margin", clearing_margin)
        self.min_angle = 1.5 * self.epsilon * math.pi
        """β of :func:`outward_target`: 1.5 times the heading tolerance επ."""
        # The latch: obstacle (c_x, c_y), activation point A, target point B; arrays of one
        # entry per robot (one robot for act(), n for a batch of observations), or None.
        self._latch: np.ndarray | None = None

    def __repr__(self) -> str:
        return (
            f"ObstacleAvoider(k2={self.k2:g}, epsilon={self.epsilon:g}, margin={self.margin:g}, "
            f"speed_margin={self.speed_margin:g}, clearing_margin={self.clearing_margin:g}, "
            f"way_epsilon={self.way_epsilon:g})"
        )

    # ------------------------------------------------------------------------------------------
    # Parameters derived from the gains

    def target_distance(self, activation_distance: Any, rho: Any, big_r: Any) -> Any:
        """:math:`R^* = \\max(R, |A - c|) + m`, with :math:`m` = ``margin`` · (R - ρ)."""
        ops = ops_for(activation_distance, rho, big_r)
        return ops.maximum(big_r, activation_distance) + self.margin * (big_r - rho)

    def latch_distance(
        self, a: Point, goal: Point, center: Point, rho: Any, big_r: Any, clearing_margin: float | None = None
    ) -> Any:
        r"""The distance from c of the latched B (elementwise): :meth:`target_distance`, and for an
        activation point beyond the paper's :math:`R + m` (predictive triggering at a large
        ``dt``, disturbances), and with a ``clearing_margin`` (the shield's default avoider under
        a declared bound) for every activation point, at least :func:`clearing_distance` of
        :math:`R + m`: where the
        chord A→B heads out steeply enough, B is on the circle about the goal, from where the
        straight way to the goal clears the release disk; behind the obstacle it is not (no chord
        from there heads out), and :func:`outward_target` turns B outwards, off the circle, at
        that distance from c. The activation then moves the robot well round the obstacle at the
        price of ``y1``: up to 0.41 m over ``y1(A)`` for an activation 0.7 m from the paper's
        obstacle straight behind it (the ``[y1(B) - y1(A)]⁺`` term of condition (15)); more under
        a declared bound, where the obstacle grows and the clearing margin widens the way.

        With a ``clearing_margin``, the way from B clears :math:`R + m` plus that margin (the
        shield gives its certificate's reach at full speed, :math:`r(v_{\max}) + M_0`: more than
        the grown release disk covers where the goal's room capped the growth),
        at most :data:`_TANGENT` of the goal's distance from c: when the goal lies within the
        wider radius (a goal near the obstacle under a large declared bound), B is taken almost
        square round the circle about the goal (about 99° from :math:`c - g` with the default
        gains), from where the way to the goal comes no closer to c than the goal itself, the
        widest berth a straight way to it can give. Without the margin, at ``dt = 0.2`` under a
        bias of 0.5, the go-to-goal controller's approach from the release disk's clearing point
        was refused each time near the goal and the activations cycled: runs ended up to 1.13 m
        from the goal, where the controller alone ends within 0.5 m. If the far B is blocked by
        another obstacle's release disk, the B of the release disk alone is tried before the
        paper's short step (after the way on from B of the class notes, which can take the far
        B of the other side first).

        :param a: the activation point A [m].
        :param goal: the goal g [m].
        :param center: the obstacle centre c [m].
        :param rho: ρ [m].
        :param big_r: R [m].
        :param clearing_margin: the margin of the way to clear [m] (default:
            :attr:`clearing_margin`). Which activations get the clearing distance is the
            avoider's own: every one with a nonzero :attr:`clearing_margin`, whatever this
            argument (0 asks for the way that clears the release disk only), those beyond
            :math:`R + m` without.
        """
        (a_x, a_y), (c_x, c_y) = a, center
        ops = ops_for(a_x, a_y, c_x, c_y, rho, big_r)
        distance = ops.hypot(a_x - c_x, a_y - c_y)
        paper = big_r + self.margin * (big_r - rho)
        target = self.target_distance(distance, rho, big_r)
        # Beyond R + m; under a declared bound (a clearing margin) every activation (class notes).
        far = distance > paper if not self.clearing_margin else distance >= 0.0
        if not ops.any(far):
            return target
        reach = self.way_radius(goal, center, rho, big_r, clearing_margin)
        clear = clearing_distance(a, goal, center, reach, min_angle=self.min_angle)
        return ops.where(far, ops.maximum(target, clear), target)

    def way_radius(
        self, goal: Point, center: Point, rho: Any, big_r: Any, clearing_margin: float | None = None
    ) -> Any:
        """The radius about c that the straight way to the goal from a far B clears [m]
        (elementwise, :meth:`latch_distance`): :math:`R + m`, plus the clearing margin, at most
        :data:`_TANGENT` of the goal's distance from c (but not below :math:`R + m`).

        :param goal: the goal g [m].
        :param center: the obstacle centre c [m].
        :param rho: ρ [m].
        :param big_r: R [m].
        :param clearing_margin: the margin to use [m] (default: :attr:`clearing_margin`).
        """
        (c_x, c_y) = center
        ops = ops_for(c_x, c_y, rho, big_r)
        paper = big_r + self.margin * (big_r - rho)
        extra = self.clearing_margin if clearing_margin is None else clearing_margin
        if not extra:
            return paper
        # The way to clear is wider; when the goal lies within it, no straight way clears it, and
        # the widest berth is a way that comes no closer to c than the goal (just inside that
        # limit, where asin stays well conditioned). A goal within R + m keeps the paper's B.
        goal_distance = ops.hypot(c_x - goal[0], c_y - goal[1])
        return ops.maximum(paper, ops.minimum(paper + extra, _TANGENT * goal_distance))

    def dwell_time(self, scenario: Any) -> float:
        r"""The dwell time :math:`\tau_D` that Theorem 2 asks of this controller (erratum 3).

        The paper gives no :math:`\tau_D`. Theorem 2 asks :math:`\beta_2(\Delta, \tau_D) = \delta`:
        the time for :math:`y_2` to fall from :math:`1/ρ` to :math:`1/R^*`. With this controller's
        estimate :math:`y_2(t) \le y_2(0)\, e^{-d_{\min}(t - T'_{\max})}` and
        :math:`T'_{\max} = \ln(1/\varepsilon) / k_2` (the paper prints it with :math:`k_1` and
        :math:`\kappa`, those of controller 1),

        .. math::

            \tau_D = \frac{\ln(1/\varepsilon)}{k_2} + \frac{\ln(R^*/ρ)}{\cos(\varepsilon\pi)},

        taking :math:`d_{\min} = \cos(\varepsilon\pi)`, its value when B lies straight out from
        the obstacle. The largest over the scenario's obstacles; 0.741 s on the paper scenario.
        It is a minimum time in mode 2: the supervisor also waits for X1.
        """
        pushes = [self._push_time(rho, big_r) for _, _, rho, big_r in scenario.rows]
        return self._turn_time() + max(pushes, default=0.0)

    def dwell_times(self, layouts: Any) -> np.ndarray:
        """:meth:`dwell_time` for each layout of a :class:`~multigoal_env.scenario.LayoutBatch`."""
        rho, big_r = layouts.safety_distances, layouts.release_distances
        real = rho > 0.0
        push = np.where(real, self._push_time(np.where(real, rho, 1.0), np.where(real, big_r, 2.0)), 0.0)
        return self._turn_time() + np.max(push, axis=1, initial=0.0)

    def _turn_time(self) -> float:
        r""":math:`T'_{\max} = \ln(1/\varepsilon) / k_2`."""
        return math.log(1.0 / self.epsilon) / self.k2

    def _push_time(self, rho: Any, big_r: Any) -> Any:
        r""":math:`\ln(R^*/ρ) / \cos(\varepsilon\pi)` for an activation at ρ, elementwise."""
        ops = ops_for(rho, big_r)
        return ops.log(self.target_distance(rho, rho, big_r) / rho) / math.cos(self.epsilon * math.pi)

    # ------------------------------------------------------------------------------------------
    # How long an activation holds

    def hold_time(self, latch: np.ndarray, rho: Any) -> np.ndarray:
        r"""The longest an activation holds mode 2 on its way to B [s], per latch row:

        .. math::

            T_B = T'_{\max} + \frac{|B - A|}{\max(|A - c|, ρ/2) \cos(\varepsilon\pi)},

        the time the law needs along the chord A→B: the heading settles within
        :math:`\varepsilon\pi` of B's direction within :math:`T'_{\max}`, then the distance to B
        falls at :math:`v \cos(\varepsilon\pi)` or faster, with :math:`v \ge |p - c| \ge |A - c|`
        on a chord that heads out of the obstacle (:func:`outward_target`; the speed margin
        makes up for a speed disturbance). A continuous-time estimate, not a bound: the sampled
        heading loop overshoots when :math:`k_2\,dt > 1` (at ``dt = 0.3`` the robot comes up to
        3 cm closer to c than A, and most activations outlast it), and the saturated speed or
        turn rate, the certificate's fallback or a disturbance without a speed margin slow the
        robot. Its role is to end the hold of :meth:`holds` in bounded time; an activation that
        outlasts it ends as the paper's does, in X1 after :math:`\tau_D`. On the legs after B of a
        planned way the law also drives while the heading is within ``way_epsilon`` of the leg's
        end, so the distance falls during the turn too, and the same estimate covers each leg.

        A certified activation point lies outside the safety disk, :math:`|A - c| \ge ρ`; under a
        declared bound the avoider sees ρ grown by :math:`g` (within a quarter of the narrowest gap
        and half the goal's room), and A lies outside half of that disk wherever :math:`g \le ρ`.
        One deeper (the reactive trigger, a disturbance beyond the declared bound) is taken at
        :math:`ρ/2`: with :math:`|A - c|` itself the estimate grows without bound as A nears c
        (some 860 s from 1 mm off c on the paper scenario), and the hold would outlast any
        episode; from :math:`ρ/2` it stays within twice the time from the safety circle, and a
        robot slower than that is handed back as the paper's would be.

        :param latch: latch rows ``(c, A, B, active)``, ``(n, 7)``, or with a planned way
            (:meth:`latch_batch`).
        :param rho: the latched obstacle's safety distance ρ [m] as the avoider sees it, per row
            (or one for all).
        """
        c_x, c_y, a_x, a_y, b_x, b_y, _ = latch[:, :_LATCH].T
        reach = np.maximum(np.hypot(a_x - c_x, a_y - c_y), np.maximum(0.5 * rho, _TINY))
        length = np.hypot(b_x - a_x, b_y - a_y)
        turns = 1.0
        if latch.shape[1] > _LATCH:  # a planned way: every leg, each with its turn
            points, count = _way_points(latch)
            legs = np.hypot(*np.diff(points[:, 1:], axis=1).transpose(2, 0, 1))
            length = length + np.sum(np.where(np.arange(_WAYPOINTS - 1) < count[:, None], legs, 0.0), axis=1)
            turns = 1.0 + count
        return turns * self._turn_time() + length / (reach * math.cos(self.epsilon * math.pi))

    def holds_batch(
        self, states: np.ndarray, latch: np.ndarray, layouts: Any, elapsed: np.ndarray
    ) -> np.ndarray:
        """:meth:`holds` for a batch: robots at ``states`` ``(n, 3)`` with latch rows (:meth:`latch_batch`)
        in ``layouts`` (their :class:`~multigoal_env.scenario.LayoutBatch`, as the avoider sees
        them), ``elapsed`` [s] since their activations began; a bool array."""
        c_x, c_y, _, _, _, _, active = latch[:, :_LATCH].T
        x, y = states[:, 0], states[:, 1]
        a_x, a_y, b_x, b_y = _leg(latch, x, y)
        held = (b_x - x) * (b_x - a_x) + (b_y - y) * (b_y - a_y) > 0.0  # en route to B (or on the way)
        held &= active > 0.0
        if layouts.centers.shape[1] == 0:  # no obstacle: none in the way
            return np.zeros_like(held)
        if not held.any():
            return held
        # The latched obstacle: its slot is the one at the latched centre.
        centers = layouts.centers
        offset = np.hypot(centers[..., 0] - c_x[:, None], centers[..., 1] - c_y[:, None])
        offset = np.where(layouts.safety_distances > 0.0, offset, np.inf)
        slot = np.argmin(offset, axis=-1)
        rows = np.arange(len(x))
        rho, big_r = layouts.safety_distances[rows, slot], layouts.release_distances[rows, slot]
        held &= elapsed < self.hold_time(latch, rho)
        goal = (layouts.goals[:, 0], layouts.goals[:, 1])
        radius = self.way_radius(goal, (c_x, c_y), rho, big_r)
        in_the_way = _segment_distance((x, y), goal, (c_x, c_y)) < radius
        if latch.shape[1] > _LATCH:  # on a planned way: while any obstacle walls the way on
            planned = latch[:, _LATCH] > 0.0
            if planned.any():
                real = layouts.safety_distances > 0.0
                walled = self._way_room(
                    (x, y), goal, (centers, layouts.safety_distances, layouts.release_distances), real
                )
                in_the_way = np.where(planned, walled < 0.0, in_the_way)
        return held & in_the_way

    def holds(self, state: Any, scenario: Any, elapsed: float) -> bool:
        """Whether the activation still needs mode 2 ``elapsed`` seconds after it began, whatever
        the release set says: while the straight way from the robot to the goal still passes
        within :meth:`way_radius` of the latched centre, and the robot is on its way to the latched B
        (short of the line through B perpendicular to A→B), for at most :meth:`hold_time`. The
        supervisor wrappers hand control back only once this is False, :math:`\\tau_D` has passed
        and the robot is in X1 (see the class notes). False without a latch.

        :param state: the current state ``(x, y, θ)``.
        :param scenario: the scenario, as for :meth:`act`.
        :param elapsed: the time since the activation began [s].
        """
        if self._latch is None or len(self._latch) != 1:
            return False
        position = np.array([[float(state[0]), float(state[1]), 0.0]])
        held = self.holds_batch(position, self._latch, _one_layout(scenario), np.array([float(elapsed)]))
        return bool(held[0])

    # ------------------------------------------------------------------------------------------
    # The latch

    @property
    def target(self) -> np.ndarray | None:
        """The latched target point B (``(2,)``, or ``(n, 2)`` after a batch), or None."""
        if self._latch is None:
            return None
        b = self._latch[:, 4:6]
        return b[0].copy() if len(b) == 1 else b.copy()

    def _latch_rows(
        self, x: Any, y: Any, goal: Any, centers: Any, rho: Any, big_r: Any, clearances: Any
    ) -> np.ndarray:
        """Latch rows ``(c_x, c_y, A_x, A_y, B_x, B_y, active)`` for robots at ``(x, y)``.

        B is the paper's (turned outwards if need be; beyond :math:`R + m` at the clearing
        distance of :meth:`latch_distance`); with a clearing margin, the far B of the other side
        where the way on from A's side's B is walled (:meth:`_onward`, the class notes); then,
        unless the segment A→B passes through the release disk of another obstacle, that B; if
        it does, with a clearing margin, the B of the release disk's own clearing distance
        (``latch_distance(..., clearing_margin=0.0)``) if its chord is free, and otherwise, with
        the paper's :math:`R^*` (the short step), B as the paper has it, and if
        that is blocked too the intersection on the other side of the line goal–c, and if that
        is blocked too, the point straight out from c at :math:`R^*`.
        """
        if centers.shape[1] == 0:  # no obstacle at all: an inactive latch (the law then rests)
            zero = np.zeros_like(x)
            return np.stack([zero, zero, x, y, x, y, zero], axis=-1)
        if centers.shape[1] == 1:
            c, r, br = centers[:, 0], rho[:, 0], big_r[:, 0]
        else:
            rows = np.arange(len(x))
            pick = np.argmin(clearances, axis=-1)
            c, r, br = centers[rows, pick], rho[rows, pick], big_r[rows, pick]
        active = r > 0.0
        distance = np.hypot(x - c[:, 0], y - c[:, 1])
        a, center, goal_xy = (x, y), (c[:, 0], c[:, 1]), (goal[..., 0], goal[..., 1])
        target = self.latch_distance(a, goal_xy, center, r, br)
        b_x, b_y = self._outward(a, center, target_point(a, goal_xy, center, target), target)
        if centers.shape[1] > 1:
            others = (rho > 0.0) & (np.arange(centers.shape[1]) != pick[:, None])
            if self.clearing_margin:  # the way on from B, before the fallbacks of a blocked chord
                obstacles = (centers, rho, big_r)
                b_x, b_y = self._onward(a, goal_xy, center, target, (b_x, b_y), obstacles, others)
            blocked = self._blocked(a, (b_x, b_y), centers, big_r, others)
            if blocked.any() and self.clearing_margin:
                # A wider way is blocked more often: first the way that clears the release disk
                # only (without it, robots between two obstacles cycled on the short step).
                plain = self.latch_distance(a, goal_xy, center, r, br, clearing_margin=0.0)
                p_x, p_y = self._outward(a, center, target_point(a, goal_xy, center, plain), plain)
                plain_ok = blocked & ~self._blocked(a, (p_x, p_y), centers, big_r, others)
                b_x, b_y = np.where(plain_ok, p_x, b_x), np.where(plain_ok, p_y, b_y)
                blocked = blocked & ~plain_ok
            if blocked.any():
                # Blocked: the short step of the paper's R*, for the fallbacks too (a far B
                # straight out, or on the other side, could lie in a neighbour's disk).
                short = self.target_distance(distance, r, br)
                s_x, s_y = self._outward(a, center, target_point(a, goal_xy, center, short), short)
                short_blocked = self._blocked(a, (s_x, s_y), centers, big_r, others)
                m_x, m_y = self._outward(a, center, target_point(a, goal_xy, center, short, flip=True), short)
                scale = short / np.maximum(distance, _TINY)
                r_x, r_y = c[:, 0] + (x - c[:, 0]) * scale, c[:, 1] + (y - c[:, 1]) * scale
                mirror_blocked = self._blocked(a, (m_x, m_y), centers, big_r, others)
                fallback_x = np.where(short_blocked, np.where(mirror_blocked, r_x, m_x), s_x)
                fallback_y = np.where(short_blocked, np.where(mirror_blocked, r_y, m_y), s_y)
                b_x = np.where(blocked, fallback_x, b_x)
                b_y = np.where(blocked, fallback_y, b_y)
        rows = np.stack([c[:, 0], c[:, 1], x, y, b_x, b_y, active], axis=-1)
        if not self.clearing_margin:
            return rows
        way = np.zeros((len(x), 1 + 2 * (_WAYPOINTS - 1)))
        if centers.shape[1] > 1:
            self._round_the_cluster(rows, way, goal_xy, (centers, rho, big_r), rho > 0.0)
        return np.concatenate([rows, way], axis=1)

    def _round_the_cluster(
        self,
        rows: np.ndarray,
        way: np.ndarray,
        goal: Point,
        obstacles: tuple[np.ndarray, np.ndarray, np.ndarray],
        walls: np.ndarray,
    ) -> None:
        """Where the straight way from the latched B to the goal is still walled (within the
        :meth:`way_radius` of one of ``obstacles``, the latched one included, in a layout of two
        or more), the planned way round the cluster (:func:`agents.way_planner.plan_way`, round
        every obstacle's way radius): B becomes its first waypoint (in ``rows``, in place) and
        ``way`` gets the number of the others and the others (the class notes: *the way round a
        cluster*).

        :param walls: the slots that can wall the way, ``(n, m)``: every real obstacle.
        """
        b = (rows[:, 4], rows[:, 5])
        several = np.count_nonzero(walls, axis=1) > 1  # never round a single obstacle
        walled = np.flatnonzero(several & (self._way_room(b, goal, obstacles, walls) < 0.0))
        if not len(walled):
            return
        centers, rho, big_r = obstacles
        goal_x, goal_y = goal[0][:, None], goal[1][:, None]
        wide = self.way_radius((goal_x, goal_y), (centers[..., 0], centers[..., 1]), rho, big_r)
        paper = big_r + self.margin * (big_r - rho)
        for i in walled:
            start, end = rows[i, 2:4], (float(goal[0][i]), float(goal[1][i]))
            for share in _WAY_SHARES:  # the widest berth that leaves a way
                radii = np.where(rho[i] > 0.0, paper[i] + share * (wide[i] - paper[i]), 0.0)
                points = plan_way(start, end, centers[i], radii)
                if points is not None:
                    break
            if points is None:  # every gap narrower than those berths: the widest that is open
                points = _widest_way(start, end, centers[i], rho[i], radii)
                if points is not None and not len(points):  # straight on at that berth: B is the goal
                    points = np.array([end])
            if points is None or not len(points):
                continue  # no way round (or none needed by the planner's own test): B stands
            points = points[:_WAYPOINTS]
            rows[i, 4:6] = points[0]
            way[i, 0] = len(points) - 1
            way[i, 1 : 1 + 2 * (len(points) - 1)] = points[1:].reshape(-1)

    def _onward(
        self,
        a: Point,
        goal: Point,
        center: Point,
        far: Any,
        b: Point,
        obstacles: tuple[np.ndarray, np.ndarray, np.ndarray],
        others: np.ndarray,
    ) -> Point:
        """B, or the far B of the other side of the line goal–c where the straight way from B to
        the goal is walled by another obstacle and the other side's way has more room from the
        other obstacles (the class notes: *the way on from B*).

        :param a: the activation points A.
        :param goal: the goals.
        :param center: the latched centres c.
        :param far: the distance from c of the far B (:meth:`latch_distance`, with the clearing
            margin; the same on both sides of the line goal–c).
        :param b: the B taken so far.
        :param obstacles: ``(centers, ρ, R)`` of every slot, ``(n, m, 2)``, ``(n, m)``, ``(n, m)``.
        :param others: the slots of the other obstacles, ``(n, m)``.
        """
        room = self._way_room(b, goal, obstacles, others)
        walled = room < 0.0
        if not walled.any():
            return b
        # The far B of latch_distance on the other side of the line goal–c, turned outwards as
        # every B is: the robot goes round the latched obstacle the other way. (Turned outwards,
        # its own way can still pass the latched obstacle: the next activation on it goes on
        # round from there; only the other obstacles' walls are weighed.)
        f_x, f_y = self._outward(a, center, target_point(a, goal, center, far, flip=True), far)
        flip = walled & (self._way_room((f_x, f_y), goal, obstacles, others) > room)
        flip &= ~self._blocked(a, (f_x, f_y), obstacles[0], obstacles[2], others)
        return np.where(flip, f_x, b[0]), np.where(flip, f_y, b[1])

    def _way_room(
        self, b: Point, goal: Point, obstacles: tuple[np.ndarray, np.ndarray, np.ndarray], others: np.ndarray
    ) -> np.ndarray:
        """How far the segment B→goal keeps outside the :meth:`way_radius` of the ``others`` [m]:
        the least over them (negative: the way is walled; ``inf`` without others)."""
        centers, rho, big_r = obstacles
        goal_x, goal_y = goal[0][:, None], goal[1][:, None]
        c = (centers[..., 0], centers[..., 1])
        radius = self.way_radius((goal_x, goal_y), c, rho, big_r)
        gap = _segment_distance((b[0][:, None], b[1][:, None]), (goal_x, goal_y), c) - radius
        return np.min(np.where(others, gap, np.inf), axis=-1)

    def _outward(self, a: Point, center: Point, b: Point, target: Any) -> Point:
        return outward_target(a, center, b, target, min_angle=self.min_angle)

    @staticmethod
    def _blocked(
        a: Point, b: Point, centers: np.ndarray, big_r: np.ndarray, others: np.ndarray
    ) -> np.ndarray:
        """Whether the segment A→B enters the release disk of one of the ``others``."""
        a_x, a_y = a[0][:, None], a[1][:, None]
        b_x, b_y = b[0][:, None], b[1][:, None]
        gap = _segment_distance((a_x, a_y), (b_x, b_y), (centers[..., 0], centers[..., 1])) - big_r
        return np.any(others & (gap < 0.0), axis=-1)

    def latch_batch(self, states: np.ndarray, layouts: Any, trigger_states: np.ndarray) -> np.ndarray:
        """Latch rows for a batch: robot ``i`` at ``states[i]`` in ``layouts`` row ``i``.

        The obstacle is the one of smallest clearance at ``trigger_states[i]``; padded slots
        (``ρ = 0``) are never chosen. Returns ``(n, 7)`` rows ``(c, A, B, active)`` for
        :meth:`act_batch`; with a :attr:`clearing_margin`, ``(n, 30)`` rows: those 7, then the
        number ``k`` of waypoints after B of a way round a cluster (0 without one) and those
        waypoints' coordinates ``(x_1, y_1, ..., x_11, y_11)``, zeros beyond ``k``
        (:meth:`_round_the_cluster`). Every row of one avoider has the same width.
        """
        centers, rho = layouts.centers, layouts.safety_distances
        clearance = None  # with one obstacle slot there is nothing to choose
        if centers.shape[1] > 1:
            probe_x, probe_y = trigger_states[:, 0, None], trigger_states[:, 1, None]
            clearance = np.sqrt((centers[..., 0] - probe_x) ** 2 + (centers[..., 1] - probe_y) ** 2) - rho
            clearance = np.where(rho > 0.0, clearance, np.inf)
        return self._latch_rows(
            states[:, 0], states[:, 1], layouts.goals, centers, rho, layouts.release_distances, clearance
        )

    def act_batch(
        self, states: np.ndarray, latch: np.ndarray, layouts: Any = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(v, ω)`` arrays for robots at ``states`` ``(n, 3)`` with latch rows (:meth:`latch_batch`).

        ``layouts`` (the robots' :class:`~multigoal_env.scenario.LayoutBatch`) tells, past B,
        whether a robot is in X1 and out of which release disk to push it; without it, the
        latched obstacle's release distance is assumed reached past B (the paper's stop).
        """
        c_x, c_y, _, _, _, _, active = latch[:, :_LATCH].T
        pose = (states[:, 0], states[:, 1], states[:, 2])
        a_x, a_y, b_x, b_y, leg = _leg_index(latch, pose[0], pose[1])
        # obstacle_avoider_law, with the law past B evaluated only for the robots past B.
        k2, epsilon, speed_margin = self.k2, self.epsilon, self.speed_margin
        tolerance = np.where(leg > 0, self.way_epsilon, epsilon)
        v, omega, en_route = _toward_target(
            pose, (c_x, c_y), (a_x, a_y), (b_x, b_y), k2, tolerance, speed_margin
        )
        past = np.flatnonzero(~en_route)
        if len(past):
            v[past] = omega[past] = 0.0  # at rest in X1 (the latched release distance, without layouts)
            if layouts is not None and layouts.centers.shape[1]:
                x, y = pose[0][past], pose[1][past]
                centers = layouts.centers[past]
                margin = np.hypot(centers[..., 0] - x[:, None], centers[..., 1] - y[:, None])
                margin = np.where(
                    layouts.safety_distances[past] > 0.0, margin - layouts.release_distances[past], np.inf
                )
                worst = np.argmin(margin, axis=-1)
                rows = np.arange(len(past))
                push = np.flatnonzero(~(margin[rows, worst] >= 0.0))  # outside X1
                if len(push):
                    exit_center = (centers[push, worst[push], 0], centers[push, worst[push], 1])
                    robots = past[push]
                    v[robots], omega[robots] = _out_of_disk(
                        (x[push], y[push], pose[2][robots]), exit_center, k2, epsilon, speed_margin
                    )
        return np.where(active > 0.0, v, 0.0), np.where(active > 0.0, omega, 0.0)

    def reset(self, state: Any, scenario: Any, *, trigger_state: Any = None) -> None:
        """Latch the obstacle, A = the position in ``state``, and B.

        The obstacle is the one of smallest clearance at ``trigger_state`` (the state that left
        X2: the current one, or under predictive triggering the predicted one), default ``state``.
        ``scenario`` is a :class:`~multigoal_env.scenario.Scenario` or anything with its goal and
        obstacle arrays (a decoded observation's layout).
        """
        probe = state if trigger_state is None else trigger_state
        position = np.array([[float(state[0]), float(state[1])]])
        probe_position = np.array([[float(probe[0]), float(probe[1])]])
        self._latch = self.latch_batch(position, _one_layout(scenario), probe_position)

    def act(self, state: Any, scenario: Any) -> tuple[float, float]:
        """``(v, ω)`` [m/s, rad/s] at ``state`` towards the latched B (latched now if need be)."""
        if self._latch is None or len(self._latch) != 1:
            self.reset(state, scenario)
        c_x, c_y, _, _, _, _, active = self._latch[0, :_LATCH].tolist()
        if not active:
            return 0.0, 0.0
        x, y = float(state[0]), float(state[1])
        a_x, a_y, b_x, b_y, leg = (float(v[0]) for v in _leg_index(self._latch, np.array([x]), np.array([y])))
        exit_center, margin = (c_x, c_y), math.inf
        for e_x, e_y, _, big_r in scenario.rows:
            value = math.hypot(x - e_x, y - e_y) - big_r
            if value < margin:
                exit_center, margin = (e_x, e_y), value
        return obstacle_avoider_law(
            (x, y, float(state[2])),
            (c_x, c_y),
            (a_x, a_y),
            (b_x, b_y),
            k2=self.k2,
            epsilon=self.epsilon,
            exit_center=exit_center,
            in_release_set=margin >= 0.0,
            speed_margin=self.speed_margin,
            leg_epsilon=self.way_epsilon if leg > 0 else self.epsilon,
        )

    def _act_observed(self, observed: ObservedState, episode_start: np.ndarray | None) -> tuple[Any, Any]:
        """From observations: latch on the first call, and again where ``episode_start``."""
        states = np.atleast_2d(observed.state)
        n = len(states)
        fresh_needed = self._latch is None or len(self._latch) != n
        if fresh_needed or (episode_start is not None and np.any(episode_start)):
            layout = observed.layout
            layouts = LayoutBatch(
                np.zeros((n, 2)),  # the decoded frame is goal-centred
                np.asarray(layout.centers).reshape(n, -1, 2),
                np.asarray(layout.safety_distances).reshape(n, -1),
                np.asarray(layout.release_distances).reshape(n, -1),
            )
            fresh = self.latch_batch(states, layouts, states)
            if fresh_needed or episode_start is None:
                self._latch = fresh
            else:
                starts = np.broadcast_to(np.asarray(episode_start, dtype=bool).reshape(-1), (n,))
                self._latch = np.where(starts[:, None], fresh, self._latch)
        layout = observed.layout
        layouts = LayoutBatch(
            np.zeros((n, 2)),
            np.asarray(layout.centers).reshape(n, -1, 2),
            np.asarray(layout.safety_distances).reshape(n, -1),
            np.asarray(layout.release_distances).reshape(n, -1),
        )
        v, omega = self.act_batch(states, self._latch, layouts)
        if np.ndim(observed.state) == 1:
            return v[0], omega[0]
        return v, omega


def _widest_way(
    start: np.ndarray, goal: tuple[float, float], centers: np.ndarray, rho: np.ndarray, outer: np.ndarray
) -> np.ndarray | None:
    r"""The way round the disks of the widest common berth that leaves one: radii
    :math:`ρ_k + t` with about the largest :math:`t` in :math:`(0, T]`,
    :math:`T = \max_k(\text{outer}_k - ρ_k)` (:func:`agents.way_planner.plan_way`, :math:`t`
    bisected :data:`_BISECTIONS` times), or None if even :math:`t = 2^{-12} T` leaves none
    (an empty way where the straight way is free at that berth).

    While no disk reaches the goal, larger disks leave no way that smaller ones do not, so a way
    exists exactly for :math:`t` below some :math:`t^*` (for the planner's polygons too, which
    ``tests/agents/test_way_planner.py`` checks on random rings), and the bisection finds the way
    of about the widest bottleneck: the way whose least clearance from the safety disks (as the
    avoider sees them) is about the largest of any way to the goal, its narrowest gap passed
    about the middle (to within twice the polygons' corners, 2 % of the radii each: their own,
    and the back-off below). Beyond the goal's clearance
    the planner lets the way into the goal pass within a disk no deeper than the goal, and a
    larger berth can open a way again (that test shows one): there the bisection still ends on a
    berth that leaves a way, not always the widest. (On the scan's seed 20 the way in needs such
    a berth: 0.223 m, where the disk nearest the goal reaches it at 0.219 m.)
    The way returned is the one at :math:`t^*` less the depth of the polygons' corners,
    :math:`(ρ_k + t^*)(1/\cos(π/\text{sides}) - 1)` for the largest disk (2 % of the radius),
    where that leaves a way (else the way at :math:`t^*`): at :math:`t^*` itself the bottleneck is
    closed to the planner's vertices, and what is left is a single straight segment through it,
    which the way reaches by a detour. On seed 20 the way from (0.799, -0.718) at :math:`t^*` went
    0.25 m back east, away from the goal, to the vertex whose segment threads the pocket's gap,
    and under a constant bias the robots went to and fro between its first two legs; backed off,
    the way bends through the gap from where the robot is (``tests/wrappers/test_liveness.py``).
    A heuristic, not a guarantee of passage: the certificate passes a gap in several steps only
    where a step can end across it, at its reach from both disks (:math:`r(v) + M(φ)` of
    :mod:`wrappers.certificate`, which slower steps and headings along a normal lower), and a
    single long step may cross a narrower gap whole; the way of the widest bottleneck is the one
    where those ends have the most room. Elsewhere it keeps only the berth :math:`t^*` from
    every obstacle, less than the way radii ask. Up to fourteen plans of a few ms, only for
    activations where no wider berth leaves a way.

    :param start: the activation point A.
    :param goal: the goal.
    :param centers: the obstacles' centres ``(m, 2)``.
    :param rho: their safety distances as the avoider sees them ``(m,)`` (0: no obstacle).
    :param outer: the radii that left no way ``(m,)``.
    """
    real = rho > 0.0
    most = float(np.max(np.where(real, outer - rho, 0.0), initial=0.0))
    low, high = 0.0, 1.0
    best = plan_way(start, goal, centers, np.where(real, rho + 2.0**-_BISECTIONS * most, 0.0))
    if best is None:
        return None
    for _ in range(_BISECTIONS):
        share = 0.5 * (low + high)
        points = plan_way(start, goal, centers, np.where(real, rho + share * most, 0.0))
        if points is None:
            high = share
        else:
            low, best = share, points
    # Back off by the polygons' corners: at t* the bottleneck is closed to the planner's
    # vertices, and only a straight segment through it is left (the docstring).
    corner = corner_depth(float(np.max(np.where(real, rho, 0.0))) + low * most)
    if low * most > corner:
        inner = plan_way(start, goal, centers, np.where(real, rho + low * most - corner, 0.0))
        if inner is not None:
            return inner
    return best


def _one_layout(scenario: Any) -> LayoutBatch:
    """One robot's layout from a scenario or a decoded layout, as a batch of one."""
    return LayoutBatch(
        np.asarray(scenario.goal, dtype=np.float64).reshape(1, 2),
        np.asarray(scenario.centers, dtype=np.float64).reshape(1, -1, 2),
        np.asarray(scenario.safety_distances, dtype=np.float64).reshape(1, -1),
        np.asarray(scenario.release_distances, dtype=np.float64).reshape(1, -1),
    )


def _way_points(latch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The points of each row's way, ``(n, 1 + _WAYPOINTS, 2)`` (A, B, the other waypoints; the
    unused ones zeros), and the number of waypoints after B, ``(n,)``."""
    n = len(latch)
    points = np.concatenate(
        [latch[:, 2:6].reshape(n, 2, 2), latch[:, _LATCH + 1 :].reshape(n, _WAYPOINTS - 1, 2)], axis=1
    )
    return points, latch[:, _LATCH]


def _leg(latch: np.ndarray, x: np.ndarray, y: np.ndarray) -> tuple[Any, Any, Any, Any]:
    """``(a_x, a_y, b_x, b_y)``: the leg of the latched way that robots at ``(x, y)`` are on
    (:func:`_leg_index`)."""
    return _leg_index(latch, x, y)[:4]


def _leg_index(latch: np.ndarray, x: np.ndarray, y: np.ndarray) -> tuple[Any, Any, Any, Any, np.ndarray]:
    """``(a_x, a_y, b_x, b_y, leg)``: the leg of the latched way that robots at ``(x, y)`` are on,
    and its number (0: the chord A→B; 1, 2, ...: the legs after B of a planned way).

    Without a planned way (a row of 7, or no waypoint after B), the chord A→B. On a planned way,
    the leg nearest to the robot (the later one of two as near: at the waypoint between them,
    the one that leaves it), or the leg after it once the robot has crossed the line through
    that leg's end perpendicular to it; on the last leg, past that line, the robot is past the
    way's end, as past B. A function of the position alone: the latch row is not written again
    during an activation.
    """
    a_x, a_y, b_x, b_y = latch[:, 2], latch[:, 3], latch[:, 4], latch[:, 5]
    if latch.shape[1] <= _LATCH or not np.any(latch[:, _LATCH] > 0.0):
        return a_x, a_y, b_x, b_y, np.zeros(len(latch), dtype=np.int64)
    points, count = _way_points(latch)
    start, end = points[:, :-1], points[:, 1:]  # leg j: points j -> j + 1
    legs = np.arange(_WAYPOINTS)
    last = count.astype(np.int64)
    near = _segment_distance(
        (start[..., 0], start[..., 1]), (end[..., 0], end[..., 1]), (x[:, None], y[:, None])
    )
    near = np.where(legs <= last[:, None], near, np.inf)
    leg = _WAYPOINTS - 1 - np.argmin(near[:, ::-1], axis=1)  # the later of equals
    rows = np.arange(len(latch))
    s_x, s_y, e_x, e_y = start[rows, leg, 0], start[rows, leg, 1], end[rows, leg, 0], end[rows, leg, 1]
    crossed = (e_x - x) * (e_x - s_x) + (e_y - y) * (e_y - s_y) <= 0.0
    leg = np.where(crossed & (leg < last), leg + 1, leg)
    return start[rows, leg, 0], start[rows, leg, 1], end[rows, leg, 0], end[rows, leg, 1], leg
