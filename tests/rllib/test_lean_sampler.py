"""``fast_path(sampler="lean")``: RLlib's default EnvRunner connector pipelines run as one function each.

Real RLlib on Pendulum-v1 (actions in [-2, 2], so unsquashing does something), two envs per EnvRunner where the
order of episodes matters.
"""

import numpy as np
import pytest
import torch
from ray.rllib.connectors.env_to_module import EnvToModulePipeline, MeanStdFilter
from ray.rllib.connectors.module_to_env import ModuleToEnvPipeline

from rllib_moeguide.rllib.fast.connectors import LeanEnvToModulePipeline, LeanModuleToEnvPipeline, lean_pipeline

from .conftest import tiny_config, train_twice_alike


def runner_of(algo):
    return algo.env_runner_group.local_env_runner


def assert_same_output(stock, lean):
    assert sorted(stock) == sorted(lean)
    for column, value in stock.items():
        other = lean[column]
        assert type(value) is type(other), column
        if torch.is_tensor(value):
            assert torch.equal(value, other) and value.dtype == other.dtype, column
        elif isinstance(value, list):
            assert len(value) == len(other), column
            for a, b in zip(value, other):
                assert np.array_equal(np.asarray(a), np.asarray(b)) and np.asarray(a).dtype == np.asarray(b).dtype, (
                    column
                )
        else:
            assert np.array_equal(value, other) and value.dtype == other.dtype and value.shape == other.shape, column


def test_lean_pipelines_give_rllibs_outputs_and_draws(ray_session):
    algo = tiny_config(None, method="er").env_runners(num_envs_per_env_runner=2).fast_path(sampler="rllib").build_algo()
    try:
        algo.train()
        runner = runner_of(algo)
        stock_in, stock_out = runner._env_to_module, runner._module_to_env
        assert type(stock_in) is EnvToModulePipeline and type(stock_out) is ModuleToEnvPipeline
        lean_in, lean_out = lean_pipeline(stock_in), lean_pipeline(stock_out)
        assert isinstance(lean_in, LeanEnvToModulePipeline) and isinstance(lean_out, LeanModuleToEnvPipeline)
        assert lean_in.get_state() == stock_in.get_state() and lean_out.get_state() == stock_out.get_state()
        episodes = runner._ongoing_episodes
        assert len(episodes) == 2
        shared_stock, shared_lean = {}, {}
        to_module = stock_in(
            rl_module=runner.module, batch={}, episodes=episodes, explore=True, shared_data=shared_stock
        )
        assert_same_output(
            to_module,
            lean_in(rl_module=runner.module, batch={}, episodes=episodes, explore=True, shared_data=shared_lean),
        )
        assert shared_stock == shared_lean  # the episodes' order, which RLlib's module-to-env side reads
        forward = runner.module.forward_exploration(to_module, t=0)
        for explore in (True, False):
            torch.manual_seed(3)
            stock = stock_out(
                rl_module=runner.module,
                batch=dict(forward),
                episodes=episodes,
                explore=explore,
                shared_data=dict(shared_stock),
            )
            after_stock = torch.rand(1)
            torch.manual_seed(3)
            lean = lean_out(
                rl_module=runner.module,
                batch=dict(forward),
                episodes=episodes,
                explore=explore,
                shared_data=dict(shared_lean),
            )
            assert torch.equal(torch.rand(1), after_stock)  # the generator was drawn from alike
            assert_same_output(stock, lean)
            assert np.abs(lean["actions_for_env"]).max() > 1.0 or not explore  # unsquashed to [-2, 2]
    finally:
        algo.stop()


def test_the_sampler_option_picks_the_pipelines(ray_session):
    lean = tiny_config(None, method="er").build_algo()
    stock = tiny_config(None, method="er").fast_path(sampler="rllib").build_algo()
    # A custom piece: its pipeline stays RLlib's, the other side is lean, and sampling works with both.
    custom = (
        tiny_config(None, method="er")
        .env_runners(env_to_module_connector=lambda env, spaces, device: MeanStdFilter())
        .build_algo()
    )
    try:
        assert type(runner_of(lean)._env_to_module) is LeanEnvToModulePipeline
        assert type(runner_of(lean)._module_to_env) is LeanModuleToEnvPipeline
        assert type(runner_of(stock)._env_to_module) is EnvToModulePipeline
        assert type(runner_of(stock)._module_to_env) is ModuleToEnvPipeline
        assert type(runner_of(custom)._env_to_module) is EnvToModulePipeline
        assert type(runner_of(custom)._module_to_env) is LeanModuleToEnvPipeline
        result = custom.train()
        assert result["env_runners"]["num_env_steps_sampled_lifetime"] >= 100
    finally:
        for algo in (lean, stock, custom):
            algo.stop()
    with pytest.raises(ValueError, match=r"fast_path\(sampler='fast'\): must be one of \['lean', 'rllib'\]"):
        tiny_config(None, method="er").fast_path(sampler="fast").validate()


def test_lean_and_rllib_samplers_train_alike(ray_session):
    """Same seed, 400 env steps (learning from step 64; episodes end at 200 and 400): the same transitions,
    weights, returns."""
    result_stock, result_lean = train_twice_alike(
        [tiny_config(None, method="er").fast_path(sampler=sampler) for sampler in ("rllib", "lean")]
    )
    returns = [result["env_runners"]["episode_return_mean"] for result in (result_stock, result_lean)]
    assert np.isfinite(returns[0]) and returns[0] == returns[1]
