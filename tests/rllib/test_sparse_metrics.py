"""log_sparse_episode_metrics on RLlib's own episode and metrics objects, and in a guided algorithm."""

import math

import numpy as np
import pytest

from rllib_moeguide.rllib.callbacks import (
    CHECKPOINTS_REACHED_MEAN,
    X_PROGRESS_MEAN,
    log_sparse_episode_metrics,
    with_sparse_metrics,
)

from .conftest import tiny_config


def _episode(final_info):
    from ray.rllib.env.single_agent_episode import SingleAgentEpisode

    episode = SingleAgentEpisode(
        observations=[np.zeros(2, np.float32)], infos=[{"checkpoints_reached": 0, "x_progress": 0.0}]
    )
    episode.add_env_step(
        np.ones(2, np.float32), np.zeros(1, np.float32), 0.0, infos={"checkpoints_reached": 0, "x_progress": 1.0}
    )
    episode.add_env_step(np.ones(2, np.float32), np.zeros(1, np.float32), -1.0, infos=final_info, terminated=True)
    return episode


class _Runner:  # what the callback reads of an EnvRunner: its config
    def __init__(self, smoothing, runners):
        from rllib_moeguide import MoEGuideConfig

        self.config = (
            MoEGuideConfig()
            .reporting(metrics_num_episodes_for_smoothing=smoothing)
            .env_runners(num_env_runners=runners)
        )


def test_logs_the_final_info_over_the_smoothing_window():
    from ray.rllib.utils.metrics.metrics_logger import MetricsLogger

    logger = MetricsLogger()
    runner = _Runner(smoothing=2, runners=0)
    for reached, progress in ((3, 16.0), (1, 7.5), (5, 26.0)):  # a fall after 3 checkpoints still counts 3
        log_sparse_episode_metrics(
            episode=_episode({"checkpoints_reached": reached, "x_progress": progress}),
            metrics_logger=logger,
            env_runner=runner,
        )
    results = logger.reduce()
    assert results[CHECKPOINTS_REACHED_MEAN].peek() == pytest.approx(3.0)  # the last 2 episodes: (1 + 5) / 2
    assert results[X_PROGRESS_MEAN].peek() == pytest.approx(16.75)


def test_other_envs_log_nothing():
    from ray.rllib.utils.metrics.metrics_logger import MetricsLogger

    logger = MetricsLogger()
    log_sparse_episode_metrics(episode=_episode({"something": 1}), metrics_logger=logger, env_runner=None)
    assert CHECKPOINTS_REACHED_MEAN not in logger.reduce()


def _user_callback(*, metrics_logger=None, **kwargs):
    metrics_logger.log_value("user_metric", 7.0)


def test_users_callables_are_kept_and_ours_added_once():
    config = tiny_config(None, method="er", l_min=None, l_max=None).callbacks(on_episode_end=_user_callback)
    with_ours = with_sparse_metrics(config)
    assert with_ours.callbacks_on_episode_end == [_user_callback, log_sparse_episode_metrics]
    assert config.callbacks_on_episode_end is _user_callback  # the user's config is not changed
    assert with_sparse_metrics(with_ours) is with_ours


def test_a_guided_algorithm_reports_them_on_a_sparse_env(ray_session, tmp_path):
    config = (
        tiny_config(None, method="er", l_min=None, l_max=None)
        .environment("rllib_moeguide/SparseHalfCheetah-v5", env_config={"max_episode_steps": 30})
        .callbacks(on_episode_end=_user_callback)
    )
    algo = config.build_algo()
    try:
        result = algo.train()
        runners = result["env_runners"]
        assert runners["num_episodes_lifetime"] >= 3
        assert runners[CHECKPOINTS_REACHED_MEAN] >= 0 and math.isfinite(runners[X_PROGRESS_MEAN])
        assert runners[X_PROGRESS_MEAN] != 0.0  # 30 random steps move the cheetah
        assert runners["user_metric"] == 7.0  # the user's callable still runs
        records = result["moe_guide"]["episodes"]  # the episode records carry the checkpoints too
        assert len(records) == runners["num_episodes"] and all(r["length"] == 30 for r in records)
        assert np.mean([r["checkpoints"] for r in records]) == pytest.approx(runners[CHECKPOINTS_REACHED_MEAN])
        assert np.mean([r["x_progress"] for r in records]) == pytest.approx(
            runners[X_PROGRESS_MEAN]
        )  # and where each ended
        # ... and they survive the sweep's episodes.csv as numbers (MuJoCo's infos hold numpy scalars)
        from rllib_moeguide.tune.episodes import append_episodes, read_episodes

        append_episodes(str(tmp_path), 1, 1.0, records)
        back = read_episodes(str(tmp_path))
        assert [(r["checkpoints"], r["x_progress"]) for r in back] == [
            (r["checkpoints"], pytest.approx(r["x_progress"])) for r in records
        ]
    finally:
        algo.stop()
