"""Sparse checkpoint envs and expert-state resets (real MuJoCo)."""

import gymnasium as gym
import numpy as np
import pytest

import rllib_moeguide.envs  # noqa: F401  (registers the sparse envs)
from rllib_moeguide.envs import SPARSE_ENVS, ExpertStateReset, SparseCheckpointReward, make_sparse

LOCOMOTION = ["Swimmer-v5", "Hopper-v5", "Walker2d-v5", "HalfCheetah-v5", "Ant-v5"]


def random_states(env_id, n=40, seed=0):
    env = gym.make(env_id)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    states = []
    for _ in range(n):
        obs, *_ = env.step(env.action_space.sample())
        states.append(obs)
    return np.array(states, np.float32)


def push_forward(env, dx):
    """Move the torso forward by dx (as if the agent had walked) without stepping."""
    sim = env.unwrapped
    qpos, qvel = sim.data.qpos.copy(), sim.data.qvel.copy()
    qpos[0] += dx
    sim.set_state(qpos, qvel)


class TestSparse:
    @pytest.mark.parametrize("env_id", sorted(SPARSE_ENVS))
    def test_registered_and_x_not_observed(self, env_id):
        env = gym.make(env_id)
        dense = gym.make(SPARSE_ENVS[env_id][0])
        assert env.observation_space.shape == dense.observation_space.shape
        obs, info = env.reset(seed=0)
        assert info["checkpoints_reached"] == 0
        # Shifting the torso in x changes nothing observed.
        push_forward(env, 3.0)
        assert np.array_equal(env.unwrapped._get_obs(), obs)

    def test_reward_only_at_checkpoints_and_once(self):
        env = SparseCheckpointReward(gym.make("HalfCheetah-v5"), interval=2.0)
        env.reset(seed=0)
        zero = np.zeros(env.action_space.shape, np.float32)
        rewards = []
        for dx in (0.5, 1.0, 1.0, -3.0, 3.0, 2.5):  # x progress ~0.5, 1.5, 2.5, -0.5, 2.5, 5.0
            push_forward(env, dx)
            _, reward, terminated, _, info = env.step(zero)
            rewards.append(reward)
            assert not terminated
        assert rewards[:3] == [0.0, 0.0, 1.0]  # first checkpoint at 2.0
        assert rewards[3:5] == [0.0, 0.0]  # back and forth past it again pays nothing
        assert rewards[5] == 1.0 and info["checkpoints_reached"] == 2

    def test_progressive_checkpoint_rewards(self):
        env = SparseCheckpointReward(gym.make("HalfCheetah-v5"), interval=1.0, checkpoint_reward=2.0, progressive=True)
        env.reset(seed=0)
        push_forward(env, 3.5)  # checkpoints 1, 2, 3 in one step: 2 * (1 + 2 + 3)
        _, reward, *_ = env.step(np.zeros(6, np.float32))
        assert reward == 12.0

    @pytest.mark.parametrize("termination, expected_total", [("total", -1.0), ("step", 0.0)])
    def test_early_termination(self, termination, expected_total):
        env = SparseCheckpointReward(gym.make("Hopper-v5"), interval=0.5, termination=termination)
        env.reset(seed=0)
        push_forward(env, 0.6)  # one checkpoint (+1) ...
        total, terminated = 0.0, False
        _, reward, terminated, *_ = env.step(np.zeros(3, np.float32))
        total += reward
        sim = env.unwrapped
        qpos = sim.data.qpos.copy()
        qpos[1] = 0.3  # ... then the torso drops below Hopper's healthy height: early termination
        sim.set_state(qpos, sim.data.qvel.copy())
        _, reward, terminated, *_ = env.step(np.zeros(3, np.float32))
        total += reward
        assert terminated
        # "total": the episode's total becomes exactly -1; "step": -1 on the terminating step.
        assert total == pytest.approx(expected_total)

    def test_bad_arguments(self):
        with pytest.raises(ValueError, match="interval must be a number > 0, got 0"):
            SparseCheckpointReward(gym.make("Hopper-v5"), interval=0)
        with pytest.raises(ValueError, match=r"termination must be one of \['total', 'step'\]"):
            SparseCheckpointReward(gym.make("Hopper-v5"), interval=1.0, termination="never")
        with pytest.raises(ValueError, match="unknown sparse env"):
            make_sparse("rllib_moeguide/SparseSwimmer-v5")
        with pytest.raises(ValueError, match="must stay True"):
            make_sparse("rllib_moeguide/SparseAnt-v5", exclude_current_positions_from_observation=False)
        with pytest.raises(ValueError, match="needs a MuJoCo env"):
            SparseCheckpointReward(gym.make("CartPole-v1"), interval=1.0)


