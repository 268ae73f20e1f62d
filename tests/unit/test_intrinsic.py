"""The reward sources of rllib_moeguide.intrinsic on their own: R_sim, RND, ICM and the running statistics (no Ray)."""

import numpy as np
import pytest

from rllib_moeguide.intrinsic import ICM, RND, RecentVisits, RegionCounts, RunningMeanStd, SimilarityReward
from rllib_moeguide.rewards import RewardMapping
from rllib_moeguide.similarity import Autoencoder


class TestRunningMeanStd:
    def test_batches_fold_into_the_statistics_of_all_data(self):
        rng = np.random.default_rng(0)
        data = rng.normal(3.0, 2.0, size=(1000, 4))
        stats = RunningMeanStd((4,), epsilon=1e-12)
        for chunk in np.array_split(data, 7):  # uneven chunks
            stats.update(chunk)
        np.testing.assert_allclose(stats.mean, data.mean(axis=0), rtol=1e-9)
        np.testing.assert_allclose(stats.var, data.var(axis=0), rtol=1e-6)
        stats.update(np.zeros((0, 4)))  # an empty batch changes nothing
        np.testing.assert_allclose(stats.mean, data.mean(axis=0), rtol=1e-9)

    def test_state_round_trip(self):
        stats = RunningMeanStd(())
        stats.update(np.arange(10.0))
        other = RunningMeanStd(())
        other.set_state(stats.get_state())
        assert (other.mean, other.var, other.count) == (stats.mean, stats.var, stats.count)


class TestSimilarityReward:
    @pytest.fixture(scope="class")
    def model(self):
        states = np.random.default_rng(0).normal(size=(300, 3)).astype(np.float32)
        return Autoencoder(3, bottleneck=2).fit(states, epochs=50)

    def test_is_the_mapping_of_the_models_loss(self, model):
        mapping = RewardMapping(0.05, 2.0, steepness=3.0, scale=0.5)
        r_sim = SimilarityReward(model, mapping)
        states = np.random.default_rng(1).normal(size=(64, 3)).astype(np.float32) * 3
        values = r_sim(states)
        assert values.shape == (64,) and values.dtype == np.float32
        np.testing.assert_allclose(values, mapping(model.loss(states)))
        assert values.min() >= 0.0 and values.max() <= 0.5

    def test_needs_a_fitted_model(self):
        with pytest.raises(ValueError, match="needs a fitted similarity model"):
            SimilarityReward(Autoencoder(3, bottleneck=2), RewardMapping(0.1, 1.0))

    def test_state_round_trip_gives_the_same_rewards(self, model):
        r_sim = SimilarityReward(model, RewardMapping(0.05, 2.0, steepness=3.0))
        states = np.random.default_rng(2).normal(size=(32, 3)).astype(np.float32)
        np.testing.assert_array_equal(SimilarityReward.from_state(r_sim.get_state())(states), r_sim(states))


@pytest.mark.parametrize("module_class", [RND, ICM], ids=["RND", "ICM"])
class TestOnlineIntrinsicReward:
    def test_seeded_modules_are_identical_and_rewards_are_normalised(self, module_class):
        rng = np.random.default_rng(0)
        obs, actions, next_obs = rng.normal(size=(128, 5)), rng.normal(size=(128, 2)), rng.normal(size=(128, 5))
        a = module_class(5, 2, feature_dim=16, hidden=32, seed=3)
        b = module_class(5, 2, feature_dim=16, hidden=32, seed=3)
        ra, rb = a.reward_and_update(obs, actions, next_obs), b.reward_and_update(obs, actions, next_obs)
        assert ra.shape == (128,) and ra.dtype == np.float32 and (ra >= 0).all()
        np.testing.assert_array_equal(ra, rb)
        assert a.num_updates == 1

    def test_training_lowers_the_reward_of_what_it_has_seen(self, module_class):
        rng = np.random.default_rng(0)
        seen = rng.normal(size=(256, 5))
        actions = rng.normal(size=(256, 2))
        module = module_class(5, 2, feature_dim=16, hidden=32, lr=1e-3, seed=0)
        module.reward_and_update(seen, actions, seen)
        first = module.score(seen, actions, seen).mean()
        for _ in range(200):
            module.reward_and_update(seen, actions, seen)
        assert module.score(seen, actions, seen).mean() < 0.5 * first  # familiar transitions become boring

    def test_score_neither_trains_nor_moves_the_statistics(self, module_class):
        rng = np.random.default_rng(0)
        obs, actions = rng.normal(size=(64, 5)), rng.normal(size=(64, 2))
        module = module_class(5, 2, feature_dim=16, hidden=32, seed=0)
        module.reward_and_update(obs, actions, obs)
        before = module.get_state()
        np.testing.assert_array_equal(module.score(obs, actions, obs), module.score(obs, actions, obs))
        assert module.num_updates == 1 and module.get_state()["obs_rms"]["count"] == before["obs_rms"]["count"]

    def test_state_round_trip_continues_identically(self, module_class):
        rng = np.random.default_rng(0)
        obs, actions = rng.normal(size=(64, 5)), rng.normal(size=(64, 2))
        module = module_class(5, 2, feature_dim=16, hidden=32, seed=0)
        module.reward_and_update(obs, actions, obs)
        copy = module_class(5, 2, feature_dim=16, hidden=32, seed=99)  # other weights until restored
        copy.set_state(module.get_state())
        np.testing.assert_array_equal(
            copy.reward_and_update(obs, actions, obs), module.reward_and_update(obs, actions, obs)
        )


