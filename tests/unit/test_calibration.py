"""The calibration rule (rllib_moeguide.calibration): quantile thresholds, held-out split, separability (ROC AUC)."""

import numpy as np
import pytest

from rllib_moeguide.calibration import dominant_features, roc_auc, split_held_out, suggest_thresholds
from rllib_moeguide.demos import Demonstrations
from rllib_moeguide.similarity import Autoencoder


def test_separable_sets_give_auc_near_one_and_the_quantile_rule():
    rng = np.random.default_rng(0)
    expert, other = rng.lognormal(-7, 0.5, 2000), rng.lognormal(-1, 0.5, 2000)
    calibration = suggest_thresholds(expert, other)
    assert calibration.auc > 0.999
    assert calibration.l_min == pytest.approx(np.quantile(expert, 0.95))
    assert calibration.l_max == pytest.approx(np.quantile(other, 0.5))
    assert not calibration.overlapping
    # "Rewarded" = R_sim >= 1 % of the scale: half the random states lie below l_max, but with s = 100 almost all of
    # them get less than e^-4.6 of it, which is not a reward.
    from rllib_moeguide.rewards import RewardMapping

    mapping = RewardMapping(calibration.l_min, calibration.l_max, steepness=100.0)
    assert 0.45 < (mapping(other) > 0).mean() < 0.55
    assert (
        calibration.other_rewarded == pytest.approx((mapping(other) >= 0.01).mean())
        and calibration.other_rewarded < 0.05
    )
    assert calibration.held_out_rewarded > 0.99


def test_inseparable_sets_give_auc_near_half_and_a_warning_flag():
    rng = np.random.default_rng(1)
    calibration = suggest_thresholds(rng.lognormal(0, 1, 3000), rng.lognormal(0, 1, 3000))
    assert abs(calibration.auc - 0.5) < 0.03
    assert calibration.overlapping and calibration.l_max > calibration.l_min
    # the user is told, with the numbers: the unraised random quantile, l_min, the raised l_max, what the band pays
    said = calibration.warning()
    assert calibration.other_quantile_loss <= calibration.l_min and calibration.l_max == pytest.approx(
        1.5 * calibration.l_min, rel=1e-9
    )
    assert f"({calibration.other_quantile_loss:.4g}) is at or below l_min ({calibration.l_min:.4g})" in said
    assert (
        f"raised to 1.5 x l_min ({calibration.l_max:.4g})" in said
        and f"pays {calibration.other_rewarded:.0%} of random-policy" in said
    )


def test_separable_sets_give_no_warning():
    rng = np.random.default_rng(0)
    calibration = suggest_thresholds(rng.lognormal(-7, 0.5, 500), rng.lognormal(-1, 0.5, 500))
    assert calibration.warning() is None and calibration.other_quantile_loss == calibration.l_max


def test_bad_quantiles_and_empty_sets():
    with pytest.raises(ValueError, match=r"min_quantile must be in \(0, 1\), got 1.0"):
        suggest_thresholds(np.ones(3), np.ones(3), min_quantile=1.0)
    with pytest.raises(ValueError, match="need losses of both sets"):
        suggest_thresholds(np.ones(3), np.ones(0))


def test_held_out_states_are_the_ones_the_gap_skips():
    demos = Demonstrations.from_episodes([np.arange(12.0)[:, None], np.arange(7.0)[:, None]])
    train, held_out = split_held_out(demos, gap=5)
    assert train[:, 0].tolist() == [0, 5, 10, 0, 5]
    assert len(held_out) == 19 - 5
    train, held_out = split_held_out(demos, gap=1)
    assert len(train) + len(held_out) == 19 and len(held_out) > 0


