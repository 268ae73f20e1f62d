"""``fast_path(update="jax")``: the SAC update as one XLA program, inside RLlib's Learner contract.

Real RLlib, real JAX (the dev extra installs it), Pendulum-v1 on a tiny budget.
"""

import numpy as np
import pytest
import torch

from tests.rllib.conftest import tiny_config

jax = pytest.importorskip("jax", reason="the dev extra installs JAX (pip install -e '.[dev]')")

MID = "default_policy"


@pytest.fixture(autouse=True)
def torch_threads_restored():
    """The JAX update sets torch's threads process-wide (fast_path(jax_torch_threads=1)): put them back for the
    tests after each one."""
    threads = torch.get_num_threads()
    yield
    torch.set_num_threads(threads)


def learner_of(algo):
    return algo.learner_group._learner


def torch_weights(module) -> dict:
    return {name: t.detach().clone() for name, t in module.state_dict().items()}


def linear_params(plan) -> list:
    """A flat plan's (weight, bias) tensors in order (oneDNN's fused LinearReLU steps too)."""
    layers = [getattr(step, "layer", step) for step in plan]
    return [p.detach() for layer in layers if hasattr(layer, "weight") for p in (layer.weight, layer.bias)]


def assert_weights_close(a: dict, b: dict, rtol=1e-5, atol=1e-6):
    assert a.keys() == b.keys()
    for name in a:
        torch.testing.assert_close(a[name], b[name], rtol=rtol, atol=atol, msg=name)


class TestValidation:
    def test_an_unknown_update_is_refused(self):
        with pytest.raises(ValueError, match=r"fast_path\(update='xla'\): must be one of \['torch', 'jax'\]"):
            tiny_config(None, method="er").fast_path(update="xla").validate()

    def test_without_jax_the_install_line_is_given(self, monkeypatch):
        import rllib_moeguide.rllib.fast.jax_update as jax_update

        monkeypatch.setattr(jax_update, "jax_available", lambda: False)
        with pytest.raises(ValueError, match=r"JAX is not installed here; install it with: pip install"):
            tiny_config(None, method="er").fast_path(update="jax").validate()

    @pytest.mark.parametrize(
        "change, named",
        [
            (lambda c: c.fast_path(compile=True), r"compile=True"),
            (lambda c: c.fast_path(learner="rllib"), r"learner='rllib'"),
            (lambda c: c.training(grad_clip=1.0), r"grad_clip=1.0"),
            (lambda c: c.training(actor_lr=[[0, 1e-3], [1000, 1e-4]]), r"actor_lr="),
        ],
    )
    def test_what_it_does_not_port_is_refused_by_name(self, change, named):
        config = change(tiny_config(None, method="er").fast_path(update="jax"))
        with pytest.raises(ValueError, match=rf"update='jax'\): not with .*{named}"):
            config.validate()

    @pytest.mark.parametrize("threads", [0, -1, 1.5, "one", True])
    def test_a_bad_torch_thread_count_is_refused(self, threads):
        config = tiny_config(None, method="er").fast_path(update="jax", jax_torch_threads=threads)
        with pytest.raises(ValueError, match=rf"jax_torch_threads={threads!r}\): must be a whole number >= 1"):
            config.validate()


class TestTorchThreads:
    """Beside the JAX update torch only acts and copies: one intra-op thread by default, so XLA has the cores."""

    def test_the_jax_update_takes_torch_to_one_thread(self, ray_session):
        torch.set_num_threads(2)
        algo = tiny_config(None, method="er").fast_path(update="jax").build_algo()
        try:
            assert torch.get_num_threads() == 1
        finally:
            algo.stop()

    def test_none_leaves_torch_threads_and_the_torch_update_ignores_the_key(self, ray_session):
        torch.set_num_threads(2)
        for config in (
            tiny_config(None, method="er").fast_path(update="jax", jax_torch_threads=None),
            tiny_config(None, method="er").fast_path(update="torch", jax_torch_threads=1),
        ):
            config.build_algo().stop()
            assert torch.get_num_threads() == 2


