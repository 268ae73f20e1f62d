"""The README's first lines and the docs' Python examples stay true (the examples these tests extend with checks of
their own; tests/cli/test_docs.py runs the others verbatim)."""

import glob
import os
import re
import subprocess
import sys
import textwrap

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
README = open(os.path.join(ROOT, "README.md")).read()
PAGES = [README] + [open(path).read() for path in sorted(glob.glob(os.path.join(ROOT, "docs", "*.md")))]
BLOCKS = [block for page in PAGES for block in re.findall(r"```python\n(.*?)```", page, re.S)]


def test_readme_starts_with_the_two_commands():
    first = README.split("```")[1].strip().splitlines()
    assert first[0] == "bash"
    assert [line.split("#")[0].strip() for line in first[1:]] == ["make run", "make test"]


def test_own_similarity_model_example_runs_and_is_selectable_by_name(tmp_path):
    block = next(b for b in BLOCKS if 'registry_name = "linear"' in b)
    code = block + textwrap.dedent("""
        import numpy as np
        from rllib_moeguide.similarity import SimilarityModel
        states = np.random.default_rng(0).normal(size=(100, 5)).astype("float32")
        model = SimilarityModel.named("linear").from_settings(
            5, bottleneck=2, hidden=(32,), num_experts=2, normalize=True)
        print(type(model).__name__, model.fit(states, epochs=50).loss(states[:2]).shape)
    """)
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "LinearAutoencoder (2,)"


def test_own_method_example_registers_a_method_the_section_takes(tmp_path):
    block = next(b for b in BLOCKS if "register_method(Method(" in b)
    code = block + textwrap.dedent("""
        from rllib_moeguide import MoEGuideConfig
        config = MoEGuideConfig().environment("Swimmer-v5").moe_guide(
            method="moe_guide_half_env", demos="shipped:Swimmer-v5")
        config.validate()
        print(config.method_spec.compose(2.0, 1.0, 0.5), config.resolved_thresholds(), config.resolved_pretrain_steps())
    """)
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert (
        proc.stdout.strip().splitlines()[-1] == "1.5 ('auto', 'auto') 0"
    )  # R_sim-paying: auto thresholds; not declared to pretrain


@pytest.mark.rllib
def test_rllib_example_runs(tmp_path):
    block = next(b for b in BLOCKS if "MoEGuideConfig()" in b and "build_algo" in b)
    proc = subprocess.run([sys.executable, "-c", block], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    beta, computed = proc.stdout.strip().splitlines()[-1].split()
    assert float(beta) < 1.0 and int(float(computed)) > 0


@pytest.mark.rllib
def test_ppo_example_runs(tmp_path):
    block = next(b for b in BLOCKS if "MoEGuidePPOConfig()" in b and "build_algo" in b)
    assert '.environment("Swimmer-v5")' in block and "planned_env_steps=300_000)" in block and "algo.train()" in block
    # Smaller than RLlib's PPO defaults (4000-step batches, 30 epochs) and a shorter fit, to keep the suite short;
    # the rest verbatim.
    code = (
        block.replace(
            '.environment("Swimmer-v5")',
            '.environment("Swimmer-v5").training(train_batch_size_per_learner=1000, minibatch_size=250, num_epochs=2)',
        )
        .replace("planned_env_steps=300_000)", "planned_env_steps=300_000, similarity_epochs=200)")
        .replace("algo.train()", "result = algo.train()")
    ) + (
        "\nprint(result['moe_guide']['num_r_sim_computed_lifetime'], "
        "result['env_runners']['num_env_steps_sampled_lifetime'])\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    computed, sampled = proc.stdout.strip().splitlines()[-1].split()
    assert int(float(computed)) == int(float(sampled)) > 0  # R_sim once per sampled transition
