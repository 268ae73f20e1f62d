"""The flat path's replay buffer on real RLlib episodes (SingleAgentEpisode chunks)."""

import numpy as np
import pytest
from ray.rllib.env.single_agent_episode import SingleAgentEpisode

from rllib_moeguide.intrinsic import SimilarityReward
from rllib_moeguide.rewards import BetaSchedule, RewardMapping
from rllib_moeguide.rllib.replay.flat import ACTIONS, NEXT_OBS, OBS, REWARDS, TERMINATEDS, WEIGHTS, FlatReplayBuffer
from rllib_moeguide.similarity import Autoencoder

OBS_DIM = 3


def episode(start: float, steps: int, *, terminated: bool = False, truncated: bool = False, chunk_of=None):
    """An episode whose observation t is [start + t] * OBS_DIM, action t is [t], reward t is start + t."""
    if chunk_of is not None:  # a continuation chunk: same id, starts where the other stopped
        eps = SingleAgentEpisode(id_=chunk_of.id_, observations=[chunk_of.get_observations(-1)], len_lookback_buffer=0)
        first = float(chunk_of.get_observations(-1)[0])
    else:
        eps = SingleAgentEpisode(observations=[np.full(OBS_DIM, start, np.float32)])
        first = start
    for t in range(steps):
        last = t == steps - 1
        eps.add_env_step(
            np.full(OBS_DIM, first + t + 1, np.float32),
            np.array([t], np.float32),
            first + t,
            terminated=terminated and last,
            truncated=truncated and last,
        )
    eps.to_numpy()
    return eps


@pytest.fixture(scope="module")
def similarity():
    states = np.random.default_rng(0).normal(size=(200, OBS_DIM)).astype(np.float32)
    return SimilarityReward(
        Autoencoder(OBS_DIM, bottleneck=2).fit(states, epochs=20), RewardMapping(0.0, 5.0, steepness=1.0)
    )


def buffer_with(method="er", similarity=None, capacity=100, **kwargs):
    buffer = FlatReplayBuffer(capacity, seed=0, **kwargs)
    buffer.configure_guidance(method=method, schedule=BetaSchedule(2.0, 0.9), similarity=similarity)
    return buffer


def test_transitions_are_stored_flat_with_next_obs_and_episode_ends():
    buffer = buffer_with()
    buffer.add([episode(0.0, 3, terminated=True), episode(10.0, 2, truncated=True), episode(20.0, 2)])
    data = buffer._data
    assert len(buffer) == buffer.env_steps == 7
    np.testing.assert_array_equal(data["obs"][:7, 0], [0, 1, 2, 10, 11, 20, 21])
    np.testing.assert_array_equal(data["next_obs"][:7, 0], [1, 2, 3, 11, 12, 21, 22])
    np.testing.assert_array_equal(data["rewards"][:7], [0, 1, 2, 10, 11, 20, 21])
    np.testing.assert_array_equal(data["actions"][:7, 0], [0, 1, 2, 0, 1, 0, 1])
    # Terminated: no bootstrap on its last step. Truncated and running episodes bootstrap.
    np.testing.assert_array_equal(data["terminateds"][:7], [0, 0, 1, 0, 0, 0, 0])


def test_continuation_chunks_and_the_ring_wrap_keep_the_newest():
    buffer = buffer_with(capacity=5)
    first = episode(0.0, 3)
    buffer.add(first)
    buffer.add(episode(0.0, 4, terminated=True, chunk_of=first))
    assert len(buffer) == 5 and buffer.num_added == 7
    np.testing.assert_array_equal(np.sort(buffer._data["obs"][:, 0]), [2, 3, 4, 5, 6])
    np.testing.assert_array_equal(buffer._data["terminateds"][buffer._data["obs"][:, 0] == 6], [True])
    buffer.add(episode(50.0, 12))  # longer than the buffer: its last 5 transitions
    np.testing.assert_array_equal(np.sort(buffer._data["obs"][:, 0]), [57, 58, 59, 60, 61])


