"""What every shield is, whatever it decides with: the contract, the checks and the info keys.

A *shield* is a wrapper whose ``step`` takes the **nominal** action (from whoever acts: an analytic
controller, a learned policy, random actions) and hands the environment an action of its own. The
project ships two kinds: the paper's switching supervisor (:class:`wrappers.SupervisorWrapper`,
:class:`wrappers.VectorSupervisorWrapper`) and a control-barrier-function filter
(:class:`wrappers.CBFSafetyFilter`, :class:`wrappers.VectorCBFSafetyFilter`). Both

* read the nominal action exactly as the environment would apply it (validated, clipped to the
  action box, cast to the action space's dtype: :func:`read_nominal`), so that what the shield
  checks is what would happen;
* refuse, at construction, an environment whose actions pass through a wrapper the shield cannot
  see through, another shield included (:func:`check_shielded_env`): the outer shield would
  certify an action that the inner one changes, or one step of several that a wrapper takes;
* report :data:`SHIELD_STEP_KEYS` in ``info`` on every step (arrays of one row per robot for the
  vector shields, with Gymnasium's ``_key`` masks: :func:`add_vector_info`), beside their own keys;
* count the episode's overridden steps (those whose applied action is the shield's own) in
  ``info["episode_safety"]``, beside the environment's totals (:data:`SHIELD_EPISODE_KEYS`,
  :func:`add_episode_counts`).

The harness measures every shield through these keys alone (the correction
``|applied - nominal|``, the chattering of the applied action, the intervention share): it knows
nothing of how a shield decides.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from multigoal_env.action import read_action
from multigoal_env.vector_env import MultigoalUnicycleVectorEnv

__all__ = [
    "IS_SHIELD",
    "SHIELD_EPISODE_KEYS",
    "SHIELD_STEP_KEYS",
    "add_episode_counts",
    "add_vector_info",
    "check_no_action_transform",
    "check_shielded_env",
    "check_stepped_once",
    "read_nominal",
    "read_nominal_batch",
    "step_base",
]

IS_SHIELD = "is_shield"
"""The class attribute (``True``) that marks a wrapper as a shield, for :func:`check_no_action_transform`."""

SHIELD_STEP_KEYS = ("nominal_action", "applied_action")
"""What every shield adds to ``info`` on every step: the nominal action as the environment would
have applied it, and the action it applied instead (equal when the shield let it through)."""

SHIELD_EPISODE_KEYS = ("overridden_steps",)
"""What every shield adds to ``info["episode_safety"]`` (the environment's episode totals,
:data:`multigoal_env.episode.EPISODE_SAFETY_KEYS`): the steps of the episode so far on which it
applied an action of its own (the supervisor: its mode-2 steps; the CBF filter: the steps on
which it changed the nominal action)."""


def check_no_action_transform(env: Any, *, wrapper: str) -> None:
    """``TypeError`` if a wrapper that the shield cannot see through stands between the shield
    and the base environment.

    The shield predicts the one step that the base environment takes under the action it hands
    down. A wrapper in between that changes the action (``RescaleAction``, ``ClipAction``, any
    ``gymnasium.ActionWrapper``, or another shield: :data:`IS_SHIELD`) would make it certify one
    action while another is applied; one that steps the environment more than once, or resets it,
    within a ``step`` (``RepeatAction``, ``MaxAndSkipObservation``, ``Autoreset``), or steps it
    within a ``reset``, would apply steps that nobody certified. So every layer in between must
    take its ``step`` and its ``reset`` from a class known to hand the action down once, unchanged
    (:func:`_passes_actions_through`: Gymnasium's observation and reward wrappers, its time limit,
    checkers, statistics, normalisation of rewards, frame stacking and rendering wrappers; SB3's
    ``Monitor``); any other ``step`` or ``reset`` of its own is refused, naming the layer. The
    hooks those classes call (an ``observation()``, a ``reward()``) are user code that this
    cannot vouch for: the shields check at every step that the environment took one step
    (:func:`check_stepped_once`).
    """
    import gymnasium as gym

    layer = env
    while layer is not layer.unwrapped:
        name = type(layer).__name__
        if getattr(type(layer), IS_SHIELD, False):
            raise TypeError(
                f"{wrapper} must see the actions its environment applies, but {name} "
                "is a shield that changes them on the way down; use one shield per environment"
            )
        if isinstance(layer, (gym.ActionWrapper, gym.vector.VectorActionWrapper)):
            raise TypeError(
                f"{wrapper} must see the actions its environment applies, but {name} "
                "transforms them on the way down; wrap the shield inside it instead, e.g. "
                f"{name}({wrapper}(env), ...)"
            )
        for method in ("step", "reset"):
            owner = next(k for k in type(layer).__mro__ if method in k.__dict__)
            known = owner in _passes_actions_through() or _full_name(owner) in _PASSES_ACTIONS_THROUGH
            if not known:
                raise TypeError(
                    f"{wrapper} must see every step its environment takes, but {name} has a "
                    f"{method}() of its own ({owner.__qualname__}.{method}) that the shield cannot "
                    "see through: it could change, repeat or skip the step, or step the environment "
                    f"unseen; wrap the shield inside it instead, e.g. {name}({wrapper}(env), ...)"
                )
        layer = layer.env


_PASSES_ACTIONS_THROUGH = frozenset({"stable_baselines3.common.monitor.Monitor"})
"""Wrappers of other libraries that hand the action down once, unchanged, and do not step in
``reset``, by name (not imported for the check): SB3's ``Monitor``, which ``make_vec_env(...,
wrapper_class=SupervisorWrapper)`` puts under the shield."""


def _full_name(cls: type) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


@functools.cache
def _passes_actions_through() -> frozenset[type]:
    """The wrapper classes whose ``step`` hands the action down once, unchanged, and whose
    ``reset`` does not step (read from Gymnasium's sources): the layers a shield sees through."""
    import gymnasium as gym
    from gymnasium import wrappers
    from gymnasium.wrappers import vector

    return frozenset(
        {
            gym.Wrapper,
            gym.ObservationWrapper,
            gym.RewardWrapper,
            wrappers.TimeLimit,
            wrappers.OrderEnforcing,
            wrappers.PassiveEnvChecker,
            wrappers.RecordEpisodeStatistics,
            wrappers.NormalizeReward,
            wrappers.FrameStackObservation,
            wrappers.TimeAwareObservation,
            wrappers.HumanRendering,
            wrappers.RecordVideo,
            wrappers.RenderCollection,
            gym.vector.VectorWrapper,
            gym.vector.VectorObservationWrapper,
            gym.vector.VectorRewardWrapper,
            vector.VectorizeTransformObservation,
            vector.RecordEpisodeStatistics,
            vector.NormalizeReward,
            vector.RecordVideo,
            vector.HumanRendering,
        }
    )


def check_shielded_env(env: Any, base_type: type, *, wrapper: str) -> Any:
    """The base environment of ``env``, if it is a ``base_type`` that the shield sees whole.

    :param env: what the shield wraps (possibly wrapped itself, e.g. ``gymnasium.make`` output).
    :param base_type: the environment class the shield is written for.
    :param wrapper: the shield's name, for the messages.
    :raises TypeError: another kind of environment, or an action wrapper in between.
    """
    base = env.unwrapped
    if not isinstance(base, base_type):
        raise TypeError(f"{wrapper} wraps a {base_type.__name__}, actually: {type(base).__name__}")
    check_no_action_transform(env, wrapper=wrapper)
    return base


def add_episode_counts(info: dict[str, Any], counts: dict[str, Any], mask: np.ndarray | None = None) -> None:
    """Put a shield's episode counts (:data:`SHIELD_EPISODE_KEYS`) into ``info["episode_safety"]``.

    :param info: the environment's step or reset ``info`` (or a ``final_info``).
    :param counts: the counts, one value (one row per robot for a vector shield).
    :param mask: a vector shield's mask of every robot, for the ``_key`` masks; None otherwise
        (and for ``final_info``, which carries no masks).
    """
    totals = info["episode_safety"]
    totals.update(counts)
    if mask is not None:
        for key in counts:
            totals["_" + key] = mask


def read_nominal(action: Any, dtype: Any) -> np.ndarray:
    """One robot's nominal action as its environment applies it: ``(2,)`` of the action dtype.

    A plain array of that dtype and shape inside the box is that reading already and is copied
    (the comparisons are False for NaN); anything else goes through
    :func:`~multigoal_env.action.read_action` and its errors.
    """
    if type(action) is np.ndarray and action.dtype == dtype and action.shape == (2,):
        a0, a1 = action.tolist()
        if -1.0 <= a0 <= 1.0 and -1.0 <= a1 <= 1.0:
            return action.copy()
    return np.array(read_action(action), dtype=dtype)


def read_nominal_batch(base: Any, actions: Any) -> np.ndarray:
    """A vector environment's nominal actions as it applies them: ``(n, 2)`` of the action dtype.

    A plain array of that dtype and shape whose entries are all finite is clipped in its own
    dtype (the bounds ±1 are exact in every float dtype, so this is the environment's reading
    cast back, at a third of the cost); anything else (array subclasses, other dtypes, a subclass
    of the environment with its own ``read_actions``) goes through ``read_actions`` and its errors.
    """
    dtype = base.single_action_space.dtype
    if (
        type(actions) is np.ndarray  # not a subclass: a masked array's mask, a matrix's shape
        and _native(base, "read_actions")
        and actions.dtype == dtype
        and actions.shape == (base.num_envs, 2)
        and np.isfinite(actions).all()
    ):
        return np.clip(actions, -1.0, 1.0)
    return base.read_actions(actions).astype(dtype)


def step_base(env: Any, base: Any, applied: np.ndarray, *, wrapper: str) -> tuple:
    """Step a vector shield's environment under its ``applied`` actions, already read: with no
    second reading when the shield wraps the base environment itself (``validated=True``), and
    through the wrappers in between otherwise (they may act on the step; :func:`check_stepped_once`
    then checks that they stepped it once), or when the base is a subclass with a ``step`` of its
    own."""
    if env is base and _native(base, "step"):
        return base.step(applied, validated=True)
    before = base.steps.copy()
    result = env.step(applied)
    check_stepped_once(before, base.steps, wrapper=wrapper)
    return result


def check_stepped_once(before: Any, after: Any, *, wrapper: str) -> None:
    """``RuntimeError`` unless the base environment took exactly the one step the shield handed
    down: its step count (per robot) rose by one, or is 0 for a robot that restarted.

    The construction check (:func:`check_no_action_transform`) vouches for the layers' classes,
    not for the hooks they call: an observation or reward wrapper whose ``observation()`` or
    ``reward()`` steps the environment, or a ``render()`` that does, would apply steps nobody
    certified (a review had a ramming policy violate on 287 of 301 such hidden steps). This
    catches them at the step they happen, instead of letting the run go on.

    :param before: the step count(s) before the step.
    :param after: the step count(s) after it.
    :param wrapper: the shield's name, for the message.
    """
    if isinstance(after, np.ndarray):
        if np.all((after == before + 1) | (after == 0)):
            return
        row = int(np.flatnonzero(~((after == before + 1) | (after == 0)))[0])
        before, after = int(before[row]), int(after[row])
        where = f" (robot {row})"
    else:
        if after == before + 1:
            return
        where = ""
    raise RuntimeError(
        f"{wrapper} stepped its environment once, but its step count went from {before} to "
        f"{after}{where}: a layer between them stepped or reset it unseen (an observation or reward "
        "hook, a render call), and those steps were not certified; wrap that layer outside the shield"
    )


def _native(base: Any, name: str) -> bool:
    """Whether ``base`` has :class:`~multigoal_env.MultigoalUnicycleVectorEnv`'s own method
    ``name`` (a subclass that overrides it keeps its own rules, and its signature)."""
    return getattr(type(base), name, None) is getattr(MultigoalUnicycleVectorEnv, name)


def add_vector_info(info: dict[str, Any], entries: dict[str, Any], mask: np.ndarray) -> None:
    """Put a vector shield's ``entries`` into ``info``, each with its Gymnasium ``_key`` mask.

    :param info: the vector environment's step or reset ``info``.
    :param entries: one array per key, a row per robot.
    :param mask: the mask of every robot (read-only, shared).
    """
    info.update(entries)
    for key in entries:
        info["_" + key] = mask
