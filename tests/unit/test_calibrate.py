"""Threshold calibration: the quantile rule, separability, and the CLI (real rollouts)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from rllib_moeguide.calibrate import split_held_out, suggest_thresholds
from rllib_moeguide.demos import Demonstrations


def test_separable_sets_give_auc_near_one_and_the_quantile_rule():
    rng = np.random.default_rng(0)
    expert, other = rng.lognormal(-7, 0.5, 2000), rng.lognormal(-1, 0.5, 2000)
    calibration = suggest_thresholds(expert, other)
    assert calibration.auc > 0.999
    assert calibration.l_min == pytest.approx(np.quantile(expert, 0.95))
    assert calibration.l_max == pytest.approx(np.quantile(other, 0.5))
    assert not calibration.overlapping
    assert calibration.held_out_rewarded > 0.99 and 0.45 < calibration.other_rewarded < 0.55


def test_inseparable_sets_give_auc_near_half_and_a_warning_flag():
    rng = np.random.default_rng(1)
    calibration = suggest_thresholds(rng.lognormal(0, 1, 3000), rng.lognormal(0, 1, 3000))
    assert abs(calibration.auc - 0.5) < 0.03
    assert calibration.overlapping and calibration.l_max > calibration.l_min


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


def test_cli_writes_histogram_and_suggestion(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "rllib_moeguide.calibrate", "--demos", "shipped:Swimmer-v5", "--env", "Swimmer-v5", "--episodes", "2",
         "--num-experts", "1", "--bottleneck", "3", "--epochs", "300", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert "suggested mapping" in proc.stdout and "l_min:" in proc.stdout
    assert (tmp_path / "histogram.png").stat().st_size > 10_000
    result = json.loads((tmp_path / "calibration.json").read_text())
    assert result["auc"] > 0.95 and result["l_min"] < result["l_max"]
    assert result["num_held_out"] == 800 and result["num_other"] == 2000
    assert "loss by feature" in proc.stdout and len(result["dominant_features"]) == 5
    assert sum(d["share"] for d in result["dominant_features"]) <= 1.0 + 1e-6


def test_cli_rejects_bad_arguments(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "rllib_moeguide.calibrate", "--demos", "shipped:Swimmer-v5", "--env", "Swimmer-v5",
                           "--episodes", "0", "--out", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "--episodes must be >= 1" in proc.stderr


def test_cli_takes_sparse_env_ids_and_rejects_unknown_envs_before_fitting(tmp_path):
    # The rllib_moeguide/Sparse* ids are registered by the package, not by Gymnasium.
    proc = subprocess.run([sys.executable, "-m", "rllib_moeguide.calibrate", "--demos", "shipped:Ant-v5", "--num-demos", "1",
                           "--env", "rllib_moeguide/SparseAnt-v5", "--episodes", "1", "--epochs", "5", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert json.loads((tmp_path / "calibration.json").read_text())["num_other"] > 0
    proc = subprocess.run([sys.executable, "-m", "rllib_moeguide.calibrate", "--demos", "shipped:Swimmer-v5", "--env", "Nope-v9",
                           "--out", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "--env 'Nope-v9': not a registered Gymnasium env" in proc.stderr
    assert "fitting" not in proc.stdout


def test_dominant_features_name_the_feature_that_carries_the_loss():
    from rllib_moeguide.calibrate import dominant_features
    from rllib_moeguide.similarity import Autoencoder

    rng = np.random.default_rng(0)
    demos = rng.normal(size=(400, 6)).astype(np.float32)
    demos[:, 2] = 0.01 * rng.normal(size=400)  # the demonstrations barely vary in feature 2
    model = Autoencoder(6, bottleneck=5).fit(demos, epochs=200)
    others = rng.normal(size=(200, 6)).astype(np.float32)  # ... the other states do, by 100 of its stds
    found = dominant_features(model, others, demos, top=3)
    assert found[0]["index"] == 2 and found[0]["share"] > 2 * found[1]["share"]  # its error also spreads to the others
    assert found[0]["demo_std"] == pytest.approx(0.01, rel=0.2)
    assert found[0]["share"] >= found[1]["share"] >= found[2]["share"]