class TestExpertStateReset:
    @pytest.mark.parametrize("env_id", LOCOMOTION)
    def test_reset_puts_the_simulator_in_the_demo_state(self, env_id):
        states = random_states(env_id)
        env = ExpertStateReset(gym.make(env_id), states, pretrain_steps=10, seed=0)
        obs, info = env.reset(seed=1)
        assert info["expert_reset"]
        sim = env.unwrapped
        nq, nv, k = len(sim.data.qpos), len(sim.data.qvel), env._k
        joint = nq - k + nv
        matches = np.flatnonzero(np.abs(states[:, :joint] - obs[:joint]).max(axis=1) < 1e-6)
        assert matches.size >= 1  # joint angles and velocities are exactly a demo state's
        assert np.abs(sim.data.qpos[:k]).max() < 0.2  # respawned at the start (x, and y for Ant/Swimmer)

    def test_phase_ends_after_pretrain_steps(self):
        states = random_states("Hopper-v5")
        env = ExpertStateReset(gym.make("Hopper-v5"), states, pretrain_steps=5, seed=0)
        _, info = env.reset(seed=0)
        assert info["expert_reset"]
        for _ in range(5):
            env.step(np.zeros(3, np.float32))
        _, info = env.reset(seed=1)
        assert not info["expert_reset"] and env.expert_resets == 1
        fresh, _ = gym.make("Hopper-v5").reset(seed=1)
        assert np.array_equal(env.reset(seed=1)[0], fresh)  # the env's own reset again

    def test_envs_it_cannot_reset(self):
        env = ExpertStateReset(gym.make("CartPole-v1"), np.zeros((3, 4)), pretrain_steps=5)
        with pytest.raises(ValueError, match="needs a Gymnasium MuJoCo env"):
            env.reset(seed=0)
        env = ExpertStateReset(
            gym.make("Hopper-v5", exclude_current_positions_from_observation=True), np.zeros((3, 11)), 5
        )
        env.reset(seed=0)  # the standard layout works

    def test_bad_states(self):
        with pytest.raises(
            ValueError, match=r"demonstration states have 5 features, the env's observations have shape \(11,\)"
        ):
            ExpertStateReset(gym.make("Hopper-v5"), np.zeros((3, 5)), 5)
        with pytest.raises(ValueError, match="pretrain_steps must be an integer >= 0"):
            ExpertStateReset(gym.make("Hopper-v5"), np.zeros((3, 11)), -1)
        holed = np.full((3, 11), np.nan)
        with pytest.raises(ValueError, match="no demonstration state observes any joint angle or velocity"):
            ExpertStateReset(gym.make("Hopper-v5"), holed, 5).reset(seed=0)

    def test_unobserved_entries_keep_the_value_of_the_envs_own_reset(self):
        """Demonstrations recorded without velocities: positions come from the demo, velocities from the env's reset."""
        states = random_states("Hopper-v5")
        states[:, 5:] = np.nan  # Hopper's 6 velocities (qvel)
        env = ExpertStateReset(gym.make("Hopper-v5"), states, pretrain_steps=10, seed=0)
        fresh = gym.make("Hopper-v5")
        for seed in range(3):
            obs, info = env.reset(seed=seed)
            assert info["expert_reset"] and not np.isnan(obs).any()
            reset_obs, _ = fresh.reset(seed=seed)
            np.testing.assert_allclose(obs[5:], reset_obs[5:], atol=1e-12)  # the reset's own velocities
            assert (np.abs(states[:, :5] - obs[:5]).max(axis=1) < 1e-6).any()  # the positions are a demo state's
        one = states[:1].copy()
        one[0, 1] = np.nan  # a state without its torso angle either
        obs, _ = ExpertStateReset(gym.make("Hopper-v5"), one, pretrain_steps=10, seed=0).reset(seed=7)
        reset_obs, _ = fresh.reset(seed=7)
        assert obs[1] == pytest.approx(reset_obs[1], abs=1e-12) and obs[2:5] == pytest.approx(one[0, 2:5], abs=1e-6)
