"""`python -m rllib_moeguide.inspect`: PCA projection and the two-panel PNG (real rollouts)."""

import subprocess
import sys

import numpy as np

from rllib_moeguide.inspect_landscape import project
from rllib_moeguide.similarity import Autoencoder


def test_projection_is_two_dimensional_and_centred_on_the_demos():
    rng = np.random.default_rng(0)
    demos = rng.normal(size=(300, 6)).astype(np.float32) * [5, 1, 1, 1, 1, 0.1]
    model = Autoencoder(6, bottleneck=2).fit(demos, epochs=5)
    demo_xy, other_xy = project(model, demos, rng.normal(size=(50, 6)).astype(np.float32))
    assert demo_xy.shape == (300, 2) and other_xy.shape == (50, 2)
    np.testing.assert_allclose(demo_xy.mean(axis=0), 0.0, atol=1e-4)
    assert demo_xy[:, 0].var() >= demo_xy[:, 1].var()  # first component has the most variance


def test_cli_writes_the_figure(tmp_path):
    model = tmp_path / "m.pt"
    subprocess.run([sys.executable, "-m", "rllib_moeguide.quickstart", "--epochs", "100", "--random-episodes", "1",
                    "--save-model", str(model)], check=True, capture_output=True, timeout=300)
    out = tmp_path / "inspect.png"
    proc = subprocess.run([sys.executable, "-m", "rllib_moeguide.inspect", "--model", str(model), "--demos", "shipped:Swimmer-v5",
                           "--env", "Swimmer-v5", "--l-min", "0.01", "--l-max", "0.5", "--episodes", "1", "--out", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert out.stat().st_size > 20_000 and "rewarded" in proc.stdout
    bad = subprocess.run([sys.executable, "-m", "rllib_moeguide.inspect", "--model", str(model), "--demos", "shipped:Hopper-v5",
                          "--env", "Hopper-v5", "--l-min", "0.01", "--l-max", "0.5"], capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "--demos have 11 features, --model 8" in bad.stderr
