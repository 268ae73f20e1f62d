"""`ci/train_expert.py` end to end in a subprocess (tiny budget): checkpoint, evaluation log, best snapshot, resume."""

import csv
import json
import os
import signal
import subprocess
import sys

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _train(*args):
    return subprocess.run(
        [sys.executable, os.path.join(REPO, "ci", "train_expert.py"), *args],
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_train_expert_keeps_the_best_evaluated_policy_and_resumes(tmp_path):
    from rllib_moeguide.demos import load_demos, rollout
    from rllib_moeguide.demos.policy import CheckpointPolicy

    out = tmp_path / "pendulum_sac"
    proc = _train(
        "--env", "Pendulum-v1", "--minutes", "0.02", "--out", str(out), "--eval-every", "0.01", "--eval-episodes", "2"
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "eval (2 deterministic episodes)" in proc.stdout and "new best" in proc.stdout
    with open(out / "eval.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert rows and float(rows[-1]["eval_length_mean"]) == 200.0
    info = json.loads((out / "best" / "snapshot.json").read_text())
    assert info["env"] == "Pendulum-v1" and len(info["eval_returns"]) == 2
    assert info["eval_return_mean"] == max(float(r["eval_return_mean"]) for r in rows)
    # The snapshot is a policy source: same deterministic return as recorded at evaluation time, steps from its info.
    best = CheckpointPolicy(str(out / "best"))
    assert best.steps_trained == info["env_steps"] and best.snapshot == info
    again = rollout("Pendulum-v1", best, episodes=2, seed=10_000 + info["env_steps"])
    np.testing.assert_allclose(again.returns, info["eval_returns"], atol=0.01)
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "rllib_moeguide.demos",
            "generate",
            "--env",
            "Pendulum-v1",
            "--source",
            f"policy:{out / 'best'}",
            "--episodes",
            "1",
            "--out",
            str(tmp_path / "best.npz"),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert load_demos(tmp_path / "best.npz").episode_lengths.tolist() == [200]
    assert json.loads((tmp_path / "best.npz.json").read_text())["snapshot"] == info

    # Without --resume an existing run is never overwritten; with it, the logs grow.
    proc = _train("--env", "Pendulum-v1", "--minutes", "0.01", "--out", str(out))
    assert proc.returncode == 2 and "pass --resume" in proc.stderr
    # A resumed run stopped with SIGTERM (how a background job is stopped) saves its checkpoint before exiting.
    with open(out / "progress.csv") as handle:
        logged = len(list(csv.DictReader(handle)))
    job = subprocess.Popen(
        [
            sys.executable,
            os.path.join(REPO, "ci", "train_expert.py"),
            "--env",
            "Pendulum-v1",
            "--minutes",
            "10",
            "--out",
            str(out),
            "--resume",
            "--eval-every",
            "0.01",
            "--eval-episodes",
            "1",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        lines = []
        for line in job.stdout:  # wait for the first evaluation after the resume
            lines.append(line)
            if "eval (1 deterministic" in line:
                break
        job.send_signal(signal.SIGTERM)
        lines += job.stdout.readlines()
        assert job.wait(timeout=300) == 0, "".join(lines)
    finally:
        job.kill()
    text = "".join(lines)
    assert "interrupted: saving" in text and f"saved {out / 'checkpoint'}" in text, text
    with open(out / "progress.csv") as handle:
        assert len(list(csv.DictReader(handle))) > logged
    with open(out / "eval.csv") as handle:
        assert len(list(csv.DictReader(handle))) > len(rows)
    proc = _train("--env", "Hopper-v5", "--minutes", "0.01", "--out", str(out), "--resume")
    assert proc.returncode == 2 and "trains Pendulum-v1" in proc.stderr
