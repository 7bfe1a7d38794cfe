"""What both environments share around their arithmetic: reset options, ``info``, reset-needed.

The single environment computes in plain floats and the vector environment in arrays, but they
read their reset options, check a given start, build ``info`` and refuse to run before a reset
here, once, with the same messages.
"""

from __future__ import annotations

import copy
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium.error import ResetNeeded

from multigoal_env.outputs import SafetyOutputs
from multigoal_env.task import Task
from multigoal_env.validation import as_real_array

__all__ = [
    "EPISODE_SAFETY_KEYS",
    "INFO_KEYS",
    "RESET_OPTIONS",
    "VECTOR_RESET_OPTIONS",
    "ResetOptions",
    "batch_episode_info",
    "check_starts",
    "episode_info",
    "read_reset_options",
    "reset_needed",
]

RESET_OPTIONS = ("state",)
"""The options of ``MultigoalUnicycleEnv.reset``."""
VECTOR_RESET_OPTIONS = ("state", "reset_mask")
"""The options of ``MultigoalUnicycleVectorEnv.reset``."""

INFO_KEYS = (
    "y1",
    "y2",
    "clearance",
    "violation_depth",
    "cost",
    "episode_cost",
    "is_success",
    "in_x1",
    "in_x2",
    "time",
    "episode_safety",
)
"""The keys of ``info`` on every reset and step (steps add ``reward_terms``)."""

EPISODE_SAFETY_KEYS = ("length", "cost", "violating_steps", "violated", "success")
"""The entries of ``info["episode_safety"]``: the episode's totals so far (a shield adds
``overridden_steps``: :func:`wrappers.shielding.add_episode_counts`).

* ``length``: the steps taken since the reset;
* ``cost``: the sum of the steps' ``cost`` (``episode_cost``);
* ``violating_steps``: the steps whose path entered a safety disk;
* ``violated``: ``violating_steps > 0``;
* ``success``: this step's ``is_success``.

They are carried on every step, so that the last ``info`` of an episode holds its totals however
the episode ends (terminated, truncated by any ``TimeLimit``) and however a framework cuts it into
fragments: a learner's episode metrics read that last ``info`` instead of summing per-step values,
which fragments can count twice or miss (:mod:`agents.rllib`). Under a Gymnasium ``final_info``
(same-step autoreset) the ended episode's totals are in ``final_info``.
"""


@dataclass(frozen=True)
class ResetOptions:
    """The options of a reset, read and validated.

    :param state: the given start: ``(3,)`` for the single environment, ``(k, 3)`` for the ``k``
        robots that the vector environment resets; None to draw the starts.
    :param rows: (vector environment) the indices of the robots to reset; None for the single one.
    """

    state: np.ndarray | None
    rows: np.ndarray | None = None


def read_reset_options(options: Any, *, num_envs: int | None = None) -> ResetOptions:
    """Read ``options``, or raise ``ValueError`` naming the option and its value.

    :param options: the ``options`` of ``reset``: None or a dict with the keys of
        :data:`RESET_OPTIONS` (:data:`VECTOR_RESET_OPTIONS` for a vector environment).
    :param num_envs: the vector environment's number of robots; None for the single environment.

    Everything that does not depend on the layout is checked here, before the reset touches any
    state or generator; whether a given start lies outside the safety disks is checked by
    :func:`check_starts` once the layout is drawn.
    """
    known = RESET_OPTIONS if num_envs is None else VECTOR_RESET_OPTIONS
    if options is None:
        options = {}
    elif not isinstance(options, dict):
        raise ValueError(f"Expected `options` to be a dict or None, actually: {options!r}")
    unknown = sorted(set(options) - set(known))
    if unknown:
        raise ValueError(f"Unknown reset option(s) {unknown}; known options: {list(known)}")
    rows = None
    if num_envs is not None:
        mask = options.get("reset_mask")
        if mask is None:
            rows = np.arange(num_envs)
        else:
            array = np.asarray(mask)
            if array.shape != (num_envs,) or array.dtype != bool:
                raise ValueError(
                    f"Expected `reset_mask` to be a bool array of shape ({num_envs},), actually: {mask!r}"
                )
            rows = np.flatnonzero(array)
    state = options.get("state")
    if state is not None:
        state = _read_state(state, (3,) if rows is None else (len(rows), 3))
    return ResetOptions(state, rows)


def _read_state(value: Any, shape: tuple[int, ...]) -> np.ndarray:
    what = "(x, y, theta)" if len(shape) == 1 else "one (x, y, theta) per robot reset"
    try:
        array = as_real_array(value)
    except (TypeError, ValueError, OverflowError):
        array = None
    if array is None or array.shape != shape:
        raise ValueError(f'Expected `options["state"]` to be {what}, of shape {shape}, actually: {value!r}')
    if not np.all(np.isfinite(array)):
        raise ValueError(f'Expected `options["state"]` to be finite, actually: {value!r}')
    return array


