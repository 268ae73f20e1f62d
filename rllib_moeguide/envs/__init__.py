"""Environments: sparse checkpoint MuJoCo variants and expert-state resets. Importing registers the envs.

>>> import gymnasium as gym, rllib_moeguide.envs
>>> env = gym.make("rllib_moeguide/SparseAnt-v5")
"""

import gymnasium as gym

from rllib_moeguide.envs.reset import ExpertStateReset
from rllib_moeguide.envs.sparse import SPARSE_ENVS, SparseCheckpointReward, make_sparse

__all__ = ["SparseCheckpointReward", "ExpertStateReset", "SPARSE_ENVS", "make_sparse", "register_envs"]


def register_envs() -> None:
    """Register the sparse envs with Gymnasium (idempotent)."""
    for env_id in SPARSE_ENVS:
        if env_id not in gym.registry:
            gym.register(env_id, entry_point="rllib_moeguide.envs.sparse:make_sparse", kwargs={"env_id": env_id}, max_episode_steps=None)


register_envs()
