"""Real RLlib on a tiny budget: one Ray instance for the whole session, Pendulum-v1, no remote workers."""

import numpy as np
import pytest


@pytest.fixture(scope="session")
def ray_session():
    import ray

    if not ray.is_initialized():
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


@pytest.fixture(scope="session")
def pendulum_demos(tmp_path_factory):
    """Three 100-step Pendulum episodes of a seeded random policy, as a .npz demo file."""
    import gymnasium as gym

    from rllib_moeguide.demos import Demonstrations

    env = gym.make("Pendulum-v1")
    rng = np.random.default_rng(0)
    episodes = []
    for i in range(3):
        obs, _ = env.reset(seed=i)
        states = [obs]
        for _ in range(100):
            obs, *_ = env.step(rng.uniform(-2, 2, size=1).astype(np.float32))
            states.append(obs)
        episodes.append(np.array(states, np.float32))
    path = tmp_path_factory.mktemp("demos") / "pendulum.npz"
    Demonstrations.from_episodes(episodes).save(path)
    return str(path)


def _tiny_sac(env: str, env_config: dict, settings: dict):
    """MoEGuideConfig with small networks and batches, no remote workers, seed 0: what every tiny config shares."""
    from rllib_moeguide import MoEGuideConfig

    return (
        MoEGuideConfig()
        .environment(env, env_config=env_config)
        .env_runners(num_env_runners=0)
        .training(num_steps_sampled_before_learning_starts=64, train_batch_size_per_learner=32)
        .rl_module(model_config={"fcnet_hiddens": [32, 32], "fcnet_activation": "relu", "head_fcnet_hiddens": []})
        .reporting(min_sample_timesteps_per_iteration=100, min_time_s_per_iteration=0)
        .debugging(seed=0)
        .moe_guide(**settings)
    )


def tiny_config(demos=None, **moe_guide):
    """MoEGuideConfig on Pendulum-v1 that trains in about a second per iteration."""
    settings = dict(
        num_experts=2,
        bottleneck=2,
        hidden=[16],
        similarity_epochs=100,
        l_min=0.01,
        l_max=0.5,
        steepness=5.0,
        decay=0.999,
    )
    settings.update(moe_guide)
    if demos is not None:
        settings.setdefault("demos", demos)
    return _tiny_sac("Pendulum-v1", {}, settings)


def tiny_swimmer_config(**moe_guide):
    """The default recipe on Swimmer-v5 (episodes cut at 100 steps), small enough to train a few iterations in seconds:
    the shipped demonstrations, a 1-expert model fitted briefly, one random-policy episode for 'auto' thresholds."""
    settings = dict(
        demos="shipped:Swimmer-v5", gap=5, num_experts=1, bottleneck=3, similarity_epochs=100, calibration_episodes=1
    )
    settings.update(moe_guide)
    return _tiny_sac("Swimmer-v5", {"max_episode_steps": 100}, settings)


def flat_results(results, prefix=()):
    """A nested RLlib result dict as ``{key path: value}`` (Stats objects peeked)."""
    out = {}
    for key, value in results.items():
        if isinstance(value, dict):
            out.update(flat_results(value, prefix + (key,)))
        else:
            out[prefix + (key,)] = value.peek() if hasattr(value, "peek") else value
    return out


def train_twice_alike(configs, iterations=4):
    """Train each config (same seed) ``iterations`` times; assert equal replay contents and weights; return the
    last results."""
    import torch

    runs = []
    for config in configs:
        algo = config.build_algo()
        try:
            for _ in range(iterations):
                result = algo.train()
            runs.append((algo.local_replay_buffer.get_state()["data"], algo.get_module().state_dict(), result))
        finally:
            algo.stop()
    (data_a, weights_a, _), (data_b, weights_b, _) = runs
    assert len(data_a["obs"]) == len(data_b["obs"]) >= 100 * iterations
    for key in data_a:
        np.testing.assert_array_equal(data_a[key], data_b[key], err_msg=key)
    for name, tensor in weights_a.items():
        assert torch.equal(tensor, weights_b[name]), name
    return runs[0][2], runs[1][2]
