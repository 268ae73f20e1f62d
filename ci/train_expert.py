"""Train a SAC expert with this plugin (method "er", the paper's SAC) for a wall-clock budget, checkpointing as it goes.

    python ci/train_expert.py --env Hopper-v5 --minutes 55 --out experts/hopper [--seed 0]

Prints progress and writes OUT/progress.csv (env steps, return) and OUT/checkpoint (the latest).
Then: python -m rllib_moeguide.demos generate --env Hopper-v5 --source policy:OUT/checkpoint --episodes 4 --out ...
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import time


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", required=True)
    parser.add_argument("--minutes", type=float, required=True, help="wall-clock training budget")
    parser.add_argument("--out", required=True, help="output directory")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--checkpoint-every", type=float, default=5.0, help="minutes between checkpoints")
    args = parser.parse_args()

    import ray

    from rllib_moeguide import MoEGuideConfig

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    config = (
        MoEGuideConfig()
        .environment(args.env)
        .env_runners(num_env_runners=0)
        .training(num_steps_sampled_before_learning_starts=5000)
        .reporting(min_sample_timesteps_per_iteration=1000, metrics_num_episodes_for_smoothing=20)
        .debugging(seed=args.seed)
        .moe_guide(method="er")
    )
    algo = config.build_algo()
    os.makedirs(args.out, exist_ok=True)
    checkpoint = os.path.join(os.path.abspath(args.out), "checkpoint")
    start = last_save = time.time()
    with open(os.path.join(args.out, "progress.csv"), "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["minutes", "env_steps", "episode_return_mean"])
        while time.time() - start < args.minutes * 60:
            result = algo.train()
            steps = result["env_runners"]["num_env_steps_sampled_lifetime"]
            ret = result["env_runners"].get("episode_return_mean", float("nan"))
            minutes = (time.time() - start) / 60
            writer.writerow([f"{minutes:.2f}", int(steps), f"{ret:.2f}"])
            handle.flush()
            print(f"{minutes:6.1f} min  {int(steps):7d} steps  return {ret:8.1f}", flush=True)
            if time.time() - last_save > args.checkpoint_every * 60:
                algo.save_to_path(checkpoint)
                last_save = time.time()
    algo.save_to_path(checkpoint)
    print(f"saved {checkpoint}")
    algo.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
