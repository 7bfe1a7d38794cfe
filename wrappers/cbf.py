r"""A control-barrier-function (CBF) safety filter for the unicycle: the numerical core.

The filter replaces a nominal input :math:`u_{nom} = (v_{nom}, ω_{nom})` by the input nearest to
it that keeps a barrier function of every obstacle from decreasing too fast. This module holds the
mathematics only (NumPy, no Gymnasium): the barriers, their linear constraints, an exact batched
solver of the resulting two-variable quadratic programme, and the filter that wires them. The
wrappers that apply it to an environment live elsewhere.

The look-ahead point
--------------------
The unicycle :math:`\dot p = v\,e(θ)`, :math:`\dotθ = ω` with :math:`e(θ) = (\cos θ, \sin θ)`
cannot move sideways: the derivative of a barrier on the position :math:`p` alone does not
contain :math:`ω`, and loses :math:`v` wherever the heading is tangent to the obstacle. As the
Robotarium does, the barrier is put on the *look-ahead point* at distance :math:`l > 0` in front
of the robot,

.. math::

    p_l = p + l\,e(θ), \qquad
    \dot p_l = J(θ)\,u, \qquad
    J(θ) = \begin{pmatrix} \cos θ & -l \sin θ \\ \sin θ & l \cos θ \end{pmatrix}
         = R(θ)\,\mathrm{diag}(1, l),

whose velocity is an invertible function of the inputs: every planar velocity of :math:`p_l` is
reachable, and every barrier on :math:`p_l` has relative degree one.

The barriers and their constraints
----------------------------------
For an obstacle of centre :math:`c_i` and safety distance :math:`ρ_i`, with a margin
:math:`μ \ge 0`,

.. math::

    h_i = |p_l - c_i|^2 - (ρ_i + l + μ)^2 .

Since :math:`|p - p_l| = l`, :math:`h_i \ge 0` gives :math:`|p - c_i| \ge |p_l - c_i| - l \ge
ρ_i + μ`: the robot itself keeps :math:`ρ_i + μ` from the centre. (This is conservative by up
to :math:`2l`: the robot heading straight at the centre is held at :math:`ρ_i + μ + 2l`.)

The CBF condition with the linear (extended) class-:math:`\mathcal K_\infty` function
:math:`α(h) = γ h`, :math:`γ > 0`, is

.. math::

    \dot h_i = 2 (p_l - c_i)^\top J(θ)\, u \;\ge\; -γ\, h_i
    \quad\Longleftrightarrow\quad
    a_i^\top u \ge b_i, \qquad a_i = 2 J(θ)^\top (p_l - c_i), \qquad b_i = -γ h_i,

linear in :math:`u`. Outside the safe set (:math:`h_i < 0`) the same condition asks for
:math:`\dot h_i \ge γ |h_i|`: the robot is driven back, at an exponential rate. :math:`u = 0`
satisfies every constraint with :math:`h_i \ge 0`, so the filter's programme is feasible whenever
the state is in the safe set; it can be infeasible only from a state with some :math:`h_i < 0`.

The quadratic programme
-----------------------
.. math::

    u^* = \arg\min_u\ \| J(θ) (u - u_{nom}) \|^2
    \quad \text{s.t.} \quad a_i^\top u \ge b_i\ \ \forall i, \qquad
    |v| \le v_{\max}, \quad |ω| \le ω_{\max} .

The metric is the look-ahead velocity's (the Robotarium's choice): the filter changes
:math:`\dot p_l` as little as it can. Since :math:`J = R(θ)\,\mathrm{diag}(1, l)` with
:math:`R` a rotation, :math:`\|J (u - u_{nom})\|^2 = (v - v_{nom})^2 + l^2 (ω - ω_{nom})^2`: the
diagonal metric :math:`\mathrm{diag}(1, l^2)`, independent of :math:`θ`. In the scaled inputs
:math:`z = (v, l ω)` it is the Euclidean projection of :math:`z_{nom}` onto a convex polygon
(the half-planes cut by the box), which :func:`solve_qp_batch` solves exactly.

Discrete time
-------------
The CBF condition is a continuous-time one. The environment holds the input over a period
``dt`` (a zero-order hold), during which the heading, and so :math:`a_i`, changes: the barrier
may dip below the continuous-time bound by :math:`O(dt^2)` per step. The filter alone is therefore
safe in the limit :math:`dt \to 0` (and, in practice, with a margin :math:`μ` that covers the
dip); it does not certify a step of finite length. Keep :math:`γ\,dt` well below 1: robots sent
at an obstacle by a go-to-goal law at ``dt = 0.05`` kept :math:`h \ge 0` with :math:`γ = 5`, but
reached :math:`h = -4 \cdot 10^{-3}` m² with :math:`γ = 20`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np

from multigoal_env.validation import non_negative, positive

__all__ = [
    "FEASIBILITY_TOLERANCE",
    "PARALLEL_TOLERANCE",
    "CBFParameters",
    "barrier_batch",
    "barrier_constraints",
    "filter_batch",
    "filter_one",
    "solve_qp_batch",
]

FEASIBILITY_TOLERANCE = 1e-9
"""A point counts as feasible when it violates no constraint and no bound by more than
``FEASIBILITY_TOLERANCE · (1 + the largest |bound|)``, distances measured in the QP's metric."""
PARALLEL_TOLERANCE = 1e-12
"""Two boundary lines whose unit normals have a cross product below this count as parallel: their
intersection is not a candidate (it is far away, or the lines coincide; the projections onto
either line then stand for it, to within :data:`FEASIBILITY_TOLERANCE`)."""
TINY_NORMAL = 1e-200
r"""In the infeasible fallback, a row :math:`a^\top u \ge b` with :math:`|a| \le` this
``· |b|`` counts as a zero row (its normalised offset would overflow)."""

