"""``report/trajectories.png`` of a point-maze sweep: where the agents went, drawn on the maze.

One panel per maze env of the sweep, seen from above: the walls, the start and the goal
(with its radius), the demonstration the trials were guided by (its first episodes, every
state, grey), and for every trial the path of its **final policy** -- the policy of its last
checkpoint, acting with its mean action for one episode from the maze's fixed start (seed
0) -- coloured by the report's row (method / setting). These are fresh roll-outs of the
final policies, not the stochastic training episodes, which are not recorded step by step.
Sweeps without maze trials draw nothing.
"""

from __future__ import annotations

import json
import os

import numpy as np

__all__ = ["maze_trajectories", "final_paths", "maze_cell_xy", "TRAJECTORIES"]

TRAJECTORIES = "trajectories.png"


def maze_cell_xy(layout: list[list[int]], row: int, col: int) -> tuple[float, float]:
    """World (x, y) of a cell's centre, as Gymnasium-Robotics' ``Maze.cell_rowcol_to_xy`` (scale 1)."""
    height, width = len(layout), len(layout[0])
    return (col + 0.5) - width / 2, height / 2 - (row + 0.5)


def _final_path(trial_dir: str, env_id: str, env_config: dict) -> np.ndarray | None:
    """(steps, 2) ball positions of one mean-action episode of the trial's last checkpoint; None without a
    checkpoint."""
    import gymnasium as gym

    from rllib_moeguide.demos.policy import CheckpointPolicy
    from rllib_moeguide.rllib.damaged import newest_usable_checkpoint

    checkpoint = newest_usable_checkpoint(trial_dir)  # a damaged newer one: skipped, with a warning
    if checkpoint is None:
        return None
    policy = CheckpointPolicy(checkpoint, deterministic=True)
    env = gym.make(env_id, **env_config)
    try:
        obs, _ = env.reset(seed=0)
        policy.reset(env)
        path, done = [obs[:2]], False
        while not done:
            obs, _, terminated, truncated, _ = env.step(policy.act(obs))
            path.append(obs[:2])
            done = terminated or truncated
        return np.array(path)
    finally:
        env.close()


def final_paths(experiment_dir: str, per_trial) -> dict[str, np.ndarray]:
    """``{trial: (steps + 1, 2) ball positions}`` of the final policy of every maze trial among ``per_trial``
    that has a checkpoint."""
    from rllib_moeguide.envs.maze import MAZE_ENVS

    paths = {}
    for _, trial in per_trial[per_trial["env"].isin(list(MAZE_ENVS))].iterrows():
        trial_dir = os.path.join(experiment_dir, trial["trial"])
        with open(os.path.join(trial_dir, "params.json")) as handle:
            sections = json.load(handle)["trial"]["sections"]
        path = _final_path(trial_dir, trial["env"], dict(sections.get("environment", {}).get("env_config") or {}))
        if path is not None:
            paths[trial["trial"]] = path
    return paths


def maze_trajectories(experiment_dir: str, per_trial, out_path: str) -> str | None:
    """Draw the figure for the maze trials among ``per_trial`` (the report's per-trial rows); returns the path, or None.

    Args:
        experiment_dir: The sweep directory (its trial directories hold params.json and checkpoints).
        per_trial: :func:`~rllib_moeguide.tune.report.final_per_trial` of the sweep (columns trial, row, env, seed).
        out_path: Where to write the PNG.
    """
    from rllib_moeguide.envs.maze import GOAL_RADIUS, MAZE_ENVS, maze_spec

    if per_trial is None or not len(per_trial):
        return None
    mazes = [env for env in dict.fromkeys(per_trial["env"]) if env in MAZE_ENVS]
    if not mazes:
        if os.path.isfile(out_path):  # a report of an earlier state of the same directory
            os.remove(out_path)
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Rectangle

    from rllib_moeguide.demos import load_demos
    from rllib_moeguide.tune.styles import row_style

    rows = list(dict.fromkeys(per_trial["row"]))
    styles = {row: row_style(i) for i, row in enumerate(rows)}
    fig, axes = plt.subplots(1, len(mazes), figsize=(4.6 * len(mazes), 4.6), squeeze=False)
    for ax, env_id in zip(axes[0], mazes):
        layout, start, goal, _ = maze_spec(MAZE_ENVS[env_id])
        for r, line in enumerate(layout):
            for c, wall in enumerate(line):
                if wall:
                    x, y = maze_cell_xy(layout, r, c)
                    ax.add_patch(Rectangle((x - 0.5, y - 0.5), 1, 1, color="0.25"))
        ax.add_patch(Circle(maze_cell_xy(layout, *goal), GOAL_RADIUS, color="gold", alpha=0.6, zorder=1))
        ax.plot(*maze_cell_xy(layout, *start), "ks", markersize=7, zorder=4, label="start")
        trials = per_trial[per_trial["env"] == env_id]
        paths = final_paths(experiment_dir, trials)
        demos_spec = None
        for _, trial in trials.iterrows():
            with open(os.path.join(experiment_dir, trial["trial"], "params.json")) as handle:
                sections = json.load(handle)["trial"]["sections"]
            demos_spec = demos_spec or sections.get("moe_guide", {}).get("demos")
            path = paths.get(trial["trial"])
            if path is not None:
                color, linestyle = styles[trial["row"]]
                ax.plot(path[:, 0], path[:, 1], color=color, linestyle=linestyle, linewidth=1.4, alpha=0.85, zorder=3)
                ax.plot(path[-1, 0], path[-1, 1], "o", color=color, markersize=4, zorder=3)
        if demos_spec:
            demos = load_demos(demos_spec)
            for i in range(min(3, demos.num_episodes)):
                episode = demos.episode(i)
                ax.plot(
                    episode[:, 0],
                    episode[:, 1],
                    color="0.6",
                    linewidth=3,
                    alpha=0.5,
                    zorder=2,
                    label="demonstration" if i == 0 else None,
                )
        for row in dict.fromkeys(trials["row"]):
            n = int((trials["row"] == row).sum())
            color, linestyle = styles[row]
            label = f"{row} (final policy, {n} seed{'s' if n > 1 else ''})"
            ax.plot([], [], color=color, linestyle=linestyle, label=label)
        height, width = len(layout), len(layout[0])
        ax.set_xlim(-width / 2, width / 2)
        ax.set_ylim(-height / 2, height / 2)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(env_id.split("/")[-1], fontsize=9)
        ax.legend(fontsize=7, loc="lower left", framealpha=0.8)
    fig.suptitle(
        "each trial's final policy: last checkpoint, mean action,\none episode from the start; gold: the goal",
        fontsize=8,
    )
    fig.tight_layout()
    fig.savefig(out_path, dpi=110)
    plt.close(fig)
    return out_path
