"""``fast_path(compile=True)``: the SAC update as one torch.compile-d function, inside real RLlib (Pendulum-v1,
tiny nets).

torch.compile needs inductor's C++ toolchain; where it is missing, the update must run eagerly with one warning
(``test_a_failed_compile_runs_eagerly_with_one_warning`` makes it fail for real by pointing inductor at a compiler
that does not exist).
"""

import json
import pathlib
import re
import shutil
import subprocess
import sys

import pytest
import torch
from ray.rllib.policy.sample_batch import MultiAgentBatch, SampleBatch

from rllib_moeguide.rllib.fast.compiled import make_sac_loss
from rllib_moeguide.rllib.fast.gemm import onednn_available

from .conftest import tiny_config

BATCH = 32  # tiny_config's train batch
MID = "default_policy"

pytestmark = pytest.mark.skipif(
    shutil.which("g++") is None and shutil.which("c++") is None,
    reason="torch.compile's CPU backend (inductor) needs a C++ compiler; none on PATH",
)


def learner_of(algo):
    return algo.learner_group._learner


@pytest.fixture(scope="module")
def compile_cache(tmp_path_factory):
    """One inductor cache for the module: the same graph compiles once, later algos load it (seconds, not tens)."""
    return str(tmp_path_factory.mktemp("torch_compile_cache"))


def compiled_config(cache, **fast_path):
    return tiny_config(None, method="er").fast_path(compile=True, compile_cache_dir=cache, **fast_path)


def update(algo, batch, step):
    torch.manual_seed(step)  # SAC's update draws the current and the next actions
    learner_of(algo).update(
        batch=MultiAgentBatch({MID: SampleBatch(dict(batch))}, env_steps=BATCH),
        timesteps={"num_env_steps_sampled_lifetime": 1000 + step},
    )


def profiled_op_names(algo, batch, step) -> set[str]:
    """The names of the ops one update of ``algo`` ran (torch's profiler)."""
    with torch.profiler.profile(activities=[torch.profiler.ProfilerActivity.CPU]) as prof:
        update(algo, batch, step)
    return {event.key for event in prof.key_averages()}


class TestCompiledUpdate:
    @pytest.mark.parametrize("gemm", ["blas", "onednn"])
    def test_compiled_update_makes_the_eager_update(self, ray_session, compile_cache, gemm):
        if gemm == "onednn" and not onednn_available():
            pytest.skip("this torch build has no oneDNN linear kernel")
        eager = tiny_config(None, method="er").fast_path(gemm=gemm).build_algo()
        compiled = compiled_config(compile_cache, gemm=gemm).build_algo()
        try:
            eager.train()
            learner_of(compiled).set_state(learner_of(eager).get_state())
            for step in range(3):
                batch = eager.local_replay_buffer.sample(BATCH)
                update(eager, batch, step)
                names = profiled_op_names(compiled, batch, step)
                # gemm='onednn': the compiled graph multiplies with oneDNN, forward and backward (the custom ops
                # inductor keeps opaque); 'blas': inductor's own products, no custom op.
                ours = {n for n in names if n.startswith("rllib_moeguide::")}
                assert ours == (
                    {"rllib_moeguide::onednn_linear", "rllib_moeguide::onednn_mm_t"} if gemm == "onednn" else set()
                ), sorted(names)
                # The TD errors (replay priorities) of the same update agree.
                torch.testing.assert_close(
                    learner_of(compiled).last_td_errors[MID],
                    learner_of(eager).last_td_errors[MID],
                    rtol=1e-4,
                    atol=1e-5,
                )
            (function,) = [f for f in learner_of(compiled).__dict__["_moe_guide_compiled"].values() if f is not None]
            assert function.active and function.failure is None and function.compile_seconds > 0  # it did run compiled
            a, b = learner_of(compiled).module[MID].state_dict(), learner_of(eager).module[MID].state_dict()
            assert a.keys() == b.keys() and any("target" in k for k in a)
            for key in a:  # actor, critics, target critics after three updates
                torch.testing.assert_close(a[key], b[key], rtol=1e-4, atol=1e-5, msg=key)
            torch.testing.assert_close(
                learner_of(compiled).curr_log_alpha[MID], learner_of(eager).curr_log_alpha[MID], rtol=1e-5, atol=1e-6
            )
            # And its loss stats reach the results like the eager learner's.
            result = compiled.train()["learners"][MID]
            for key in ("qf_loss", "policy_loss", "alpha_loss", "td_error_mean"):
                assert key in result and torch.isfinite(torch.as_tensor(result[key])), key
        finally:
            eager.stop()
            compiled.stop()

    def test_the_loss_function_gives_the_eager_learners_losses(self, ray_session):
        # make_sac_loss (uncompiled) against the module's forward pass + the learner's loss, same draws.
        algo = tiny_config(None, method="er").build_algo()
        try:
            algo.train()
            learner = learner_of(algo)
            module = learner.module[MID].unwrapped()
            batch = {k: torch.as_tensor(v) for k, v in algo.local_replay_buffer.sample(BATCH).items()}
            torch.manual_seed(0)
            fwd_out = module._forward_train_continuous(batch)
            total_eager = learner._twin_q_continuous_loss(
                MID, learner.config.get_config_for_module(MID), batch, fwd_out
            )
            eager_stats = learner._loss_stats[MID]
            torch.manual_seed(0)
            shape = (BATCH, batch["actions"].shape[-1])
            eps, eps_next = torch.empty(shape).normal_(), torch.empty(shape).normal_()
            loss = make_sac_loss(module, gamma=0.99, target_entropy=float(learner.target_entropy[MID]))
            total, stats = loss(
                learner.curr_log_alpha[MID],
                batch["obs"],
                batch["actions"],
                batch["rewards"],
                batch["new_obs"],
                batch["terminateds"],
                batch["weights"],
                batch["n_step"],
                eps,
                eps_next,
            )
            torch.testing.assert_close(total, total_eager, rtol=1e-5, atol=1e-6)
            torch.testing.assert_close(stats[-1], learner.last_td_errors[MID], rtol=1e-5, atol=1e-6)  # TD errors
            for ours, theirs in zip(stats, eager_stats):  # actor, critic, twin, alpha losses, alpha, logp, q_curr, TD
                torch.testing.assert_close(ours, theirs, rtol=1e-5, atol=1e-6)
        finally:
            algo.stop()

    def test_a_failed_compile_runs_eagerly_with_one_warning(self, tmp_path):
        # A real failure, in a fresh process (inductor remembers its compiler): no cached kernels to fall back on,
        # and a C++ compiler that does not exist.
        result = subprocess.run(
            [sys.executable, "-c", FAILING_COMPILE, str(tmp_path)], capture_output=True, text=True, timeout=300
        )
        assert result.returncode == 0, result.stderr[-3000:]
        report = json.loads(result.stdout.strip().splitlines()[-1])
        assert report["warnings"] == 1, report  # one warning, on the first call only
        assert re.search(r"torch.compile failed .*runs eagerly", report["message"]), report
        assert report["active"] is False and report["failure"]
        assert report["same_as_eager"] is True