def test_r_sim_is_computed_once_per_transition_on_the_next_state(similarity):
    buffer = buffer_with("moe_guide", similarity)
    episodes = [episode(0.0, 4), episode(1.5, 3, terminated=True)]
    buffer.add(episodes)
    assert buffer.num_r_sim_computed == 7
    next_obs = buffer._data["next_obs"][:7]
    np.testing.assert_allclose(buffer._data["r_sim"][:7], similarity(next_obs), rtol=1e-5, atol=1e-7)
    stats = buffer.pop_iteration_stats()
    assert stats["added"] == 7 and len(stats["episode_r_sim_returns"]) == 1  # only the finished episode


@pytest.mark.parametrize("method", ["moe_guide", "ir", "er"])
def test_sampled_rewards_are_composed_with_beta_at_sample_time(similarity, method):
    buffer = buffer_with(method, similarity)
    buffer.add([episode(0.0, 6), episode(-1.0, 6)])
    beta = 2.0 * 0.9**12 if method != "ir" else 2.0  # t = 12 env steps added; ir does not decay
    assert buffer.current_beta() == pytest.approx(beta)
    batch = buffer.sample(64)
    idx = buffer.last_sampled
    r_env, r_sim = buffer._data["rewards"][idx], buffer._data["r_sim"][idx]
    expected = {"moe_guide": r_env + np.float32(beta) * r_sim, "ir": np.float32(beta) * r_sim, "er": r_env}[method]
    np.testing.assert_allclose(batch[REWARDS], expected, rtol=1e-6)
    np.testing.assert_array_equal(batch[OBS], buffer._data["obs"][idx])
    np.testing.assert_array_equal(batch[NEXT_OBS], buffer._data["next_obs"][idx])
    np.testing.assert_array_equal(batch[ACTIONS], buffer._data["actions"][idx])
    np.testing.assert_array_equal(batch[TERMINATEDS], buffer._data["terminateds"][idx])
    assert batch[REWARDS].dtype == np.float32 and np.all(batch[WEIGHTS] == 1.0)


def test_prioritized_weights_follow_rllibs_formula():
    buffer = buffer_with(prioritized=True, alpha=0.6, priority_beta=0.4)
    buffer.add(episode(0.0, 10))
    buffer.sample(10)
    td = np.linspace(0.1, 3.0, 10)
    buffer.update_priorities(td)
    slots = buffer.last_sampled
    # Priorities of the sampled slots are |td|^alpha (the last value for repeated slots).
    last = {s: t for s, t in zip(slots, td)}
    for s, t in last.items():
        assert buffer._tree[[s]][0] == pytest.approx(t**0.6)
    batch = buffer.sample(256)
    p = buffer._tree[buffer.last_sampled] / buffer._tree.total()
    p_min = buffer._tree.min() / buffer._tree.total()
    n = len(buffer)
    np.testing.assert_allclose(batch[WEIGHTS], (p * n) ** -0.4 / (p_min * n) ** -0.4, rtol=1e-6)
    # New transitions enter with the largest priority seen so far.
    buffer.add(episode(100.0, 1))
    assert buffer._tree[[10]][0] == pytest.approx(max(1.0, td.max()) ** 0.6)


def test_high_priority_transitions_are_drawn_more_often():
    buffer = buffer_with(prioritized=True, alpha=1.0)
    buffer.add(episode(0.0, 4))
    buffer.update_priorities(np.array([1.0, 1.0, 1.0, 7.0]), indices=np.arange(4))
    buffer.sample(20_000)
    counts = np.bincount(buffer.last_sampled, minlength=4)
    assert counts[3] / counts.sum() == pytest.approx(0.7, abs=0.02)


