"""The fast replay path inside real RLlib (Pendulum-v1, tiny networks, no mocks)."""

import numpy as np
import pytest
import torch
from ray.rllib.policy.sample_batch import MultiAgentBatch, SampleBatch

from rllib_moeguide.rllib.fast.gemm import OneDNNLinear, onednn_available
from rllib_moeguide.rllib.fast.learner import MoEGuideSACTorchLearner
from rllib_moeguide.rllib.replay.flat import FlatReplayBuffer

from .conftest import flat_results, tiny_config

BATCH = 32  # tiny_config's train batch
START = 64  # tiny_config's num_steps_sampled_before_learning_starts


def learner_of(algo):
    return algo.learner_group._learner


def steps_trained(result) -> float:
    return result["learners"]["default_policy"]["num_module_steps_trained_lifetime"]


def sampled(result) -> float:
    return result["env_runners"]["num_env_steps_sampled_lifetime"]


def record_keep_freed_memory(monkeypatch) -> list:
    """Where the algorithm asks to keep freed memory (its own process, its Learner's): the names of the callers."""
    import rllib_moeguide.rllib.fast.learner as learner_module
    import rllib_moeguide.rllib.guided as guided_module

    calls = []
    for module in (guided_module, learner_module):
        monkeypatch.setattr(module, "keep_freed_memory", lambda name=module.__name__: calls.append(name))
    return calls


class TestDefaults:
    def test_flat_replay_and_fast_learner_are_the_default(self, ray_session, monkeypatch):
        kept = record_keep_freed_memory(monkeypatch)
        algo = tiny_config(None, method="er").build_algo()
        try:
            # Freed memory is kept for reuse in the algorithm's process and by its Learner (fast_path's default).
            assert kept == ["rllib_moeguide.rllib.guided", "rllib_moeguide.rllib.fast.learner"]
            assert isinstance(algo.local_replay_buffer, FlatReplayBuffer)
            assert algo.local_replay_buffer.prioritized  # RLlib SAC's default buffer type
            assert isinstance(learner_of(algo), MoEGuideSACTorchLearner)
            result = algo.train()
            # One update per env step from the learning start on (the paper's 1:1).
            assert steps_trained(result) == (sampled(result) - START + 1) * BATCH
            assert result["learners"]["default_policy"]["num_target_updates"] == sampled(result) - START + 1
        finally:
            algo.stop()

    @pytest.mark.parametrize(
        "settings, message",
        [
            (dict(replay="fast"), "replay='fast'"),
            (dict(replay_ratio=0), "replay_ratio=0"),
            (dict(replay_ratio=float("nan")), "replay_ratio=nan"),
            (dict(learner="torch"), "learner='torch'"),
            (dict(keep_freed_memory="yes"), r"keep_freed_memory='yes'\): must be True or False"),
            (dict(gemm="mkl"), r"gemm='mkl'\): must be one of 'auto', 'onednn', 'blas'"),
        ],
    )
    def test_bad_settings_are_refused_in_validate(self, settings, message):
        with pytest.raises(ValueError, match=message):
            tiny_config(None, method="er").fast_path(**settings).validate()

    def test_keep_freed_memory_false_leaves_the_allocator_alone(self, ray_session, monkeypatch):
        kept = record_keep_freed_memory(monkeypatch)
        tiny_config(None, method="er").fast_path(keep_freed_memory=False).build_algo().stop()
        assert kept == []

    def test_rllibs_training_intensity_points_to_replay_ratio(self):
        config = tiny_config(None, method="er").training(training_intensity=256)
        with pytest.raises(ValueError, match=r"training_intensity=256.*fast_path\(replay_ratio=\.\.\.\)"):
            config.validate()
        config.fast_path(replay="episode").validate()  # RLlib's loop honours it


