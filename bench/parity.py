"""Learning parity: the fast path reaches what stock RLlib SAC reaches, at the same env-step budget.

    python bench/parity.py [--env Pendulum-v1] [--steps 4000] [--seeds 0 1 2] [--paths stock fast] [--no-write]
    python bench/parity.py --env Hopper-v5 --steps 20000 --paths fast compiled   # fast_path(compile=True) vs eager
    python bench/parity.py --env Hopper-v5 --steps 20000 --paths fast-rllib fast # the lean runner +
      one-batch update
    python bench/parity.py --env Hopper-v5 --steps 20000 --paths fast-blas fast-onednn  # the learner's GEMMs by
      torch's BLAS vs oneDNN (fast_path(gemm=...))
    python bench/parity.py --env Hopper-v5 --steps 20000 --paths fast fast-jax   # the torch update vs the JAX one
      (fast_path(update="jax"), issue 61)

Same hyperparameters for both (the paper's SAC: batch 256, 2 x 256 ReLU, lr 3e-4, tau 0.005, gamma 0.99, automatic
entropy, prioritized replay, one update per env step), no intrinsic reward (``method="er"``), one env. "stock" is
``SACConfig`` (episode replay, learner connector, stock learner); "fast" is ``MoEGuideConfig`` on its default fast
path; "compiled" the same with ``fast_path(compile=True)``; "fast-rllib" the fast path as it was before the lean
EnvRunner (RLlib's own ``SingleAgentEnvRunner``, ``fast_path(env_runner="rllib")``, and the learner's update through
RLlib's ``Learner.update``, ``one_batch_update = False``); "fast-blas" and "fast-onednn" the fast path with
``fast_path(gemm="blas")`` (torch's MKL) and ``fast_path(gemm="onednn")`` ("fast" is ``gemm="auto"``: oneDNN on a
non-Intel CPU with AVX-512); "fast-jax" the fast path with ``fast_path(update="jax")`` (the SAC update as one XLA
program, its random draws from JAX's generator). Each run is a fresh process with one torch thread; two
run at once, the stock runs first. The learning curve (return of the last 5 episodes every 500 env steps) goes to
``bench/parity_<env>.csv`` (``parity_<env>_<paths>.csv`` for other pairs); the table (final return per seed, mean +-
std) to ``bench/RESULTS.md``. The fast and compiled paths' figures are exact (each iteration's finished episodes,
recorded by the algorithm); the stock path has only RLlib's ``episode_return_mean``, the mean over the episodes that
finished in the iteration (at most 5). Parity: the two means within seed noise (|difference| <= the larger std, or
<= 10 % of the return range seen).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import statistics
import sys
from concurrent.futures import ThreadPoolExecutor

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from results import add_note_option, run_child, write_section  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
PATHS = ("stock", "fast", "compiled", "fast-rllib", "fast-blas", "fast-onednn", "fast-jax")
LAST = 5  # episodes in the final figure and in each curve point


def run_one(path: str, env: str, steps: int, seed: int) -> list[tuple[int, float]]:
    """Train one seed in this process; return [(env steps, mean return of the last 5 episodes)]."""
    import ray
    import torch
    from ray.rllib.algorithms.sac import SACConfig
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    from rllib_moeguide import MoEGuideConfig
    from rllib_moeguide.rllib.fast.catalog import PaperSACCatalog
    from rllib_moeguide.rllib.sac import PAPER_MODEL_CONFIG, PAPER_SAC_TRAINING

    torch.set_num_threads(1)  # two runs share the two cores
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    config = (
        SACConfig()
        if path == "stock"
        else MoEGuideConfig().moe_guide(method="er").fast_path(compile=path == "compiled")
    )
    if path == "fast-rllib":
        config = config.fast_path(env_runner="rllib")
    if path in ("fast-blas", "fast-onednn"):
        config = config.fast_path(gemm=path.removeprefix("fast-"))
    if path == "fast-jax":
        config = config.fast_path(update="jax")
    config = (
        config.environment(env)
        .env_runners(num_env_runners=0)
        .training(**PAPER_SAC_TRAINING)
        .reporting(
            min_sample_timesteps_per_iteration=500, min_time_s_per_iteration=0, metrics_num_episodes_for_smoothing=5
        )
        .debugging(seed=seed)
    )
    if path == "stock":
        config = config.rl_module(
            rl_module_spec=RLModuleSpec(catalog_class=PaperSACCatalog),
            model_config=PAPER_MODEL_CONFIG,
        )
    algo = config.build_algo()
    if path == "fast-rllib":
        algo.learner_group._learner.one_batch_update = False  # RLlib's Learner.update, as before the one-batch update
    curve, returns = [], []
    while not curve or curve[-1][0] < steps:
        result = algo.train()
        records = (result.get("moe_guide") or {}).get("episodes")
        if records is not None:  # exact: the mean of the last LAST finished episodes
            returns.extend(float(r["return"]) for r in records)
            value = statistics.mean(returns[-LAST:]) if returns else float("nan")
        else:  # stock RLlib: the iteration's own mean
            value = float(result["env_runners"].get("episode_return_mean", float("nan")))
        curve.append((int(result["env_runners"]["num_env_steps_sampled_lifetime"]), value))
        print(f"{path} seed {seed}: {curve[-1][0]} steps, return {curve[-1][1]:.1f}", file=sys.stderr, flush=True)
    algo.stop()
    return curve


def _report(args, paths: tuple[str, str], runs: list, csv_path: str) -> list[str]:
    """The section's lines: the parity verdict (pre-set rule) and the final return per seed of each path."""
    ref, new = paths
    final = {path: [curve[-1][1] for p, _, curve in runs if p == path] for path in paths}
    mean = {p: statistics.mean(v) for p, v in final.items()}
    std = {p: statistics.stdev(v) if len(v) > 1 else 0.0 for p, v in final.items()}
    seen = [r for _, _, curve in runs for _, r in curve if r == r]
    span = max(seen) - min(seen)
    diff = abs(mean[new] - mean[ref])
    ok = diff <= max(std.values()) or diff <= 0.1 * span
    print(
        f"final return: {ref} {mean[ref]:.1f} +- {std[ref]:.1f}, {new} {mean[new]:.1f} +- {std[new]:.1f}; "
        f"parity {'yes' if ok else 'NO'}"
    )
    window = (
        f"Final = mean return of each run's last {LAST} episodes"
        if "stock" not in paths
        else "Final = the last iteration's mean return (stock: RLlib's `episode_return_mean`, the episodes "
        "that finished "
        f"in that iteration, at most {LAST}; fast/compiled: the mean of the last {LAST} episodes)"
    )
    body = [
        f"{args.env}, {args.steps} env steps per run, seeds {args.seeds}, the paper's SAC for both, method er "
        "(no intrinsic reward). "
        f"{window}. Curves: `bench/{os.path.basename(csv_path)}`.",
        "",
        f"**|{new} - {ref}| = {diff:.1f}; parity (within the larger std {max(std.values()):.1f}, or 10 % of "
        f"the range {span:.0f}): "
        f"{'yes' if ok else 'NO'}.**",
        "",
        "| path | final return per seed | mean +- std |",
        "|---|---|---:|",
        *[f"| {p} | {', '.join(f'{v:.1f}' for v in final[p])} | {mean[p]:.1f} +- {std[p]:.1f} |" for p in paths],
    ]
    return body


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="Pendulum-v1")
    parser.add_argument("--steps", type=int, default=4000, help="env steps per run")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument(
        "--paths",
        nargs=2,
        choices=PATHS,
        default=["stock", "fast"],
        metavar="PATH",
        help=f"the two paths compared, the reference first (of {', '.join(PATHS)}; default: stock fast)",
    )
    parser.add_argument("--no-write", action="store_true", help="print only")
    add_note_option(parser)
    parser.add_argument("--child", nargs=2, metavar=("PATH", "SEED"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(run_one(args.child[0], args.env, args.steps, int(args.child[1]))))
        return 0

    def child(job):
        path, seed = job
        curve = run_child(
            __file__,
            ["--env", args.env, "--steps", args.steps, "--child", path, seed],
            f"parity: {path} seed {seed}",
            progress=f"{path} seed {seed}:",
        )
        print(f"done: {path} seed {seed}", flush=True)
        return path, seed, curve

    paths = tuple(args.paths)
    if paths[0] == paths[1]:
        parser.error(f"--paths: two different paths, got {paths[0]!r} twice")
    ref, new = paths
    jobs = [(path, seed) for path in paths for seed in args.seeds]  # the slow stock runs first: shortest total
    with ThreadPoolExecutor(max_workers=2) as pool:
        runs = list(pool.map(child, jobs))

    csv_path = os.path.join(
        HERE, f"parity_{args.env}.csv" if paths == ("stock", "fast") else f"parity_{args.env}_{ref}_{new}.csv"
    )
    with open(csv_path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["path", "seed", "env_steps", "episode_return_mean"])
        for path, seed, curve in runs:
            writer.writerows([path, seed, s, r] for s, r in curve)
    body = _report(args, paths, runs, csv_path)
    if not args.no_write:
        write_section(
            f"parity ({args.env})" if paths == ("stock", "fast") else f"parity ({args.env}, {ref} vs {new})",
            "\n".join(body),
            notes=args.note,
        )
        print("written to", csv_path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
