"""MoEGuideConfig / MoEGuide on real RLlib (tiny Pendulum runs, no remote workers)."""

import os
import shutil

import numpy as np
import pytest
from ray.rllib.algorithms.sac import SACConfig

from rllib_moeguide import MoEGuide, MoEGuideConfig
from rllib_moeguide.rllib.replay import REWARD_COMPOSITIONS
from rllib_moeguide.rllib.replay.episode import (
    R_SIM,
    MoEGuideEpisodeReplayBuffer,
    MoEGuidePrioritizedEpisodeReplayBuffer,
)

from .conftest import tiny_config

pytestmark = pytest.mark.rllib


class TestConfig:
    def test_is_a_sac_config_with_the_papers_defaults(self):
        config = MoEGuideConfig()
        assert isinstance(config, SACConfig) and config.algo_class is MoEGuide
        assert (config.gamma, config.actor_lr, config.critic_lr, config.alpha_lr, config.tau) == (
            0.99,
            3e-4,
            3e-4,
            3e-4,
            5e-3,
        )
        assert (config.train_batch_size_per_learner, config.n_step, config.target_entropy) == (256, 1, "auto")
        model = config.model_config
        assert (model["fcnet_hiddens"], model["fcnet_activation"]) == ([256, 256], "relu")
        assert (
            config.method == "moe_guide" and config.decay == "auto" and config.resolved_decay() == 0.999999
        )  # no plan: the paper's 1M

    def test_stock_sac_takes_the_same_paper_settings(self):
        from rllib_moeguide.rllib.sac import PAPER_MODEL_CONFIG, PAPER_SAC_TRAINING

        stock, ours = SACConfig().training(**PAPER_SAC_TRAINING), MoEGuideConfig()
        assert {k: getattr(stock, k) for k in PAPER_SAC_TRAINING} == PAPER_SAC_TRAINING
        assert {k: getattr(ours, k) for k in PAPER_SAC_TRAINING} == PAPER_SAC_TRAINING
        assert SACConfig().actor_lr != PAPER_SAC_TRAINING["actor_lr"]  # RLlib's own default differs
        ours.model_config["fcnet_hiddens"].append(1)  # a config's model_config is its own copy
        assert PAPER_MODEL_CONFIG["fcnet_hiddens"] == [256, 256] == MoEGuideConfig().model_config["fcnet_hiddens"]

    def test_builder_returns_self_and_sets_values(self):
        config = MoEGuideConfig()
        assert config.moe_guide(method="er", num_experts=3, hidden=(8, 4)) is config
        assert (config.method, config.num_experts, config.hidden) == ("er", 3, [8, 4])
        assert config.training(tau=0.01) is config and config.tau == 0.01

    def test_user_model_config_overrides_paper_networks(self):
        config = MoEGuideConfig().rl_module(model_config={"fcnet_hiddens": [64]})
        assert config.model_config["fcnet_hiddens"] == [64]

    def test_default_beta0_depends_on_method(self):
        assert MoEGuideConfig().moe_guide(method="moe_guide").resolved_beta0() == 1.0
        assert MoEGuideConfig().moe_guide(method="er_rnd").resolved_beta0() == 0.01
        assert MoEGuideConfig().moe_guide(method="er_icm", beta0=0.2).resolved_beta0() == 0.2

    @pytest.mark.parametrize(
        "settings, message",
        [
            (
                dict(method="curious"),
                r"method='curious'\): must be one of \['er', 'moe_guide', 'ir', 'er_rnd', 'er_icm', "
                r"'er_pretrain', 'ir_pretrain'\]",
            ),
            (
                dict(l_min=None, demos=None, similarity_model_path="m.pt"),
                r"'auto' thresholds compare held-out demonstration states",
            ),
            (dict(l_min="low"), r"l_min='low'\): must be a number or 'auto'"),
            (dict(l_min=0.5, l_max=0.1), r"l_min \(0.5\) must be < l_max \(0.1\)"),
            (dict(steepness=0), r"steepness \(0.0\) must be > 0"),
            (dict(scale=-1), r"scale \(-1.0\) must be >= 0"),
            (dict(decay=1.5), r"decay \(1.5\) must be in \(0, 1\]"),
            (dict(beta0=-1), r"beta0 \(-1.0\) must be >= 0"),
            (dict(num_experts=0), r"num_experts=0\): must be an integer >= 1"),
            (dict(bottleneck=2.5), r"bottleneck=2.5\): must be an integer >= 1"),
            (dict(gap=0), r"gap=0\): must be an integer >= 1"),
            (dict(num_demos=0), r"num_demos=0\): must be an integer >= 1 or None"),
            (dict(hidden=[0]), r"hidden=\[0\]\): must be a list of layer widths"),
            (
                dict(similarity_model="gmm"),
                r"similarity_model='gmm'\): must be one of \['moe', 'ae', 'vae'",
            ),  # + any registered later
            (dict(mapping="cubic"), r"mapping='cubic'\): must be one of"),
            (dict(sac_networks="big"), r"sac_networks='big'\): must be one of \['paper', 'rllib'\]"),
            (dict(similarity_lr=0), r"similarity_lr=0\): must be a finite number > 0"),
            (
                dict(novelty="sometimes"),
                r"novelty='sometimes'\): must be None, 'auto' or one of \['episodic', 'lifetime', 'recent'\]",
            ),
            (dict(novelty="recent", novelty_window=0), r"novelty_window=0\): must be an integer >= 1 \(env steps\)"),
            (dict(novelty="episodic", novelty_bits=63), r"novelty_bits=63\): must be an integer in \[1, 62\]"),
            (dict(novelty="episodic", novelty_power=-1), r"novelty_power=-1\): must be a finite number > 0"),
            (dict(novelty="lifetime", method="er"), r"novelty='lifetime'\): decays R_sim: method 'er' pays none"),
            (dict(demos="missing.npz"), r"demos='missing.npz'\): file does not exist"),
            (dict(demos="demo.json"), r"demos='demo.json'\): unknown demonstration file extension '.json'; allowed"),
            (dict(demos=None), r"needs one of them"),
            (
                dict(similarity_model_path="nope.pt", demos=None),
                r"similarity_model_path='nope.pt'\): file does not exist",
            ),
        ],
    )
    def test_bad_values_fail_in_validate(self, pendulum_demos, settings, message):
        settings = {"demos": pendulum_demos, **settings}
        config = tiny_config(**settings)
        with pytest.raises(ValueError, match=message):
            config.validate()

    @pytest.mark.parametrize(
        "training, message",
        [
            (dict(gamma=1.5), r"MoEGuideConfig.training\(gamma=1.5\): must be a number in \(0, 1\]"),
            (dict(gamma=0.0), r"training\(gamma=0.0\): must be a number in \(0, 1\]"),
            (dict(tau=2.0), r"training\(tau=2.0\): must be a number in \(0, 1\]"),
            (dict(actor_lr=float("nan")), r"training\(actor_lr=nan\): must be a finite number > 0, or a schedule"),
            (dict(critic_lr=-1e-3), r"training\(critic_lr=-0.001\): must be a finite number > 0"),
            (dict(alpha_lr=[[0, 1e-3], [100, 0.0]]), r"training\(alpha_lr=\[\[0, 0.001\], \[100, 0.0\]\]\): must be"),
            (
                dict(train_batch_size_per_learner=0),
                r"training\(train_batch_size_per_learner=0\): must be an integer >= 1",
            ),
            (dict(initial_alpha=-1.0), r"training\(initial_alpha=-1.0\): must be a finite number > 0"),
        ],
    )
    def test_impossible_values_of_rllibs_own_keys_are_refused(self, training, message):
        config = MoEGuideConfig().environment("Pendulum-v1").moe_guide(method="er").training(**training)
        with pytest.raises(ValueError, match=message):
            config.validate()

    def test_learning_rate_schedules_and_dqn_defaults_pass(self):
        from rllib_moeguide import MoEGuideDQNConfig

        MoEGuideConfig().environment("Pendulum-v1").moe_guide(method="er").training(
            critic_lr=[[0, 1e-3], [1000, 1e-4]]
        ).validate()
        MoEGuideDQNConfig().environment("CartPole-v1").moe_guide(method="er").validate()
        with pytest.raises(ValueError, match=r"MoEGuideDQNConfig.training\(lr=0\)"):
            MoEGuideDQNConfig().environment("CartPole-v1").moe_guide(method="er").training(lr=0).validate()

    def test_n_step_and_buffer_type_are_checked(self, pendulum_demos):
        with pytest.raises(ValueError, match="supports n_step=1 only"):
            tiny_config(pendulum_demos).training(n_step=3).validate()
        with pytest.raises(ValueError, match="is not supported by MoE-GUIDE"):
            tiny_config(pendulum_demos).training(
                replay_buffer_config={"type": "MultiAgentEpisodeReplayBuffer"}
            ).validate()

    def test_bad_values_raise_before_anything_is_built(self, ray_session, pendulum_demos, monkeypatch):
        built = []
        import rllib_moeguide.rllib.guided as guided

        monkeypatch.setattr(guided, "build_similarity_reward", lambda *args: built.append(1))
        with pytest.raises(ValueError, match="l_min"):
            tiny_config(pendulum_demos, l_min=0.9, l_max=0.1).build_algo()
        assert built == []

    def test_er_needs_no_demos(self):
        tiny_config(None, method="er", l_min=None, l_max=None).validate()


