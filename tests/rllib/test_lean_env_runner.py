"""``fast_path(env_runner="lean")``: RLlib's SingleAgentEnvRunner with its metrics buffered until ``get_metrics()``.

Real RLlib on Pendulum-v1, the lean runner side by side with RLlib's own from the same seed.
"""

import numpy as np
import pytest
import torch
from ray.rllib.callbacks.callbacks import RLlibCallback
from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner
from ray.rllib.utils.metrics.metrics_logger import MetricsLogger

from rllib_moeguide.rllib.fast.deferred_metrics import DeferredMetrics
from rllib_moeguide.rllib.fast.env_runner import LeanSingleAgentEnvRunner

from .conftest import flat_results as flat
from .conftest import tiny_config, train_twice_alike

TIMERS = ("timer", "time_between_sampling", "duration_sec", "throughput")
SAMPLE_TIMER = "sample"  # RLlib's key of the sample() timer


def runner_of(algo):
    return algo.env_runner_group.local_env_runner


def is_timer(key) -> bool:
    return key[-1] == SAMPLE_TIMER or any(part in name for name in key for part in TIMERS)


def assert_same_episode(a, b):
    assert (len(a), a.t_started, a.is_terminated, a.is_truncated) == (
        len(b),
        b.t_started,
        b.is_terminated,
        b.is_truncated,
    )
    for getter in ("get_observations", "get_actions", "get_rewards"):
        x, y = getattr(a, getter)(), getattr(b, getter)()
        assert np.asarray(x).dtype == np.asarray(y).dtype, getter
        np.testing.assert_array_equal(x, y, err_msg=getter)
    assert sorted(a.extra_model_outputs) == sorted(b.extra_model_outputs)
    for key in a.extra_model_outputs:
        np.testing.assert_array_equal(a.get_extra_model_outputs(key), b.get_extra_model_outputs(key), err_msg=key)
    assert a.get_infos() == b.get_infos()


def test_deferred_metrics_reduce_to_what_direct_logging_gives():
    direct, deferred_logger, deferred = MetricsLogger(root=True), MetricsLogger(root=True), DeferredMetrics()
    values = [0.5, 2.0, 1.25, 4.0, 3.0]
    for i, value in enumerate(values):
        direct.log_value("steps", i + 1, reduce="sum")
        deferred.add("steps", i + 1, reduce="sum")
        direct.log_value(("life", "agent"), i, reduce="lifetime_sum")
        deferred.add(("life", "agent"), i, reduce="lifetime_sum")
        direct.log_value("seq", i * 10, window=1)
        deferred.last("seq", i * 10, window=1)
        direct.log_value("timer", value)  # EMA: order matters, every value counts
        deferred.push("timer", value)
        direct.log_value("ret", value, window=3)
        deferred.push("ret", value, window=3)
    assert deferred
    deferred.flush_into(deferred_logger)
    assert not deferred
    assert_same_reduce(direct, deferred_logger)
    # the next period: the lifetime sum goes on, the others start over, as with direct logging
    direct.log_value(("life", "agent"), 7, reduce="lifetime_sum")
    deferred.add(("life", "agent"), 7, reduce="lifetime_sum")
    deferred.flush_into(deferred_logger)
    assert_same_reduce(direct, deferred_logger)


def assert_same_reduce(a, b):
    x, y = flat(a.reduce(compile=True)), flat(b.reduce(compile=True))
    assert sorted(x) == sorted(y)
    for key in x:
        np.testing.assert_equal(x[key], y[key], err_msg=str(key))
    assert x[("life", "agent")] > 0 and x[("steps",)] in (15, 0) or np.isnan(x[("steps",)])


