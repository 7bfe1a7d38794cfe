r"""The shortest way to the goal round a cluster of obstacles: a visibility graph on a few disks.

The obstacle avoider aims at one target point B about the obstacle it latched. In clutter under
a declared disturbance bound, two obstacles can stand closer than the ways the shield's
certificate asks of both (:meth:`agents.ObstacleAvoider.way_radius`): the gap between them is
closed, and no B about either obstacle has a straight way on to the goal; a robot in front of
the gap went from one obstacle's avoider to the other's and back. :func:`plan_way` gives the
avoider a way round the whole cluster instead.

*The problem.* Given a start :math:`A`, the goal :math:`g` and disks :math:`(c_k, s_k)`, find a
shortest polygonal way from :math:`A` to :math:`g` that enters no open disk. Each disk is
replaced by the regular polygon of ``sides`` vertices circumscribed about it (its vertices at
:math:`s_k / \cos(\pi/\text{sides})` from :math:`c_k`, so every edge of the polygon lies outside
the disk, touching it at its middle); a vertex inside another disk is dropped. The nodes are
:math:`A`, :math:`g` and the vertices left; two nodes are joined when the segment between them
keeps at least :math:`s_k` from every :math:`c_k`; Dijkstra's algorithm on the lengths gives the
way. Every segment of it keeps out of every disk. Round disks whose gaps are wide against the
polygons' corners it is at most :math:`1/\cos(\pi/\text{sides})` longer than the shortest way
(2 % with 16 sides; within 0.8 % of the closed form round one disk, and within that factor of a
256-gon's way in 400 random layouts of up to six, in a red-team run); through a gap narrower than
about :math:`s_k (1/\cos(\pi/\text{sides}) - 1)` the vertices fall inside the neighbour and
the way goes round both disks (two unit disks 1 cm apart: 5.95 m against 4.18 m): it is a way,
not always the shortest.

*Starts and goals inside a disk.* The avoider plans from its activation point, which the shield
takes close to an obstacle, often within its way radius, and in a closed gap within two. A
segment from :math:`A` must keep at least :math:`\min(s_k, |A - c_k|)` from :math:`c_k`: it may
start inside a disk but never goes deeper into it; the same for the segments into the goal.

The disks are few (a clutter layout has at most six obstacles), so the graph has at most about a
hundred nodes: building and searching it takes a few milliseconds, once per activation, and only
for activations whose straight way on is walled. The visibility test runs disk by disk, so its
memory grows as the square of the nodes, not their square times the disks; with more than
:data:`MOST_DISKS` disks no way is planned (None), as the time grows as the square of the nodes
times the disks (about a second at 40).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["MOST_DISKS", "SIDES", "corner_depth", "plan_way"]

SIDES = 16
"""Vertices of the polygon that replaces each disk."""
MOST_DISKS = 16
"""The most disks a way is planned round (:func:`plan_way` returns None beyond)."""

_SLACK = 1e-9
"""[m] Rounding allowed in the tests of a segment against a disk."""


def corner_depth(radius: float, sides: int = SIDES) -> float:
    """How far the polygon that replaces a disk of ``radius`` stands out beyond it at its corners
    [m]: :math:`s (1/\\cos(\\pi/\\text{sides}) - 1)`, 2 % of the radius with 16 sides."""
    return radius * (1.0 / math.cos(math.pi / sides) - 1.0)


def _segment_distances(p: np.ndarray, q: np.ndarray, centers: np.ndarray) -> np.ndarray:
    """``|c_k - segment(p_i, q_i)|``: ``p``, ``q`` ``(..., 2)``, ``centers`` ``(m, 2)`` -> ``(..., m)``."""
    u = (q - p)[..., None, :]
    w = centers - p[..., None, :]
    length2 = np.sum(u * u, axis=-1)
    t = np.clip(np.sum(w * u, axis=-1) / np.maximum(length2, 1e-300), 0.0, 1.0)
    return np.hypot(w[..., 0] - t * u[..., 0], w[..., 1] - t * u[..., 1])


def plan_way(
    start: tuple[float, float],
    goal: tuple[float, float],
    centers: np.ndarray,
    radii: np.ndarray,
    *,
    sides: int = SIDES,
) -> np.ndarray | None:
    """The way from ``start`` to ``goal`` round the disks, as its waypoints between them.

    :param start: the start :math:`A` [m].
    :param goal: the goal :math:`g` [m].
    :param centers: the disks' centres ``(m, 2)`` [m].
    :param radii: their radii ``(m,)`` [m]; a disk of radius 0 or less is left out.
    :param sides: the polygon's vertices per disk (at least 3).
    :return: the waypoints ``(k, 2)`` in order (``k = 0``: the straight way is free), or None when
        no way round the disks exists (the goal enclosed, or the start), or when the straight way
        is not free and there are more than :data:`MOST_DISKS` disks.
    """
    if isinstance(sides, bool) or not isinstance(sides, int) or sides < 3:
        raise ValueError(f"Expected `sides` to be an int >= 3, actually: {sides!r}")
    centers = np.asarray(centers, dtype=np.float64)
    radii = np.asarray(radii, dtype=np.float64)
    if centers.ndim != 2 or centers.shape[1] != 2 or radii.shape != centers.shape[:1]:
        raise ValueError(
            f"Expected `centers` of shape (m, 2) and `radii` of shape (m,), actually: {centers.shape} "
            f"and {radii.shape}"
        )
    for name, value in (("start", start), ("goal", goal)):
        if np.shape(value) != (2,) or not np.all(np.isfinite(value)):
            raise ValueError(f"Expected `{name}` to be two finite numbers, actually: {value!r}")
    if not (np.all(np.isfinite(centers)) and np.all(np.isfinite(radii))):
        raise ValueError("Expected finite `centers` and `radii`")
    real = radii > 0.0
    centers, radii = centers[real], radii[real]
    a = np.asarray(start, dtype=np.float64)
    g = np.asarray(goal, dtype=np.float64)
    from_start = np.minimum(radii, np.hypot(*(a - centers).T)) - _SLACK
    into_goal = np.minimum(radii, np.hypot(*(g - centers).T)) - _SLACK
    inner = radii - _SLACK
    if len(radii) == 0 or np.all(_segment_distances(a, g, centers) >= np.minimum(from_start, into_goal)):
        return np.zeros((0, 2))
    if len(radii) > MOST_DISKS:
        return None
    angles = 2.0 * math.pi * np.arange(sides) / sides
    ring = np.stack([np.cos(angles), np.sin(angles)], axis=-1) / math.cos(math.pi / sides)
    vertices = (centers[:, None, :] + radii[:, None, None] * ring).reshape(-1, 2)
    outside = np.all(np.hypot(*(vertices[:, None, :] - centers).transpose(2, 0, 1)) >= inner, axis=1)
    nodes = np.concatenate([a[None], vertices[outside], g[None]])
    n = len(nodes)
    # Which pairs see each other: each segment's least distance to every centre, against the
    # disk's radius (from the start and into the goal: the exemptions above).
    visible = np.ones((n, n), dtype=bool)
    for k in range(len(radii)):  # disk by disk: (n, n) arrays only
        distance = _segment_distances(nodes[:, None, :], nodes[None, :, :], centers[k : k + 1])[..., 0]
        need = np.full((n, n), inner[k])
        need[0, :] = need[:, 0] = min(inner[k], from_start[k])
        need[-1, :] = need[:, -1] = min(inner[k], into_goal[k])
        need[0, -1] = need[-1, 0] = min(inner[k], from_start[k], into_goal[k])
        visible &= distance >= need
    lengths = np.where(visible, np.hypot(*(nodes[:, None, :] - nodes[None, :, :]).transpose(2, 0, 1)), np.inf)
    np.fill_diagonal(lengths, np.inf)
    # Dijkstra from node 0 to node n - 1 on the dense graph.
    best = np.full(n, np.inf)
    best[0] = 0.0
    previous = np.full(n, -1)
    done = np.zeros(n, dtype=bool)
    while True:
        current = int(np.argmin(np.where(done, np.inf, best)))
        if done[current] or not math.isfinite(best[current]):
            return None
        if current == n - 1:
            break
        done[current] = True
        through = best[current] + lengths[current]
        better = ~done & (through < best)
        best[better] = through[better]
        previous[better] = current
    way = []
    node = previous[n - 1]
    while node > 0:
        way.append(nodes[node])
        node = previous[node]
    return np.array(way[::-1]).reshape(-1, 2)
