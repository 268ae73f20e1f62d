"""Sparse-reward, partially observable MuJoCo locomotion (paper, "Environment details").

The agent is rewarded only for reaching checkpoints at fixed intervals of forward
(x) distance from where the episode started: 2.5 (Walker2d), 5 (Ant) and 11
(HalfCheetah) units. Early termination (falling) "results in a total reward of -1":
by default the terminating step pays ``-1 - (checkpoint rewards earned so far)``, so
the episode's total is exactly -1 (``termination="total"``); ``termination="step"``
pays -1 on that step only. HalfCheetah never terminates early. The x-position is not in
the observation (Gymnasium's v5 default, ``exclude_current_positions_from_observation``),
so demonstrations recorded on the dense envs are reused unchanged.

Reward per checkpoint. The paper does not say; here the k-th checkpoint of an episode
pays ``checkpoint_reward`` (default 1), or ``k * checkpoint_reward`` with
``progressive=True``. (Its final returns -- e.g. Ant ~530 with checkpoints every 5 units --
are closer to the progressive reading than to +1 per checkpoint; both are offered.)
Checkpoints are counted on the furthest x reached, so walking back and forth pays once.

``info`` gains ``checkpoints_reached`` (this episode), ``x_progress`` (x - x_start) and
``extrinsic_dense_reward`` (the wrapped env's own reward, for diagnostics only).
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

__all__ = ["SparseCheckpointReward", "SPARSE_ENVS", "make_sparse"]

#: Registered id -> (dense Gymnasium id, checkpoint interval in x units).
SPARSE_ENVS = {
    "rllib_moeguide/SparseWalker2d-v5": ("Walker2d-v5", 2.5),
    "rllib_moeguide/SparseAnt-v5": ("Ant-v5", 5.0),
    "rllib_moeguide/SparseHalfCheetah-v5": ("HalfCheetah-v5", 11.0),
}
TERMINATION_MODES = ("total", "step")


class SparseCheckpointReward(gym.Wrapper):
    """Replace a MuJoCo locomotion env's reward by checkpoint rewards.

    Args:
        env: A Gymnasium MuJoCo env whose ``qpos[0]`` is the torso's x position.
        interval: Distance between checkpoints (> 0).
        checkpoint_reward: Reward of a checkpoint (k-th: ``k *`` it if ``progressive``).
        progressive: Pay ``k * checkpoint_reward`` for the k-th checkpoint.
        termination: ``"total"`` (episode total -1 on early termination) or ``"step"``.
    """

    def __init__(
        self,
        env: gym.Env,
        interval: float,
        *,
        checkpoint_reward: float = 1.0,
        progressive: bool = False,
        termination: str = "total",
    ) -> None:
        super().__init__(env)
        if not (isinstance(interval, (int, float)) and math.isfinite(interval) and interval > 0):
            raise ValueError(f"interval must be a number > 0, got {interval!r}")
        if termination not in TERMINATION_MODES:
            raise ValueError(f"termination must be one of {list(TERMINATION_MODES)}, got {termination!r}")
        if not hasattr(env.unwrapped, "data") or not hasattr(env.unwrapped.data, "qpos"):
            raise ValueError(f"SparseCheckpointReward needs a MuJoCo env (with .data.qpos), got {env.unwrapped!r}")
        self.interval = float(interval)
        self.checkpoint_reward = float(checkpoint_reward)
        self.progressive = bool(progressive)
        self.termination = termination
        self._x_start = 0.0
        self._reached = 0
        self._earned = 0.0

    def _x(self) -> float:
        return float(self.env.unwrapped.data.qpos[0])

    def reset(self, **kwargs) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._x_start, self._reached, self._earned = self._x(), 0, 0.0
        info.update(checkpoints_reached=0, x_progress=0.0)
        return obs, info

    def step(self, action):
        obs, dense_reward, terminated, truncated, info = self.env.step(action)
        progress = self._x() - self._x_start
        reached = max(self._reached, int(math.floor(progress / self.interval)))
        reward = 0.0
        for k in range(self._reached + 1, reached + 1):
            reward += self.checkpoint_reward * (k if self.progressive else 1.0)
        self._reached = reached
        if terminated:
            reward = -1.0 - self._earned if self.termination == "total" else reward - 1.0
        self._earned += reward
        info.update(checkpoints_reached=self._reached, x_progress=progress, extrinsic_dense_reward=float(dense_reward))
        return obs, reward, terminated, truncated, info


def make_sparse(env_id: str, **kwargs) -> gym.Env:
    """Build a registered sparse env by id; ``kwargs`` go to :class:`SparseCheckpointReward`
    (``interval``, ``checkpoint_reward``, ``progressive``, ``termination``) or to the dense env."""
    if env_id not in SPARSE_ENVS:
        raise ValueError(f"unknown sparse env {env_id!r}; known: {sorted(SPARSE_ENVS)}")
    dense_id, interval = SPARSE_ENVS[env_id]
    wrapper_keys = ("interval", "checkpoint_reward", "progressive", "termination")
    wrapper_kwargs = {k: kwargs.pop(k) for k in wrapper_keys if k in kwargs}
    wrapper_kwargs.setdefault("interval", interval)
    if kwargs.get("exclude_current_positions_from_observation") is False:
        raise ValueError(
            "sparse envs keep x out of the observation (exclude_current_positions_from_observation must stay True)"
        )
    return SparseCheckpointReward(gym.make(dense_id, **kwargs), **wrapper_kwargs)