def test_dominant_features_name_the_feature_that_carries_the_loss():
    rng = np.random.default_rng(0)
    demos = rng.normal(size=(400, 6)).astype(np.float32)
    demos[:, 2] = 0.01 * rng.normal(size=400)  # the demonstrations barely vary in feature 2
    model = Autoencoder(6, bottleneck=5).fit(demos, epochs=200)
    others = rng.normal(size=(200, 6)).astype(np.float32)  # ... the other states do, by 100 of its stds
    found = dominant_features(model, others, demos, top=3)
    assert found[0]["index"] == 2 and found[0]["share"] > 2 * found[1]["share"]  # its error also spreads to the others
    assert found[0]["demo_std"] == pytest.approx(0.01, rel=0.2)
    assert found[0]["share"] >= found[1]["share"] >= found[2]["share"]


def test_perfect_none_and_reversed_separation():
    assert roc_auc([0.1, 0.2], [0.5, 0.9]) == 1.0
    assert roc_auc([0.5, 0.9], [0.1, 0.2]) == 0.0
    assert roc_auc([1.0, 1.0], [1.0, 1.0]) == 0.5


def test_matches_pairwise_definition():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=50).round(1), rng.normal(0.5, size=70).round(1)
    pairwise = ((b[None, :] > a[:, None]) + 0.5 * (b[None, :] == a[:, None])).mean()
    assert roc_auc(a, b) == pytest.approx(pairwise)


def test_empty_set_is_an_error():
    with pytest.raises(ValueError, match="both sets"):
        roc_auc([], [1.0])


def test_probe_states_are_the_demos_mean_and_their_poses_held_still_and_run_backwards():
    from rllib_moeguide.calibration import BACKWARDS_PROBE, STILL_PROBE, probe_states

    demos = np.arange(24, dtype=np.float32).reshape(6, 4)
    probes = probe_states(demos, velocities=slice(2, 4))
    np.testing.assert_allclose(probes["demo mean state"], demos.mean(axis=0, keepdims=True))
    still, backwards = probes[STILL_PROBE], probes[BACKWARDS_PROBE]
    np.testing.assert_array_equal(still[:, :2], demos[:, :2])
    np.testing.assert_array_equal(still[:, 2:], 0.0)
    np.testing.assert_array_equal(backwards[:, :2], demos[:, :2])
    np.testing.assert_array_equal(backwards[:, 2:], -demos[:, 2:])
    assert demos[0, 2] == 2.0  # the demonstrations themselves untouched
    assert list(probe_states(demos)) == ["demo mean state"]  # no velocity features known: no held poses


def test_scored_probes_say_what_holding_them_earns():
    from rllib_moeguide.calibration import REWARDED_SHARE, score_probes
    from rllib_moeguide.rewards import RewardMapping

    rng = np.random.default_rng(0)
    demos = rng.normal(size=(300, 3)).astype(np.float32)
    model = Autoencoder(3, bottleneck=2).fit(demos, epochs=100)
    centre, far = demos.mean(axis=0, keepdims=True), np.full((5, 3), 40.0, np.float32)
    mapping = RewardMapping(float(model.loss(centre)[0]) * 2, 1.0, steepness=5.0, scale=0.5)
    rows = {r["name"]: r for r in score_probes(model, mapping, {"centre": centre, "far": far}, episode_length=100)}
    assert rows["centre"]["reward_mean"] == pytest.approx(0.5) and rows["centre"]["rewarded"] == 1.0
    assert rows["centre"]["pose_episode_r_sim"] == pytest.approx(50.0)  # 100 steps x kappa
    assert rows["centre"]["pose_episode_r_sim_novelty"] == pytest.approx(0.5 * np.sum(np.arange(1, 101) ** -0.5))
    # recent (window 25): 1, 2**-0.5, ..., 25**-0.5, then 25**-0.5 = 0.2 for the other 75 steps.
    assert rows["centre"]["pose_episode_r_sim_recent"] == pytest.approx(
        0.5 * (np.sum(np.arange(1, 26) ** -0.5) + 75 * 0.2)
    )
    assert rows["far"]["rewarded"] == 0.0 and rows["far"]["n"] == 5 and REWARDED_SHARE == 0.01
