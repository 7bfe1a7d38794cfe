"""A Stable-Baselines3 ``VecEnv`` over a Gymnasium vector environment (same-step autoreset)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

__all__ = ["SB3VecEnv"]


def _row(info: dict[str, Any], i: int) -> dict[str, Any]:
    """Robot ``i``'s entries of a Gymnasium vector ``info`` (masks dropped, values unboxed)."""
    row: dict[str, Any] = {}
    for key, value in info.items():
        if key.startswith("_") or key in ("final_obs", "final_info"):
            continue
        mask = info.get("_" + key)
        if mask is not None and not mask[i]:
            continue
        if isinstance(value, dict):
            row[key] = _row(value, i)
        else:
            item = value[i]
            row[key] = item.item() if isinstance(item, np.generic) else item
    return row


class SB3VecEnv(VecEnv):
    """SB3's ``VecEnv`` interface over a Gymnasium ``VectorEnv`` such as
    :class:`~multigoal_env.MultigoalUnicycleVectorEnv` (or it under
    :class:`wrappers.VectorSupervisorWrapper`), so that ``PPO("MlpPolicy", SB3VecEnv(env))``
    trains on the native batch.

    SB3 resets an environment within the step that ends it and hands the last observation over
    as ``info["terminal_observation"]``, with ``info["TimeLimit.truncated"]`` on truncation. With
    ``AutoresetMode.SAME_STEP`` the vector environment does exactly that; with
    ``AutoresetMode.NEXT_STEP`` (``gymnasium.make_vec``'s default) the adapter resets the robots
    that ended itself, at once (``reset(options={"reset_mask": ...})``, which the native vector
    environment and the shields take), so that ``SB3VecEnv(gym.make_vec("MultigoalUnicycle-v0",
    num_envs=8))`` trains as it is. Other modes are refused. Infos become one dict per robot, the
    ending step's own info for robots that ended. Wrap in SB3's ``VecMonitor`` for
    episode statistics. ``env.seed(s)`` then ``reset()`` seeds robot ``i`` with ``s + i``, as SB3's
    own vector environments do.
    """

    def __init__(self, env: gym.vector.VectorEnv) -> None:
        mode = env.metadata.get("autoreset_mode")
        if mode not in (AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP):
            raise ValueError(
                "Expected a vector environment with autoreset_mode=AutoresetMode.SAME_STEP or "
                f"NEXT_STEP, actually: {mode!r}"
            )
        self._same_step = mode == AutoresetMode.SAME_STEP
        self.env = env
        self.render_mode = None
        super().__init__(env.num_envs, env.single_observation_space, env.single_action_space)
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        seed = self._seeds[0]
        options = self._options[0] or None
        if any(o != self._options[0] for o in self._options):
            raise ValueError("SB3VecEnv takes one set of reset options for all robots")
        obs, info = self.env.reset(seed=seed, options=options)
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [_row(info, i) for i in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, terminated, truncated, info = self.env.step(self._actions)
        dones = np.asarray(terminated | truncated)
        if self._same_step:
            final, final_obs = info.get("final_info"), info.get("final_obs")
        else:  # NEXT_STEP: this step's info is the ending one; reset the robots that ended now
            final, final_obs = info, obs
            if dones.any():
                final_obs = obs.copy()
                obs, _ = self.env.reset(options={"reset_mask": dones})
        infos = []
        for i in range(self.num_envs):
            if dones[i] and final is not None:
                row = _row(final, i)
                row["terminal_observation"] = final_obs[i]
                row["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            else:
                row = _row(info, i)
            infos.append(row)
        return obs, np.asarray(rewards, dtype=np.float32), dones, infos

    def close(self) -> None:
        self.env.close()

    def _indices(self, indices: VecEnvIndices) -> Iterable[int]:
        return self._get_indices(indices)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self.env, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.env, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        result = getattr(self.env, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]