@pytest.fixture(scope="module")
def trained(ray_session, pendulum_demos):
    # RLlib's episode buffers (the flat path has its own tests, tests/rllib/test_fast_path.py).
    algo = tiny_config(pendulum_demos).fast_path(replay="episode").build_algo()
    calls = []
    original = algo.similarity.__call__
    algo.similarity.__class__ = type(
        "CountingSimilarityReward",
        (type(algo.similarity),),
        {
            "__call__": lambda self, states: (calls.append(len(states)), original(states))[1],
        },
    )
    results = [algo.train() for _ in range(2)]
    yield algo, results, calls
    algo.stop()


class TestGuidance:
    def test_r_sim_is_computed_exactly_once_per_transition(self, trained):
        algo, results, calls = trained
        lifetime = results[-1]["env_runners"]["num_env_steps_sampled_lifetime"]
        assert lifetime >= 200
        assert sum(calls) == lifetime  # every transition scored once, never again
        assert results[-1]["moe_guide"]["num_r_sim_computed_lifetime"] == lifetime
        # ... and it is stored with each transition in the buffer.
        buffer = algo.local_replay_buffer
        assert isinstance(buffer, MoEGuidePrioritizedEpisodeReplayBuffer)
        stored = sum(len(eps.get_extra_model_outputs(R_SIM)) for eps in buffer.episodes)
        assert stored == buffer.get_num_timesteps() == lifetime

    def test_beta_follows_the_schedule_per_env_step(self, trained):
        _, results, _ = trained
        for result in results:
            t = result["env_runners"]["num_env_steps_sampled_lifetime"]
            assert result["moe_guide"]["env_steps"] == t
            assert result["moe_guide"]["beta"] == pytest.approx(1.0 * 0.999**t, rel=1e-12)

    @pytest.mark.parametrize("replay", ["episode", "flat"])
    def test_every_finished_episode_is_recorded_with_its_returns(self, ray_session, pendulum_demos, replay):
        algo = tiny_config(pendulum_demos).fast_path(replay=replay).build_algo()
        try:
            results = [algo.train() for _ in range(5)]  # >= 500 env steps: two 200-step episodes at least
        finally:
            algo.stop()
        records = [record for result in results for record in result["moe_guide"]["episodes"]]
        assert len(records) >= 2 and all(r["length"] == 200 and r["checkpoints"] is None for r in records)
        assert [r["env_steps"] for r in records] == [200 * (i + 1) for i in range(len(records))]
        for result in results:
            mine = result["moe_guide"]["episodes"]
            if mine:  # RLlib's own per-iteration means of the episodes that ended in it, and ours
                assert np.mean([r["return"] for r in mine]) == pytest.approx(
                    result["env_runners"]["episode_return_mean"], rel=1e-6
                )
                assert np.mean([r["intrinsic_return"] for r in mine]) == pytest.approx(
                    result["moe_guide"]["episode_intrinsic_return_mean"], rel=1e-6
                )
                assert all(0 <= r["intrinsic_return"] <= 200 for r in mine)  # R_sim in [0, scale=1] per step

    def test_results_name_the_fitted_model_in_the_config_without_repeating_it(self, trained):
        """A sweep's trial carries its fitted model in the config; Tune writes the results' "config" into every
        result.json line, so the model is named there, not copied (it stays in the config and the checkpoints)."""
        import json

        fitted = trained[0].similarity.get_state()
        config = tiny_config()
        config._similarity_state = fitted  # as tune.prepare.apply_payload gives a trial its model
        algo = config.build_algo()
        try:
            logged = algo.get_auto_filled_metrics()["config"]
            assert logged["_similarity_state"] == "<dict: in the checkpoints, not repeated in results>"
            assert len(json.dumps(logged, default=str)) < len(json.dumps(fitted, default=str))
            assert algo.config._similarity_state == fitted  # the config itself keeps it
            assert algo.get_ctor_args_and_kwargs()[0][0]["_similarity_state"] is not None
            assert logged["lr"] == algo.config.to_dict()["lr"]  # the settings are all still there
        finally:
            algo.stop()

    def test_metrics_are_reported(self, trained):
        _, results, _ = trained
        metrics = results[-1]["moe_guide"]
        for key in (
            "sampled_intrinsic_mean",
            "sampled_bonus_mean",
            "added_r_sim_mean",
            "episode_intrinsic_return_mean",
        ):
            assert np.isfinite(metrics[key]), key
        assert 0 <= metrics["sampled_intrinsic_mean"] <= 1.0
        # Means over the iteration's sampled batches: the bonus is R_sim times the beta of the
        # step that sampled it, so their ratio is a weighted mean of this iteration's betas.
        ratio = metrics["sampled_bonus_mean"] / metrics["sampled_intrinsic_mean"]
        assert metrics["beta"] * (1 - 1e-9) <= ratio <= results[-2]["moe_guide"]["beta"] * (1 + 1e-9)
        # Pendulum episodes are 200 steps: the intrinsic return is a sum of 200 rewards in [0, 1].
        assert 0 < metrics["episode_intrinsic_return_mean"] <= 200
        # The extrinsic return is the env's own (Pendulum's rewards are <= 0; R_sim >= 0 would lift them).
        assert results[-1]["env_runners"]["episode_return_mean"] < 0

    def test_sampled_rewards_are_env_reward_plus_beta_r_sim(self, trained):
        algo, _, _ = trained
        buffer = algo.local_replay_buffer
        sampled = buffer.sample(num_items=64, n_step=1, gamma=0.99, beta=0.4)
        beta = buffer.current_beta()
        for eps, tree_idx in zip(sampled, buffer._last_sampled_indices):
            episode_idx, ts = buffer._indices[buffer._tree_idx_to_sample_idx[tree_idx]][:2]
            stored = buffer.episodes[episode_idx - buffer._num_episodes_evicted]
            expected = float(stored.get_rewards(ts)) + beta * float(stored.get_extra_model_outputs(R_SIM, ts))
            assert eps.get_rewards(0) == pytest.approx(expected, rel=1e-12, abs=1e-12)
            assert set(eps.extra_model_outputs) == {"weights", "n_step"}  # no R_sim column in the train batch

    def test_r_sim_is_taken_on_the_next_state(self, trained):
        algo, _, _ = trained
        stored = algo.local_replay_buffer.episodes[0]
        next_obs = np.asarray(stored.get_observations(slice(1, 11)), np.float32)
        # (float32 GEMMs round differently for other batch sizes: equal up to float precision)
        np.testing.assert_allclose(
            stored.get_extra_model_outputs(R_SIM)[:10], algo.similarity(next_obs), rtol=1e-5, atol=1e-7
        )

    def test_paper_critic_is_the_classic_concat_mlp(self, trained):
        algo, _, _ = trained
        module = algo.learner_group._learner.module["default_policy"]
        assert type(module.qf_encoder).__name__ == "ConcatObsActionEncoder"
        # Pendulum: obs 3 + action 1 -> 32 -> 32 -> 1 (tiny_config's widths).
        assert sum(p.numel() for p in module.qf_encoder.parameters()) + sum(
            p.numel() for p in module.qf.parameters()
        ) == (4 * 32 + 32) + (32 * 32 + 32) + (32 + 1)


