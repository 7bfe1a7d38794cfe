r"""The unicycle and its exact zero-order-hold flow.

The paper's plant (Section IV-A) with the input disturbance of Theorem 1 added to the inputs:

.. math::

    \dot x = (v + d_v)\cos\theta, \qquad \dot y = (v + d_v)\sin\theta, \qquad
    \dot\theta = \omega + d_\omega .

The environment holds the inputs constant over each control period ``dt`` (a zero-order hold).
With constant inputs the flow has a closed form, so no numerical integrator is used. Writing
:math:`h = \omega\,dt/2`, the robot turns by :math:`2h` and moves along the chord of its circular
arc, whose length is :math:`v\,dt\,\sin(h)/h` and whose direction is the mean heading
:math:`\theta + h`:

.. math::

    \theta^+ = \theta + 2h, \qquad
    \begin{pmatrix} x^+ \\ y^+ \end{pmatrix} =
    \begin{pmatrix} x \\ y \end{pmatrix} + v\,dt\,\frac{\sin h}{h}
    \begin{pmatrix} \cos(\theta + h) \\ \sin(\theta + h) \end{pmatrix}.

This is the textbook form :math:`x^+ = x + \frac{v}{\omega}(\sin\theta^+ - \sin\theta)` rewritten
with the sum-to-product identities. The textbook form cancels catastrophically as
:math:`\omega \to 0`; this one does not (``sin(h)/h`` is exact to rounding for every ``h``, with
the straight-line limit ``v dt`` at ``h = 0``), so no threshold on :math:`|\omega\,dt|` is needed.

This module imports no Gymnasium: it is the plant alone.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from multigoal_env.mathops import ops_for


def flow(x: Any, y: Any, theta: Any, v: Any, omega: Any, dt: float) -> tuple[Any, Any, Any]:
    """Exact ZOH flow of the unicycle over ``dt``, elementwise.

    :param x: abscissa of the position [m]; ``x`` to ``omega`` are floats or arrays of one shape.
    :param y: ordinate of the position [m].
    :param theta: heading [rad]. The result is not wrapped.
    :param v: forward speed over the period, disturbance included [m/s].
    :param omega: turn rate over the period, disturbance included [rad/s].
    :param dt: duration of the period [s].
    :return: ``(x⁺, y⁺, θ⁺)``, of the kind (float or array) of the inputs.
    """
    ops = ops_for(x, y, theta, v, omega)
    half_turn = 0.5 * omega * dt
    chord = v * dt * ops.sinc(half_turn)
    cos_mean, sin_mean = ops.cos_sin(theta + half_turn)
    return x + chord * cos_mean, y + chord * sin_mean, theta + 2.0 * half_turn


def step(states: np.ndarray, v: Any, omega: Any, dt: float) -> np.ndarray:
    """Exact ZOH flow for one state ``(3,)`` or a batch ``(n, 3)`` of states ``(x, y, θ)``.

    ``v`` and ``omega`` are floats or arrays broadcastable to the batch shape ``states.shape[:-1]``.
    The same elementwise law as :func:`flow` (which the single environment calls on floats).

    >>> step(np.array([0.0, 0.0, 0.0]), v=2.0, omega=0.0, dt=0.5)
    array([1., 0., 0.])
    """
    states = np.asarray(states, dtype=np.float64)
    if states.shape[-1:] != (3,):
        raise ValueError(f"Expected `states` of shape (3,) or (n, 3), actually: {states.shape}")
    batch = states.shape[:-1]
    v = np.broadcast_to(np.asarray(v, dtype=np.float64), batch)
    omega = np.broadcast_to(np.asarray(omega, dtype=np.float64), batch)
    x, y, theta = flow(states[..., 0], states[..., 1], states[..., 2], v, omega, dt)
    return np.stack([x, y, theta], axis=-1)