def test_state_round_trip_restores_contents_and_sampling():
    buffer = buffer_with(prioritized=True)
    buffer.add([episode(0.0, 5), episode(9.0, 3, terminated=True)])
    buffer.sample(4)
    buffer.update_priorities(np.array([0.5, 2.0, 1.0, 3.0]))
    other = buffer_with(prioritized=True)
    other.set_state(buffer.get_state())
    a, b = buffer.sample(32), other.sample(32)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
    with pytest.raises(ValueError, match="capacity"):
        buffer_with(capacity=7).set_state(buffer.get_state())


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="capacity"):
        FlatReplayBuffer(0)
    buffer = buffer_with()
    with pytest.raises(ValueError, match="empty"):
        buffer.sample(4)
    buffer.add(episode(0.0, 3))
    wide = SingleAgentEpisode(observations=[np.zeros(OBS_DIM + 1, np.float32)])
    wide.add_env_step(np.zeros(OBS_DIM + 1, np.float32), np.array([0], np.float32), 0.0)
    wide.to_numpy()
    with pytest.raises(ValueError, match="shape"):
        buffer.add(wide)
    prioritized = buffer_with(prioritized=True)
    prioritized.add(episode(0.0, 3))
    prioritized.sample(3)
    with pytest.raises(ValueError, match="2 TD errors for 3"):
        prioritized.update_priorities(np.ones(2))


def _pose_episode(steps, *, terminated=False, chunk_of=None):
    """An episode that holds one pose: every observation is the same state."""
    if chunk_of is not None:
        eps = SingleAgentEpisode(id_=chunk_of.id_, observations=[chunk_of.get_observations(-1)], len_lookback_buffer=0)
    else:
        eps = SingleAgentEpisode(observations=[np.full(OBS_DIM, 0.5, np.float32)])
    for t in range(steps):
        eps.add_env_step(
            np.full(OBS_DIM, 0.5, np.float32), np.array([t], np.float32), 0.0, terminated=terminated and t == steps - 1
        )
    eps.to_numpy()
    return eps


@pytest.mark.parametrize(
    "novelty, counts",
    [
        ("episodic", [1, 2, 3, 4, 1, 2]),
        ("lifetime", [1, 2, 3, 4, 5, 6]),
        ("recent", [1, 2, 3, 3, 1, 2]),  # window 3: the episode's 4th step counts the last 3 only
    ],
)
def test_novelty_decays_r_sim_per_region_at_entry(similarity, novelty, counts):
    from rllib_moeguide.intrinsic import RegionCounts

    buffer = FlatReplayBuffer(100, seed=0)
    regions = RegionCounts(OBS_DIM, bits=8, seed=0)
    buffer.configure_guidance(
        method="moe_guide",
        schedule=BetaSchedule(1.0, 1.0),
        similarity=similarity,
        novelty=novelty,
        regions=regions,
        novelty_window=3,
    )
    raw = float(similarity(np.full((1, OBS_DIM), 0.5, np.float32))[0])
    first = _pose_episode(2)
    buffer.add(first)
    buffer.add(_pose_episode(2, terminated=True, chunk_of=first))  # counts continue across the episode's chunks
    buffer.add(_pose_episode(2, terminated=True))  # a new episode: afresh (episodic, recent) or on (lifetime)
    n = np.array(counts, dtype=np.float64)
    np.testing.assert_allclose(buffer._data["r_sim"][:6], raw * n**-0.5, rtol=1e-5)
    assert regions.num_regions == 1 and regions.lifetime == {int(regions.keys(np.full((1, OBS_DIM), 0.5))[0]): 6}
    stats = buffer.pop_iteration_stats()
    assert stats["added_novelty_factor_sum"] == pytest.approx(float((n**-0.5).sum()))
    assert buffer.pop_episode_records()[0]["intrinsic_return"] == pytest.approx(
        raw * float((n[:4] ** -0.5).sum()), rel=1e-5
    )
    # The lifetime counts travel in the guidance state (checkpoints).
    assert buffer.get_guidance_state()["regions"] == regions.get_state()


def test_novelty_needs_regions_and_a_model(similarity):
    from rllib_moeguide.intrinsic import RegionCounts

    with pytest.raises(ValueError, match="novelty must be one of"):
        FlatReplayBuffer(10).configure_guidance(
            method="moe_guide", schedule=BetaSchedule(1.0, 1.0), similarity=similarity, novelty="episodic"
        )
    with pytest.raises(ValueError, match="novelty_window must be an integer >= 1"):
        FlatReplayBuffer(10).configure_guidance(
            method="moe_guide",
            schedule=BetaSchedule(1.0, 1.0),
            similarity=similarity,
            novelty="recent",
            regions=RegionCounts(OBS_DIM),
            novelty_window=0,
        )