class TestMethods:
    @pytest.mark.parametrize("method", REWARD_COMPOSITIONS)  # the *_pretrain ones: TestEnvironments
    def test_every_method_trains(self, ray_session, pendulum_demos, method):
        # RND / ICM need no demonstrations (with them, R_sim would also be logged).
        needs_demos = method in ("moe_guide", "ir", "er")
        extra = {} if needs_demos else dict(l_min=None, l_max=None)
        algo = tiny_config(pendulum_demos if needs_demos else None, method=method, **extra).build_algo()
        try:
            results = [algo.train() for _ in range(2)]
        finally:
            algo.stop()
        assert results[-1]["env_runners"]["num_env_steps_sampled_lifetime"] >= 200
        assert "default_policy" in results[-1]["learners"]
        metrics = results[-1]["moe_guide"]
        if method == "er":
            assert metrics["sampled_bonus_mean"] == 0.0  # R_sim is logged, but not added
        if method == "ir":
            assert metrics["beta"] == 1.0  # no decay for intrinsic-only
        if method in ("er_rnd", "er_icm"):
            assert metrics["num_r_sim_computed_lifetime"] == 0
            assert metrics["sampled_intrinsic_mean"] > 0
        records = [r for result in results for r in result["moe_guide"]["episodes"]]
        assert records and all(
            r["intrinsic_return"] is not None and r["intrinsic_return"] >= 0 for r in records
        )  # R_sim, or RND/ICM at entry

    def test_er_trains_on_the_environments_rewards(self, ray_session):
        algo = tiny_config(None, method="er", l_min=None, l_max=None).fast_path(replay="episode").build_algo()
        try:
            algo.train()
            buffer = algo.local_replay_buffer
            assert algo.similarity is None
            sampled = buffer.sample(num_items=32, n_step=1, gamma=0.99, beta=0.4)
            for eps, tree_idx in zip(sampled, buffer._last_sampled_indices):
                episode_idx, ts = buffer._indices[buffer._tree_idx_to_sample_idx[tree_idx]][:2]
                assert eps.get_rewards(0) == buffer.episodes[episode_idx - buffer._num_episodes_evicted].get_rewards(ts)
        finally:
            algo.stop()

    def test_uniform_buffer_is_supported(self, ray_session, pendulum_demos):
        algo = (
            tiny_config(pendulum_demos)
            .training(replay_buffer_config={"type": "EpisodeReplayBuffer"})
            .fast_path(replay="episode")
            .build_algo()
        )
        try:
            result = algo.train()
            assert isinstance(algo.local_replay_buffer, MoEGuideEpisodeReplayBuffer)
            assert (
                result["moe_guide"]["num_r_sim_computed_lifetime"]
                == result["env_runners"]["num_env_steps_sampled_lifetime"]
            )
        finally:
            algo.stop()

    def test_wrong_demo_width_is_reported(self, ray_session, tmp_path):
        from rllib_moeguide.demos import Demonstrations

        Demonstrations.from_episodes([np.random.default_rng(0).normal(size=(50, 5))]).save(tmp_path / "wide.npz")
        # Refused by validate(), before any fit ...
        with pytest.raises(
            ValueError, match=r"the demonstrations have 5 features but env 'Pendulum-v1' has 3 observation features"
        ):
            tiny_config(str(tmp_path / "wide.npz")).validate()
        # ... and, where validate() cannot tell (an env class, not a name), when the algorithm is set up.
        import gymnasium as gym

        pendulum = type(gym.make("Pendulum-v1").unwrapped)
        with pytest.raises(
            ValueError, match=r"similarity model has 5 features but the env's observations have shape \(3,\)"
        ):
            tiny_config(str(tmp_path / "wide.npz")).environment(pendulum).build_algo()


