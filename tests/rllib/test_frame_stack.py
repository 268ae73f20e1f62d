"""Frame-stacked similarity in RLlib: pairs at buffer entry (flat, episode, on-policy), validation, fit, checkpoints.

Each incoming transition's ``s_{t+1}`` is scored with ``s_{t+1-k}`` of its own episode, taken from the episode's
earlier chunks as they arrive (no second pass): one R_sim per transition, the reset state standing in while ``t < k``.
"""

import numpy as np
import pytest
from ray.rllib.env.single_agent_episode import SingleAgentEpisode

from rllib_moeguide.demos.stacking import stack_demos
from rllib_moeguide.intrinsic import SimilarityReward
from rllib_moeguide.rewards import BetaSchedule, RewardMapping
from rllib_moeguide.rllib.onpolicy.guidance import EpisodeGuidance
from rllib_moeguide.rllib.replay.episode import R_SIM, MoEGuidePrioritizedEpisodeReplayBuffer
from rllib_moeguide.rllib.replay.flat import FlatReplayBuffer
from rllib_moeguide.similarity import Autoencoder

from .conftest import tiny_swimmer_config

OBS_DIM = 2
OFFSET = 3


def walk(steps: int, seed: int) -> np.ndarray:
    """A random walk of ``steps + 1`` states (distinct values, so every pair is checkable)."""
    return np.cumsum(np.random.default_rng(seed).normal(size=(steps + 1, OBS_DIM)), axis=0).astype(np.float32)


def chunks(states: np.ndarray, cut_at: list[int], *, terminated: bool = True) -> list:
    """One episode over ``states`` as RLlib's EnvRunners deliver it: cut (``SingleAgentEpisode.cut``) after the
    given steps, each later chunk with ``t_started`` and the id of the first."""
    episode = SingleAgentEpisode(observations=[states[0]])
    out, done_cuts = [], 0
    for t in range(1, len(states)):
        last = t == len(states) - 1
        episode.add_env_step(states[t], np.zeros(1, np.float32), 0.0, terminated=terminated and last)
        if t in cut_at:
            successor = episode.cut()
            episode.to_numpy()
            out.append(episode)
            episode = successor
            done_cuts += 1
    episode.to_numpy()
    out.append(episode)
    return out


def expected_r_sim(similarity: SimilarityReward, states: np.ndarray) -> np.ndarray:
    """R_sim of every transition of a whole episode, computed in one piece: s_{t+1} with s_{max(t+1-k, 0)}."""
    index = np.arange(1, len(states))
    return similarity(states[index], states[np.maximum(index - OFFSET, 0)])


@pytest.fixture(scope="module")
def similarity():
    from rllib_moeguide.demos import Demonstrations

    demos = Demonstrations.from_episodes([walk(60, 100), walk(60, 101)])
    stacked = stack_demos(demos, OFFSET)
    model = Autoencoder(2 * OBS_DIM, bottleneck=2).fit(stacked.states, epochs=40)
    return SimilarityReward(model, RewardMapping(0.0, 8.0, steepness=1.0), frame_offset=OFFSET)


def flat(similarity):
    buffer = FlatReplayBuffer(1000, seed=0)
    buffer.configure_guidance(method="moe_guide", schedule=BetaSchedule(1.0, 0.99), similarity=similarity)
    return buffer


def test_flat_buffer_pairs_across_chunks_and_the_start_once_per_transition(similarity):
    first, second = walk(20, 1), walk(9, 2)
    buffer = flat(similarity)
    a = chunks(first, [1, 2, 11])  # chunks of 1, 1, 9, 9 steps: two shorter than k
    b = chunks(second, [4])
    # Chunks of two episodes interleaved, as two env copies deliver them.
    for batch in ([a[0], b[0]], [a[1]], [a[2], b[1]], [a[3]]):
        buffer.add(batch)
    assert buffer.num_r_sim_computed == len(buffer) == 29
    stored = buffer._data["r_sim"][:29]
    got_a = np.concatenate([stored[0:1], stored[5:6], stored[6:15], stored[20:29]])
    got_b = np.concatenate([stored[1:5], stored[15:20]])
    np.testing.assert_allclose(got_a, expected_r_sim(similarity, first), rtol=1e-5)
    np.testing.assert_allclose(got_b, expected_r_sim(similarity, second), rtol=1e-5)
    assert len(buffer._lookback) == 0 and buffer._lookback.num_unseen_starts == 0  # both episodes ended


def test_a_restored_buffer_scores_new_episodes_from_their_reset_state(similarity):
    buffer = flat(similarity)
    buffer.add(chunks(walk(10, 3), [])[0])
    restored = flat(similarity)
    restored.set_state(buffer.get_state())
    restored.set_guidance_state(buffer.get_guidance_state())
    states = walk(8, 4)
    restored.add(chunks(states, [])[0])
    assert restored.num_r_sim_computed == 18
    np.testing.assert_allclose(restored._data["r_sim"][10:18], expected_r_sim(similarity, states), rtol=1e-5)


def test_rllibs_episode_buffer_stores_the_stacked_r_sim_column(similarity):
    buffer = MoEGuidePrioritizedEpisodeReplayBuffer(capacity=1000)
    buffer.configure_guidance(method="moe_guide", schedule=BetaSchedule(1.0, 0.99), similarity=similarity)
    states = walk(15, 5)
    parts = chunks(states, [2, 7])
    for part in parts:
        buffer.add([part])
    assert buffer.num_r_sim_computed == 15
    column = np.concatenate([part.get_extra_model_outputs(R_SIM) for part in parts])
    np.testing.assert_allclose(column, expected_r_sim(similarity, states), rtol=1e-5)


