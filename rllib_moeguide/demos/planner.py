"""Waypoint-planner expert for the point mazes: a shortest path over the maze grid, tracked by a PD controller.

This is how the D4RL / Minari maze datasets were made (D4RL's ``WaypointController``):
a breadth-first search over the open cells from the ball's cell to the goal's gives a list
of cell centres; the ball is pushed towards the next one with

    u = clip(kp * (waypoint - position) - kd * velocity, -1, 1)

and the waypoint advances when the ball is within ``reach`` of it. The last waypoint is the
goal itself, which the controller then holds. The planner reads the maze layout and the
goal from the env (Gymnasium-Robotics' ``PointMazeEnv``, possibly wrapped); the ball's
position and velocity from the observation (``x, y, vx, vy, ...``).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["WaypointPlanner", "shortest_path"]


def shortest_path(layout: Sequence[Sequence], start: tuple[int, int], goal: tuple[int, int]) -> list[tuple[int, int]]:
    """Cells ``(row, col)`` of a shortest 4-connected path from ``start`` to ``goal``, both included.

    ``layout[row][col]`` is ``1`` (or ``"1"``) for a wall, anything else is open.

    Raises:
        ValueError: ``start`` or ``goal`` is a wall or outside the layout, or the goal is unreachable.
    """
    rows, cols = len(layout), len(layout[0])

    def open_cell(cell: tuple[int, int]) -> bool:
        r, c = cell
        return 0 <= r < rows and 0 <= c < cols and str(layout[r][c]) != "1"

    for name, cell in (("start", start), ("goal", goal)):
        if not open_cell(tuple(cell)):
            raise ValueError(f"{name} cell {tuple(cell)} is a wall or outside the {rows}x{cols} layout")
    start, goal = tuple(start), tuple(goal)
    previous: dict[tuple[int, int], tuple[int, int] | None] = {start: None}
    queue = deque([start])
    while queue:
        cell = queue.popleft()
        if cell == goal:
            break
        for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            nxt = (cell[0] + dr, cell[1] + dc)
            if open_cell(nxt) and nxt not in previous:
                previous[nxt] = cell
                queue.append(nxt)
    if goal not in previous:
        raise ValueError(f"goal cell {goal} cannot be reached from {start}")
    path = [goal]
    while previous[path[-1]] is not None:
        path.append(previous[path[-1]])
    return path[::-1]


@dataclass
class WaypointPlanner:
    """Shortest-path waypoints over the maze grid, tracked by a PD controller (D4RL's gains).

    Args:
        kp: Proportional gain (D4RL: 10).
        kd: Derivative gain on the velocity (D4RL: 1).
        reach: A waypoint counts as reached within this distance (cell units; the goal is
            held, never passed).
        noise: Std of Gaussian noise added to each action before clipping (0: deterministic;
            D4RL's datasets used none). Seeded by :meth:`seed`.
    """

    kp: float = 10.0
    kd: float = 1.0
    reach: float = 0.3
    noise: float = 0.0

    def __post_init__(self) -> None:
        for name in ("kp", "kd", "reach", "noise"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value >= 0):
                raise ValueError(f"WaypointPlanner {name} must be a finite number >= 0, got {value!r}")
        self._rng = np.random.default_rng(0)
        self.waypoints: list[np.ndarray] = []

    def seed(self, seed: int) -> None:
        """Seed the action noise (called by :func:`~rllib_moeguide.demos.generate.rollout` per episode)."""
        self._rng = np.random.default_rng(seed)

    def reset(self, env) -> None:
        """Plan from the ball's current cell to the goal of ``env`` (a PointMaze, possibly wrapped; call after
        its reset)."""
        sim = env.unwrapped
        if not hasattr(sim, "maze") or not hasattr(sim, "goal"):
            raise ValueError(f"WaypointPlanner needs a Gymnasium-Robotics maze env (with .maze and .goal), got {sim!r}")
        maze = sim.maze
        position = np.asarray(sim.data.qpos[:2], dtype=np.float64)
        goal = np.asarray(sim.goal, dtype=np.float64)
        cells = shortest_path(
            maze.maze_map, tuple(maze.cell_xy_to_rowcol(position)), tuple(maze.cell_xy_to_rowcol(goal))
        )
        # Cell centres after the ball's own cell; the goal (not its cell's centre) last.
        self.waypoints = [
            np.asarray(maze.cell_rowcol_to_xy(np.array(cell)), dtype=np.float64) for cell in cells[1:-1]
        ] + [goal]
        self._next = 0

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The PD action towards the current waypoint (advancing past reached ones; the goal is held)."""
        if not self.waypoints:
            raise RuntimeError("WaypointPlanner.act called before reset(env)")
        obs = np.asarray(obs, dtype=np.float64)
        position, velocity = obs[:2], obs[2:4]
        while (
            self._next < len(self.waypoints) - 1 and np.linalg.norm(self.waypoints[self._next] - position) <= self.reach
        ):
            self._next += 1
        u = self.kp * (self.waypoints[self._next] - position) - self.kd * velocity
        if self.noise > 0:
            u = u + self._rng.normal(0.0, self.noise, size=u.shape)
        return np.clip(u, -1.0, 1.0).astype(np.float32)
