"""A sweep's whole-run record of sparse rewards: which episodes reached a checkpoint (or a maze's goal), when the
first one did, which fell, how far the body got, and whether pretraining itself ever crossed one -- the columns
:func:`rllib_moeguide.tune.report.final_per_trial` adds per trial and ``checkpoints_reached.md``."""

from __future__ import annotations

import json
import os

import numpy as np

from rllib_moeguide.tune.trial_files import PARAMS_FILE

__all__ = ["REACHED_TITLE", "checkpoints_markdown", "fall_limit", "pretraining_iterations", "whole_run_checkpoints"]


def pretraining_iterations(curves, trial: str) -> set | None:
    """The trial's training iterations at whose end it was still pretraining (episodes starting from demonstration
    states); None where its results do not log the phase (runs before the metric, other algorithms)."""
    if curves is None or not len(curves) or "pretraining" not in curves:
        return None
    logged = curves[(curves["trial"] == trial)].dropna(subset=["pretraining"])
    if logged.empty:
        return None
    return set(logged.loc[logged["pretraining"] > 0, "iteration"].astype(int))


def fall_limit(trial_dir: str, env: str | None) -> int | None:
    """The time limit of a sparse locomotion trial's episodes (its env_config's max_episode_steps, else the
    env's); None for other envs."""
    from rllib_moeguide.envs import SPARSE_ENVS

    if env not in SPARSE_ENVS:
        return None
    with open(os.path.join(trial_dir, PARAMS_FILE)) as handle:
        env_config = json.load(handle)["trial"]["sections"].get("environment", {}).get("env_config") or {}
    if env_config.get("max_episode_steps"):
        return int(env_config["max_episode_steps"])
    import gymnasium as gym

    import rllib_moeguide.envs  # noqa: F401  (registers the sparse ids)

    # The sparse ids are registered without a limit of their own: the dense env they wrap keeps its TimeLimit.
    return gym.spec(env).max_episode_steps or gym.spec(SPARSE_ENVS[env][0]).max_episode_steps


def whole_run_checkpoints(records: list[dict], pretraining_iterations: set | None = None) -> dict:
    """Over all of a trial's episode records: how many, how many reached a checkpoint, when the first of those ended,
    the furthest an episode's body ended up in x, and of the pretraining episodes (those that ended in an iteration
    at whose end the trial was still pretraining, so they started from a demonstration state) how many there were and
    how many reached a checkpoint -- whether pretraining itself ever crosses one (the paper: never).

    Checkpoint and x columns are None where no record logs them (not a sparse env; x: records written before
    2026-12-18); the pretraining ones where ``pretraining_iterations`` is None (the phase not logged).
    """
    logged = [r for r in records if r.get("checkpoints") is not None and not np.isnan(r["checkpoints"])]
    reached = [r for r in logged if r["checkpoints"] > 0]
    xs = [r["x_progress"] for r in records if r.get("x_progress") is not None and not np.isnan(r["x_progress"])]
    row = {
        "recorded_episodes": len(records),
        "episodes_with_checkpoints": len(reached) if logged else None,
        "first_checkpoint_env_steps": int(reached[0]["env_steps"]) if reached else None,
        "furthest_x_progress": float(max(xs)) if xs else None,
        "pretraining_episodes": None,
        "pretraining_episodes_with_checkpoints": None,
    }
    if pretraining_iterations is not None:
        during = [
            r
            for r in records
            if r.get("training_iteration") is not None and int(r["training_iteration"]) in pretraining_iterations
        ]
        row["pretraining_episodes"] = len(during)
        if logged:
            reached_ids = {id(r) for r in reached}
            row["pretraining_episodes_with_checkpoints"] = sum(id(r) in reached_ids for r in during)
    return row


#: The heading of ``checkpoints_reached.md`` (a report part only sparse envs have).
REACHED_TITLE = "## Checkpoints reached over the whole run (sparse envs)"


def checkpoints_markdown(per_trial) -> str | None:
    """The whole-run checkpoint table of ``checkpoints_reached.md`` (None: no trial logs checkpoints)."""
    import pandas as pd

    known = per_trial.dropna(subset=["episodes_with_checkpoints"])
    if known.empty:
        return None
    lines = [
        "| method / setting | env | seeds that reached one | per seed: episodes with a checkpoint / recorded "
        "(first at env step; falls; furthest x at an episode's end; "
        "in pretraining: episodes with one / pretraining episodes) |",
        "|---|---|---:|---|",
    ]
    for (row, env), group in known.groupby(["row", "env"], sort=True):
        group = group.sort_values("seed")
        cells = []
        for _, trial in group.iterrows():
            first = (
                f", first at {int(trial['first_checkpoint_env_steps']):,}"
                if trial["episodes_with_checkpoints"] > 0
                else ""
            )
            falls = f"; {int(trial['falls'])} fell" if "falls" in trial and not pd.isna(trial["falls"]) else ""
            furthest = trial.get("furthest_x_progress")
            x = f"; furthest x {furthest:.1f}" if furthest is not None and not pd.isna(furthest) else ""
            during, hit = trial.get("pretraining_episodes"), trial.get("pretraining_episodes_with_checkpoints")
            pretraining = (
                f"; in pretraining {int(hit)} / {int(during)}"
                if not pd.isna(during) and during > 0 and not pd.isna(hit)
                else ""
            )
            cells.append(
                f"seed {trial['seed']}: {int(trial['episodes_with_checkpoints'])} / "
                f"{int(trial['recorded_episodes'])}{first}{falls}{x}{pretraining}"
            )
        hits = int((group["episodes_with_checkpoints"] > 0).sum())
        lines.append(f"| {row} | {env} | {hits} of {len(group)} | " + "; ".join(cells) + " |")
    return (
        f"{REACHED_TITLE}\n\n"
        "Every recorded episode of each trial, not only the final window: an episode counts if it reached at "
        "least one checkpoint "
        '(in the point mazes: the goal); "first at" is the trial\'s lifetime env steps when the first such '
        "episode ended.\n\n" + "\n".join(lines) + "\n"
    )