def test_the_env_runner_option_picks_the_class(ray_session):
    assert tiny_config(None, method="er").validate() is None
    config = tiny_config(None, method="er")
    config.validate()
    assert config.env_runner_cls is LeanSingleAgentEnvRunner
    stock = tiny_config(None, method="er").fast_path(env_runner="rllib")
    stock.validate()
    assert stock.env_runner_cls is None  # RLlib picks SingleAgentEnvRunner

    class Mine(SingleAgentEnvRunner):
        pass

    own = tiny_config(None, method="er").env_runners(env_runner_cls=Mine)
    own.validate()
    assert own.env_runner_cls is Mine
    with pytest.raises(ValueError, match=r"fast_path\(env_runner='fast'\): must be one of \['lean', 'rllib'\]"):
        tiny_config(None, method="er").fast_path(env_runner="fast").validate()


def test_lean_runner_samples_rllibs_episodes(ray_session):
    """Two envs per runner (episode order matters), chunks across episode ends, and the whole-episode fallback."""
    samples = {}
    for kind in ("rllib", "lean"):
        algo = (
            tiny_config(None, method="er")
            .env_runners(num_envs_per_env_runner=2)
            .fast_path(env_runner=kind)
            .build_algo()
        )
        try:
            runner = runner_of(algo)
            assert type(runner) is (LeanSingleAgentEnvRunner if kind == "lean" else SingleAgentEnvRunner)
            torch.manual_seed(5)
            chunks = []
            for num in (7, 1, 200, 200):
                chunks.append(runner.sample(num_timesteps=num))
            chunks.append(runner.sample(num_episodes=2))
            chunks.append(runner.sample(num_timesteps=3, explore=False))
            metrics = runner.get_metrics()
            samples[kind] = (chunks, metrics, torch.rand(1))
        finally:
            algo.stop()
    (stock, stock_metrics, stock_after), (lean, lean_metrics, lean_after) = samples["rllib"], samples["lean"]
    assert torch.equal(stock_after, lean_after)  # torch's generator was drawn from alike
    assert [len(c) for c in stock] == [len(c) for c in lean]
    for stock_chunk, lean_chunk in zip(stock, lean):
        for a, b in zip(stock_chunk, lean_chunk):
            assert_same_episode(a, b)
    assert any(
        episode.is_done for episode in stock[3]
    )  # Pendulum ends episodes at 200 steps: both envs end inside the 4th call
    a, b = flat(stock_metrics), flat(lean_metrics)
    assert sorted(a) == sorted(b)
    compared = [key for key in a if not is_timer(key)]
    assert ("num_env_steps_sampled_lifetime",) in compared and ("episode_return_mean",) in compared
    for key in compared:
        np.testing.assert_equal(a[key], b[key], err_msg=str(key))


def test_lean_and_rllib_runners_train_alike(ray_session):
    """Same seed, 400 env steps, learning from step 64: the same replay contents, weights and reported metrics."""
    result_stock, result_lean = train_twice_alike(
        [tiny_config(None, method="er").fast_path(env_runner=kind) for kind in ("rllib", "lean")]
    )
    a, b = flat(result_stock["env_runners"]), flat(result_lean["env_runners"])
    assert sorted(a) == sorted(b)
    for key in a:
        if not is_timer(key):
            np.testing.assert_equal(a[key], b[key], err_msg=str(key))
    assert np.isfinite(a[("episode_return_mean",)])
    assert result_stock["num_env_steps_sampled_lifetime"] == result_lean["num_env_steps_sampled_lifetime"]


def test_checkpoints_restore_across_the_two_runners(ray_session, tmp_path):
    lean = tiny_config(None, method="er").training(store_buffer_in_checkpoints=True).build_algo()
    stock = (
        tiny_config(None, method="er")
        .training(store_buffer_in_checkpoints=True)
        .fast_path(env_runner="rllib")
        .build_algo()
    )
    try:
        for _ in range(2):
            lean.train()
        lean.save_to_path(str(tmp_path / "lean"))
        stock.restore_from_path(str(tmp_path / "lean"))
        for name, tensor in lean.get_module().state_dict().items():
            assert torch.equal(tensor, stock.get_module().state_dict()[name]), name
        runner_weights = runner_of(stock).module.state_dict()
        for name, tensor in runner_of(lean).module.state_dict().items():
            assert torch.equal(tensor, runner_weights[name]), name
        assert len(stock.local_replay_buffer) == len(lean.local_replay_buffer) >= 200
        result = stock.train()
        assert result["num_env_steps_sampled_lifetime"] >= 300
        stock.save_to_path(str(tmp_path / "stock"))
        lean.restore_from_path(str(tmp_path / "stock"))
        assert len(lean.local_replay_buffer) == len(stock.local_replay_buffer)
        assert lean.train()["num_env_steps_sampled_lifetime"] >= 400
    finally:
        lean.stop()
        stock.stop()


