"""Greedy intrinsic-reward exploration in the gridworld (paper supplement).

"The agent always selects randomly among actions that yield the highest intrinsic
reward." Each method scores the cell every action leads to:

* ``random``: all actions equal (uniform random walk);
* ``count``: ``1 / sqrt(1 + visits(s'))``;
* ``icm``: the forward-model error of ICM (:class:`~rllib_moeguide.intrinsic.ICM`) on
  ``(s, a, s')``, trained online on each transition taken;
* ``rnd``: RND's prediction error on ``s'`` (:class:`~rllib_moeguide.intrinsic.RND`),
  trained online on each state reached;
* ``moe_guide``: ``R_sim(s')`` of a mixture of autoencoders fitted on the demonstration
  cells, paid **once per cell** (a visited cell's reward becomes 0), so the agent is not
  stuck on the first expert-like cell.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rllib_moeguide.envs.gridworld import GridWorld
from rllib_moeguide.intrinsic import ICM, RND
from rllib_moeguide.rewards import RewardMapping
from rllib_moeguide.similarity import MixtureOfAutoencoders

__all__ = ["EXPLORERS", "Exploration", "explore", "demonstration_cells"]

EXPLORERS = ("random", "count", "icm", "rnd", "moe_guide")


@dataclass
class Exploration:
    method: str
    visits: np.ndarray  # (size, size) visit counts
    steps_to_goal: int | None
    path: list
    demo_cells: list

    def coverage(self, world: GridWorld) -> float:
        return float((self.visits > 0).sum() / (~world.walls).sum())

    def near_demo_share(self) -> float:
        """Share of steps on a cell within Chebyshev distance 1 of a demonstration cell."""
        demo = np.array(self.demo_cells)
        cells = np.array(self.path)
        near = (np.abs(cells[:, None, :] - demo[None, :, :]).max(axis=2) <= 1).any(axis=1)
        return float(near.mean())


def demonstration_cells(world: GridWorld, gap: int = 0) -> list:
    """The shortest path with ``gap`` cells skipped between kept ones (the paper's G)."""
    if gap < 0:
        raise ValueError(f"gap must be >= 0 (cells skipped between demonstration states), got {gap}")
    return world.shortest_path()[:: gap + 1]


def fit_similarity(world: GridWorld, demo_cells: list, *, seed: int = 0, num_experts: int = 2, epochs: int = 1500):
    # Raw [0, 1] coordinates (no standardisation): a handful of demo cells would make the std tiny.
    model = MixtureOfAutoencoders(2, num_experts=num_experts, bottleneck=1, hidden=(32,), normalize=False)
    return model.fit(world.to_obs(demo_cells), epochs=epochs, seed=seed)


def explore(
    world: GridWorld,
    method: str,
    *,
    steps: int = 400,
    demo_cells: list | None = None,
    seed: int = 0,
    model=None,
    mapping: RewardMapping | None = None,
) -> Exploration:
    """Run ``steps`` greedy exploration steps of ``method`` from the start (stops at the goal)."""
    if method not in EXPLORERS:
        raise ValueError(f"method must be one of {list(EXPLORERS)}, got {method!r}")
    rng = np.random.default_rng(seed)
    demo_cells = demo_cells if demo_cells is not None else demonstration_cells(world)
    visits = np.zeros((world.size, world.size), dtype=np.int64)
    n_actions = len(world.moves)
    eye = np.eye(n_actions, dtype=np.float32)
    module = None
    if method in ("icm", "rnd"):
        module = (ICM if method == "icm" else RND)(2, n_actions, seed=seed, hidden=64, feature_dim=32, lr=1e-3)
    r_sim = None
    if method == "moe_guide":
        model = model if model is not None else fit_similarity(world, demo_cells, seed=seed)
        mapping = mapping or RewardMapping(l_min=0.0005, l_max=0.01, steepness=5.0, scale=1.0)
        free = np.argwhere(~world.walls)
        r_sim = np.zeros((world.size, world.size), dtype=np.float64)
        r_sim[free[:, 0], free[:, 1]] = mapping(model.loss(world.to_obs(free)))
    cell = world.start
    visits[cell] += 1
    path, steps_to_goal = [cell], None
    for t in range(steps):
        nexts = [world.next_cell(cell, a) for a in range(n_actions)]
        if method == "random":
            scores = np.zeros(n_actions)
        elif method == "count":
            scores = np.array([1.0 / np.sqrt(1.0 + visits[n]) for n in nexts])
        elif method == "moe_guide":
            scores = np.array([r_sim[n] for n in nexts])
        else:
            obs = np.repeat(world.to_obs(cell)[None], n_actions, axis=0)
            scores = module.score(obs, eye, world.to_obs(nexts)).astype(np.float64)
        best = np.flatnonzero(scores >= scores.max() - 1e-12)
        action = int(rng.choice(best))
        nxt = nexts[action]
        if module is not None:
            module.reward_and_update(world.to_obs(cell)[None], eye[action][None], world.to_obs(nxt)[None])
        if r_sim is not None:
            r_sim[nxt] = 0.0  # MoE-GUIDE's reward is paid once per state
        cell = nxt
        visits[cell] += 1
        path.append(cell)
        if cell == world.goal:
            steps_to_goal = t + 1
            break
    return Exploration(method, visits, steps_to_goal, path, list(demo_cells))
