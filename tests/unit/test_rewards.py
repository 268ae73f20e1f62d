"""RewardMapping g(L) and BetaSchedule beta_t."""

import math

import numpy as np
import pytest

from rllib_moeguide.rewards import BetaSchedule, RewardMapping


class TestRewardMapping:
    @pytest.mark.parametrize("kind", ["exponential", "linear"])
    def test_exact_values_at_and_beyond_thresholds(self, kind):
        g = RewardMapping(l_min=0.03, l_max=0.05, steepness=100, scale=2.0, kind=kind)
        out = g(np.array([-1.0, 0.0, 0.03, 0.05, 0.0500001, 7.0]))
        assert out.dtype == np.float32
        assert out.tolist() == [2.0, 2.0, 2.0, 0.0, 0.0, 0.0]

    @pytest.mark.parametrize("kind", ["exponential", "linear"])
    def test_strictly_decreasing_between_thresholds(self, kind):
        g = RewardMapping(l_min=0.01, l_max=0.1, steepness=20, scale=1.0, kind=kind)
        losses = np.linspace(0.01, 0.1, 200)[1:-1]
        rewards = g(losses)
        assert np.all(np.diff(rewards) < 0)
        assert np.all((rewards > 0) & (rewards < 1))

    def test_exponential_formula(self):
        g = RewardMapping(l_min=0.1, l_max=0.9, steepness=5, scale=3.0)
        loss = np.array([0.3, 0.5])
        x = (loss - 0.1) / 0.8
        np.testing.assert_allclose(g(loss), 3.0 * np.exp(-5 * x), rtol=1e-6)

    def test_linear_formula(self):
        g = RewardMapping(l_min=0.0, l_max=2.0, scale=1.0, kind="linear")
        np.testing.assert_allclose(g(np.array([0.5, 1.0, 1.5])), [0.75, 0.5, 0.25], rtol=1e-6)

    def test_vectorised_keeps_shape(self):
        g = RewardMapping(0.0, 1.0)
        assert g(np.zeros((3, 4))).shape == (3, 4)
        assert g(0.5).shape == ()

    def test_zero_scale_gives_zero_reward(self):
        assert RewardMapping(0.0, 1.0, scale=0.0)(np.array([0.0, 0.5])).tolist() == [0.0, 0.0]

    def test_no_overflow_far_below_l_min(self):
        g = RewardMapping(l_min=1.0, l_max=1.001, steepness=1e4)
        with np.errstate(over="raise"):
            assert g(np.array([-1e6])).tolist() == [1.0]

    def test_nan_loss_is_an_error(self):
        with pytest.raises(ValueError, match="NaN"):
            RewardMapping(0.0, 1.0)(np.array([0.1, np.nan]))

    @pytest.mark.parametrize(
        "kwargs, message",
        [
            (dict(l_min=0.1, l_max=0.1), r"l_min \(0.1\) must be < l_max \(0.1\)"),
            (dict(l_min=0.2, l_max=0.1), r"l_min \(0.2\) must be < l_max \(0.1\)"),
            (dict(l_min=0.0, l_max=1.0, steepness=0), r"steepness \(0.0\) must be > 0"),
            (dict(l_min=0.0, l_max=1.0, steepness=-3), r"steepness \(-3.0\) must be > 0"),
            (dict(l_min=0.0, l_max=1.0, scale=-1), r"scale \(-1.0\) must be >= 0"),
            (dict(l_min=0.0, l_max=1.0, kind="cubic"), r"kind \('cubic'\) must be one of"),
            (dict(l_min=float("nan"), l_max=1.0), r"l_min must be finite"),
            (dict(l_min="low", l_max=1.0), r"l_min must be a number, got 'low'"),
        ],
    )
    def test_validation_names_the_value(self, kwargs, message):
        with pytest.raises(ValueError, match=message):
            RewardMapping(**kwargs)

    def test_to_dict_round_trip(self):
        g = RewardMapping(0.01, 0.1, 20, 1, "linear")
        assert RewardMapping(**g.to_dict()) == g


class TestBetaSchedule:
    def test_exact_power_law(self):
        schedule = BetaSchedule(beta0=2.0, decay=0.999999)
        assert schedule(0) == 2.0
        assert schedule(1) == 2.0 * 0.999999
        assert schedule(1_000_000) == 2.0 * 0.999999**1_000_000
        t = np.array([0, 10, 12345])
        np.testing.assert_array_equal(schedule(t), 2.0 * np.power(0.999999, t.astype(float)))

    def test_no_decay(self):
        assert BetaSchedule(0.5, 1.0)(10**9) == 0.5
        assert BetaSchedule(0.5, 1.0).half_life == math.inf

    def test_half_life(self):
        schedule = BetaSchedule(1.0, 0.999999)
        assert schedule(schedule.half_life) == pytest.approx(0.5)
        assert 693_000 < schedule.half_life < 693_200

    def test_scalar_in_scalar_out(self):
        assert isinstance(BetaSchedule(1.0, 0.9)(3), float)

    @pytest.mark.parametrize(
        "kwargs, message",
        [
            (dict(decay=0.0), r"decay \(0.0\) must be in \(0, 1\]"),
            (dict(decay=1.5), r"decay \(1.5\) must be in \(0, 1\]"),
            (dict(decay=-0.1), r"decay \(-0.1\) must be in \(0, 1\]"),
            (dict(beta0=-1.0), r"beta0 \(-1.0\) must be >= 0"),
            (dict(beta0=float("inf")), r"beta0 must be finite"),
        ],
    )
    def test_validation(self, kwargs, message):
        with pytest.raises(ValueError, match=message):
            BetaSchedule(**kwargs)

    def test_negative_step_is_an_error(self):
        with pytest.raises(ValueError, match=r"t \(-1\) must be >= 0"):
            BetaSchedule(1.0, 0.9)(-1)