class TestCheckpoints:
    def test_restore_continues_beta_and_keeps_r_sim_without_demos(self, ray_session, pendulum_demos, tmp_path):
        from ray.rllib.algorithms.algorithm import Algorithm

        demos = tmp_path / "copy.npz"
        shutil.copy(pendulum_demos, demos)
        algo = tiny_config(str(demos)).build_algo()
        probe = np.array([[0.5, 0.5, 0.1], [-1.0, 0.0, 3.0]], np.float32)
        try:
            for _ in range(2):
                algo.train()
            beta, steps, r_sim = algo.guidance.current_beta(), algo.guidance.env_steps, algo.similarity(probe)
            checkpoint = algo.save_to_path(str(tmp_path / "ckpt"))
        finally:
            algo.stop()
        os.remove(demos)  # a restore needs neither the demo file ...
        restored = Algorithm.from_checkpoint(checkpoint)
        try:
            assert isinstance(restored, MoEGuide)
            assert restored.guidance.env_steps == steps
            assert restored.guidance.current_beta() == beta  # not beta0 again
            np.testing.assert_array_equal(restored.similarity(probe), r_sim)  # ... nor a refit
            result = restored.train()
            assert result["moe_guide"]["beta"] == pytest.approx(
                0.999 ** result["env_runners"]["num_env_steps_sampled_lifetime"]
            )
            assert result["moe_guide"]["beta"] < beta
        finally:
            restored.stop()

    def test_lifetime_novelty_trains_reports_and_keeps_its_counts_in_checkpoints(
        self, ray_session, pendulum_demos, tmp_path
    ):
        from ray.rllib.algorithms.algorithm import Algorithm

        algo = tiny_config(pendulum_demos, novelty="lifetime", novelty_bits=6).build_algo()
        try:
            results = [algo.train() for _ in range(3)]
            regions = dict(algo.guidance.regions.lifetime)
            checkpoint = algo.save_to_path(str(tmp_path / "ckpt"))
        finally:
            algo.stop()
        metrics = results[-1]["moe_guide"]
        assert 0 < metrics["added_novelty_factor_mean"] < 1  # revisited regions pay less
        assert 1 < metrics["novelty_regions"] <= 2**6 and sum(regions.values()) == metrics["env_steps"]
        restored = Algorithm.from_checkpoint(checkpoint)
        try:
            assert restored.guidance.novelty == "lifetime" and restored.guidance.regions.lifetime == regions
            restored.train()
            assert sum(restored.guidance.regions.lifetime.values()) > sum(regions.values())  # counting on
        finally:
            restored.stop()

    def test_a_truncated_checkpoint_file_is_named(self, ray_session, tmp_path):
        from rllib_moeguide.rllib.damaged import DamagedCheckpointError

        algo = tiny_config(method="er").build_algo()
        try:
            algo.train()
            checkpoint = algo.save_to_path(str(tmp_path / "ckpt"))
            state = tmp_path / "ckpt" / "learner_group" / "learner" / "state.pkl"
            state.write_bytes(state.read_bytes()[:100])  # a killed copy
            message = (
                r"checkpoint '.*ckpt': learner_group/learner/state.pkl is damaged or truncated "
                r"\((UnpicklingError|EOFError)"
            )
            with pytest.raises(DamagedCheckpointError, match=message):
                algo.restore_from_path(checkpoint)
            (tmp_path / "ckpt" / "class_and_ctor_args.pkl").write_bytes(b"")
            with pytest.raises(
                DamagedCheckpointError, match=r"class_and_ctor_args.pkl is damaged or truncated \(EOFError"
            ):
                MoEGuide.from_checkpoint(checkpoint)
        finally:
            algo.stop()

    def test_restore_into_a_running_algorithm(self, ray_session, pendulum_demos, tmp_path):
        first = tiny_config(pendulum_demos, similarity_seed=1).build_algo()
        second = tiny_config(pendulum_demos, similarity_seed=2).build_algo()
        probe = np.array([[0.1, 0.9, -2.0]], np.float32)
        try:
            first.train()
            checkpoint = first.save_to_path(str(tmp_path / "ckpt"))
            second.restore_from_path(checkpoint)
            assert second.guidance.env_steps == first.guidance.env_steps
            np.testing.assert_array_equal(second.similarity(probe), first.similarity(probe))
            assert second.local_replay_buffer.similarity is second.similarity
        finally:
            first.stop()
            second.stop()