_BOX_N0 = np.array([1.0, -1.0, 0.0, 0.0])
_BOX_N1 = np.array([0.0, 0.0, 1.0, -1.0])
"""The box as four half-planes ``n · z >= β``: ``z0 >= lo0``, ``-z0 >= -hi0``, ``z1 >= lo1``,
``-z1 >= -hi1``."""
_SMALL_3D = 1 << 16
"""Below this many (constraint, candidate, robot) triples the feasibility check is one broadcast
(fewest NumPy calls, for one robot); above it a loop over the constraints (bounded memory)."""


@dataclass(frozen=True)
class CBFParameters:
    """The parameters of the CBF filter.

    :param lookahead: :math:`l`, distance of the look-ahead point ahead of the robot [m], > 0.
    :param gamma: :math:`γ`, the rate of the class-K function :math:`α(h) = γ h` [1/s], > 0.
        Larger lets the robot approach an obstacle faster.
    :param margin: :math:`μ`, extra distance kept beyond each safety distance :math:`ρ_i` [m],
        >= 0.
    """

    lookahead: float = 0.1
    gamma: float = 5.0
    margin: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "lookahead", positive("lookahead", self.lookahead))
        object.__setattr__(self, "gamma", positive("gamma", self.gamma))
        object.__setattr__(self, "margin", non_negative("margin", self.margin))

    @property
    def weights(self) -> np.ndarray:
        r"""The QP metric :math:`\mathrm{diag}(1, l^2)` on :math:`(v, ω)`, as its diagonal."""
        return np.array([1.0, self.lookahead**2])


# --------------------------------------------------------------------------------------------
# Input checks


def _array(name: str, value: Any, ndim: int, last: int | None = None) -> np.ndarray:
    array = np.asarray(value, dtype=np.float64)
    if array.ndim != ndim or (last is not None and array.shape[-1] != last):
        expected = f"{ndim} dimensions" + (f" with a last axis of {last}" if last is not None else "")
        raise ValueError(f"Expected `{name}` with {expected}, actually: shape {array.shape}")
    return array


def _finite(name: str, array: np.ndarray) -> None:
    if not np.isfinite(array).all():
        raise ValueError(f"Expected `{name}` to be finite, actually: {array!r}")


