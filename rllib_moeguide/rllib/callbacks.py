"""RLlib callbacks: per-episode metrics of the sparse checkpoint envs, logged by the EnvRunners.

In a sparse env an early fall makes the episode's total reward -1, whatever it reached
before, so ``episode_return_mean`` alone cannot tell "fell after 3 checkpoints" from "fell
at once". :func:`log_sparse_episode_metrics` is an ``on_episode_end`` callback that logs,
from the episode's last ``info`` (see :class:`~rllib_moeguide.envs.SparseCheckpointReward`):

* ``checkpoints_reached_mean`` -- checkpoints reached per episode, falls included;
* ``x_progress_mean`` -- the episode's final ``x - x_start`` (where the body ended up,
  negative if it went backwards; checkpoints count the furthest x reached).

Both appear under ``env_runners/`` in the results, smoothed over the same window as
``episode_return_mean`` (``metrics_num_episodes_for_smoothing``). Episodes whose info has
no ``checkpoints_reached`` (any other env) log nothing.

The guided algorithms (``MoEGuide``, ``MoEGuideDQN``) add it to the config's
``on_episode_end`` callables themselves; for other RLlib algorithms::

    config.callbacks(on_episode_end=log_sparse_episode_metrics)
"""

from __future__ import annotations

import math

from ray.rllib.utils import force_list

__all__ = ["log_sparse_episode_metrics", "with_sparse_metrics", "CHECKPOINTS_REACHED_MEAN", "X_PROGRESS_MEAN"]

CHECKPOINTS_REACHED_MEAN = "checkpoints_reached_mean"
X_PROGRESS_MEAN = "x_progress_mean"


def log_sparse_episode_metrics(*, episode, metrics_logger=None, env_runner=None, **kwargs) -> None:
    """``on_episode_end`` callback: log a finished episode's checkpoints reached and x progress."""
    if metrics_logger is None:
        return
    info = episode.get_infos(-1)
    if not isinstance(info, dict) or "checkpoints_reached" not in info:
        return
    window = None
    config = getattr(env_runner, "config", None)
    if config is not None:
        # As RLlib's own episode metrics: the window is split over the EnvRunners (merged later).
        window = max(1, math.ceil(config.metrics_num_episodes_for_smoothing / (config.num_env_runners or 1)))
    metrics_logger.log_value(CHECKPOINTS_REACHED_MEAN, float(info["checkpoints_reached"]), window=window)
    if "x_progress" in info:
        metrics_logger.log_value(X_PROGRESS_MEAN, float(info["x_progress"]), window=window)


def with_sparse_metrics(config):
    """``config`` (an RLlib ``AlgorithmConfig``) with :func:`log_sparse_episode_metrics` among its
    ``on_episode_end`` callables.

    The user's callables are kept, in their order, ours after them; a config that has it
    already is returned unchanged (not copied).
    """
    current = force_list(config.callbacks_on_episode_end)
    if log_sparse_episode_metrics in current:
        return config
    config = config.copy(copy_frozen=False)
    config.callbacks_on_episode_end = [*current, log_sparse_episode_metrics]
    return config
