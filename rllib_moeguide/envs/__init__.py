"""Environments: sparse checkpoint MuJoCo variants and expert-state resets. Importing registers the envs.

>>> import gymnasium as gym, rllib_moeguide.envs
>>> env = gym.make("rllib_moeguide/SparseAnt-v5")
"""

import gymnasium as gym

from rllib_moeguide.envs.reset import ExpertStateReset
from rllib_moeguide.envs.sparse import SPARSE_ENVS, SparseCheckpointReward, make_sparse

__all__ = ["SparseCheckpointReward", "ExpertStateReset", "SPARSE_ENVS", "GRIDWORLD_ID", "make_sparse", "register_envs"]


GRIDWORLD_ID = "rllib_moeguide/GridWorld-v0"


def register_envs() -> None:
    """Register the sparse envs and the gridworld with Gymnasium (idempotent)."""
    for env_id in SPARSE_ENVS:
        if env_id not in gym.registry:
            gym.register(env_id, entry_point="rllib_moeguide.envs.sparse:make_sparse", kwargs={"env_id": env_id}, max_episode_steps=None)
    if GRIDWORLD_ID not in gym.registry:
        gym.register(GRIDWORLD_ID, entry_point="rllib_moeguide.envs.gridworld:GridWorld")


register_envs()
