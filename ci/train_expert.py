"""Train a SAC expert with this plugin (method "er", the paper's SAC) for a wall-clock budget, checkpointing as it goes.

    python ci/train_expert.py --env Hopper-v5 --minutes 55 --out experts/hopper [--seed 0] [--resume]

Prints progress and writes OUT/progress.csv (env steps, return) and OUT/checkpoint (the latest,
replay buffer included). Every --eval-every minutes the current policy plays --eval-episodes
deterministic episodes (OUT/eval.csv); the best so far is kept as an RLModule snapshot in OUT/best
(with OUT/best/snapshot.json: env steps, returns), since SAC's latest policy is often not its best. ``--resume``
continues from OUT/checkpoint for another --minutes (training
an expert can span sessions: the step count, buffer, temperature and schedule all carry over).
Ctrl-C, SIGINT or SIGTERM (``kill PID``, also for a job started in the background) stops after the current
iteration and still saves the checkpoint (a second signal stops at once, without saving).
Then: python -m rllib_moeguide.demos generate --env Hopper-v5 --source policy:OUT/best --episodes 4 --out ...
(or policy:OUT/checkpoint for the latest policy).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import signal
import sys
import time


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", required=True)
    parser.add_argument("--minutes", type=float, required=True, help="wall-clock training budget")
    parser.add_argument("--out", required=True, help="output directory")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--checkpoint-every", type=float, default=5.0, help="minutes between checkpoints")
    parser.add_argument(
        "--eval-every", type=float, default=5.0, help="minutes between deterministic evaluations (0: never)"
    )
    parser.add_argument("--eval-episodes", type=int, default=3, help="deterministic episodes per evaluation")
    parser.add_argument(
        "--resume", action="store_true", help="continue from OUT/checkpoint (appends to OUT/progress.csv)"
    )
    return parser


def main() -> int:
    parser = _parser()
    args = parser.parse_args()
    checkpoint = os.path.join(os.path.abspath(args.out), "checkpoint")
    if args.resume and not os.path.isdir(checkpoint):
        parser.error(f"--resume: no checkpoint at {checkpoint}")
    if args.eval_every < 0 or args.eval_episodes < 1:
        parser.error(
            f"--eval-every must be >= 0 (got {args.eval_every}) and --eval-episodes >= 1 (got {args.eval_episodes})"
        )
    if not args.resume and os.path.isdir(checkpoint):
        parser.error(f"--out {args.out}: {checkpoint} exists; pass --resume to continue it, or choose another --out")

    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    stop = _stop_on_signals()
    algo, earlier = _build_or_resume(parser, args, checkpoint)
    os.makedirs(args.out, exist_ok=True)
    start = time.time()
    _train(algo, args, checkpoint, earlier, stop)
    if stop:
        print("interrupted: saving", flush=True)
    algo.save_to_path(checkpoint)
    print(f"saved {checkpoint}", flush=True)
    if args.eval_every:
        _evaluate(algo, args, _env_steps(algo), earlier + (time.time() - start) / 60, _best_so_far(args.out))
    algo.stop()
    return 0


def _stop_on_signals() -> list:
    """Ctrl-C, SIGINT or SIGTERM: finish the current iteration, save, exit (a second signal stops at once, unsaved).
    Handled here for both, since a shell starts background jobs with SIGINT ignored. The list is non-empty once
    asked."""
    stop: list = []

    def request_stop(signum, frame):
        if stop:
            raise KeyboardInterrupt
        stop.append(signum)
        print(
            f"{signal.Signals(signum).name}: stopping after this iteration, then saving (again: stop now, unsaved)",
            flush=True,
        )

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    return stop


def _build_or_resume(parser, args, checkpoint: str):
    """The algorithm (restored with ``--resume``, its logs cut back to the checkpoint) and the minutes trained
    before."""
    from rllib_moeguide import MoEGuide, MoEGuideConfig

    if not args.resume:
        config = (
            MoEGuideConfig()
            .environment(args.env)
            .env_runners(num_env_runners=0)
            .training(num_steps_sampled_before_learning_starts=5000, store_buffer_in_checkpoints=True)
            .reporting(min_sample_timesteps_per_iteration=1000, metrics_num_episodes_for_smoothing=20)
            .debugging(seed=args.seed)
            .moe_guide(method="er")
        )
        return config.build_algo(), 0.0
    algo = MoEGuide.from_checkpoint(checkpoint)
    if algo.config.env != args.env:
        parser.error(f"--env {args.env}: the checkpoint at {checkpoint} trains {algo.config.env}")
    resumed_at = _env_steps(algo)
    # Rows past the checkpoint come from a run that ended without saving (killed): its policy is gone, so are they.
    rows = _truncate_log(os.path.join(args.out, "progress.csv"), resumed_at)
    _truncate_log(os.path.join(args.out, "eval.csv"), resumed_at)
    print(f"resumed {checkpoint} at {resumed_at} env steps", flush=True)
    return algo, float(rows[-1]["minutes"]) if rows else 0.0


def _train(algo, args, checkpoint: str, earlier: float, stop: list) -> None:
    """Train until ``--minutes`` pass or a stop is asked: progress rows, checkpoints and evaluations on schedule."""
    best = _best_so_far(args.out)
    start = last_save = last_eval = time.time()
    with open(os.path.join(args.out, "progress.csv"), "a" if args.resume else "w", newline="") as handle:
        writer = csv.writer(handle)
        if not args.resume:
            writer.writerow(["minutes", "env_steps", "episode_return_mean"])
        while not stop and time.time() - start < args.minutes * 60:
            result = algo.train()
            steps = result["env_runners"]["num_env_steps_sampled_lifetime"]
            ret = result["env_runners"].get("episode_return_mean", float("nan"))
            minutes = earlier + (time.time() - start) / 60
            writer.writerow([f"{minutes:.2f}", int(steps), f"{ret:.2f}"])
            handle.flush()
            print(f"{minutes:6.1f} min  {int(steps):7d} steps  return {ret:8.1f}", flush=True)
            if time.time() - last_save > args.checkpoint_every * 60:
                algo.save_to_path(checkpoint)
                last_save = time.time()
            if args.eval_every and time.time() - last_eval > args.eval_every * 60:
                best = _evaluate(algo, args, int(steps), minutes, best)
                last_eval = time.time()


def _env_steps(algo) -> int:
    """Env steps the algorithm has sampled (across restores)."""
    return int(algo.metrics.peek(("env_runners", "num_env_steps_sampled_lifetime"), default=0))


def _truncate_log(path: str, env_steps: int) -> list:
    """Drop the rows of a CSV log (``env_steps`` column) past ``env_steps``; return the rows kept."""
    if not os.path.exists(path):
        return []
    with open(path, newline="") as handle:
        reader = csv.DictReader(handle)
        fields, rows = reader.fieldnames, list(reader)
    kept = [row for row in rows if int(row["env_steps"]) <= env_steps]
    if len(kept) < len(rows):
        with open(path, "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=fields)
            writer.writeheader()
            writer.writerows(kept)
        print(f"{path}: dropped {len(rows) - len(kept)} row(s) past the checkpoint's {env_steps} env steps", flush=True)
    return kept


def _best_so_far(out: str) -> float:
    """The mean evaluation return of the snapshot in OUT/best (-inf if there is none)."""
    from rllib_moeguide.demos.policy import SNAPSHOT_INFO

    try:
        with open(os.path.join(out, "best", SNAPSHOT_INFO)) as handle:
            return float(json.load(handle)["eval_return_mean"])
    except (OSError, KeyError, TypeError, ValueError):
        return float("-inf")


def _evaluate(algo, args, steps: int, minutes: float, best: float) -> float:
    """Play deterministic episodes with the current policy; log them; snapshot the policy if it is the best yet."""
    import numpy as np

    from rllib_moeguide.demos.generate import rollout
    from rllib_moeguide.demos.policy import SNAPSHOT_INFO, ModulePolicy

    module = algo.get_module()  # the local EnvRunner's copy (inference-only), synced after every training step
    played = rollout(args.env, ModulePolicy(module), episodes=args.eval_episodes, seed=10_000 + steps)
    returns, lengths = played.returns, played.demos.episode_lengths
    mean, std, length = float(np.mean(returns)), float(np.std(returns)), float(np.mean(lengths))
    path = os.path.join(args.out, "eval.csv")
    fresh = not os.path.exists(path)
    with open(path, "a", newline="") as handle:
        writer = csv.writer(handle)
        if fresh:
            writer.writerow(["minutes", "env_steps", "eval_return_mean", "eval_return_std", "eval_length_mean"])
        writer.writerow([f"{minutes:.2f}", steps, f"{mean:.2f}", f"{std:.2f}", f"{length:.1f}"])
    note = ""
    if mean > best:
        snapshot = os.path.join(args.out, "best")
        module.save_to_path(snapshot)
        with open(os.path.join(snapshot, SNAPSHOT_INFO), "w") as handle:
            json.dump(
                {
                    "env": args.env,
                    "env_steps": steps,
                    "minutes": round(minutes, 2),
                    "eval_return_mean": round(mean, 2),
                    "eval_return_std": round(std, 2),
                    "eval_returns": [round(float(r), 2) for r in returns],
                    "eval_lengths": [int(n) for n in lengths],
                },
                handle,
                indent=2,
            )
        best, note = mean, f"  -> new best, saved {snapshot}"
    print(
        f"  eval ({args.eval_episodes} deterministic episodes): return {mean:.1f} +- {std:.1f}, "
        f"length {length:.0f}{note}",
        flush=True,
    )
    return best


if __name__ == "__main__":
    sys.exit(main())
