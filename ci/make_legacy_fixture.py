"""Write the old-layout artefacts that tests/compat/ restores with today's code.

Run once, with the package as it was before the package's current layout (commit 6276421, where
``MoEGuide`` lived in ``rllib_moeguide.algorithm`` and the Tune trainable in
``rllib_moeguide.tune_trial``)::

    python ci/make_legacy_fixture.py tests/data/legacy

It writes, each small enough to commit (tiny networks, a few hundred env steps):

* ``checkpoint/``: a ``MoEGuide`` checkpoint (Swimmer-v5, episodes cut at 100 steps, the
  shipped demonstrations, replay buffer included) after 2 training iterations, and
  ``checkpoint.json`` with what it held (env steps, beta, R_sim evaluations);
* ``sweep.yaml`` and ``sweep/``: a Tune experiment of ``python -m rllib_moeguide.tune`` on
  that file, interrupted (SIGINT) after its trial's second checkpoint, so ``--resume``
  has a trial to continue from an old checkpoint.

Their pickles name the old module paths (``rllib_moeguide.algorithm.MoEGuide``,
``rllib_moeguide.tune_trial.MoEGuideTrial``, ``rllib_moeguide.envs.metrics...``); the
tests check that they still resolve.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

SWEEP = """\
# Made by ci/make_legacy_fixture.py: one tiny trial, interrupted after its second checkpoint.
name: legacy
stop_env_steps: 3000
seeds: [0]
checkpoint_every: 1
max_failures: 0
base:
  environment: {env: Swimmer-v5, env_config: {max_episode_steps: 100}}
  env_runners: {num_env_runners: 0}
  training: {num_steps_sampled_before_learning_starts: 100, train_batch_size_per_learner: 16,
             replay_buffer_config: {type: PrioritizedEpisodeReplayBuffer, capacity: 5000}}
  rl_module: {model_config: {fcnet_hiddens: [16, 16], fcnet_activation: relu, head_fcnet_hiddens: []}}
  reporting: {min_sample_timesteps_per_iteration: 100, min_time_s_per_iteration: 0}
  moe_guide: {method: moe_guide, demos: "shipped:Swimmer-v5", gap: 5, num_experts: 1, bottleneck: 3,
              similarity_epochs: 50, l_min: 0.01, l_max: 0.1, steepness: 20, decay: 0.999}
"""


def make_checkpoint(out: str) -> None:
    import ray

    from rllib_moeguide import MoEGuideConfig

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    config = (
        MoEGuideConfig()
        .environment("Swimmer-v5", env_config={"max_episode_steps": 100})
        .env_runners(num_env_runners=0)
        .training(
            num_steps_sampled_before_learning_starts=100,
            train_batch_size_per_learner=16,
            store_buffer_in_checkpoints=True,
            replay_buffer_config={"type": "PrioritizedEpisodeReplayBuffer", "capacity": 1000},
        )
        .rl_module(model_config={"fcnet_hiddens": [16, 16], "fcnet_activation": "relu", "head_fcnet_hiddens": []})
        .reporting(min_sample_timesteps_per_iteration=100, min_time_s_per_iteration=0)
        .debugging(seed=0)
        .moe_guide(
            method="moe_guide",
            demos="shipped:Swimmer-v5",
            gap=5,
            num_experts=1,
            bottleneck=3,
            similarity_epochs=50,
            l_min=0.01,
            l_max=0.1,
            steepness=20,
            decay=0.999,
        )
    )
    algo = config.build_algo()
    for _ in range(2):
        algo.train()
    algo.save_to_path(os.path.join(out, "checkpoint"))
    buffer = algo.local_replay_buffer
    facts = {
        "env_steps": buffer.env_steps,
        "beta": buffer.current_beta(),
        "num_r_sim_computed": buffer.num_r_sim_computed,
        "buffer_size": len(buffer),
        "class": f"{type(algo).__module__}.{type(algo).__qualname__}",
    }
    with open(os.path.join(out, "checkpoint.json"), "w") as handle:
        json.dump(facts, handle, indent=1)
    algo.stop()
    ray.shutdown()


def make_sweep(out: str) -> None:
    config = os.path.join(out, "sweep.yaml")
    with open(config, "w") as handle:
        handle.write(SWEEP)
    with tempfile.TemporaryDirectory() as tmp:
        proc = subprocess.Popen(
            [sys.executable, "-m", "rllib_moeguide.tune", "--config", config, "--output", tmp], cwd=ROOT
        )
        deadline = time.time() + 600
        while time.time() < deadline and proc.poll() is None:
            trials = (
                [d for d in os.listdir(os.path.join(tmp, "legacy"))]
                if os.path.isdir(os.path.join(tmp, "legacy"))
                else []
            )
            if any(os.path.isdir(os.path.join(tmp, "legacy", d, "checkpoint_000001")) for d in trials):
                break
            time.sleep(0.5)
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=300)
        shutil.copytree(
            os.path.join(tmp, "legacy"),
            os.path.join(out, "sweep"),
            ignore=shutil.ignore_patterns("events.out.*", "report"),
        )


def main() -> int:
    out = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "tests", "data", "legacy"))
    if os.path.exists(out):
        shutil.rmtree(out)
    os.makedirs(out)
    make_checkpoint(out)
    make_sweep(out)
    print(f"legacy artefacts in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
