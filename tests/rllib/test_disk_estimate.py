"""The disk estimate of a sweep (rllib_moeguide.tune.disk) against the checkpoint a real trial writes."""

import os

import pytest

from .conftest import tiny_swimmer_config


def _size(path: str) -> int:
    return sum(os.path.getsize(os.path.join(root, name)) for root, _, files in os.walk(path) for name in files)


@pytest.mark.parametrize("buffer_type", ["PrioritizedEpisodeReplayBuffer", "EpisodeReplayBuffer"])
def test_a_checkpoints_estimate_is_within_a_third_of_what_the_trial_writes(ray_session, tmp_path, buffer_type):
    from rllib_moeguide.tune.disk import trial_checkpoint_bytes

    config = tiny_swimmer_config(method="er", demos=None).training(
        store_buffer_in_checkpoints=True, replay_buffer_config={"type": buffer_type, "capacity": 20_000}
    )
    config.validate()
    algo = config.build_algo()
    try:
        for _ in range(3):
            steps = algo.train()["env_runners"]["num_env_steps_sampled_lifetime"]
        written = _size(algo.save_to_path(str(tmp_path / "checkpoint")))
    finally:
        algo.stop()
    estimated = trial_checkpoint_bytes(config, steps)
    assert 0.67 * written <= estimated <= 1.5 * written, (estimated, written)