class TestRegionCounts:
    def test_a_state_always_falls_in_the_same_region_and_the_seed_fixes_the_projection(self):
        rng = np.random.default_rng(0)
        states = rng.normal(size=(50, 6))
        a, b, other = RegionCounts(6, seed=1), RegionCounts(6, seed=1), RegionCounts(6, seed=2)
        np.testing.assert_array_equal(a.keys(states), b.keys(states))
        assert (a.keys(states) != other.keys(states)).any()
        assert a.keys(states).dtype == np.int64 and (a.keys(states) < 2**16).all()
        assert len(set(a.keys(states).tolist())) > 10  # 50 random states spread over many regions

    def test_states_are_standardised_first(self):
        mean, std = np.array([10.0, -5.0, 0.0]), np.array([100.0, 0.01, 1.0])
        counts = RegionCounts(3, bits=8, mean=mean, std=std, seed=0)
        z = np.random.default_rng(1).normal(size=(20, 3))
        np.testing.assert_array_equal(counts.keys(mean + z * std), RegionCounts(3, bits=8, seed=0).keys(z))

    def test_visits_decay_as_n_to_the_minus_power(self):
        regions = RegionCounts(2, bits=4, power=0.5, seed=0)
        pose = np.tile([[0.3, -1.2]], (4, 1))
        counts = {}
        np.testing.assert_allclose(regions.visit(regions.keys(pose), counts), [1, 2**-0.5, 3**-0.5, 0.5])
        assert list(counts.values()) == [4] and regions.num_regions == 1
        # A second table (another episode) starts afresh; the lifetime table saw all eight visits.
        np.testing.assert_allclose(regions.visit(regions.keys(pose[:1]), {}), [1.0])
        assert list(regions.lifetime.values()) == [5]
        squared = RegionCounts(2, bits=4, power=2.0, seed=0)
        np.testing.assert_allclose(squared.visit(squared.keys(pose[:3]), squared.lifetime), [1, 0.25, 1 / 9])

    def test_a_jitter_around_the_mean_is_few_regions_with_offset_planes(self):
        # Planes through the origin (plain SimHash, spread 0) put every small jitter around the
        # demonstrations' mean into a new region; offset planes keep it in one or a few.
        jitter = 0.05 * np.random.default_rng(0).normal(size=(500, 8))
        plain, offset = RegionCounts(8, seed=0, spread=0.0), RegionCounts(8, seed=0)
        assert len(set(plain.keys(jitter).tolist())) > 100
        assert len(set(offset.keys(jitter).tolist())) <= 4
        assert offset.visit(offset.keys(jitter), {}).mean() < 0.2  # episodic counts then take most of its R_sim
        with pytest.raises(ValueError, match="spread must be a finite number >= 0"):
            RegionCounts(8, spread=-1.0)

    def test_recent_window_forgets_visits_older_than_its_length(self):
        regions = RegionCounts(1, bits=1, power=0.5, seed=0)
        a, b = regions.keys(np.array([[1.0]]))[0], regions.keys(np.array([[-1.0]]))[0]
        assert a != b
        window = RecentVisits(3)
        # a a a a: counts in the last 3 steps are 1, 2, 3, then 3 (the first visit has left the window).
        np.testing.assert_allclose(regions.visit(np.array([a, a, a, a]), window), [1, 2**-0.5, 3**-0.5, 3**-0.5])
        # b b: a new region starts at 1; then a again: its visits 3 steps back are gone but for one.
        np.testing.assert_allclose(regions.visit(np.array([b, b, a]), window), [1, 2**-0.5, 1.0])
        assert window.counts == {b: 2, a: 1} and len(window.keys) == 3
        # Every visit counts in the lifetime table too.
        assert regions.lifetime == {a: 5, b: 2}

    def test_recent_window_pays_a_cycle_longer_than_the_window_in_full(self):
        regions = RegionCounts(2, bits=8, seed=0)
        angles = np.linspace(0, 2 * np.pi, 40, endpoint=False)
        cycle = np.stack([np.cos(angles), np.sin(angles)], axis=1)  # a gait: 40 steps around the origin
        keys = regions.keys(np.tile(cycle, (5, 1)))
        assert len(set(keys.tolist())) >= 8  # the cycle passes through several regions
        gait_recent = regions.visit(keys, RecentVisits(5)).mean()
        gait_episodic = regions.visit(keys, {}).mean()
        pose = regions.keys(np.tile(cycle[:1], (200, 1)))
        pose_recent = regions.visit(pose, RecentVisits(5)).mean()
        assert gait_recent > 0.6 > gait_episodic  # episodic counts grow with every lap
        assert pose_recent < 0.5  # a pose fills the window: factor 5**-0.5 after the first steps
        with pytest.raises(ValueError, match="novelty_window must be an integer >= 1"):
            RecentVisits(0)
        with pytest.raises(ValueError, match="novelty_window must be an integer >= 1"):
            RecentVisits(2.5)

    def test_state_round_trip_and_bad_arguments(self):
        regions = RegionCounts(3, seed=0)
        regions.visit(regions.keys(np.eye(3)), regions.lifetime)
        copy = RegionCounts(3, seed=0)
        copy.set_state(regions.get_state())
        assert copy.lifetime == regions.lifetime and copy.num_regions == regions.num_regions
        with pytest.raises(ValueError, match=r"novelty_bits must be an integer in \[1, 62\]"):
            RegionCounts(3, bits=0)
        with pytest.raises(ValueError, match=r"novelty_bits must be an integer in \[1, 62\]"):
            RegionCounts(3, bits=True)
        with pytest.raises(ValueError, match="novelty_power must be a finite number > 0"):
            RegionCounts(3, power=0)