def hopper_demos(path, steps=300):
    import gymnasium as gym

    from rllib_moeguide.demos import Demonstrations

    env = gym.make("Hopper-v5")
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    states = []
    for _ in range(steps):
        states.append(obs)
        obs, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
        if terminated or truncated:
            obs, _ = env.reset()
    Demonstrations.from_episodes([np.array(states, np.float32)]).save(path)
    return str(path)


def find_wrapper(env, cls):
    while env is not None and not isinstance(env, cls):
        env = getattr(env, "env", None)
    return env


class TestEnvironments:
    @pytest.mark.parametrize("method", ["er_pretrain", "ir_pretrain", "moe_guide"])
    def test_pretraining_resets_to_demo_states_then_stops(self, ray_session, tmp_path, method):
        from rllib_moeguide.envs import ExpertStateReset

        demos = hopper_demos(tmp_path / "hopper.npz")
        thresholds = dict(l_min=None, l_max=None) if method == "er_pretrain" else {}
        config = tiny_config(demos, method=method, pretrain_steps=60, **thresholds).environment("Hopper-v5")
        algo = config.build_algo()
        try:
            first = algo.train()
            wrapper = find_wrapper(algo.env_runner.env.unwrapped.envs[0], ExpertStateReset)
            assert wrapper is not None and wrapper.pretrain_steps == 60
            assert wrapper.expert_resets >= 1
            resets_during_phase = wrapper.expert_resets
            assert first["moe_guide"]["pretraining"] == 0.0  # 100+ steps > 60
            second = algo.train()
            assert wrapper.expert_resets == resets_during_phase  # the env's own resets afterwards
            if method == "ir_pretrain":
                assert second["moe_guide"]["beta"] == 1.0 and second["moe_guide"]["sampled_bonus_mean"] > 0
            if method == "er_pretrain":
                assert second["moe_guide"].get("sampled_bonus_mean", 0.0) == 0.0  # no bonus, no R_sim model
        finally:
            algo.stop()

    def test_pretrain_methods_need_steps_and_demos(self, pendulum_demos):
        with pytest.raises(
            ValueError, match=r"pretrain_steps=0\): method 'er_pretrain' pretrains: set pretrain_steps > 0$"
        ):
            tiny_config(pendulum_demos, method="er_pretrain", pretrain_steps=0, l_min=None, l_max=None).validate()
        with pytest.raises(
            ValueError,
            match=r"pretrain_steps='auto'\): method 'er_pretrain' pretrains: .* \(resolved to 0: env 'Pendulum-v1' "
            r"cannot be reset to demonstration states",
        ):
            tiny_config(pendulum_demos, method="er_pretrain", l_min=None, l_max=None).validate()
        with pytest.raises(ValueError, match=r"moe_guide\(demos=None\): pretraining"):
            tiny_config(None, method="er", pretrain_steps=10, l_min=None, l_max=None).validate()
        with pytest.raises(ValueError, match=r"pretrain_steps=-1\): must be an integer >= 0"):
            tiny_config(pendulum_demos, pretrain_steps=-1).validate()

    def test_sparse_env_by_name(self, ray_session):
        config = tiny_config(None, method="er", l_min=None, l_max=None).environment(
            "rllib_moeguide/SparseHalfCheetah-v5"
        )
        algo = config.build_algo()
        try:
            result = algo.train()
            assert result["env_runners"]["num_env_steps_sampled_lifetime"] >= 100
            env = algo.env_runner.env.unwrapped.envs[0]
            from rllib_moeguide.envs import SparseCheckpointReward

            assert find_wrapper(env, SparseCheckpointReward) is not None
        finally:
            algo.stop()


