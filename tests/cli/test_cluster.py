"""A sweep on a two-node Ray cluster whose worker node does not see the driver's files.

Both nodes run on this machine; the worker node is started in a private mount namespace
(``unshare -m``) with a tmpfs mounted over the directory of the user's demonstration file, so
that path is empty there, as on a cluster node without a shared filesystem. The head node has
no CPUs, so every trial runs on the worker. The sweep's output is a directory both see (what
a shared mount gives a real cluster); an output the worker can't see is refused before any
trial starts. Only this test's Ray processes are ended (by their temp dir), never `ray stop`.
"""

import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
import time

import pytest

from .test_tune_cli import ROOT, _can_hide_files, _free_port

pytestmark = pytest.mark.skipif(
    not _can_hide_files(), reason="needs unshare -m (a private mount namespace) to hide files from the worker node"
)

SWEEP = """
name: cluster
stop_env_steps: 200
seeds: [0]
checkpoint_every: 1
max_failures: 0
max_concurrent: 2
base:
  environment: {{env: Swimmer-v5, env_config: {{max_episode_steps: 100}}}}
  env_runners: {{num_env_runners: 0}}
  resources: {{num_cpus_for_main_process: 1}}
  training: {{num_steps_sampled_before_learning_starts: 100, train_batch_size_per_learner: 32}}
  rl_module: {{model_config: {{fcnet_hiddens: [32, 32], fcnet_activation: relu, head_fcnet_hiddens: []}}}}
  reporting: {{min_sample_timesteps_per_iteration: 100, min_time_s_per_iteration: 0}}
  moe_guide: {{demos: "{demos}", gap: 5, num_experts: 1, bottleneck: 2, hidden: [16], similarity_epochs: 100,
              l_min: auto, l_max: auto, calibration_episodes: 1}}
variants:
  - label: MoE-GUIDE
    moe_guide: {{method: moe_guide}}
  - label: MoE-GUIDE (pretraining)
    moe_guide: {{method: moe_guide, pretrain_steps: 100}}
"""


def _wait_for_cpus(ray_cli, address, cpus, deadline=120):
    end = time.time() + deadline
    while time.time() < end:
        probe = subprocess.run([ray_cli, "status", f"--address={address}"], capture_output=True, text=True)
        if probe.returncode == 0 and (cpus == 0 or f"/{cpus}.0 CPU" in probe.stdout):  # a head without CPUs lists none
            return
        time.sleep(2)
    pytest.fail(f"the Ray cluster at {address} did not reach {cpus} CPUs")


def test_a_sweep_runs_on_a_node_that_sees_none_of_the_drivers_files(tmp_path):
    from rllib_moeguide.calibration import RandomPolicy
    from rllib_moeguide.demos import rollout

    private = tmp_path / "private"  # the user's files: visible to the driver only
    private.mkdir()
    demos = private / "demo.npz"
    rollout("Swimmer-v5", RandomPolicy(0), episodes=1, seed=0).demos.save(demos)  # a user's own file
    sweep = private / "sweep.yaml"
    sweep.write_text(textwrap.dedent(SWEEP.format(demos=demos)))
    shared = tmp_path / "shared"  # the sweep's storage: both nodes see it

    ray_cli = os.path.join(os.path.dirname(sys.executable), "ray")
    port = _free_port()
    ray_tmp = tempfile.mkdtemp(prefix="rc", dir="/tmp")  # short: Ray's Unix sockets live under it
    address = f"127.0.0.1:{port}"
    common = ["--block", "--node-ip-address=127.0.0.1", "--disable-usage-stats"]
    head = subprocess.Popen(
        [
            ray_cli,
            "start",
            "--head",
            f"--port={port}",
            "--num-cpus=0",
            "--include-dashboard=false",
            f"--temp-dir={ray_tmp}",
            *common,
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    worker = None
    try:
        _wait_for_cpus(ray_cli, address, 0)
        start = f"{ray_cli} start --address={address} --num-cpus=2 {' '.join(common)}"
        hide = f"mount -t tmpfs tmpfs {private} && exec {start}"
        worker = subprocess.Popen(
            ["unshare", "-m", "--propagation", "private", "sh", "-c", hide],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        _wait_for_cpus(ray_cli, address, 2)
        env = dict(os.environ, RAY_TMPDIR=ray_tmp)

        # An output the worker node can't see is refused before any trial starts.
        refused = subprocess.run(
            [
                sys.executable,
                "-m",
                "rllib_moeguide.tune",
                "--config",
                str(sweep),
                "--address",
                address,
                "--output",
                str(private / "out"),
            ],
            capture_output=True,
            text=True,
            timeout=600,
            cwd=ROOT,
            env=env,
        )
        assert refused.returncode == 2, refused.stdout[-2000:] + refused.stderr[-2000:]
        assert (
            "is not visible on 1 of 2 Ray node(s)" in refused.stderr and "a mount every node shares" in refused.stderr
        )

        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "rllib_moeguide.tune",
                "--config",
                str(sweep),
                "--address",
                address,
                "--output",
                str(shared),
            ],
            capture_output=True,
            text=True,
            timeout=900,
            cwd=ROOT,
            env=env,
        )
        out = proc.stdout + proc.stderr
        assert proc.returncode == 0, out[-4000:]
        assert f"joined the Ray cluster at {address}: 2 node(s), 2 CPUs" in proc.stdout
        assert "preparing 2 distinct similarity model(s) / demonstration set(s) on the driver" in proc.stdout
        assert "FileNotFoundError" not in out
        final = (shared / "cluster" / "report" / "final_per_trial.csv").read_text().splitlines()
        assert len(final) == 3, final  # header + both trials, each with its episodes
        for trial_dir in (shared / "cluster").glob("*MoE-GUIDE*"):
            assert (trial_dir / "episodes.csv").is_file()
    finally:
        for process in (worker, head):
            if process is not None:
                process.terminate()
                process.wait(timeout=60)
        # `ray stop` would also stop other Ray instances on this machine: end only this cluster's processes.
        subprocess.run(["pkill", "-f", ray_tmp], check=False)
        subprocess.run(["pkill", "-f", f"127.0.0.1:{port}"], check=False)
        shutil.rmtree(ray_tmp, ignore_errors=True)
