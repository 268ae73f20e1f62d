"""MoE-GUIDE on RLlib's PPO: R_sim once per transition on the driver, beta per transition, the bonus before GAE.

Real RLlib on Pendulum-v1 (200-step episodes), tiny networks and batches.
"""

import numpy as np
import pytest
import torch
from ray.rllib.core.columns import Columns
from ray.rllib.env.single_agent_episode import SingleAgentEpisode

from rllib_moeguide.rllib.onpolicy.connector import AddGuidanceBonus
from rllib_moeguide.rllib.onpolicy.guidance import BONUS, EpisodeGuidance
from rllib_moeguide.rllib.pieces import build_schedule

SETTINGS = dict(
    num_experts=2, bottleneck=2, hidden=[16], similarity_epochs=100, l_min=0.01, l_max=0.5, steepness=5.0, decay=0.999
)


def ppo_config(demos=None, **moe_guide):
    from rllib_moeguide import MoEGuidePPOConfig

    settings = dict(SETTINGS, **moe_guide)
    if demos is not None:
        settings.setdefault("demos", demos)
    return (
        MoEGuidePPOConfig()
        .environment("Pendulum-v1")
        .env_runners(num_env_runners=0)
        .training(train_batch_size_per_learner=128, minibatch_size=64, num_epochs=1)
        .rl_module(model_config={"fcnet_hiddens": [16, 16]})
        .debugging(seed=0)
        .moe_guide(**settings)
    )


def lifetime_steps(result) -> int:
    return int(result["env_runners"]["num_env_steps_sampled_lifetime"])


def chunk(observations, rewards, *, terminated=False):
    """A numpy'd SingleAgentEpisode chunk of len(rewards) steps (observations: one more)."""
    n = len(rewards)
    episode = SingleAgentEpisode(
        observations=list(observations),
        actions=[np.zeros(1, np.float32)] * n,
        rewards=list(rewards),
        terminated=terminated,
        len_lookback_buffer=0,
    )
    return episode.to_numpy()


class TestEpisodeGuidance:
    def test_each_transition_gets_its_own_beta_across_batches(self, ray_session, pendulum_demos):
        from rllib_moeguide import load_demos
        from rllib_moeguide.rllib.pieces import build_similarity_reward

        config = ppo_config(pendulum_demos)
        config.validate()
        similarity = build_similarity_reward(config, load_demos(pendulum_demos))
        schedule = build_schedule(config)
        guidance = EpisodeGuidance(method="moe_guide", schedule=schedule, similarity=similarity)
        rng = np.random.default_rng(0)
        first = [
            chunk(rng.normal(size=(6, 3)).astype(np.float32), np.ones(5)),
            chunk(rng.normal(size=(4, 3)).astype(np.float32), np.ones(3)),
        ]
        assert guidance.score(first, env_steps_before=1000) == 8
        second = [chunk(rng.normal(size=(3, 3)).astype(np.float32), np.ones(2))]
        guidance.score(second, env_steps_before=1008)  # the next iteration continues the count
        t = 1000
        for episode in first + second:
            next_obs = np.asarray(episode.get_observations(slice(1, len(episode) + 1)), np.float32)
            expected = np.array([schedule(t + i) for i in range(len(episode))]) * similarity(next_obs)
            np.testing.assert_allclose(episode.get_extra_model_outputs(BONUS), expected, rtol=1e-6)
            t += len(episode)
        assert guidance.num_r_sim_computed == 10 and guidance.env_steps == 1010
        # betas differ within a batch: one per transition, not per batch
        assert len(set(np.round([schedule(1000 + i) for i in range(8)], 12))) == 8
        np.testing.assert_array_equal(first[0].get_rewards(), np.ones(5))  # the env's rewards stay

    def test_ir_uses_beta0_and_er_attaches_nothing(self, ray_session, pendulum_demos):
        from rllib_moeguide import load_demos
        from rllib_moeguide.rllib.pieces import build_similarity_reward

        config = ppo_config(pendulum_demos, method="ir", beta0=2.0)
        config.validate()
        similarity = build_similarity_reward(config, load_demos(pendulum_demos))
        rng = np.random.default_rng(1)
        episode = chunk(rng.normal(size=(5, 3)).astype(np.float32), np.ones(4))
        EpisodeGuidance(method="ir", schedule=build_schedule(config), similarity=similarity).score(
            [episode], env_steps_before=10_000
        )
        np.testing.assert_allclose(
            episode.get_extra_model_outputs(BONUS),
            2.0 * similarity(np.asarray(episode.get_observations(slice(1, 5)))),
            rtol=1e-6,
        )
        plain = chunk(rng.normal(size=(5, 3)).astype(np.float32), np.ones(4))
        EpisodeGuidance(method="er", schedule=build_schedule(config)).score([plain], env_steps_before=0)
        assert BONUS not in plain.extra_model_outputs