class TestLearner:
    @pytest.mark.parametrize("gemm", ["blas", "onednn"])
    def test_fast_learner_makes_the_stock_learners_updates(self, ray_session, gemm):
        if gemm == "onednn" and not onednn_available():
            pytest.skip("this torch build has no oneDNN linear kernel")
        fast = tiny_config(None, method="er").fast_path(gemm=gemm).build_algo()
        stock = tiny_config(None, method="er").fast_path(learner="rllib").build_algo()
        try:
            # The fast module's flat forward passes are in use (not RLlib's, as a fallback).
            module = learner_of(fast).module["default_policy"]
            assert module._q_plans is not None
            assert fast.env_runner.module._pi_plan is not None
            # gemm='onednn': every hidden layer of the learner's networks multiplies with oneDNN (the 1-wide critic
            # outputs keep torch's kernel); the EnvRunner's copy acts with torch's own.
            linears = [m for m in module.modules() if isinstance(m, torch.nn.Linear)]
            onednn = [m for m in linears if isinstance(m, OneDNNLinear)]
            assert len(onednn) == (
                0 if gemm == "blas" else sum(min(m.in_features, m.out_features) >= 8 for m in linears)
            )
            # ... and the flat forward passes use them: a hidden layer and its ReLU as one oneDNN call (Pendulum's
            # 4 -> 32 input layer and the 32 -> 1 output keep torch's kernel: fewer than 8 features).
            plan_kinds = [type(step).__name__ for step in module._q_plans["qf"]]
            relu = "builtin_function_or_method"
            assert plan_kinds == (
                ["Linear", relu, "Linear", relu, "Linear"]
                if gemm == "blas"
                else ["Linear", relu, "LinearReLU", "Linear"]
            )
            assert not any(isinstance(m, OneDNNLinear) for m in fast.env_runner.module.modules())
            fast.train()
            learner_of(stock).set_state(learner_of(fast).get_state())
            with torch.no_grad():  # the stock learner's state has no log_alpha (see test below)
                learner_of(stock).curr_log_alpha["default_policy"].copy_(
                    learner_of(fast).curr_log_alpha["default_policy"]
                )
            for step in range(3):
                batch = fast.local_replay_buffer.sample(BATCH)
                for algo in (fast, stock):
                    torch.manual_seed(step)  # SAC's forward pass samples actions
                    learner_of(algo).update(
                        batch=MultiAgentBatch({"default_policy": SampleBatch(dict(batch))}, env_steps=BATCH),
                        timesteps={"num_env_steps_sampled_lifetime": 1000 + step},
                    )
            a = learner_of(fast).module["default_policy"].state_dict()
            b = learner_of(stock).module["default_policy"].state_dict()
            assert a.keys() == b.keys() and any("target" in k for k in a)
            for key in a:  # actor, critics, target critics (fused Adam: equal up to rounding)
                torch.testing.assert_close(a[key], b[key], rtol=1e-5, atol=1e-6, msg=key)
            torch.testing.assert_close(
                learner_of(fast).curr_log_alpha["default_policy"], learner_of(stock).curr_log_alpha["default_policy"]
            )
        finally:
            fast.stop()
            stock.stop()

    @pytest.mark.parametrize("deferred", [False, True])
    def test_one_batch_update_is_rllibs_update(self, ray_session, deferred):
        """The learner's own update() for one ready batch = RLlib's Learner.update on the same learner class,
        metrics included."""
        from ray.rllib.core.learner.learner import Learner

        from rllib_moeguide.rllib.fast.learner import MoEGuideSACTorchLearner

        lean, stock = tiny_config(None, method="er").build_algo(), tiny_config(None, method="er").build_algo()
        try:
            lean.train()
            learner_of(stock).set_state(learner_of(lean).get_state())
            for algo in (lean, stock):
                learner = learner_of(algo)
                learner.metrics.reduce()  # start both from an empty reduce period
                learner.defer_loss_stats = deferred
            batches = [lean.local_replay_buffer.sample(BATCH) for _ in range(3)]
            results = []
            for algo, update in ((lean, MoEGuideSACTorchLearner.update), (stock, Learner.update)):
                learner = learner_of(algo)
                for step in range(3):
                    batch = MultiAgentBatch({"default_policy": SampleBatch(dict(batches[step]))}, env_steps=BATCH)
                    assert learner._is_one_ready_batch(batch)  # the lean path is what runs for `lean`
                    torch.manual_seed(step)
                    update(
                        learner,
                        batch=batch,
                        timesteps={"num_env_steps_sampled_lifetime": 1000 + step},
                        _no_metrics_reduce=True,
                    )
                if deferred:
                    learner.log_deferred_loss_stats()
                results.append(learner.metrics.reduce(compile=True))
            a, b = learner_of(lean), learner_of(stock)
            for key, tensor in a.module["default_policy"].state_dict().items():
                assert torch.equal(tensor, b.module["default_policy"].state_dict()[key]), key
            assert a._weights_seq_no == b._weights_seq_no
            flat_a, flat_b = flat_results(results[0]), flat_results(results[1])
            assert sorted(flat_a) == sorted(flat_b)
            assert flat_a[("default_policy", "num_module_steps_trained")] == 3 * BATCH
            for key, value in flat_a.items():
                if not any("timer" in part or "throughput" in part for part in key):
                    np.testing.assert_allclose(
                        np.asarray(value, dtype=float), np.asarray(flat_b[key], dtype=float), err_msg=str(key)
                    )
        finally:
            lean.stop()
            stock.stop()

    def test_unplanned_networks_take_rllibs_forward_pass(self, ray_session):
        # RLlib's default SAC critic (a multi-stream encoder) is no plain MLP: the module
        # falls back to RLlib's forward pass for the critics, and gives RLlib's outputs.
        from ray.rllib.algorithms.sac.torch.default_sac_torch_rl_module import DefaultSACTorchRLModule

        algo = tiny_config(None, method="er", sac_networks="rllib").build_algo()
        try:
            module = learner_of(algo).module["default_policy"]
            assert module._q_plans is None and module._pi_plan is not None
            algo.train()
            batch = {k: torch.as_tensor(v) for k, v in algo.local_replay_buffer.sample(BATCH).items()}
            outs = []
            for forward in (
                module._forward_train_continuous,
                lambda b: DefaultSACTorchRLModule._forward_train_continuous(module, b),
            ):
                torch.manual_seed(0)
                outs.append(forward(batch))
            assert outs[0].keys() == outs[1].keys()
            for key in outs[0]:
                torch.testing.assert_close(outs[0][key], outs[1][key], rtol=0, atol=0, msg=key)
        finally:
            algo.stop()

    def test_planned_forward_pass_gives_rllibs_outputs_and_gradients(self, ray_session):
        from ray.rllib.algorithms.sac.torch.default_sac_torch_rl_module import DefaultSACTorchRLModule

        algo = tiny_config(None, method="er").build_algo()
        try:
            algo.train()
            module = learner_of(algo).module["default_policy"]
            batch = {k: torch.as_tensor(v) for k, v in algo.local_replay_buffer.sample(BATCH).items()}
            outs, grads = [], []
            for forward in (
                module._forward_train_continuous,
                lambda b: DefaultSACTorchRLModule._forward_train_continuous(module, b),
            ):
                torch.manual_seed(0)
                out = forward(batch)
                module.zero_grad(set_to_none=True)
                # The actor's objective must reach the policy only (not the critics), as in RLlib.
                (out["q_curr"].mean() + out["logp_resampled"].mean()).backward()
                grads.append({n: None if p.grad is None else p.grad.clone() for n, p in module.named_parameters()})
                outs.append({k: v.detach() for k, v in out.items()})
            for key in outs[1]:
                torch.testing.assert_close(outs[0][key], outs[1][key], rtol=1e-6, atol=1e-6, msg=key)
            assert grads[0].keys() == grads[1].keys()
            for name in grads[1]:
                if grads[1][name] is None or not grads[1][name].any():
                    assert grads[0][name] is None or not grads[0][name].any(), name
                else:
                    torch.testing.assert_close(grads[0][name], grads[1][name], rtol=1e-6, atol=1e-6, msg=name)
            assert any(n.startswith("pi") and g is not None and g.any() for n, g in grads[0].items())
            assert all(g is None or not g.any() for n, g in grads[0].items() if n.startswith("qf"))
        finally:
            algo.stop()

    def test_learned_temperature_survives_a_checkpoint(self, ray_session, tmp_path):
        algo = tiny_config(None, method="er").build_algo()
        try:
            algo.train()
            log_alpha = float(learner_of(algo).curr_log_alpha["default_policy"][0])
            assert log_alpha != 0.0  # it has moved from alpha = 1
            algo.save_to_path(str(tmp_path / "ckpt"))
        finally:
            algo.stop()
        from rllib_moeguide import MoEGuide

        restored = MoEGuide.from_checkpoint(str(tmp_path / "ckpt"))
        try:
            assert float(learner_of(restored).curr_log_alpha["default_policy"][0]) == pytest.approx(log_alpha, abs=1e-7)
        finally:
            restored.stop()

    def test_nan_gradients_take_rllibs_path(self, ray_session):
        algo = tiny_config(None, method="er").build_algo()
        try:
            learner = learner_of(algo)
            params = list(learner._params.values())
            before = [p.detach().clone() for p in params]
            grads = {pid: torch.full_like(p, float("nan")) for pid, p in learner._params.items()}
            learner.apply_gradients(grads)  # RLlib's default: NaN gradients are zeroed, then stepped
            for p, _ in zip(params, before):
                assert torch.isfinite(p).all()
        finally:
            algo.stop()


