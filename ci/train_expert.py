"""Train a SAC expert with this plugin (method "er", the paper's SAC) for a wall-clock budget, checkpointing as it goes.

    python ci/train_expert.py --env Hopper-v5 --minutes 55 --out experts/hopper [--seed 0] [--resume]

Prints progress and writes OUT/progress.csv (env steps, return) and OUT/checkpoint (the latest,
replay buffer included). ``--resume`` continues from OUT/checkpoint for another --minutes (training
an expert can span sessions: the step count, buffer, temperature and schedule all carry over).
Ctrl-C (SIGINT) stops early and still saves the checkpoint.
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
    parser.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint (appends to OUT/progress.csv)")
    args = parser.parse_args()
    checkpoint = os.path.join(os.path.abspath(args.out), "checkpoint")
    if args.resume and not os.path.isdir(checkpoint):
        parser.error(f"--resume: no checkpoint at {checkpoint}")
    if not args.resume and os.path.isdir(checkpoint):
        parser.error(f"--out {args.out}: {checkpoint} exists; pass --resume to continue it, or choose another --out")

    import ray

    from rllib_moeguide import MoEGuide, MoEGuideConfig

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    progress = os.path.join(args.out, "progress.csv")
    earlier = 0.0  # minutes trained in earlier runs (resume)
    if args.resume:
        algo = MoEGuide.from_checkpoint(checkpoint)
        if algo.config.env != args.env:
            parser.error(f"--env {args.env}: the checkpoint at {checkpoint} trains {algo.config.env}")
        with open(progress) as handle:
            rows = list(csv.DictReader(handle))
        earlier = float(rows[-1]["minutes"]) if rows else 0.0
        print(f"resumed {checkpoint} at {int(algo.metrics.peek(('env_runners', 'num_env_steps_sampled_lifetime'), default=0))} env steps", flush=True)
    else:
        config = (
            MoEGuideConfig()
            .environment(args.env)
            .env_runners(num_env_runners=0)
            .training(num_steps_sampled_before_learning_starts=5000, store_buffer_in_checkpoints=True)
            .reporting(min_sample_timesteps_per_iteration=1000, metrics_num_episodes_for_smoothing=20)
            .debugging(seed=args.seed)
            .moe_guide(method="er")
        )
        algo = config.build_algo()
    os.makedirs(args.out, exist_ok=True)
    start = last_save = time.time()
    with open(progress, "a" if args.resume else "w", newline="") as handle:
        writer = csv.writer(handle)
        if not args.resume:
            writer.writerow(["minutes", "env_steps", "episode_return_mean"])
        while time.time() - start < args.minutes * 60:
            try:
                result = algo.train()
            except KeyboardInterrupt:  # Ctrl-C / SIGINT: save as is (the interrupted iteration is not in progress.csv)
                print("interrupted: saving", flush=True)
                break
            steps = result["env_runners"]["num_env_steps_sampled_lifetime"]
            ret = result["env_runners"].get("episode_return_mean", float("nan"))
            minutes = earlier + (time.time() - start) / 60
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