class TestPolicyDemos:
    def test_policy_source_rolls_out_a_checkpointed_actor(self, ray_session, pendulum_demos, tmp_path, monkeypatch):
        import json
        import subprocess
        import sys

        from rllib_moeguide.demos import load_demos, rollout
        from rllib_moeguide.demos.policy import CheckpointPolicy

        algo = tiny_config(pendulum_demos).build_algo()
        try:
            algo.train()
            checkpoint = algo.save_to_path(str(tmp_path / "ckpt"))
            steps = algo.guidance.env_steps
        finally:
            algo.stop()
        policy = CheckpointPolicy(checkpoint)
        assert policy.steps_trained == steps
        a = rollout("Pendulum-v1", policy, episodes=1, seed=0, max_steps=50)
        b = rollout("Pendulum-v1", CheckpointPolicy(checkpoint), episodes=1, seed=0, max_steps=50)
        np.testing.assert_array_equal(a.demos.states, b.demos.states)  # deterministic actor
        # A path relative to the working directory loads too (RLlib would take it for a URI without a scheme).
        monkeypatch.chdir(tmp_path)
        c = rollout(
            "Pendulum-v1", CheckpointPolicy(os.path.relpath(checkpoint, tmp_path)), episodes=1, seed=0, max_steps=50
        )
        np.testing.assert_array_equal(a.demos.states, c.demos.states)
        # Sampled actions are seeded per episode: the same seed repeats an episode, another seed does not.
        sampled = [
            rollout("Pendulum-v1", CheckpointPolicy(checkpoint, deterministic=False), episodes=2, seed=s, max_steps=50)
            for s in (0, 0, 1)
        ]
        np.testing.assert_array_equal(sampled[0].demos.states, sampled[1].demos.states)
        np.testing.assert_array_equal(
            sampled[0].demos.states[50:], sampled[2].demos.states[:50]
        )  # episode 1 of seed 0 = episode 0 of seed 1
        assert not np.array_equal(sampled[0].demos.states[:50], a.demos.states)
        (tmp_path / "progress.csv").write_text(
            "minutes,env_steps,episode_return_mean\n1.00,100,-900.50\n2.00,200,-700.25\n"
        )
        out = tmp_path / "pendulum.npz"
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "rllib_moeguide.demos",
                "generate",
                "--env",
                "Pendulum-v1",
                "--source",
                f"policy:{checkpoint}",
                "--episodes",
                "1",
                "--out",
                str(out),
            ],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert proc.returncode == 0, proc.stderr
        assert load_demos(out).episode_lengths.tolist() == [200]
        provenance = json.loads(out.with_name("pendulum.npz.json").read_text())
        assert provenance["source"] == "policy" and provenance["steps_trained"] == steps and provenance["deterministic"]
        # How good the expert is and how long it trained travel with the demos (ci/train_expert.py's log).
        # Paths relative to where the command ran (the subprocess's cwd is this process's): no machine's absolute paths.
        assert not provenance["checkpoint"].startswith("/") and "policy:/" not in provenance["command"]
        assert os.path.abspath(provenance["checkpoint"]) == os.path.abspath(checkpoint)
        assert provenance["training"] == {
            "log": os.path.relpath(tmp_path / "progress.csv"),
            "minutes": 2.0,
            "env_steps": 200,
            "episode_return_mean": -700.25,
            "best_episode_return_mean": -700.25,
        }
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "rllib_moeguide.demos",
                "generate",
                "--env",
                "MountainCarContinuous-v0",
                "--source",
                f"policy:{checkpoint}",
                "--episodes",
                "1",
                "--out",
                str(tmp_path / "car.npz"),
            ],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert (
            proc.returncode == 2
            and "trained on observations of shape (3,), MountainCarContinuous-v0 has (2,)" in proc.stderr
        )
        assert not (tmp_path / "car.npz").exists()