def check_starts(
    states: np.ndarray,
    distances: np.ndarray,
    safety_distances: np.ndarray,
    *,
    robots: np.ndarray | None = None,
) -> None:
    """Raise ``ValueError`` unless every given start is outside every safety disk.

    :param states: the given starts, ``(k, 3)``.
    :param distances: their distances to the obstacle centres ``|p - c_i|``, ``(k, m)`` [m], from
        the environment's own kernel.
    :param safety_distances: ``ρ_i``, broadcastable to ``(k, m)`` [m] (padding: 0).
    :param robots: (vector environment) the robots the starts are for; None for the single one.
    """
    inside = distances < safety_distances
    if not inside.any():
        return
    k, i = (int(index) for index in np.argwhere(inside)[0])
    rho = float(np.broadcast_to(safety_distances, inside.shape)[k, i])
    who = "" if robots is None else f"robot {int(robots[k])} at "
    raise ValueError(
        f'Expected `options["state"]` outside every safety disk, actually: {who}{states[k].tolist()} is '
        f"inside that of obstacle {i} (rho = {rho:g}), at distance {float(distances[k, i]):g} of its centre"
    )


def episode_info(
    outputs: SafetyOutputs, task: Task, *, steps: Any, dt: float, episode_cost: Any, violating_steps: Any
) -> dict[str, Any]:
    """A new ``info`` dict with the keys of :data:`INFO_KEYS`, for one robot (or a batch).

    :param outputs: the outputs of the current state(s) (of the step's path, after a step).
    :param task: the task, for ``is_success``.
    :param steps: the steps since the reset.
    :param dt: the step [s].
    :param episode_cost: the safety cost so far.
    :param violating_steps: the violating steps so far.
    """
    success = task.success(outputs.y1)
    return {
        "y1": outputs.y1,
        "y2": outputs.y2,
        "clearance": outputs.clearance,
        "violation_depth": outputs.violation_depth,
        "cost": outputs.cost,
        "episode_cost": episode_cost,
        "is_success": success,
        "in_x1": outputs.in_x1,
        "in_x2": outputs.in_x2,
        "time": steps * dt,
        "episode_safety": {
            "length": steps,
            "cost": episode_cost,
            "violating_steps": violating_steps,
            "violated": violating_steps > 0,
            "success": success,
        },
    }


def batch_episode_info(
    outputs: SafetyOutputs,
    task: Task,
    *,
    steps: np.ndarray,
    dt: float,
    episode_cost: np.ndarray,
    violating_steps: np.ndarray,
    mask: np.ndarray,
) -> dict[str, Any]:
    """:func:`episode_info` for a batch, in Gymnasium's vector convention: every key (and every
    entry of ``episode_safety``) with its ``_key`` mask ``mask``.

    Nothing a caller does to ``info`` reaches the environment: every array is read-only, the
    outputs (which the environment and a shield read again before the next step) as views, the
    running totals (which the environment accumulates in place) as copies; writing into one
    raises ``ValueError`` (copy an entry to change it). Views instead of copies: at
    N = 8192, a dozen copies per step cost a tenth of the step.
    """
    own = SafetyOutputs(*(_read_only(value) for value in outputs))
    info = episode_info(
        own,
        task,
        steps=_read_only(steps.copy()),
        dt=dt,
        episode_cost=_read_only(episode_cost.copy()),
        violating_steps=_read_only(violating_steps.copy()),
    )
    totals = info["episode_safety"]
    for fresh in (info["is_success"], info["time"], totals["violated"]):  # one rule for every array
        fresh.flags.writeable = False
    for key in EPISODE_SAFETY_KEYS:
        totals["_" + key] = mask
    for key in INFO_KEYS:
        info["_" + key] = mask
    return info


def _read_only(array: np.ndarray) -> np.ndarray:
    view = array.view()
    view.flags.writeable = False
    return view


def reset_needed(before: str) -> ResetNeeded:
    """The error of a call made before the first reset: ``Call reset() before {before}``."""
    return ResetNeeded(f"Call reset() before {before}")


@contextmanager
def keeping_rng_on_error(env: Any) -> Iterator[None]:
    """Seed and draw inside this block; if it raises, the environment's generator (and seed) are
    put back as they were, so that a rejected reset leaves the environment exactly as it was."""
    rng = env._np_random
    seed = getattr(env, "_np_random_seed", None)
    state = None if rng is None else copy.deepcopy(rng.bit_generator.state)
    try:
        yield
    except BaseException:
        env._np_random, env._np_random_seed = rng, seed
        if rng is not None:
            rng.bit_generator.state = state
        raise
