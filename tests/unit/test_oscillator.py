"""The open-loop oscillator expert and rollouts (real MuJoCo)."""

import numpy as np
import pytest

from rllib_moeguide.demos import SWIMMER_OSCILLATOR, OpenLoopOscillator, rollout


def test_swimmer_oscillator_is_an_expert():
    result = rollout("Swimmer-v5", OpenLoopOscillator(**SWIMMER_OSCILLATOR), episodes=1, seed=0)
    # Measured ~346-351; random actions reach ~0-30, the paper's expert 359.5.
    assert result.returns[0] > 330
    assert result.demos.states.shape == (1000, 8)
    assert result.demos.episode_lengths.tolist() == [1000]


def test_rollout_is_reproducible_and_reports_progress():
    seen = []
    a = rollout(
        "Swimmer-v5",
        OpenLoopOscillator(**SWIMMER_OSCILLATOR),
        episodes=2,
        seed=3,
        max_steps=50,
        progress=lambda i, ret: seen.append(i),
    )
    b = rollout("Swimmer-v5", OpenLoopOscillator(**SWIMMER_OSCILLATOR), episodes=2, seed=3, max_steps=50)
    np.testing.assert_array_equal(a.demos.states, b.demos.states)
    assert seen == [0, 1] and a.demos.episode_lengths.tolist() == [50, 50]


def test_actions_respect_the_action_range():
    import gymnasium as gym

    env = gym.make("Hopper-v5")
    env.reset(seed=0)
    osc = OpenLoopOscillator(amplitude=3.0, phase=(0.0, 1.0, 2.0), frequency=2.0, kp=100.0)
    osc.reset(env)
    actions = np.stack([osc.act() for _ in range(20)])
    assert actions.shape == (20, 3)
    assert (np.abs(actions) <= 1.0).all() and (np.abs(actions) == 1.0).any()


def test_phase_count_must_match_the_joints():
    import gymnasium as gym

    with pytest.raises(ValueError, match="phase has 2 value.*3 actuated joints"):
        OpenLoopOscillator(amplitude=1.0, phase=(0.0, 1.0), frequency=1.0).reset(gym.make("Hopper-v5"))


def test_episodes_must_be_positive():
    with pytest.raises(ValueError, match="episodes must be an integer >= 1, got 0"):
        rollout("Swimmer-v5", OpenLoopOscillator(**SWIMMER_OSCILLATOR), episodes=0)