def test_shipped_demos_by_name_are_validated():
    from rllib_moeguide import MoEGuideConfig

    MoEGuideConfig().environment("Hopper-v5").moe_guide(
        demos="shipped:Hopper-v5", l_min=0.03, l_max=0.05
    ).validate_moe_guide()
    with pytest.raises(ValueError, match=r"demos='shipped:Humanoid-v5'\): no shipped demonstrations"):
        MoEGuideConfig().moe_guide(demos="shipped:Humanoid-v5", l_min=0.03, l_max=0.05).validate_moe_guide()


def test_remote_env_runner_with_sparse_env_and_pretraining(ray_session, tmp_path):
    """A remote EnvRunner gets the sparse env by name and the pretraining wrapper through Ray's registry."""
    import gymnasium as gym

    from rllib_moeguide.demos import Demonstrations

    env = gym.make("HalfCheetah-v5")
    obs, _ = env.reset(seed=0)
    states = []
    for _ in range(200):
        states.append(obs)
        obs, *_ = env.step(env.action_space.sample())
    Demonstrations.from_episodes([np.array(states, np.float32)]).save(tmp_path / "cheetah.npz")
    config = (
        tiny_config(str(tmp_path / "cheetah.npz"), method="moe_guide", pretrain_steps=50)
        .environment("rllib_moeguide/SparseHalfCheetah-v5")
        .env_runners(num_env_runners=1)
    )
    algo = config.build_algo()
    try:
        result = algo.train()
        assert result["env_runners"]["num_env_steps_sampled_lifetime"] >= 100
        assert (
            result["moe_guide"]["num_r_sim_computed_lifetime"]
            == result["env_runners"]["num_env_steps_sampled_lifetime"]
        )
        resets = algo.env_runner_group.foreach_env_runner(
            lambda runner: sum(getattr(e, "expert_resets", 0) for e in _wrappers(runner.env.unwrapped.envs[0])),
            local_env_runner=False,
        )
        assert resets and resets[0] >= 1
    finally:
        algo.stop()


def _wrappers(env):
    while env is not None:
        yield env
        env = getattr(env, "env", None)


class TestAutoThresholds:
    def test_auto_thresholds_follow_the_calibration_rule(self, ray_session, pendulum_demos):
        from rllib_moeguide.calibration import RandomPolicy, split_held_out, suggest_thresholds
        from rllib_moeguide.demos import load_demos, rollout

        config = tiny_config(pendulum_demos, gap=2, l_min="auto", l_max="auto", calibration_episodes=2)
        algo = config.build_algo()
        try:
            mapping = algo.similarity.mapping
            _, held_out = split_held_out(load_demos(pendulum_demos), 2, seed=0)
            others = rollout("Pendulum-v1", RandomPolicy(0), episodes=2, seed=1).demos.states
            expected = suggest_thresholds(algo.similarity.model.loss(held_out), algo.similarity.model.loss(others))
            assert (mapping.l_min, mapping.l_max) == (expected.l_min, expected.l_max)
            result = algo.train()["moe_guide"]
            assert result["num_r_sim_computed_lifetime"] > 0
            # Calibrated thresholds bring novelty="recent" by default (novelty="auto"): the buffer decays R_sim per
            # region.
            assert algo.local_replay_buffer.novelty == "recent" and 0 < result["added_novelty_factor_mean"] <= 1
        finally:
            algo.stop()

    def test_one_auto_threshold_with_a_fixed_other(self, ray_session, pendulum_demos):
        algo = tiny_config(pendulum_demos, l_min=1e-6, l_max="auto", calibration_episodes=1).build_algo()
        try:
            assert algo.similarity.mapping.l_min == 1e-6 and algo.similarity.mapping.l_max > 1e-6
            assert algo.local_replay_buffer.novelty == "recent"
        finally:
            algo.stop()

    @pytest.mark.parametrize(
        "settings, novelty",
        [
            (dict(l_min="auto", l_max="auto"), "recent"),  # the default "auto": recent with calibrated thresholds
            (dict(l_min=0.01, l_max=0.1), None),  # ... none with the paper's fixed ones
            (dict(l_min="auto", l_max="auto", novelty=None), None),  # an explicit None stays None
            (dict(l_min="auto", l_max="auto", novelty="episodic"), "episodic"),
            (dict(method="er", l_min="auto", l_max="auto"), None),  # ER pays no R_sim: nothing to decay, no error
        ],
    )
    def test_novelty_default_follows_the_thresholds(self, pendulum_demos, settings, novelty):
        config = tiny_config(pendulum_demos, **settings)
        config.validate()
        assert config.resolved_novelty() == novelty

    @pytest.mark.parametrize(
        "settings, message",
        [
            (dict(l_min="automatic"), r"l_min='automatic'\): must be a number or 'auto'"),
            (
                dict(l_min="auto", demos=None, similarity_model_path="m.pt"),
                r"'auto' thresholds compare held-out demonstration states",
            ),
            (dict(l_max="auto", auto_max_quantile=1.5), r"auto_max_quantile=1.5\): must be a number in \(0, 1\)"),
            (dict(l_max="auto", calibration_episodes=0), r"calibration_episodes=0\): must be an integer >= 1"),
        ],
    )
    def test_bad_auto_settings(self, pendulum_demos, settings, message):
        settings = {"demos": pendulum_demos, **settings}
        with pytest.raises(ValueError, match=message):
            tiny_config(**settings).validate()


