"""Frame-stacked states (rllib_moeguide.demos.stacking), their scoring (SimilarityReward) and the aliasing check."""

import numpy as np
import pytest

from rllib_moeguide.demos import Demonstrations, load_demos
from rllib_moeguide.demos.aliasing import ALIASING_SHARE, change_energy, gap_aliasing, kept_variance_share
from rllib_moeguide.demos.stacking import (
    EpisodeLookback,
    check_frame_offset,
    lookback_indices,
    stack_demos,
    stack_frames,
    stacked_names,
)
from rllib_moeguide.intrinsic import SimilarityReward
from rllib_moeguide.rewards import RewardMapping
from rllib_moeguide.similarity import Autoencoder


def counting(lengths, width=2):
    """Episodes whose state t of episode e is [100 e + t] * width."""
    return Demonstrations.from_episodes(
        [np.repeat((100 * e + np.arange(n, dtype=np.float32))[:, None], width, axis=1) for e, n in enumerate(lengths)]
    )


class TestStackFrames:
    def test_the_state_then_its_change(self):
        stacked = stack_frames(np.array([[3.0, 5.0]]), np.array([[1.0, 7.0]]))
        np.testing.assert_array_equal(stacked, [[3.0, 5.0, 2.0, -2.0]])
        assert stacked.dtype == np.float32

    def test_shapes_must_agree(self):
        with pytest.raises(ValueError, match=r"states \(2, 2\) and previous \(1, 2\)"):
            stack_frames(np.zeros((2, 2)), np.zeros((1, 2)))

    def test_names(self):
        assert stacked_names(["x", "v"]) == ["x", "v", "d(x)", "d(v)"]


class TestLookback:
    def test_indices_stay_inside_their_episode(self):
        np.testing.assert_array_equal(lookback_indices(np.array([3, 4]), 2), [0, 0, 0, 3, 3, 3, 4])

    def test_demonstrations_pair_each_state_with_the_frame_k_steps_back_and_the_gap_thins_pairs(self):
        demos = counting([12, 7])
        stacked = stack_demos(demos, 3)
        assert stacked.obs_dim == 4 and list(stacked.episode_lengths) == [12, 7]
        # episode 1, state 5 (value 105): change over 3 steps = 3; state 1: paired with the first state (change 1).
        np.testing.assert_array_equal(stacked.episode(1)[5], [105, 105, 3, 3])
        np.testing.assert_array_equal(stacked.episode(1)[1], [101, 101, 1, 1])
        np.testing.assert_array_equal(stacked.episode(0)[0], [0, 0, 0, 0])  # a reset state with itself
        kept = load_demos(stacked, gap=5)  # pairs of every 5th state, each made of frames 3 steps apart
        np.testing.assert_array_equal(kept.episode(0)[:, 2], [0, 3, 3])

    def test_a_file_of_every_5th_step_pairs_multiples_of_5_only(self, tmp_path):
        demos = counting([20, 20])
        path = tmp_path / "thinned.csv"
        frame = demos.to_frame()
        frame["step"] *= 5  # recorded every 5th env step
        frame.to_csv(path, index=False)
        loaded = load_demos(path)
        assert loaded.frame_spacing == 5 and load_demos(path, gap=2).frame_spacing == 10
        with pytest.raises(
            ValueError,
            match=r"frame_offset \(1\): .* holds every 5-th env step only, so it can pair "
            r"frames 5, 10, 15, \.\.\. env steps apart",
        ):
            stack_demos(loaded, 1)
        np.testing.assert_array_equal(stack_demos(loaded, 10).episode(0)[4, 2:], [2, 2])  # 2 rows = 10 env steps

    def test_uneven_step_numbers_cannot_be_paired(self, tmp_path):
        frame = counting([6]).to_frame()
        frame.loc[3:, "step"] += 1  # a hole in the steps
        frame.to_csv(tmp_path / "holes.csv", index=False)
        loaded = load_demos(tmp_path / "holes.csv")
        assert loaded.frame_spacing is None
        with pytest.raises(ValueError, match="not evenly spaced"):
            check_frame_offset(loaded, 1)

    @pytest.mark.parametrize(
        "lengths, offset, message",
        [
            ([5], 0, r"frame_offset \(0\) must be an integer >= 1"),
            ([5, 3], 5, r"frame_offset \(5\) is longer than every demonstration episode .* allowed 1\.\.4"),
            ([1, 1], 1, r"every episode of .* holds a single state"),
        ],
    )
    def test_offsets_the_data_cannot_pair_are_refused(self, lengths, offset, message):
        with pytest.raises(ValueError, match=message):
            check_frame_offset(counting(lengths), offset)

    def test_unobserved_features_stay_unobserved_in_their_change(self):
        demos = counting([6], width=3).hide([1])
        stacked = stack_demos(demos, 1)
        assert stacked.unobserved == (1, 4)
        assert np.isnan(stacked.states[:, [1, 4]]).all() and not np.isnan(stacked.states[:, [0, 2, 3, 5]]).any()