class TestOneUpdate:
    def test_equals_the_torch_update_on_the_same_draws(self, ray_session):
        """From the same weights, Adam moments, batch and standard-normal draws, the JAX update's losses, TD errors,
        updated weights, targets, temperature and optimizer moments are the torch learner's (float32 rounding)."""
        from ray.rllib.policy.sample_batch import MultiAgentBatch, SampleBatch

        from rllib_moeguide.rllib.fast.jax_update import JaxSACUpdate

        algo = tiny_config(None, method="er").build_algo()  # the torch update
        try:
            algo.train()  # past learning start: Adam moments and a moved temperature
            learner = learner_of(algo)
            module = learner.module[MID].unwrapped()
            update = learner.build_jax_update(MID)  # on the torch update's learner: both share one module
            assert isinstance(update, JaxSACUpdate) and not learner.jax_updates
            for step in range(3):
                update.from_torch()
                batch = algo.local_replay_buffer.sample(32)
                torch.manual_seed(100 + step)  # the torch update's two draws, in its order: current, next actions
                shape = (32, batch["actions"].shape[-1])
                draws = (torch.empty(shape).normal_().numpy(), torch.empty(shape).normal_().numpy())
                torch.manual_seed(100 + step)
                learner.update(
                    batch=MultiAgentBatch({MID: SampleBatch(dict(batch))}, env_steps=32),
                    timesteps={"num_env_steps_sampled_lifetime": 10_000 + step},
                )
                want = torch_weights(module)
                want_alpha = float(learner.curr_log_alpha[MID][0])
                want_td = learner.last_td_errors[MID].numpy().copy()
                opt = learner._sac_optimizers(MID, module)["qf"]
                want_moment = {id(p): opt.state[p]["exp_avg"].clone() for p in opt.param_groups[0]["params"]}
                out = update(batch, target_update=True, draws=draws)
                update.to_torch()  # the JAX state written into the same torch module and optimizers
                assert_weights_close(torch_weights(module), want)
                assert float(learner.curr_log_alpha[MID][0]) == pytest.approx(want_alpha, rel=1e-5, abs=1e-7)
                np.testing.assert_allclose(out["td_error"], want_td, rtol=1e-4, atol=1e-5)
                for p in opt.param_groups[0]["params"]:
                    torch.testing.assert_close(opt.state[p]["exp_avg"], want_moment[id(p)], rtol=1e-4, atol=1e-7)
                pi_opt = learner._sac_optimizers(MID, module)["pi"]
                pi_weight = pi_opt.param_groups[0]["params"][0]
                qf_weight = opt.param_groups[0]["params"][0]
                assert float(opt.state[qf_weight]["step"]) == float(pi_opt.state[pi_weight]["step"])
        finally:
            algo.stop()

    def test_no_target_update_leaves_the_targets(self, ray_session):
        algo = tiny_config(None, method="er").fast_path(update="jax").build_algo()
        try:
            algo.train()
            learner = learner_of(algo)
            update = learner.jax_updates[MID]
            targets = [np.array(x) for pair in update.state["target_qf"] for x in pair]
            update(algo.local_replay_buffer.sample(32), target_update=False)
            after = [np.array(x) for pair in update.state["target_qf"] for x in pair]
            assert all(np.array_equal(a, b) for a, b in zip(targets, after))
            update(algo.local_replay_buffer.sample(32), target_update=True)
            moved = [np.array(x) for pair in update.state["target_qf"] for x in pair]
            assert not all(np.array_equal(a, b) for a, b in zip(targets, moved))
        finally:
            algo.stop()