class TestTrainingStep:
    @pytest.mark.parametrize("ratio", [0.5, 2.0])
    def test_replay_ratio_sets_updates_per_env_step(self, ray_session, ratio):
        algo = tiny_config(None, method="er").fast_path(replay_ratio=ratio).build_algo()
        try:
            result = algo.train()
            updates = steps_trained(result) / BATCH
            assert updates == pytest.approx(ratio * (sampled(result) - START + 1), abs=1)
        finally:
            algo.stop()

    def test_target_update_frequency_counts_every_update_of_a_step(self, ray_session):
        # 4 env steps and 4 updates per training step: their timesteps are interpolated, so
        # target_network_update_freq=2 updates the target on every 2nd update (not once per step).
        config = (
            tiny_config(None, method="er").env_runners(rollout_fragment_length=4).training(target_network_update_freq=2)
        )
        algo = config.build_algo()
        try:
            result = algo.train()
            updates = steps_trained(result) / BATCH
            assert result["learners"]["default_policy"]["num_target_updates"] == pytest.approx(updates / 2, abs=2)
        finally:
            algo.stop()

    @pytest.mark.parametrize("num_learners", [0, 1], ids=["local learner", "remote learner"])
    def test_priorities_are_updated_from_td_errors(self, ray_session, num_learners):
        # Local: TD errors handed over per update; remote: from the reduced results.
        algo = tiny_config(None, method="er").learners(num_learners=num_learners).build_algo()
        try:
            algo.train()
            tree = algo.local_replay_buffer._tree
            leaves = tree[np.arange(len(algo.local_replay_buffer))]
            assert len(np.unique(leaves)) > 10  # not all the initial max priority any more
            assert "td_error" not in algo.train()["learners"]["default_policy"]
        finally:
            algo.stop()

    def test_deferred_metrics_reach_every_iterations_result(self, ray_session):
        # A local EnvRunner's and Learner's metrics are fetched once per iteration: the
        # results must hold the same counts and stats as with a fetch per step.
        algo = tiny_config(None, method="er").build_algo()
        try:
            first, second = algo.train(), algo.train()
            for i, result in enumerate((first, second), start=1):
                runners = result["env_runners"]
                assert runners["num_env_steps_sampled_lifetime"] == 100 * i  # min_sample_timesteps_per_iteration
                assert runners["num_env_steps_sampled"] == 100
                stats = result["learners"]["default_policy"]
                for key in (
                    "qf_loss",
                    "qf_twin_loss",
                    "policy_loss",
                    "alpha_loss",
                    "alpha_value",
                    "logps",
                    "qf_mean",
                    "td_error_mean",
                ):
                    assert np.isfinite(stats[key]), key
            assert (
                second["learners"]["default_policy"]["num_module_steps_trained_lifetime"] == (200 - START + 1) * BATCH
            )
            # Pendulum's episodes are 200 steps: the first ends in the second iteration.
            assert (
                "episode_return_mean" in second["env_runners"] and second["env_runners"]["num_episodes_lifetime"] == 1
            )
            log_alpha = float(learner_of(algo).curr_log_alpha["default_policy"].detach()[0])
            # The reported temperature is the last update's (before its own alpha step).
            assert second["learners"]["default_policy"]["alpha_value"] == pytest.approx(np.exp(log_alpha), rel=1e-3)
        finally:
            algo.stop()

    def test_local_env_runner_acts_with_the_learners_weights(self, ray_session):
        algo = tiny_config(None, method="er").build_algo()
        try:
            algo.train()
            runner = algo.env_runner_group.local_env_runner.module.state_dict()
            learner = learner_of(algo).module["default_policy"].state_dict()
            assert runner  # the inference-only module: the actor
            for key, value in runner.items():
                torch.testing.assert_close(value, learner[key], rtol=0, atol=0)
        finally:
            algo.stop()

    def test_guided_training_scores_each_transition_once(self, ray_session, pendulum_demos):
        algo = tiny_config(pendulum_demos).build_algo()
        try:
            results = [algo.train() for _ in range(2)]
            metrics = results[-1]["moe_guide"]
            assert metrics["num_r_sim_computed_lifetime"] == sampled(results[-1]) == len(algo.local_replay_buffer)
            assert metrics["beta"] == pytest.approx(0.999 ** sampled(results[-1]))
            assert 0 < metrics["sampled_intrinsic_mean"] <= 1 and np.isfinite(metrics["episode_intrinsic_return_mean"])
        finally:
            algo.stop()

    def test_remote_env_runner(self, ray_session, pendulum_demos):
        algo = tiny_config(pendulum_demos).env_runners(num_env_runners=1).build_algo()
        try:
            result = algo.train()
            assert steps_trained(result) > 0
            assert result["moe_guide"]["num_r_sim_computed_lifetime"] == sampled(result)
            learner = learner_of(algo).module["default_policy"].state_dict()
            remote = algo.env_runner_group.foreach_env_runner(lambda r: r.module.get_state(), local_env_runner=False)[0]
            for key, value in remote.items():
                np.testing.assert_allclose(value, learner[key].numpy(), rtol=0, atol=0)
        finally:
            algo.stop()