class TestDQN:
    @pytest.fixture(scope="class")
    @staticmethod
    def grid_demos(tmp_path_factory):
        from rllib_moeguide.demos import Demonstrations
        from rllib_moeguide.envs.gridworld import GridWorld

        world = GridWorld(8, 0.15, seed=0)
        path = tmp_path_factory.mktemp("grid") / "path.npz"
        Demonstrations.from_episodes([world.to_obs(world.shortest_path())]).save(path)
        return str(path)

    def dqn_config(self, demos, **moe_guide):
        from rllib_moeguide.rllib import MoEGuideDQNConfig

        settings = dict(
            demos=demos,
            num_experts=2,
            bottleneck=1,
            hidden=[16],
            normalize_states=False,
            similarity_epochs=200,
            l_min=5e-4,
            l_max=0.01,
            steepness=5.0,
            decay=0.999,
        )
        settings.update(moe_guide)
        return (
            MoEGuideDQNConfig()
            .environment(
                "rllib_moeguide/GridWorld-v0", env_config={"size": 8, "wall_density": 0.15, "seed": 0, "max_steps": 50}
            )
            .env_runners(num_env_runners=0)
            .training(num_steps_sampled_before_learning_starts=64, train_batch_size_per_learner=32)
            .reporting(min_sample_timesteps_per_iteration=100, min_time_s_per_iteration=0)
            .moe_guide(**settings)
        )

    @pytest.mark.parametrize("method", ["er", "moe_guide", "ir"])
    def test_dqn_trains_with_the_guided_buffer(self, ray_session, grid_demos, method):
        algo = self.dqn_config(grid_demos, method=method).build_algo()
        try:
            results = [algo.train() for _ in range(2)]
            metrics = results[-1]["moe_guide"]
            assert (
                metrics["num_r_sim_computed_lifetime"] == results[-1]["env_runners"]["num_env_steps_sampled_lifetime"]
            )
            assert metrics["beta"] == pytest.approx(1.0 if method == "ir" else 0.999 ** metrics["env_steps"])
            assert isinstance(algo.local_replay_buffer, MoEGuidePrioritizedEpisodeReplayBuffer)
        finally:
            algo.stop()

    def test_unsupported_dqn_settings(self, grid_demos):
        with pytest.raises(ValueError, match=r"method='er_rnd'\): DQN supports \['er', 'moe_guide', 'ir'\]"):
            self.dqn_config(grid_demos, method="er_rnd").validate()
        with pytest.raises(ValueError, match="sac_networks='rllib'\\): a SAC setting"):
            self.dqn_config(grid_demos, sac_networks="rllib").validate()


def test_a_method_of_ones_own_trains_end_to_end(ray_session, pendulum_demos):
    """Adding a method is one declaration (rllib_moeguide.methods): here half the env reward plus beta_t R_sim, on the
    default fast path; the sampled training rewards are that composition of what the buffer stored."""
    from rllib_moeguide.methods import METHODS, Method, register_method

    register_method(Method("moe_guide_half_env", "0.5 r_env + beta_t R_sim", intrinsic="similarity", env_weight=0.5))
    try:
        algo = tiny_config(pendulum_demos, method="moe_guide_half_env").build_algo()
        try:
            results = [algo.train() for _ in range(2)]
            buffer = algo.local_replay_buffer
            batch = buffer.sample(64)
            stored = {key: buffer._data[key][buffer.last_sampled] for key in ("rewards", "r_sim")}
            beta = np.float32(buffer.current_beta())
            np.testing.assert_array_equal(
                batch["rewards"], (0.5 * stored["rewards"] + beta * stored["r_sim"]).astype(np.float32)
            )
            assert (
                results[-1]["moe_guide"]["num_r_sim_computed_lifetime"] >= 200
                and results[-1]["moe_guide"]["sampled_bonus_mean"] > 0
            )
        finally:
            algo.stop()
    finally:
        METHODS.pop("moe_guide_half_env", None)
