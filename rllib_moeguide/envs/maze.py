"""Sparse point-maze navigation: Gymnasium-Robotics' PointMaze with a fixed start, a fixed goal and a flat observation.

A force-actuated ball (action: a force in [-1, 1]^2) starts in one cell of a maze and is
rewarded 1 for every step it spends within 0.45 of the goal (Gymnasium-Robotics'
``reward_type="sparse"``, continuing task: the episode does not end at the goal, the goal
stays where it is). Unlike ``PointMaze_*-v3``, whose start and goal are drawn anew from
every open cell, the start and goal *cells* are fixed (D4RL's ``maze2d`` layouts: a goal a
demonstration can lead to); both get Gymnasium-Robotics' uniform noise of +-0.25 cell.

Registered ids (``import rllib_moeguide.envs``), with the episode lengths of Gymnasium-Robotics:

=====================================  ===========  ============  =================
id                                     start cell   goal cell     steps per episode
=====================================  ===========  ============  =================
``rllib_moeguide/PointMaze_UMaze-v0``  (3, 1)       (1, 1)        300
``rllib_moeguide/PointMaze_Medium-v0`` (1, 1)       (6, 6)        600
``rllib_moeguide/PointMaze_Large-v0``  (1, 1)       (7, 9)        800
=====================================  ===========  ============  =================

Observation (``float32``, 6): ``x, y, vx, vy`` of the ball (the env's ``observation``) and
``goal_x, goal_y`` (``desired_goal``), so a policy knows where the goal is and state-only
demonstrations of the same layout fit unchanged. ``info`` gains ``success`` (within 0.45 of
the goal now), ``checkpoints_reached`` (1 once the goal was reached this episode, else 0:
the goal is the maze's one checkpoint, reported like the sparse MuJoCo envs' checkpoints)
and ``distance`` (to the goal). The episode return is the number of steps spent at the goal.

``action_repeat=k`` (an env kwarg, default 1) applies each action for ``k`` simulator steps
(``k * 0.01`` s): the agent then acts every ``k`` steps, the step's reward is that of its last
simulator step (1 at the goal, else 0) and ``info`` is that step's. The episode limit counts
agent steps, so ``gym.make(id, action_repeat=5, max_episode_steps=60)`` covers the same
300 simulator steps as the UMaze default. States are the same kind of states at every
``k``: demonstrations recorded at ``k = 1`` (and thinned by a gap) fit any ``k``.

Needs ``gymnasium-robotics`` (a dependency of this package); it is imported on ``gym.make``,
not on ``import rllib_moeguide.envs``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

__all__ = [
    "MAZES",
    "MAZE_ENVS",
    "GOAL_RADIUS",
    "VELOCITY_FEATURES",
    "FlatGoalObservation",
    "make_maze",
    "make_flat_maze",
    "maze_spec",
]

#: Within this distance of the goal the ball is "at the goal" (Gymnasium-Robotics' threshold).
GOAL_RADIUS = 0.45
#: The observation's velocity features (``vx, vy``): what calibration zeroes to probe for rewarded standstills.
VELOCITY_FEATURES = slice(2, 4)

# Layouts of Gymnasium-Robotics' maps.py (U_MAZE, MEDIUM_MAZE, LARGE_MAZE): 1 wall, 0 open.
_UMAZE = [
    [1, 1, 1, 1, 1],
    [1, 0, 0, 0, 1],
    [1, 1, 1, 0, 1],
    [1, 0, 0, 0, 1],
    [1, 1, 1, 1, 1],
]
_MEDIUM = [
    [1, 1, 1, 1, 1, 1, 1, 1],
    [1, 0, 0, 1, 1, 0, 0, 1],
    [1, 0, 0, 1, 0, 0, 0, 1],
    [1, 1, 0, 0, 0, 1, 1, 1],
    [1, 0, 0, 1, 0, 0, 0, 1],
    [1, 0, 1, 0, 0, 1, 0, 1],
    [1, 0, 0, 0, 1, 0, 0, 1],
    [1, 1, 1, 1, 1, 1, 1, 1],
]
_LARGE = [
    [1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1],
    [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 1],
    [1, 0, 1, 1, 0, 1, 0, 1, 0, 1, 0, 1],
    [1, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1],
    [1, 0, 1, 1, 1, 1, 0, 1, 1, 1, 0, 1],
    [1, 0, 0, 1, 0, 1, 0, 0, 0, 0, 0, 1],
    [1, 1, 0, 1, 0, 1, 0, 1, 0, 1, 1, 1],
    [1, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1],
    [1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1],
]

#: maze name -> (layout, start cell (row, col), goal cell (row, col), steps per episode).
MAZES: dict[str, tuple[list[list[int]], tuple[int, int], tuple[int, int], int]] = {
    "umaze": (_UMAZE, (3, 1), (1, 1), 300),
    "medium": (_MEDIUM, (1, 1), (6, 6), 600),
    "large": (_LARGE, (1, 1), (7, 9), 800),
}

#: Registered id -> maze name.
MAZE_ENVS = {
    "rllib_moeguide/PointMaze_UMaze-v0": "umaze",
    "rllib_moeguide/PointMaze_Medium-v0": "medium",
    "rllib_moeguide/PointMaze_Large-v0": "large",
}


def maze_spec(maze: str) -> tuple[list[list[int]], tuple[int, int], tuple[int, int], int]:
    """(layout, start cell, goal cell, steps per episode) of a maze by name."""
    if maze not in MAZES:
        raise ValueError(f"unknown maze {maze!r}; known: {sorted(MAZES)}")
    return MAZES[maze]


class FlatGoalObservation(gym.ObservationWrapper):
    """Flatten a PointMaze dict observation to ``[observation, desired_goal]`` (float32); optionally repeat actions.

    Adds ``info["checkpoints_reached"]`` (1 once the goal was reached this episode) and
    ``info["distance"]`` (to the goal) on every reset and step.

    Args:
        env: A Gymnasium-Robotics PointMaze (dict observations).
        action_repeat: Simulator steps per agent step (the reward and info are the last one's).
    """

    def __init__(self, env: gym.Env, action_repeat: int = 1) -> None:
        super().__init__(env)
        if not (isinstance(action_repeat, int) and not isinstance(action_repeat, bool) and action_repeat >= 1):
            raise ValueError(f"action_repeat must be an integer >= 1, got {action_repeat!r}")
        self.action_repeat = action_repeat
        spaces = env.observation_space
        if not isinstance(spaces, gym.spaces.Dict) or not {"observation", "desired_goal"} <= set(spaces.spaces):
            raise ValueError(f"FlatGoalObservation needs a goal-conditioned Dict observation space, got {spaces!r}")
        size = spaces["observation"].shape[0] + spaces["desired_goal"].shape[0]
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float32)
        self._reached = 0

    def observation(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        return np.concatenate([observation["observation"], observation["desired_goal"]]).astype(np.float32)

    def _annotate(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        distance = float(np.linalg.norm(obs["achieved_goal"] - obs["desired_goal"]))
        self._reached = max(self._reached, int(distance <= GOAL_RADIUS))
        info.update(checkpoints_reached=self._reached, distance=distance)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._reached = 0
        self._annotate(obs, info)
        return self.observation(obs), info

    def step(self, action):
        for _ in range(self.action_repeat):
            obs, reward, terminated, truncated, info = self.env.step(action)
            self._annotate(obs, info)
            if terminated or truncated:
                break
        return self.observation(obs), float(reward), terminated, truncated, info


def _marked_layout(maze: str) -> list[list[Any]]:
    layout, start, goal, _ = maze_spec(maze)
    marked: list[list[Any]] = [list(row) for row in layout]
    marked[start[0]][start[1]] = "r"  # Gymnasium-Robotics' reset cell
    marked[goal[0]][goal[1]] = "g"  # and goal cell: the only ones it draws from
    return marked


def make_maze(maze: str = "umaze", max_episode_steps: int | None = None, **kwargs) -> gym.Env:
    """Build a fixed-start, fixed-goal sparse PointMaze with a flat observation and its time limit.

    ``gym.make("rllib_moeguide/PointMaze_UMaze-v0")`` builds the same env (Gymnasium adds the
    time limit from the registration there; ``gym.make(..., max_episode_steps=N)`` changes it).

    Args:
        maze: ``"umaze"``, ``"medium"`` or ``"large"``.
        max_episode_steps: Agent steps per episode (default: the maze's, see the module docs).
        action_repeat (in kwargs): Simulator steps per agent step (default 1).
        kwargs: Passed to Gymnasium-Robotics' ``PointMazeEnv`` (e.g. ``render_mode``);
            ``maze_map``, ``reward_type``, ``continuing_task`` and ``reset_target`` are fixed here.
    """
    steps = maze_spec(maze)[3]
    limit = steps if max_episode_steps is None else max_episode_steps
    if not (isinstance(limit, int) and not isinstance(limit, bool) and limit >= 1):
        raise ValueError(f"max_episode_steps must be an integer >= 1, got {max_episode_steps!r}")
    return gym.wrappers.TimeLimit(make_flat_maze(maze, **kwargs), max_episode_steps=limit)


def make_flat_maze(maze: str = "umaze", action_repeat: int = 1, **kwargs) -> gym.Env:
    """The maze without a time limit (the registered ids' entry point: Gymnasium adds the limit)."""
    maze_spec(maze)
    fixed = sorted(set(kwargs) & {"maze_map", "reward_type", "continuing_task", "reset_target"})
    if fixed:
        raise ValueError(
            f"{fixed} are fixed by the rllib_moeguide maze envs (sparse, continuing, goal kept); got them as env kwargs"
        )
    try:
        try:  # gymnasium-robotics prints a notice about its Adroit envs on import (not used here): skip it
            import farama_notifications

            farama_notifications.notifications.pop("gymnasium_robotics", None)
        except Exception:  # noqa: BLE001 - only a notice
            pass
        from gymnasium_robotics.envs.maze.point_maze import PointMazeEnv
    except ImportError as err:  # pragma: no cover - a dependency of the package
        raise ImportError("the maze envs need gymnasium-robotics: pip install 'gymnasium-robotics>=1.4'") from err
    env = PointMazeEnv(
        maze_map=_marked_layout(maze), reward_type="sparse", continuing_task=True, reset_target=False, **kwargs
    )
    return FlatGoalObservation(env, action_repeat=action_repeat)
