"""The reward sources of rllib_moeguide.intrinsic on their own: R_sim, RND, ICM and the running statistics (no Ray)."""

import numpy as np
import pytest

from rllib_moeguide.intrinsic import ICM, RND, RunningMeanStd, SimilarityReward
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
        np.testing.assert_array_equal(copy.reward_and_update(obs, actions, obs), module.reward_and_update(obs, actions, obs))