class TestAddGuidanceBonus:
    def test_rewards_get_the_bonus_except_on_artificial_steps(self):
        batch = {
            "p": {
                Columns.REWARDS: torch.tensor([1.0, 2.0, 0.0, 3.0, 0.0]),
                BONUS: torch.tensor([0.5, 0.25, 0.25, 1.0, 1.0]),
                Columns.LOSS_MASK: torch.tensor([True, True, False, True, False]),
            }
        }
        out = AddGuidanceBonus()(rl_module=None, batch=batch, episodes=[])
        torch.testing.assert_close(out["p"][Columns.REWARDS], torch.tensor([1.5, 2.25, 0.0, 4.0, 0.0]))
        assert BONUS not in out["p"]
        batch = {
            "p": {
                Columns.REWARDS: torch.tensor([1.0, 0.0]),
                BONUS: torch.tensor([0.5, 0.5]),
                Columns.LOSS_MASK: torch.tensor([True, False]),
            }
        }
        out = AddGuidanceBonus(method="ir")(rl_module=None, batch=batch, episodes=[])
        torch.testing.assert_close(
            out["p"][Columns.REWARDS], torch.tensor([0.5, 0.0])
        )  # ir: the intrinsic reward alone
        untouched = {"p": {Columns.REWARDS: torch.tensor([1.0])}}
        assert AddGuidanceBonus()(rl_module=None, batch=untouched, episodes=[])["p"][Columns.REWARDS].item() == 1.0


def test_ppo_trains_on_the_guided_reward_and_reports_the_envs(ray_session, pendulum_demos):
    """Two iterations: R_sim once per sampled transition; the learner's GAE input is r_env + bonus; returns stay
    the env's."""
    algo = ppo_config(pendulum_demos).build_algo()
    try:
        learner = algo.learner_group._learner
        pieces = [type(piece).__name__ for piece in learner._learner_connector.connectors]
        assert pieces.index("AddGuidanceBonus") == pieces.index("GeneralAdvantageEstimation") - 1
        for _ in range(2):
            result = algo.train()
        steps = lifetime_steps(result)
        guide = result["moe_guide"]
        assert steps >= 256 and guide["num_r_sim_computed_lifetime"] == steps == guide["env_steps"]
        assert guide["beta"] == pytest.approx(0.999**steps)
        assert 0 < guide["sampled_bonus_mean"] < guide["sampled_intrinsic_mean"] <= 1.0

        # The learner pipeline on freshly sampled chunks: rewards = env rewards + bonus, artificial steps 0.
        episodes = algo.env_runner_group.local_env_runner.sample(num_timesteps=64)
        env_rewards = np.concatenate([np.asarray(e.get_rewards(), np.float32) for e in episodes])
        algo.guidance.score(episodes, env_steps_before=steps)
        bonus = np.concatenate([np.asarray(e.get_extra_model_outputs(BONUS), np.float32) for e in episodes])
        batch = learner._learner_connector(
            rl_module=learner.module, batch={}, episodes=episodes, shared_data={}, metrics=None
        )
        module_batch = batch["default_policy"]
        mask = module_batch[Columns.LOSS_MASK].numpy().astype(bool)
        rewards = module_batch[Columns.REWARDS].numpy()
        np.testing.assert_allclose(rewards[mask], env_rewards + bonus, rtol=1e-5)
        assert np.all(rewards[~mask] == 0) and "advantages" in module_batch and BONUS not in module_batch
        assert np.any(bonus > 0)
    finally:
        algo.stop()


def test_a_restored_ppo_keeps_its_model_and_beta(ray_session, pendulum_demos, tmp_path):
    from rllib_moeguide import MoEGuidePPO

    algo = ppo_config(pendulum_demos).build_algo()
    try:
        first = algo.train()
        algo.save_to_path(str(tmp_path / "ckpt"))
        probe = np.random.default_rng(0).normal(size=(8, 3)).astype(np.float32)
        expected = algo.similarity(probe)
    finally:
        algo.stop()
    restored = MoEGuidePPO.from_checkpoint(str(tmp_path / "ckpt"))
    try:
        np.testing.assert_array_equal(restored.similarity(probe), expected)  # no demo file, no refit
        second = restored.train()
        steps = lifetime_steps(second)
        assert steps == 2 * lifetime_steps(first)
        assert second["moe_guide"]["num_r_sim_computed_lifetime"] == steps
        assert second["moe_guide"]["beta"] == pytest.approx(0.999**steps)
    finally:
        restored.stop()


def test_plain_ppo_method_er_adds_nothing(ray_session):
    algo = ppo_config(None, method="er").build_algo()
    try:
        result = algo.train()
        assert result["moe_guide"]["num_r_sim_computed_lifetime"] == 0
        assert "sampled_bonus_mean" not in result["moe_guide"]
    finally:
        algo.stop()


def test_ppo_refuses_what_does_not_apply(ray_session, pendulum_demos):
    with pytest.raises(ValueError, match=r"MoEGuidePPOConfig.moe_guide\(method='er_rnd'\): PPO supports"):
        ppo_config(None, method="er_rnd").validate()
    with pytest.raises(ValueError, match=r"add_default_connectors_to_learner_pipeline=False"):
        ppo_config(pendulum_demos).training(add_default_connectors_to_learner_pipeline=False).validate()
    with pytest.raises(ValueError, match=r"sac_networks='rllib'"):
        ppo_config(pendulum_demos, sac_networks="rllib").validate()


def test_ppo_with_a_remote_env_runner_scores_every_transition_once(ray_session, pendulum_demos):
    """Episodes sampled in another process are scored on the driver as they arrive: the count still equals the
    env steps."""
    algo = ppo_config(pendulum_demos).env_runners(num_env_runners=1).build_algo()
    try:
        for _ in range(2):
            result = algo.train()
        steps = lifetime_steps(result)
        assert steps >= 256 and result["moe_guide"]["num_r_sim_computed_lifetime"] == steps
        records = result["moe_guide"]["episodes"]
        assert all(record["intrinsic_return"] is not None for record in records)
    finally:
        algo.stop()