class TestTraining:
    def test_trains_and_the_envrunner_acts_with_the_current_actor(self, ray_session):
        algo = tiny_config(None, method="er").fast_path(update="jax").build_algo()
        try:
            for _ in range(2):
                result = algo.train()
            stats = result["learners"][MID]
            for key in ("qf_loss", "qf_twin_loss", "policy_loss", "alpha_loss", "alpha_value", "td_error_mean"):
                assert np.isfinite(float(stats[key])), key
            assert float(stats["num_target_updates"]) > 0
            learner = learner_of(algo)
            update = learner.jax_updates[MID]
            runner = algo.env_runner_group.local_env_runner.module
            runner = runner[MID] if hasattr(runner, "__getitem__") else runner
            acting = linear_params(runner.unwrapped()._pi_plan)
            current = [torch.from_numpy(np.array(x)) for pair in update.state["pi"] for x in pair]
            for p, q in zip(acting, current):
                torch.testing.assert_close(p, q.T if q.dim() == 2 else q, rtol=0, atol=0)
            # The learner's torch critics lag until its state is read; reading it brings them up to date.
            qf = [np.array(x) for pair in update.state["qf"] for x in pair]
            learner.get_state()
            torch_qf = linear_params(learner.module[MID].unwrapped()._q_plans["qf"])
            assert len(torch_qf) == len(qf)
            for a, b in zip(torch_qf, qf):
                np.testing.assert_array_equal(a.numpy(), b.T if b.ndim == 2 else b)
        finally:
            algo.stop()

    def test_a_checkpoint_restores_into_the_torch_update_and_back(self, ray_session, tmp_path):
        from rllib_moeguide import MoEGuide
        from rllib_moeguide.rllib.fast.learner import JAX_KEY_STATE

        algo = tiny_config(None, method="er").fast_path(update="jax").build_algo()
        try:
            algo.train()
            learner = learner_of(algo)
            key = learner.jax_updates[MID].get_key()
            algo.save_to_path(str(tmp_path / "jax"))
            saved = torch_weights(learner.module[MID])
            log_alpha = float(learner.curr_log_alpha[MID][0])
        finally:
            algo.stop()

        # Into the torch update: the same networks and temperature, and it trains on.
        config = tiny_config(None, method="er")
        torch_algo = config.build_algo()
        try:
            torch_algo.restore_from_path(str(tmp_path / "jax"))
            torch_learner = learner_of(torch_algo)
            assert not torch_learner.jax_updates
            assert_weights_close(torch_weights(torch_learner.module[MID]), saved, rtol=0, atol=0)
            assert float(torch_learner.curr_log_alpha[MID][0]) == pytest.approx(log_alpha, abs=1e-7)
            opt = torch_learner._sac_optimizers(MID, torch_learner.module[MID].unwrapped())["qf"]
            assert all(float(opt.state[p]["step"]) > 0 for p in opt.param_groups[0]["params"])  # moments came too
            torch_algo.train()
            torch_algo.save_to_path(str(tmp_path / "torch"))
            trained = torch_weights(torch_learner.module[MID])
        finally:
            torch_algo.stop()

        # Back into the JAX update: it starts from the torch run's state (a torch checkpoint has no JAX key: the
        # key starts from the seed, as in a new run).
        back = MoEGuide.from_checkpoint(str(tmp_path / "jax"))
        try:
            assert back.config.fast_update == "jax"
            back_learner = learner_of(back)
            back.restore_from_path(str(tmp_path / "torch"))
            assert_weights_close(torch_weights(back_learner.module[MID]), trained, rtol=0, atol=0)
            update = back_learner._jax_update_for(MID)
            assert update.get_key() == [int(x) for x in np.asarray(jax.random.PRNGKey(0)).reshape(-1)] != key
            update.from_torch()
            weights = [np.array(x) for pair in update.state["qf"] for x in pair]
            for a, b in zip(linear_params(back_learner.module[MID].unwrapped()._q_plans["qf"]), weights):
                np.testing.assert_array_equal(a.numpy(), b.T if b.ndim == 2 else b)
            back.train()
            assert JAX_KEY_STATE in back_learner.get_state()
            assert np.isfinite(float(back_learner.curr_log_alpha[MID][0]))
        finally:
            back.stop()

    def test_the_random_key_survives_a_checkpoint(self, ray_session, tmp_path):
        from rllib_moeguide import MoEGuide

        algo = tiny_config(None, method="er").fast_path(update="jax").build_algo()
        try:
            algo.train()
            key = learner_of(algo).jax_updates[MID].get_key()
            algo.save_to_path(str(tmp_path / "ckpt"))
        finally:
            algo.stop()
        restored = MoEGuide.from_checkpoint(str(tmp_path / "ckpt"))
        try:
            learner = learner_of(restored)
            update = learner._jax_update_for(MID)
            assert update.get_key() == key
        finally:
            restored.stop()

    def test_a_jax_checkpoint_restores_into_plain_rllib(self, ray_session, tmp_path):
        """RLlib's own SAC learner and module read the JAX run's checkpoint (its learner state is RLlib's)."""
        from ray.rllib.algorithms.sac.torch.sac_torch_learner import SACTorchLearner

        algo = tiny_config(None, method="er").fast_path(update="jax").build_algo()
        try:
            algo.train()
            algo.save_to_path(str(tmp_path / "ckpt"))
            saved = torch_weights(learner_of(algo).module[MID])
        finally:
            algo.stop()
        plain = tiny_config(None, method="er").fast_path(learner="rllib").build_algo()
        try:
            plain.restore_from_path(str(tmp_path / "ckpt"))
            learner = learner_of(plain)
            assert type(learner) is SACTorchLearner
            assert_weights_close(torch_weights(learner.module[MID]), saved, rtol=0, atol=0)
            plain.train()
        finally:
            plain.stop()
