"""A 2-D gridworld with random walls (paper supplement, "Grid world").

Cells are ``(row, col)``; the start is the top-left free cell, the goal the bottom-right
one, walls are drawn from a seed until start and goal are connected. The agent moves in
4 (or, with ``diagonal=True``, 8) directions; moving into a wall or off the grid leaves
it where it is. Reaching the goal pays 1 and ends the episode. Observations are the cell
scaled to ``[0, 1]^2`` (``(row, col) / (size - 1)``), so similarity models see a
continuous 2-D state.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import gymnasium as gym
import numpy as np

from rllib_moeguide.checks import is_int

__all__ = ["GridWorld", "MOVES_4", "MOVES_8"]

MOVES_4 = np.array([(-1, 0), (1, 0), (0, -1), (0, 1)])
MOVES_8 = np.array([(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1)])


class GridWorld(gym.Env):
    """Random-wall gridworld.

    Args:
        size: Side length (>= 4).
        wall_density: Probability that a cell is a wall (0 <= p < 0.6).
        seed: Seed of the walls (the layout is a function of ``size``, ``wall_density``, ``seed``).
        diagonal: Allow the 4 diagonal moves too.
        max_steps: Truncate episodes after this many steps (default ``4 * size**2``).
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        size: int = 20,
        wall_density: float = 0.25,
        seed: int = 0,
        diagonal: bool = False,
        max_steps: int | None = None,
    ) -> None:
        if not is_int(size, minimum=4):
            raise ValueError(f"size must be an integer >= 4, got {size!r}")
        if not 0 <= wall_density < 0.6:
            raise ValueError(f"wall_density must be in [0, 0.6), got {wall_density!r}")
        self.size, self.wall_density, self.layout_seed = size, float(wall_density), int(seed)
        self.moves = MOVES_8 if diagonal else MOVES_4
        self.max_steps = max_steps or 4 * size * size
        self.walls = self._draw_walls()
        free = np.argwhere(~self.walls)
        self.start = tuple(int(v) for v in free[0])
        self.goal = tuple(int(v) for v in free[-1])
        self.observation_space = gym.spaces.Box(0.0, 1.0, shape=(2,), dtype=np.float32)
        self.action_space = gym.spaces.Discrete(len(self.moves))
        self.cell = self.start
        self._steps = 0

    def _draw_walls(self) -> np.ndarray:
        rng = np.random.default_rng(self.layout_seed)
        for _ in range(1000):
            walls = rng.random((self.size, self.size)) < self.wall_density
            walls[0, 0] = walls[-1, -1] = False
            if self._bfs_path(walls, (0, 0), (self.size - 1, self.size - 1)) is not None:
                return walls
        raise ValueError(f"no connected layout found for size={self.size}, wall_density={self.wall_density}")

    def _bfs_path(self, walls: np.ndarray, start: tuple, goal: tuple) -> list | None:
        parent = {start: None}
        queue = deque([start])
        while queue:
            cell = queue.popleft()
            if cell == goal:
                path = []
                while cell is not None:
                    path.append(cell)
                    cell = parent[cell]
                return path[::-1]
            for move in self.moves:
                nxt = (cell[0] + int(move[0]), cell[1] + int(move[1]))
                if 0 <= nxt[0] < self.size and 0 <= nxt[1] < self.size and not walls[nxt] and nxt not in parent:
                    parent[nxt] = cell
                    queue.append(nxt)
        return None

    def shortest_path(self) -> list[tuple[int, int]]:
        """Cells of a shortest start -> goal path (the expert's demonstration)."""
        return self._bfs_path(self.walls, self.start, self.goal)

    def next_cell(self, cell: tuple, action: int) -> tuple:
        """Where ``action`` leads from ``cell`` (unchanged if blocked)."""
        move = self.moves[int(action)]
        nxt = (cell[0] + int(move[0]), cell[1] + int(move[1]))
        if 0 <= nxt[0] < self.size and 0 <= nxt[1] < self.size and not self.walls[nxt]:
            return nxt
        return cell

    def to_obs(self, cells) -> np.ndarray:
        """Cells ``(n, 2)`` (or one cell) -> observations in ``[0, 1]^2``."""
        return (np.asarray(cells, dtype=np.float32) / (self.size - 1)).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.cell, self._steps = self.start, 0
        return self.to_obs(self.cell), {"cell": self.cell}

    def step(self, action):
        self.cell = self.next_cell(self.cell, action)
        self._steps += 1
        reached = self.cell == self.goal
        return (
            self.to_obs(self.cell),
            float(reached),
            reached,
            self._steps >= self.max_steps and not reached,
            {"cell": self.cell},
        )