class TestEpisodeLookback:
    def chunks(self, states, cuts):
        """(t_started, observations s_t0..s_t0+n) of one episode cut at ``cuts``."""
        edges = [0, *cuts, len(states) - 1]
        return [(a, states[a : b + 1]) for a, b in zip(edges[:-1], edges[1:])]

    @pytest.mark.parametrize("offset", [1, 2, 4])
    def test_chunked_arrival_pairs_as_the_whole_episode_does(self, offset):
        states = np.arange(12, dtype=np.float32)[:, None] * np.ones((1, 2), np.float32)
        whole = EpisodeLookback(offset).previous("e", 0, states, done=True)
        np.testing.assert_array_equal(whole[:, 0], np.maximum(np.arange(1, 12) - offset, 0))
        lookback = EpisodeLookback(offset)
        parts = self.chunks(states, [1, 2, 7])  # chunks of 1, 1, 5 and 4 steps: shorter than offset too
        pieces = [lookback.previous("e", t0, obs, done=i == len(parts) - 1) for i, (t0, obs) in enumerate(parts)]
        np.testing.assert_array_equal(np.concatenate(pieces), whole)
        assert len(lookback) == 0  # the finished episode's tail is dropped

    def test_a_continuing_chunk_never_seen_before_pairs_with_its_own_first_state_and_is_counted(self):
        lookback = EpisodeLookback(3)
        pairs = lookback.previous("late", 40, np.arange(5, dtype=np.float32)[:, None] + 40, done=False)
        np.testing.assert_array_equal(pairs[:, 0], [40, 40, 40, 41])  # next states 41..44, 3 steps back
        assert lookback.num_unseen_starts == 1 and len(lookback) == 1

    def test_refuses_an_offset_below_1(self):
        with pytest.raises(ValueError, match=r"frame_offset \(0\)"):
            EpisodeLookback(0)


@pytest.fixture(scope="module")
def reward():
    stacked = stack_demos(counting([30, 30]), 2)
    model = Autoencoder(4, bottleneck=2).fit(stacked.states, epochs=30)
    return SimilarityReward(model, RewardMapping(0.0, 5.0, steepness=1.0), frame_offset=2)


class TestStackedSimilarityReward:
    def test_scores_states_with_their_pair_and_refuses_to_guess_it(self, reward):
        assert reward.stacked and reward.obs_dim == 2
        states, previous = np.full((3, 2), 7.0, np.float32), np.full((3, 2), 5.0, np.float32)
        np.testing.assert_array_equal(
            reward(states, previous), reward.mapping(reward.model.loss(stack_frames(states, previous)))
        )
        with pytest.raises(ValueError, match="pass each state's pair"):
            reward(states)

    def test_episode_features_stack_within_episodes(self, reward):
        demos = counting([4, 3])
        features = reward.episode_features(demos)
        np.testing.assert_array_equal(features[:, 2], [0, 1, 2, 2, 0, 1, 2])

    def test_state_round_trip_keeps_the_offset_and_plain_states_read_as_before(self, reward):
        again = SimilarityReward.from_state(reward.get_state())
        assert again.frame_offset == 2
        plain = SimilarityReward(reward.model, reward.mapping)
        assert "frame_offset" not in plain.get_state()
        assert SimilarityReward.from_state(plain.get_state()).frame_offset is None

    def test_a_model_of_odd_width_cannot_score_stacked_states(self):
        model = Autoencoder(3, bottleneck=2).fit(np.random.default_rng(0).normal(size=(20, 3)), epochs=5)
        with pytest.raises(ValueError, match="a model of stacked states"):
            SimilarityReward(model, RewardMapping(0.0, 1.0), frame_offset=1)


class TestAliasing:
    def gait(self, period, steps=400, episodes=2):
        t = np.arange(steps)
        return Demonstrations.from_episodes(
            [
                np.stack([np.sin(2 * np.pi * (t + e) / period), np.cos(2 * np.pi * (t + e) / period)], axis=1)
                for e in range(episodes)
            ]
        )

    def test_a_gap_on_the_period_keeps_almost_no_variance_and_is_said_with_a_gap_that_does_not(self):
        demos = self.gait(5)
        assert kept_variance_share(demos, 5) < 0.01 and kept_variance_share(demos, 4) > 0.9
        said = gap_aliasing(demos, 5)
        assert said is not None and "gap 5 keeps 0%" in said and "gap 4 or 6 keeps >= 90 %" in said
        assert gap_aliasing(demos, 4) is None

    def test_an_offset_on_the_period_sees_no_change(self):
        demos = self.gait(5)
        assert change_energy(demos, 5) < ALIASING_SHARE * change_energy(demos, 2)
        said = gap_aliasing(demos, 1, 5)
        assert said is not None and "frame_offset 5" in said and "frame_offset 3 does not" in said
        assert gap_aliasing(demos, 1, 2) is None and gap_aliasing(demos, 1, 1) is None

    def test_velocities_are_left_out_of_the_posture(self):
        demos = self.gait(5)  # feature 1 stands for a velocity: only feature 0 is posture
        assert kept_variance_share(demos, 5, velocities=slice(1, 2)) < 0.01


def test_rollouts_shorter_than_the_offset_are_paired_with_their_first_state_not_refused():
    short = counting([2, 3])  # e.g. a random policy's episodes that end (fall) within a few steps
    with pytest.raises(ValueError, match="longer than every demonstration episode"):
        stack_demos(short, 5)
    stacked = stack_demos(short, 5, check=False)
    np.testing.assert_array_equal(stacked.states[:, 2], [0, 1, 0, 1, 2])
