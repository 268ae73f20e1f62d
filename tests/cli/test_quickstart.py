"""`python -m rllib_moeguide.tools.quickstart` (the similarity model alone, no RL) end to end, in a subprocess."""

import subprocess
import sys

import numpy as np

from rllib_moeguide.demos import load_demos
from rllib_moeguide.similarity import SimilarityModel


def run(*args):
    return subprocess.run(
        [sys.executable, "-m", "rllib_moeguide.tools.quickstart", *args], capture_output=True, text=True, timeout=300
    )


def test_quickstart_fits_scores_and_saves(tmp_path):
    proc = run(
        "--epochs",
        "300",
        "--random-episodes",
        "1",
        "--save-model",
        str(tmp_path / "m.pt"),
        "--save-demos",
        str(tmp_path / "d.npz"),
    )
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert "200 training states, 800 held-out expert states" in out
    auc = float(out.split("ROC AUC ")[1].split()[0])
    assert auc > 0.95
    model = SimilarityModel.load(tmp_path / "m.pt")
    demos = load_demos(tmp_path / "d.npz")
    assert len(demos) == 1000 and model.obs_dim == 8
    assert np.median(model.loss(demos.states)) < 0.05


def test_quickstart_rejects_bad_settings_before_work():
    proc = run("--l-min", "0.5", "--l-max", "0.1")
    assert proc.returncode == 2
    assert "l_min (0.5) must be < l_max (0.1)" in proc.stderr
    assert "recording" not in proc.stdout


def test_help():
    proc = run("--help")
    assert proc.returncode == 0 and "--num-experts" in proc.stdout