#: Builds the fast SAC module for Pendulum-v1 (no Ray needed), breaks inductor's compiler, calls CompiledSACLoss 3
#: times.
FAILING_COMPILE = """
import json, sys, warnings
import gymnasium as gym, torch
import torch._inductor.config as inductor
from rllib_moeguide import MoEGuideConfig
from rllib_moeguide.rllib.fast.compiled import CompiledSACLoss
inductor.fx_graph_cache = False
inductor.cpp.cxx = (sys.argv[1] + "/no-such-compiler",)
config = MoEGuideConfig().environment("Pendulum-v1").rl_module(
    model_config={"fcnet_hiddens": [16], "fcnet_activation": "relu", "head_fcnet_hiddens": []})
module = config.get_rl_module_spec(env=gym.make("Pendulum-v1")).build()
module.make_target_networks()
function = CompiledSACLoss(module, gamma=0.99, target_entropy=-1.0, cache_dir=sys.argv[1] + "/cache")
b = 8
args = (torch.zeros(1, requires_grad=True), torch.randn(b, 3), torch.rand(b, 1) * 2 - 1, torch.randn(b),
        torch.randn(b, 3), torch.zeros(b, dtype=torch.bool), torch.ones(b), torch.ones(b, dtype=torch.int64),
        torch.randn(b, 1), torch.randn(b, 1))
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    totals = [function(*args)[0] for _ in range(3)]
caught = [w for w in caught if issubclass(w.category, RuntimeWarning) and "fast_path(compile=True)" in str(w.message)]
eager = function.eager(*args)[0]
print(json.dumps({"warnings": len(caught), "message": str(caught[0].message) if caught else "",
                  "active": function.active, "failure": function.failure,
                  "same_as_eager": all(bool(torch.equal(t, eager)) for t in totals)}))
"""


class TestCompiledTraining:
    def test_checkpoints_move_between_compiled_and_eager(self, ray_session, compile_cache, tmp_path):
        compiled = compiled_config(compile_cache).build_algo()
        try:
            compiled.train()
            compiled.save_to_path(str(tmp_path / "compiled"))
            weights = {k: v.clone() for k, v in learner_of(compiled).module[MID].state_dict().items()}
            log_alpha = float(learner_of(compiled).curr_log_alpha[MID].detach()[0])
        finally:
            compiled.stop()
        eager = tiny_config(None, method="er").build_algo()
        try:
            eager.restore_from_path(str(tmp_path / "compiled"))
            restored = learner_of(eager).module[MID].state_dict()
            for key, value in weights.items():
                torch.testing.assert_close(restored[key], value, rtol=0, atol=0, msg=key)
            assert float(learner_of(eager).curr_log_alpha[MID].detach()[0]) == pytest.approx(log_alpha, abs=1e-7)
            eager.train()  # and trains on from there
            eager.save_to_path(str(tmp_path / "eager"))
        finally:
            eager.stop()
        again = compiled_config(compile_cache).build_algo()
        try:
            again.restore_from_path(str(tmp_path / "eager"))
            assert again.train()["learners"][MID]["num_module_steps_trained"] > 0  # compiled, from the eager checkpoint
        finally:
            again.stop()

    def test_compiled_kernels_land_in_the_cache_directory(self, ray_session, compile_cache):
        # (The module's algos share this directory: the first compile in this process writes it, later ones
        # are served from memory. Another process, a Tune trial or a restart, reads it from disk.)
        algo = compiled_config(compile_cache).build_algo()
        try:
            algo.train()
        finally:
            algo.stop()
        cache = pathlib.Path(compile_cache)
        assert any(
            path.suffix in (".py", ".so", ".cpp") or "fxgraph" in str(path)
            for path in cache.rglob("*")
            if path.is_file()
        )


class TestConfig:
    @pytest.mark.parametrize(
        "settings, message",
        [
            ({"compile": "yes"}, r"compile='yes'.*True or False"),
            ({"compile": True, "learner": "rllib"}, r"compile=True.*learner='rllib'"),
            ({"compile_cache_dir": ""}, r"compile_cache_dir=''"),
        ],
    )
    def test_bad_settings_are_refused_in_validate(self, settings, message):
        config = tiny_config(None, method="er").fast_path(**settings)
        with pytest.raises(ValueError, match=message):
            config.validate()

    def test_compile_is_off_by_default(self):
        assert tiny_config(None, method="er").fast_compile is False
