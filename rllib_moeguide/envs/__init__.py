"""Environments: sparse checkpoint MuJoCo variants, sparse point mazes and expert-state resets. Importing
registers the envs.

>>> import gymnasium as gym, rllib_moeguide.envs
>>> env = gym.make("rllib_moeguide/SparseAnt-v5")
>>> maze = gym.make("rllib_moeguide/PointMaze_UMaze-v0")
"""

import gymnasium as gym

from rllib_moeguide.envs.maze import MAZE_ENVS, MAZES, make_maze
from rllib_moeguide.envs.observations import observation_names
from rllib_moeguide.envs.reset import ExpertStateReset
from rllib_moeguide.envs.sparse import SPARSE_ENVS, SparseCheckpointReward, make_sparse

__all__ = [
    "SparseCheckpointReward",
    "MAZE_ENVS",
    "MAZES",
    "make_maze",
    "ExpertStateReset",
    "SPARSE_ENVS",
    "GRIDWORLD_ID",
    "make_sparse",
    "observation_names",
    "register_envs",
]


GRIDWORLD_ID = "rllib_moeguide/GridWorld-v0"


def register_envs() -> None:
    """Register the sparse envs, the mazes and the gridworld with Gymnasium (idempotent)."""
    for env_id in SPARSE_ENVS:
        if env_id not in gym.registry:
            gym.register(
                env_id,
                entry_point="rllib_moeguide.envs.sparse:make_sparse",
                kwargs={"env_id": env_id},
                max_episode_steps=None,
            )
    for env_id, maze in MAZE_ENVS.items():
        if env_id not in gym.registry:
            gym.register(
                env_id,
                entry_point="rllib_moeguide.envs.maze:make_flat_maze",
                kwargs={"maze": maze},
                max_episode_steps=MAZES[maze][3],
            )
    if GRIDWORLD_ID not in gym.registry:
        gym.register(GRIDWORLD_ID, entry_point="rllib_moeguide.envs.gridworld:GridWorld")


register_envs()