class TestCheckpoints:
    def test_restore_without_buffer_refills_before_learning(self, ray_session, pendulum_demos, tmp_path):
        algo = tiny_config(pendulum_demos).build_algo()
        try:
            first = algo.train()
            algo.save_to_path(str(tmp_path / "ckpt"))
        finally:
            algo.stop()
        from rllib_moeguide import MoEGuide

        restored = MoEGuide.from_checkpoint(str(tmp_path / "ckpt"))
        try:
            assert len(restored.local_replay_buffer) == 0
            result = restored.train()
            new_steps = sampled(result) - sampled(first)
            assert len(restored.local_replay_buffer) == new_steps
            # Learning resumes once the buffer holds START transitions again, not at once.
            assert steps_trained(result) - steps_trained(first) == (new_steps - START + 1) * BATCH
            assert result["moe_guide"]["env_steps"] == sampled(result)  # beta continues
        finally:
            restored.stop()

    def test_a_restored_guided_buffer_is_the_saved_one_exactly(self, ray_session, pendulum_demos, tmp_path):
        """moe_guide with prioritized replay and recent novelty: after a restore the buffer's transitions, R_sim,
        sum-tree priorities, max priority, sampling RNG, counters and novelty regions are the saved ones, and beta
        continues from the saved env step."""
        config = tiny_config(pendulum_demos, novelty="recent").training(store_buffer_in_checkpoints=True)
        algo = config.build_algo()
        try:
            algo.train()
            result = algo.train()
            algo.save_to_path(str(tmp_path / "ckpt"))
            expected, guidance = algo.local_replay_buffer.get_state(), algo.guidance.get_guidance_state()
            beta = algo.guidance.current_beta()
        finally:
            algo.stop()
        from rllib_moeguide import MoEGuide

        restored = MoEGuide.from_checkpoint(str(tmp_path / "ckpt"))
        try:
            got = restored.local_replay_buffer.get_state()
            assert got["size"] == expected["size"] == result["moe_guide"]["env_steps"] > 0
            assert "r_sim" in got["data"] and got["max_priority"] == expected["max_priority"] > 0
            for key in ("pos", "num_added", "num_sampled", "rng"):
                assert got[key] == expected[key], key
            for key, value in expected["data"].items():
                np.testing.assert_array_equal(got["data"][key], value, err_msg=key)
            for key, value in expected["tree"].items():
                np.testing.assert_array_equal(np.asarray(got["tree"][key]), np.asarray(value), err_msg=f"tree {key}")
            restored_guidance = restored.guidance.get_guidance_state()
            assert {k: restored_guidance[k] for k in ("env_steps", "num_r_sim_computed")} == {
                k: guidance[k] for k in ("env_steps", "num_r_sim_computed")
            }
            assert repr(restored_guidance["regions"]) == repr(guidance["regions"])
            assert restored.guidance.current_beta() == beta
            after = restored.train()
            assert (
                after["moe_guide"]["num_r_sim_computed_lifetime"] == after["moe_guide"]["env_steps"] > expected["size"]
            )
        finally:
            restored.stop()

    def test_buffer_contents_are_checkpointed_when_asked(self, ray_session, tmp_path):
        config = tiny_config(None, method="er").training(store_buffer_in_checkpoints=True)
        algo = config.build_algo()
        try:
            algo.train()
            algo.save_to_path(str(tmp_path / "ckpt"))
            expected = algo.local_replay_buffer.get_state()
        finally:
            algo.stop()
        from rllib_moeguide import MoEGuide

        restored = MoEGuide.from_checkpoint(str(tmp_path / "ckpt"))
        try:
            got = restored.local_replay_buffer.get_state()
            assert got["size"] == expected["size"] > 0
            for key, value in expected["data"].items():
                np.testing.assert_array_equal(got["data"][key], value)
            np.testing.assert_array_equal(got["tree"]["sum"], expected["tree"]["sum"])
        finally:
            restored.stop()