def test_on_policy_guidance_pairs_the_same_way(similarity):
    guidance = EpisodeGuidance(method="moe_guide", schedule=BetaSchedule(1.0, 1.0), similarity=similarity)
    states = walk(12, 6)
    parts = chunks(states, [5])
    scored = [guidance.score([part], env_steps_before=i) for i, part in enumerate(parts)]
    assert sum(scored) == 12 == guidance.num_r_sim_computed
    from rllib_moeguide.rllib.onpolicy.guidance import BONUS

    bonus = np.concatenate([part.get_extra_model_outputs(BONUS) for part in parts])
    np.testing.assert_allclose(bonus, expected_r_sim(similarity, states), rtol=1e-5)


@pytest.mark.parametrize(
    "settings, message",
    [
        (dict(frame_stack=True, frame_offset=0), r"frame_offset=0\): must be an integer >= 1"),
        (dict(frame_stack="yes"), r"frame_stack='yes'\): must be True or False"),
        (
            dict(frame_stack=True, frame_offset=1000),
            r"frame_offset=1000\): .*longer than every demonstration episode .* allowed 1\.\.999",
        ),
        (dict(num_experts="many"), r"num_experts='many'\): must be an integer >= 1 or 'auto'"),
        (
            dict(bottleneck="auto", similarity_model_path="model.pt"),
            r"'auto' sizes a model fitted on the demonstrations",
        ),
    ],
)
def test_bad_settings_are_refused_before_any_fit(settings, message, capsys):
    with pytest.raises(ValueError, match=message):
        tiny_swimmer_config(**settings).validate()
    assert "fitting" not in capsys.readouterr().out


def test_the_recipe_line_says_stacking_and_auto_size():
    line = tiny_swimmer_config(frame_stack=True, frame_offset=2, num_experts="auto").recipe_summary()
    assert "frame-stacked states (s_t, s_t - s_t-2)" in line and "num_experts 'auto'" in line
    assert "frame-stacked" not in tiny_swimmer_config().recipe_summary()


def test_stacked_band_with_auto_size_is_fitted_calibrated_and_recorded(tmp_path, caplog):
    """Velocities unobserved, stacked, size 'auto': the model scores 2 d features, the band line probes the change,
    the choice is in the model's provenance and survives a state round trip."""
    import logging

    from rllib_moeguide.rllib.pieces import build_similarity_reward

    config = tiny_swimmer_config(
        frame_stack=True,
        num_experts="auto",
        bottleneck="auto",
        similarity_epochs=30,
        unobserved_features=["vx", "vy", "vangle", "vjoint1", "vjoint2"],
        similarity_cache_dir=str(tmp_path),
    )
    config.validate()
    with caplog.at_level(logging.INFO, logger="rllib_moeguide"):
        reward = build_similarity_reward(config)
    assert reward.stacked and reward.model.obs_dim == 16 and reward.obs_dim == 8
    choice = reward.model.fit_info["size_choice"]
    assert len(choice["candidates"]) <= 7 and choice["num_experts"] in (1, 2, 4)
    best = min(c["held_out_loss"] for c in choice["candidates"])
    chosen = next(
        c
        for c in choice["candidates"]
        if (c["num_experts"], c["bottleneck"]) == (choice["num_experts"], choice["bottleneck"])
    )
    assert chosen["held_out_loss"] <= best * 1.1 + 1e-12
    assert set(reward.model.unobserved_features) == {3, 4, 5, 6, 7, 11, 12, 13, 14, 15}
    text = caplog.text
    assert "model size auto ->" in text and "run backwards (velocities negated)" in text
    again = SimilarityReward.from_state(reward.get_state())
    assert again.frame_offset == 1 and again.model.fit_info["size_choice"] == choice


def test_build_train_checkpoint_and_restore_carry_the_stacked_model(ray_session, tmp_path):
    from rllib_moeguide import MoEGuide

    config = tiny_swimmer_config(frame_stack=True, frame_offset=2, planned_env_steps=2000, pretrain_steps=100)
    algo = config.build_algo()
    try:
        result = algo.train()
        guide = result["moe_guide"]
        assert guide["num_r_sim_computed_lifetime"] == result["num_env_steps_sampled_lifetime"] > 0
        buffer = algo.local_replay_buffer
        assert buffer.similarity.frame_offset == 2
        path = algo.save_to_path(str(tmp_path / "ckpt"))
    finally:
        algo.stop()
    restored = MoEGuide.from_checkpoint(path)
    try:
        assert restored.local_replay_buffer.similarity.frame_offset == 2
        restored.train()
        assert restored.local_replay_buffer.num_r_sim_computed == restored.local_replay_buffer.env_steps
    finally:
        restored.stop()


def test_a_saved_stacked_model_needs_frame_stack_to_be_used(ray_session, tmp_path):
    from rllib_moeguide.demos import load_demos

    stacked = load_demos(stack_demos(load_demos("shipped:Swimmer-v5"), 1), gap=5)
    Autoencoder(16, bottleneck=3).fit(stacked.states, epochs=20).save(tmp_path / "stacked.pt")
    plain = tiny_swimmer_config(demos=None, similarity_model_path=str(tmp_path / "stacked.pt"), l_min=0.01, l_max=1.0)
    with pytest.raises(
        ValueError, match=r"twice the env's 8: a model of frame-stacked states -- set .*frame_stack=True"
    ):
        plain.build_algo()
    algo = tiny_swimmer_config(
        demos=None, similarity_model_path=str(tmp_path / "stacked.pt"), l_min=0.01, l_max=1.0, frame_stack=True
    ).build_algo()
    try:
        algo.train()
        assert algo.local_replay_buffer.num_r_sim_computed == algo.local_replay_buffer.env_steps > 0
    finally:
        algo.stop()