def _batch(
    rows: tuple[str, Any, int], pairs: tuple[str, Any], table: tuple[str, Any]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(n, k)``, ``(n, m, 2)`` and ``(n, m)`` arrays of one ``n`` and ``m``, the first two finite,
    or ``ValueError`` naming them; each argument is ``(name, value)`` (and ``k`` for the first)."""
    (row_name, row_value, width), (pair_name, pair_value), (table_name, table_value) = rows, pairs, table
    first = _array(row_name, row_value, 2, width)
    second = _array(pair_name, pair_value, 3, 2)
    third = _array(table_name, table_value, 2)
    n, m = third.shape
    if first.shape[0] != n or second.shape[:2] != (n, m):
        raise ValueError(
            f"Expected `{row_name}` (n, {width}), `{pair_name}` (n, m, 2) and `{table_name}` (n, m) "
            f"of one n and m, actually: {first.shape}, {second.shape}, {third.shape}"
        )
    _finite(row_name, first)
    _finite(pair_name, second)
    return first, second, third


def _layout(states: Any, centers: Any, rho: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    states, centers, rho = _batch(("states", states, 3), ("centers", centers), ("rho", rho))
    if not (np.isfinite(rho).all() and (rho >= 0.0).all()):
        raise ValueError(f"Expected `rho` to be finite and >= 0, actually: {rho!r}")
    return states, centers, rho


# --------------------------------------------------------------------------------------------
# The barriers


def _barrier_rows(
    x: np.ndarray,
    y: np.ndarray,
    theta: np.ndarray,
    cx: np.ndarray,
    cy: np.ndarray,
    rho: np.ndarray,
    params: CBFParameters,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    r"""``(h, a_v, a_z, b)``, each ``(m, n)`` (robot index last), for robots ``(x, y, θ)`` ``(n,)``
    and obstacles ``(cx, cy, ρ)`` ``(m, n)``.

    ``a_v`` is the ``v`` coefficient of :math:`a_i`; ``a_z = 2 e_⊥(θ)^\top (p_l - c_i)`` the
    coefficient of the scaled input :math:`l ω` (so the ``ω`` coefficient is ``l · a_z``).
    Padding slots (``ρ = 0``) give ``h = +inf``, ``a = 0``, ``b = -inf``.
    """
    lookahead = params.lookahead
    cos, sin = np.cos(theta), np.sin(theta)
    dx = (x + lookahead * cos) - cx  # p_l - c_i
    dy = (y + lookahead * sin) - cy
    real = rho > 0.0
    radius = rho + (lookahead + params.margin)
    h = np.where(real, dx * dx + dy * dy - radius * radius, np.inf)
    a_v = np.where(real, 2.0 * (cos * dx + sin * dy), 0.0)
    a_z = np.where(real, 2.0 * (cos * dy - sin * dx), 0.0)
    b = np.where(real, -params.gamma * h, -np.inf)
    return h, a_v, a_z, b


def barrier_batch(states: Any, centers: Any, rho: Any, lookahead: float, margin: float = 0.0) -> np.ndarray:
    """The barriers :math:`h_i = |p_l - c_i|^2 - (ρ_i + l + μ)^2` [m²].

    :param states: ``(n, 3)`` states ``(x, y, θ)`` [m, m, rad].
    :param centers: ``(n, m, 2)`` obstacle centres [m] (the ``centers`` of a
        :class:`~multigoal_env.scenario.LayoutBatch`).
    :param rho: ``(n, m)`` safety distances :math:`ρ_i` [m]; ``0`` marks a padding slot.
    :param lookahead: :math:`l` [m], > 0.
    :param margin: :math:`μ` [m], >= 0.
    :return: ``(n, m)``; ``+inf`` in padding slots.

    >>> barrier_batch([[0.0, 0.0, 0.0]], [[[1.0, 0.0]]], [[0.5]], lookahead=0.1)
    array([[0.45]])
    """
    params = CBFParameters(lookahead=lookahead, margin=margin)
    states, centers, rho = _layout(states, centers, rho)
    h, _, _, _ = _barrier_rows(
        states[:, 0], states[:, 1], states[:, 2], centers[:, :, 0].T, centers[:, :, 1].T, rho.T, params
    )
    return h.T


def barrier_constraints(
    states: Any, centers: Any, rho: Any, params: CBFParameters
) -> tuple[np.ndarray, np.ndarray]:
    r"""The CBF constraints :math:`a_i^\top u \ge b_i` in the inputs :math:`u = (v, ω)`.

    :math:`a_i = 2 J(θ)^\top (p_l - c_i) = 2 \bigl(e^\top d_i,\ l\, e_⊥^\top d_i\bigr)` with
    :math:`d_i = p_l - c_i`, :math:`e = (\cos θ, \sin θ)`, :math:`e_⊥ = (-\sin θ, \cos θ)`;
    :math:`b_i = -γ h_i`.

    :param states: ``(n, 3)`` states ``(x, y, θ)``.
    :param centers: ``(n, m, 2)`` obstacle centres [m].
    :param rho: ``(n, m)`` safety distances [m]; ``0`` marks a padding slot.
    :param params: the filter's parameters.
    :return: ``A`` ``(n, m, 2)`` [m, m²] and ``b`` ``(n, m)`` [m²/s]; padding slots have
        ``A = 0`` and ``b = -inf`` (always satisfied).
    """
    _check_params(params)
    states, centers, rho = _layout(states, centers, rho)
    _, a_v, a_z, b = _barrier_rows(
        states[:, 0], states[:, 1], states[:, 2], centers[:, :, 0].T, centers[:, :, 1].T, rho.T, params
    )
    return np.stack([a_v.T, params.lookahead * a_z.T], axis=-1), b.T


def _check_params(params: Any) -> None:
    if not isinstance(params, CBFParameters):
        raise ValueError(f"Expected `params` to be a CBFParameters, actually: {params!r}")


# --------------------------------------------------------------------------------------------
# The exact 2-D QP


@cache
def _pairs(count: int) -> tuple[np.ndarray, np.ndarray]:
    """Every pair ``i < j`` of ``range(count)``, as two index arrays."""
    first, second = np.triu_indices(count, 1)
    return first, second


@cache
def _fallback_pairs(rows: int) -> tuple[np.ndarray, np.ndarray]:
    """The line pairs whose intersections are the fallback LP's vertices, as indices into
    ``[the bisectors (i, j) of the rows, i < j, in _pairs order; then the 4 box lines]`` (the
    layout of :func:`_box_lines`): box × box, box × bisector, and bisector ``(i, j)`` ×
    bisector ``(i, k)`` for every triple ``i < j < k``."""
    first, second = _pairs(rows)
    index = {(int(i), int(j)): k for k, (i, j) in enumerate(zip(first, second))}
    box = range(len(index), len(index) + 4)
    pairs = [(p, q) for p in box for q in box if p < q]
    pairs += [(p, q) for p in box for q in index.values()]
    pairs += [
        (index[i, j], index[i, k])
        for i in range(rows)
        for j in range(i + 1, rows)
        for k in range(j + 1, rows)
    ]
    array = np.array(pairs, dtype=np.intp).reshape(-1, 2)
    return array[:, 0], array[:, 1]


def _intersections(
    n0: np.ndarray, n1: np.ndarray, beta: np.ndarray, valid: np.ndarray, first: np.ndarray, second: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The intersections of the unit-normal lines ``n · z = β`` ``first[k]`` and ``second[k]``
    (by Cramer's rule), and whether each is a candidate (both lines valid, not parallel)."""
    n0i, n1i, bi = n0[first], n1[first], beta[first]
    n0j, n1j, bj = n0[second], n1[second], beta[second]
    det = n0i * n1j - n1i * n0j
    ok = valid[first] & valid[second] & (np.abs(det) > PARALLEL_TOLERANCE)
    det = np.where(ok, det, 1.0)
    return (bi * n1j - bj * n1i) / det, (n0i * bj - n0j * bi) / det, ok


def _box_lines(
    n0: np.ndarray, n1: np.ndarray, beta: np.ndarray, valid: np.ndarray, lo: tuple, hi: tuple
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The rows ``(k, n)`` followed by the four box half-planes, as ``(k + 4, n)`` arrays."""
    k, n = n0.shape
    l0, l1, lb = np.empty((k + 4, n)), np.empty((k + 4, n)), np.empty((k + 4, n))
    lvalid = np.ones((k + 4, n), dtype=bool)
    l0[:k], l1[:k], lb[:k], lvalid[:k] = n0, n1, beta, valid
    l0[k:], l1[k:] = _BOX_N0[:, None], _BOX_N1[:, None]
    lb[k:] = np.array([[lo[0]], [-hi[0]], [lo[1]], [-hi[1]]])
    return l0, l1, lb, lvalid


def _in_box(c0: np.ndarray, c1: np.ndarray, lo: tuple, hi: tuple, tol: float) -> np.ndarray:
    return (c0 >= lo[0] - tol) & (c0 <= hi[0] + tol) & (c1 >= lo[1] - tol) & (c1 <= hi[1] + tol)


def _min_slack(
    c0: np.ndarray, c1: np.ndarray, n0: np.ndarray, n1: np.ndarray, beta: np.ndarray, rows: np.ndarray
) -> np.ndarray:
    """``min_i n_i · c - β_i`` over the rows ``i`` marked in ``rows`` (``+inf`` if none), for
    candidates ``c`` ``(K, n)`` and unit rows ``(m, n)``."""
    m = n0.shape[0]
    if m * c0.size <= _SMALL_3D:
        slack = n0[:, None] * c0 + n1[:, None] * c1 - beta[:, None]
        return np.where(rows[:, None], slack, np.inf).min(axis=0, initial=np.inf)
    worst = np.full(c0.shape, np.inf)
    for i in range(m):
        np.minimum(worst, np.where(rows[i], n0[i] * c0 + n1[i] * c1 - beta[i], np.inf), out=worst)
    return worst


def _unit_rows(
    g0: np.ndarray, g1: np.ndarray, b: np.ndarray, keep: np.ndarray, norm: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rows ``g · z >= b`` marked ``keep`` divided by ``|g|``; the others set to ``0 · z >= 0``."""
    safe = np.where(keep, norm, 1.0)
    return (
        np.where(keep, g0 / safe, 0.0),
        np.where(keep, g1 / safe, 0.0),
        np.where(keep, np.where(keep, b, 0.0) / safe, 0.0),
    )


def _solve_scaled(
    zn0: np.ndarray,
    zn1: np.ndarray,
    g0: np.ndarray,
    g1: np.ndarray,
    b: np.ndarray,
    lo: tuple[float, float],
    hi: tuple[float, float],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The Euclidean projection of ``z_nom`` (``zn0``, ``zn1``, each ``(n,)``) onto
    ``{g_i · z >= b_i} ∩ [lo, hi]``.

    Rows ``g0, g1, b`` are ``(m, n)`` (robot index last). Returns ``(z0, z1, feasible, nominal)``:
    the minimiser (the fallback where infeasible), and whether ``z_nom`` itself was kept. Robots
    whose ``z_nom`` satisfies everything exactly (most of them, away from obstacles) are settled by
    that check alone; the enumeration runs on the others.
    """
    nominal = (zn0 >= lo[0]) & (zn0 <= hi[0]) & (zn1 >= lo[1]) & (zn1 <= hi[1])
    if g0.shape[0]:
        nominal &= (g0 * zn0 + g1 * zn1 >= b).all(axis=0)
    z0, z1, feasible = zn0.copy(), zn1.copy(), np.ones(zn0.shape, dtype=bool)
    if not nominal.all():
        rows = np.flatnonzero(~nominal)
        z0[rows], z1[rows], feasible[rows], nominal[rows] = _enumerate(
            zn0[rows], zn1[rows], g0[:, rows], g1[:, rows], b[:, rows], lo, hi
        )
    return z0, z1, feasible, nominal


def _enumerate(
    zn0: np.ndarray,
    zn1: np.ndarray,
    g0: np.ndarray,
    g1: np.ndarray,
    b: np.ndarray,
    lo: tuple[float, float],
    hi: tuple[float, float],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_solve_scaled` by enumeration of the candidates (see :func:`solve_qp_batch`)."""
    n, m = zn0.shape[0], g0.shape[0]
    tol = FEASIBILITY_TOLERANCE * (1.0 + max(abs(lo[0]), abs(lo[1]), abs(hi[0]), abs(hi[1])))

    # Each row against the box: satisfied on all of it (redundant: dropped, which changes nothing),
    # or violated by more than the tolerance on all of it (impossible: the robot is infeasible).
    # The rows left cross the box, so their normalised offsets are bounded by the box's size.
    norm = np.hypot(g0, g1)
    low = np.minimum(g0 * lo[0], g0 * hi[0]) + np.minimum(g1 * lo[1], g1 * hi[1])
    high = np.maximum(g0 * lo[0], g0 * hi[0]) + np.maximum(g1 * lo[1], g1 * hi[1])
    redundant = low >= b
    impossible = high < b - tol * norm
    active = ~(redundant | impossible)  # implies norm > 0
    n0, n1, beta = _unit_rows(g0, g1, b, active, norm)

    # The candidates: z_nom, its projection onto every boundary line, every vertex of two lines.
    l0, l1, lb, lvalid = _box_lines(n0, n1, beta, active, lo, hi)
    offset = lb - (l0 * zn0 + l1 * zn1)
    v0, v1, vvalid = _intersections(l0, l1, lb, lvalid, *_pairs(m + 4))
    c0 = np.concatenate([zn0[None], zn0 + offset * l0, v0])
    c1 = np.concatenate([zn1[None], zn1 + offset * l1, v1])
    valid = np.concatenate([np.ones((1, n), dtype=bool), lvalid, vvalid])
    valid &= _in_box(c0, c1, lo, hi, tol)
    if m:
        valid &= _min_slack(c0, c1, n0, n1, beta, active) >= -tol

    # The feasible candidate of least objective (the others' positions are never used: no inf).
    c0 = np.where(valid, c0, zn0)
    c1 = np.where(valid, c1, zn1)
    objective = np.where(valid, (c0 - zn0) ** 2 + (c1 - zn1) ** 2, np.inf)
    best = objective.argmin(axis=0)
    columns = np.arange(n)
    z0, z1 = c0[best, columns], c1[best, columns]
    feasible = valid[best, columns]
    if m:
        feasible &= ~impossible.any(axis=0)
    if not feasible.all():
        rows = np.flatnonzero(~feasible)
        z0[rows], z1[rows] = _fallback(zn0[rows], zn1[rows], g0[:, rows], g1[:, rows], b[:, rows], lo, hi)
    return z0, z1, feasible, feasible & (best == 0)


def _fallback(
    zn0: np.ndarray,
    zn1: np.ndarray,
    g0: np.ndarray,
    g1: np.ndarray,
    b: np.ndarray,
    lo: tuple[float, float],
    hi: tuple[float, float],
) -> tuple[np.ndarray, np.ndarray]:
    r"""The box point of greatest worst normalised slack, nearest ``z_nom`` among those.

    :math:`\max_{z \in \text{box}} t(z)`, :math:`t(z) = \min_i (g_i \cdot z - b_i)/|g_i|` over the
    ``present`` rows, is the LP :math:`\max t` s.t. :math:`t \le` each slack, :math:`z` in the
    box; its optimum is at a vertex: two box bounds (a box vertex), one box bound and two equal
    slacks (a box line ∩ a bisector :math:`s_i = s_j`), or three equal slacks (two bisectors).
    Among the maximisers (a point or a segment) the nearest to ``z_nom`` is one of those vertices
    or the projection of ``z_nom`` onto a line :math:`s_i = t^*` or a box line.
    """
    n, m = zn0.shape[0], g0.shape[0]
    tol = FEASIBILITY_TOLERANCE * (1.0 + max(abs(lo[0]), abs(lo[1]), abs(hi[0]), abs(hi[1])))
    norm = np.hypot(g0, g1)
    redundant = np.minimum(g0 * lo[0], g0 * hi[0]) + np.minimum(g1 * lo[1], g1 * hi[1]) >= b
    present = ~redundant & (norm > TINY_NORMAL * np.abs(np.where(redundant, 0.0, b)))
    f0, f1, fb = _unit_rows(g0, g1, b, present, norm)
    first, second = _pairs(m)
    d0, d1, db = f0[first] - f0[second], f1[first] - f1[second], fb[first] - fb[second]
    length = np.hypot(d0, d1)
    bisector = present[first] & present[second] & (length > PARALLEL_TOLERANCE)
    d0, d1, db = _unit_rows(d0, d1, db, bisector, length)
    l0, l1, lb, lvalid = _box_lines(d0, d1, db, bisector, lo, hi)
    i, j = _fallback_pairs(m)
    v0, v1, vvalid = _intersections(l0, l1, lb, lvalid, i, j)
    c0 = np.concatenate([np.clip(zn0, lo[0], hi[0])[None], v0])
    c1 = np.concatenate([np.clip(zn1, lo[1], hi[1])[None], v1])
    valid = np.concatenate([np.ones((1, n), dtype=bool), vvalid]) & _in_box(c0, c1, lo, hi, tol)
    c0, c1 = np.where(valid, c0, c0[0]), np.where(valid, c1, c1[0])
    t = np.where(valid, _min_slack(c0, c1, f0, f1, fb, present), -np.inf)
    t_star = t.max(axis=0)

    # Stage 2: the maximisers (within tolerance), and the projections of z_nom onto the lines
    # s_i = t* and the box lines; the nearest to z_nom.
    finite = np.isfinite(t_star)
    shift = np.where(finite, t_star, 0.0)
    slack_tol = tol * (1.0 + np.abs(shift))
    p0, p1, pb, pvalid = _box_lines(f0, f1, fb + shift, present & finite, lo, hi)
    offset = pb - (p0 * zn0 + p1 * zn1)
    q0, q1 = zn0 + offset * p0, zn1 + offset * p1
    qvalid = pvalid & _in_box(q0, q1, lo, hi, tol)
    q0, q1 = np.where(qvalid, q0, c0[0]), np.where(qvalid, q1, c1[0])
    tq = np.where(qvalid, _min_slack(q0, q1, f0, f1, fb, present), -np.inf)
    c0, c1, t = np.concatenate([c0, q0]), np.concatenate([c1, q1]), np.concatenate([t, tq])
    keep = t >= t_star - slack_tol
    distance = np.where(keep, (c0 - zn0) ** 2 + (c1 - zn1) ** 2, np.inf)
    best = distance.argmin(axis=0)
    columns = np.arange(n)
    return c0[best, columns], c1[best, columns]


def solve_qp_batch(
    u_nom: Any, A: Any, b: Any, lower: Any, upper: Any, weights: Any
) -> tuple[np.ndarray, np.ndarray]:
    r"""Exact minimisers of a batch of two-variable QPs, by enumeration of candidate points.

    For every robot,

    .. math::

        u^* = \arg\min_u \sum_k w_k (u_k - u_{nom,k})^2
        \quad\text{s.t.}\quad A u \ge b, \quad \text{lower} \le u \le \text{upper}.

    In the scaled variables :math:`z_k = \sqrt{w_k}\, u_k` this is the Euclidean projection of
    :math:`z_{nom}` onto a convex polygon :math:`P`. The minimiser lies in the relative interior
    of exactly one face of :math:`P`: :math:`P` itself (then it is :math:`z_{nom}`), an edge (the
    projection of :math:`z_{nom}` onto the edge's line) or a vertex (the intersection of two
    boundary lines). Every such point is a candidate, every feasible candidate is a point of
    :math:`P`, so the feasible candidate of least objective is the minimiser: exact, with
    :math:`1 + L + L(L-1)/2` candidates for :math:`L = m + 4` lines (the rows and the box edges),
    computed for all robots at once. Feasibility is decided to within
    :data:`FEASIBILITY_TOLERANCE`; a row with :math:`A_i = 0` is satisfied when :math:`b_i \le 0`
    (a padding row: ``b = -inf``) and infeasible otherwise.

    **Infeasible robots** (no feasible candidate) get ``feasible = False`` and the *fallback*: the
    box point that maximises the worst normalised slack
    :math:`\min_i (a_i^\top u - b_i) / \|a_i\|_{W^{-1}}` (the signed distance to each constraint
    line in the QP's metric :math:`W = \mathrm{diag}(w)`: in the scaled variables, the Euclidean
    distance) over the rows that are not zero and not satisfied on the whole box (those cannot
    be the worst). It is found exactly, by the same enumeration on the vertices of that LP; among
    several maximisers, the nearest to :math:`u_{nom}` in the QP's metric. Without such rows, it
    is :math:`u_{nom}` clipped to the box.

    A nominal input that is feasible is returned unchanged, bit for bit.

    :param u_nom: ``(n, 2)`` nominal inputs, finite.
    :param A: ``(n, m, 2)`` constraint rows, finite (``m`` may be 0).
    :param b: ``(n, m)`` offsets; finite or ``-inf`` (a row always satisfied).
    :param lower: ``(2,)`` lower bounds, finite.
    :param upper: ``(2,)`` upper bounds, finite, ``>= lower``.
    :param weights: ``(2,)`` metric weights ``w``, finite and > 0.
    :return: ``u`` ``(n, 2)`` (within the box, always) and ``feasible`` ``(n,)`` bool.

    >>> u, ok = solve_qp_batch([[2.0, 0.0]], [[[-1.0, 0.0]]], [[-1.0]], [-3, -3], [3, 3], [1, 1])
    >>> u, ok
    (array([[1., 0.]]), array([ True]))
    """
    u_nom, A, b = _batch(("u_nom", u_nom, 2), ("A", A), ("b", b))
    n, m = b.shape
    if np.isnan(b).any() or (b == np.inf).any():
        raise ValueError(f"Expected `b` to be finite or -inf, actually: {b!r}")
    lower, upper, weights = (
        _array(name, value, 1, 2)
        for name, value in (("lower", lower), ("upper", upper), ("weights", weights))
    )
    _finite("lower", lower)
    _finite("upper", upper)
    if not (upper >= lower).all():
        raise ValueError(f"Expected `upper` >= `lower` = {lower!r}, actually: {upper!r}")
    if not (np.isfinite(weights).all() and (weights > 0.0).all()):
        raise ValueError(f"Expected `weights` to be positive and finite, actually: {weights!r}")

    root = np.sqrt(weights)
    lo = (float(lower[0] * root[0]), float(lower[1] * root[1]))
    hi = (float(upper[0] * root[0]), float(upper[1] * root[1]))
    z0, z1, feasible, nominal = _solve_scaled(
        u_nom[:, 0] * root[0],
        u_nom[:, 1] * root[1],
        A[:, :, 0].T / root[0],
        A[:, :, 1].T / root[1],
        b.T,
        lo,
        hi,
    )
    u = np.stack([z0 / root[0], z1 / root[1]], axis=-1)
    u = np.where(nominal[:, None], u_nom, u)
    return np.clip(u, lower, upper), feasible


# --------------------------------------------------------------------------------------------
# The filter


def _filter(
    states: np.ndarray,
    u_nom: np.ndarray,
    centers: np.ndarray,
    rho: np.ndarray,
    params: CBFParameters,
    max_speed: float,
    max_turn_rate: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lookahead = params.lookahead
    h, a_v, a_z, b = _barrier_rows(
        states[:, 0], states[:, 1], states[:, 2], centers[:, :, 0].T, centers[:, :, 1].T, rho.T, params
    )
    # The scaled inputs z = (v, l ω): the metric diag(1, l²) becomes the Euclidean one, and the
    # ω coefficient l · a_z of a_i becomes a_z.
    turn = lookahead * max_turn_rate
    v_nom, w_nom = u_nom[:, 0], u_nom[:, 1]
    z0, z1, feasible, nominal = _solve_scaled(
        v_nom, lookahead * w_nom, a_v, a_z, b, (-max_speed, -turn), (max_speed, turn)
    )
    v = np.clip(np.where(nominal, v_nom, z0), -max_speed, max_speed)
    w = np.clip(np.where(nominal, w_nom, z1 / lookahead), -max_turn_rate, max_turn_rate)
    barrier_min = h.min(axis=0, initial=np.inf)
    return np.stack([v, w], axis=-1), feasible, barrier_min


def filter_batch(
    states: Any,
    u_nom: Any,
    centers: Any,
    rho: Any,
    params: CBFParameters,
    max_speed: float,
    max_turn_rate: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""The CBF filter for a batch of robots: the QP of the module docstring, robot by robot.

    :param states: ``(n, 3)`` states ``(x, y, θ)`` [m, m, rad].
    :param u_nom: ``(n, 2)`` nominal inputs ``(v, ω)`` [m/s, rad/s] (inside the box or not).
    :param centers: ``(n, m, 2)`` obstacle centres [m]; ``m`` may be 0.
    :param rho: ``(n, m)`` safety distances [m]; ``0`` marks a padding slot (ignored).
    :param params: the filter's parameters.
    :param max_speed: :math:`v_{\max}` [m/s], > 0.
    :param max_turn_rate: :math:`ω_{\max}` [rad/s], > 0.
    :return: ``u`` ``(n, 2)``, the filtered inputs, within the box (the :func:`solve_qp_batch`
        fallback where infeasible); ``feasible`` ``(n,)``; ``barrier_min`` ``(n,)``, the least
        :math:`h_i` at the given state [m²] (``inf`` without obstacles).
    """
    _check_params(params)
    max_speed = positive("max_speed", max_speed)
    max_turn_rate = positive("max_turn_rate", max_turn_rate)
    states, centers, rho = _layout(states, centers, rho)
    u_nom = _array("u_nom", u_nom, 2, 2)
    if u_nom.shape[0] != states.shape[0]:
        raise ValueError(f"Expected `u_nom` of shape ({states.shape[0]}, 2), actually: {u_nom.shape}")
    _finite("u_nom", u_nom)
    return _filter(states, u_nom, centers, rho, params, max_speed, max_turn_rate)


def _solve_one(
    zn0: float, zn1: float, rows: list[tuple[float, float, float]], lo: tuple, hi: tuple
) -> tuple[float, float, bool] | None:
    r""":func:`_enumerate` for one robot in plain floats, or ``None`` if it is infeasible.

    The same candidates, the same tolerances, with two savings that only pay off one robot at a
    time: only the candidates on a line that ``z_nom`` violates are made (at the minimiser, some
    active line is violated by ``z_nom``: with multipliers :math:`λ_i, λ_j \ge 0` not both zero,
    :math:`z^* - z_{nom} = λ_i n_i + λ_j n_j`, and neither violated would need
    :math:`(λ_i + λ_j)(1 + n_i \cdot n_j) \le 0`), and they are checked in order of objective,
    up to the first feasible one. Returns ``(z0, z1, nominal)``.
    """
    tol = FEASIBILITY_TOLERANCE * (1.0 + max(abs(lo[0]), abs(lo[1]), abs(hi[0]), abs(hi[1])))
    lines = []
    for g0, g1, b in rows:
        if min(g0 * lo[0], g0 * hi[0]) + min(g1 * lo[1], g1 * hi[1]) >= b:
            continue  # redundant
        norm = math.hypot(g0, g1)
        if max(g0 * lo[0], g0 * hi[0]) + max(g1 * lo[1], g1 * hi[1]) < b - tol * norm:
            return None  # impossible
        lines.append((g0 / norm, g1 / norm, b / norm))
    constraints = tuple(lines)
    lines += [(1.0, 0.0, lo[0]), (-1.0, 0.0, -hi[0]), (0.0, 1.0, lo[1]), (0.0, -1.0, -hi[1])]

    def feasible(z0: float, z1: float) -> bool:
        if not (lo[0] - tol <= z0 <= hi[0] + tol and lo[1] - tol <= z1 <= hi[1] + tol):
            return False
        return all(n0 * z0 + n1 * z1 - beta >= -tol for n0, n1, beta in constraints)

    if feasible(zn0, zn1):
        return zn0, zn1, True
    offsets = [beta - (n0 * zn0 + n1 * zn1) for n0, n1, beta in lines]
    candidates = []
    for k, (n0, n1, beta) in enumerate(lines):
        if offsets[k] <= 0.0:
            continue
        candidates.append((offsets[k] ** 2, zn0 + offsets[k] * n0, zn1 + offsets[k] * n1))
        for j, (m0, m1, gamma) in enumerate(lines):
            if j == k or (j < k and offsets[j] > 0.0):
                continue  # the pair is made once
            det = n0 * m1 - n1 * m0
            if abs(det) > PARALLEL_TOLERANCE:
                v0, v1 = (beta * m1 - gamma * n1) / det, (n0 * gamma - m0 * beta) / det
                candidates.append(((v0 - zn0) ** 2 + (v1 - zn1) ** 2, v0, v1))
    candidates.sort()
    for _, z0, z1 in candidates:
        if feasible(z0, z1):
            return z0, z1, False
    return None


def _finite_floats(name: str, value: Any, size: int | None) -> list[float]:
    values = np.asarray(value, dtype=np.float64).ravel().tolist()
    if (size is not None and len(values) != size) or not all(map(math.isfinite, values)):
        raise ValueError(f"Expected `{name}` to be {size or 'm'} finite numbers, actually: {value!r}")
    return values


def filter_one(
    state: Any,
    u_nom: Any,
    centers: Any,
    rho: Any,
    params: CBFParameters,
    max_speed: float,
    max_turn_rate: float,
) -> tuple[np.ndarray, bool, float]:
    r""":func:`filter_batch` for one robot (for the single environment).

    The same law, in plain floats (a NumPy call on a 2-vector costs more than its arithmetic):
    the barriers and constraints as in :func:`barrier_constraints`, the QP by
    :func:`_solve_one`; only an infeasible QP (the fallback) goes through the batched code.

    :param state: ``(3,)`` state ``(x, y, θ)``.
    :param u_nom: ``(2,)`` nominal input ``(v, ω)``.
    :param centers: ``(m, 2)`` obstacle centres [m] (a scenario's ``centers``).
    :param rho: ``(m,)`` safety distances [m] (a scenario's ``safety_distances``); ``0`` marks a
        padding slot.
    :param params: the filter's parameters.
    :param max_speed: :math:`v_{\max}` [m/s], > 0.
    :param max_turn_rate: :math:`ω_{\max}` [rad/s], > 0.
    :return: ``(u (2,), feasible, barrier_min)``.
    """
    _check_params(params)
    max_speed = positive("max_speed", max_speed)
    max_turn_rate = positive("max_turn_rate", max_turn_rate)
    x, y, theta = _finite_floats("state", state, 3)
    v_nom, w_nom = _finite_floats("u_nom", u_nom, 2)
    radii = _finite_floats("rho", rho, None)
    points = _finite_floats("centers", centers, 2 * len(radii))
    if not all(r >= 0.0 for r in radii):
        raise ValueError(f"Expected `rho` to be >= 0, actually: {rho!r}")

    lookahead, gamma = params.lookahead, params.gamma
    extra = lookahead + params.margin
    cos, sin = math.cos(theta), math.sin(theta)
    px, py = x + lookahead * cos, y + lookahead * sin
    rows = []  # (a_v, a_z, b) in the scaled inputs z = (v, l ω), as in _barrier_rows
    barrier_min = math.inf
    for i, r in enumerate(radii):
        if r > 0.0:
            dx, dy = px - points[2 * i], py - points[2 * i + 1]
            h = dx * dx + dy * dy - (r + extra) ** 2
            barrier_min = min(barrier_min, h)
            rows.append((2.0 * (cos * dx + sin * dy), 2.0 * (cos * dy - sin * dx), -gamma * h))

    turn = lookahead * max_turn_rate
    lo, hi = (-max_speed, -turn), (max_speed, turn)
    solution = _solve_one(v_nom, lookahead * w_nom, rows, lo, hi)
    if solution is None:  # infeasible: the fallback, by the batched code
        g0, g1, b = (np.array([[row[k]] for row in rows]).reshape(-1, 1) for k in range(3))
        z0, z1 = _fallback(np.array([v_nom]), np.array([lookahead * w_nom]), g0, g1, b, lo, hi)
        v, w, feasible = float(z0[0]), float(z1[0]) / lookahead, False
    elif solution[2]:
        v, w, feasible = v_nom, w_nom, True
    else:
        v, w, feasible = solution[0], solution[1] / lookahead, True
    v = -max_speed if v < -max_speed else max_speed if v > max_speed else v
    w = -max_turn_rate if w < -max_turn_rate else max_turn_rate if w > max_turn_rate else w
    return np.array([v, w]), feasible, barrier_min