class CountSteps(RLlibCallback):
    def on_episode_step(self, *, episode, metrics_logger=None, **kwargs):
        metrics_logger.log_value("my_steps", 1, reduce="sum")


def test_callbacks_a_user_defines_are_called_as_rllib_calls_them(ray_session):
    counts = {}
    for kind in ("rllib", "lean"):
        algo = tiny_config(None, method="er").callbacks(CountSteps).fast_path(env_runner=kind).build_algo()
        try:
            result = algo.train()
            counts[kind] = (result["env_runners"]["my_steps"], result["env_runners"]["num_env_steps_sampled"])
        finally:
            algo.stop()
    assert counts["rllib"] == counts["lean"]
    assert counts["lean"][0] == counts["lean"][1] == 100  # once per env step


def test_hooks_nobody_listens_to_are_skipped(ray_session):
    plain = tiny_config(None, method="er").build_algo()
    mine = tiny_config(None, method="er").callbacks(CountSteps).build_algo()
    try:
        hooks = runner_of(plain)._hooks
        assert (
            hooks["on_episode_step"] is False
            and hooks["on_episode_created"] is False
            and hooks["on_sample_end"] is False
        )
        assert hooks["on_episode_end"] is True  # the guided algorithms log the sparse envs' metrics there
        assert runner_of(mine)._hooks["on_episode_step"] is True
    finally:
        plain.stop()
        mine.stop()


def test_remote_env_runners_are_lean_and_train(ray_session):
    algo = tiny_config(None, method="er").env_runners(num_env_runners=1).build_algo()
    try:
        kinds = algo.env_runner_group.foreach_env_runner(lambda runner: type(runner).__name__, local_env_runner=False)
        assert kinds == ["LeanSingleAgentEnvRunner"]
        for _ in range(
            4
        ):  # Pendulum's first episode ends at step 200: reported by the iteration it ends in (as RLlib does)
            result = algo.train()["env_runners"]
            if result["num_episodes"]:
                break
        assert result["num_env_steps_sampled_lifetime"] >= 200
        assert result["num_episodes_lifetime"] == 1 and np.isfinite(result["episode_return_mean"])
    finally:
        algo.stop()


def test_a_sweeps_runner_builds_halfcheetah_without_mujocos_log_file(ray_session, tmp_path, monkeypatch):
    """In a quiet sweep (rllib_moeguide.rllib.quiet.QUIET_ENV, inherited by every Ray worker) the runner sends MuJoCo's
    warnings through logging before it builds its env: a remote runner once wrote Gymnasium's half_cheetah.xml
    deprecation to a MUJOCO_LOG.TXT in its working directory and printed it through the driver's console."""
    import mujoco

    from rllib_moeguide import log
    from rllib_moeguide.rllib.quiet import QUIET_ENV

    from .conftest import _tiny_sac

    before = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(None)  # MuJoCo's own printing and log file, as in a fresh worker
    monkeypatch.setenv(QUIET_ENV, "1")
    monkeypatch.chdir(tmp_path)
    algo = _tiny_sac("HalfCheetah-v5", {"max_episode_steps": 10}, {"method": "er"}).build_algo()
    try:
        assert type(runner_of(algo)) is LeanSingleAgentEnvRunner
        assert mujoco.get_mju_user_warning() is log._mujoco_warning
        assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    finally:
        algo.stop()
        mujoco.set_mju_user_warning(before)
