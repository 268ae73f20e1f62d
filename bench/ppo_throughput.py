"""Guidance's cost on PPO's env steps/s: plain PPO against PPO + MoE-GUIDE on Swimmer-v5 (goal: >= 0.95x).

    python bench/ppo_throughput.py [--rounds 4] [--iterations 5] [--no-write] [--note TEXT]

Settings as tune_configs/ppo.yaml (2048-step batches, 10 epochs of 64-sample minibatches, 2 x 64 tanh nets,
lr 3e-4, one env, no remote workers, one torch thread as in a sweep's trial). Rows:

* ``PPO``: ``MoEGuidePPOConfig`` with method ``er`` (RLlib's PPO, no model);
* ``PPO + MoE-GUIDE, R_sim = 0``: method ``moe_guide`` on the shipped Swimmer demonstration with thresholds
  below any state's loss, no pretraining and no novelty decay: every transition is scored, beta applied, the
  bonus column attached and added before GAE -- all of guidance's work -- but the bonus is 0, so the run follows
  plain PPO's trajectory exactly and the difference is the cost alone;
* ``PPO + MoE-GUIDE``: the default recipe (auto thresholds, novelty ``recent``, pretraining for a tenth of a
  300k-step plan), whose trajectory differs (behaviour, not only cost).

Each measurement is a fresh process (build, one warm-up iteration, ``--iterations`` timed ones); rounds interleave
the rows (order reversed every other round); ratios are medians of per-round ratios. Run it on an idle box.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from results import add_note_option, run_child, write_section  # noqa: E402

ENV = "Swimmer-v5"
BATCH = 2048
GOAL = 0.95
PLAIN, ZERO, GUIDED = "PPO", "PPO + MoE-GUIDE, R_sim = 0", "PPO + MoE-GUIDE"
ROWS = (PLAIN, ZERO, GUIDED)
MOE = dict(demos="shipped:Swimmer-v5", gap=5, num_demos=1, num_experts=1, bottleneck=3, planned_env_steps=300_000)


def config_for(name: str):
    from rllib_moeguide import MoEGuidePPOConfig

    config = (
        MoEGuidePPOConfig()
        .environment(ENV)
        .env_runners(num_env_runners=0)
        .training(
            train_batch_size_per_learner=BATCH,
            minibatch_size=64,
            num_epochs=10,
            lr=3e-4,
            gamma=0.99,
            lambda_=0.95,
            clip_param=0.2,
            entropy_coeff=0.0,
        )
        .rl_module(model_config={"fcnet_hiddens": [64, 64], "fcnet_activation": "tanh"})
        .reporting(min_sample_timesteps_per_iteration=BATCH, min_time_s_per_iteration=0)
        .debugging(seed=0)
    )
    if name == PLAIN:
        return config.moe_guide(method="er")
    if name == ZERO:
        return config.moe_guide(method="moe_guide", l_min=1e-9, l_max=2e-9, novelty=None, pretrain_steps=0, **MOE)
    return config.moe_guide(method="moe_guide", **MOE)


def measure(name: str, iterations: int) -> dict:
    import ray
    import torch

    torch.set_num_threads(1)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    algo = config_for(name).build_algo()
    algo.train()  # warm-up
    start = time.perf_counter()
    for _ in range(iterations):
        result = algo.train()
    elapsed = time.perf_counter() - start
    # The return of the last episodes: equal for PPO and "R_sim = 0" when their trajectories are the same.
    return {
        "steps_per_s": iterations * BATCH / elapsed,
        "episodes": round(float(result["env_runners"]["episode_return_mean"]), 6),
        "r_sim_computed": int(result["moe_guide"]["num_r_sim_computed_lifetime"]),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=4, help="timed rounds per row (interleaved)")
    parser.add_argument(
        "--iterations", type=int, default=5, help=f"timed PPO iterations ({BATCH} env steps each) per row per round"
    )
    add_note_option(parser)
    parser.add_argument("--no-write", action="store_true", help="print only")
    parser.add_argument("--row", choices=ROWS, help=argparse.SUPPRESS)  # child mode
    args = parser.parse_args()
    if args.row:
        print(json.dumps(measure(args.row, args.iterations)))
        return 0
    if args.rounds < 1 or args.iterations < 1:
        parser.error(f"--rounds {args.rounds} / --iterations {args.iterations}: both must be >= 1")
    rates: dict[str, list[float]] = {name: [] for name in ROWS}
    counts: dict[str, set] = {name: set() for name in ROWS}
    for round_ in range(args.rounds):
        for name in ROWS if round_ % 2 == 0 else tuple(reversed(ROWS)):
            result = run_child(
                __file__, ["--row", name, "--iterations", args.iterations], f"ppo_throughput: row {name!r}"
            )
            rates[name].append(result["steps_per_s"])
            counts[name].add((result["episodes"], result["r_sim_computed"]))
            print(
                f"round {round_ + 1}/{args.rounds}  {name:<28} {rates[name][-1]:7.1f} env steps/s  (last "
                "return mean, R_sim computed: "
                f"{result['episodes']}, {result['r_sim_computed']})",
                flush=True,
            )

    def ratio(a: str, b: str) -> float:
        return statistics.median(x / y for x, y in zip(rates[a], rates[b]))

    cost = ratio(ZERO, PLAIN)
    same_path = {episodes for episodes, _ in counts[ZERO]} == {episodes for episodes, _ in counts[PLAIN]}
    verdict = (
        f"PPO + MoE-GUIDE (R_sim = 0, plain PPO's trajectory{'' if same_path else ' -- NOT the same returns'}) / PPO = "
        f"{cost:.3f} -- goal >= {GOAL} {'met' if cost >= GOAL else 'NOT met'}; the default recipe / PPO = "
        f"{ratio(GUIDED, PLAIN):.3f}"
    )
    print(verdict)
    body = [
        f"{ENV}, PPO as tune_configs/ppo.yaml ({BATCH}-step batches, 10 epochs of 64, 2 x 64 tanh nets, one "
        "torch thread); "
        f"{args.rounds} interleaved rounds, each row a fresh process timing {args.iterations} iterations after "
        "a warm-up one.",
        "",
        f"**{verdict}.**",
        "",
        "| row | median env steps/s | vs PPO (median per round) | per round | (last return mean, R_sim "
        "computed) at the end |",
        "|---|---:|---:|---|---|",
        *[
            f"| {name} | {statistics.median(rates[name]):.1f} | {ratio(name, PLAIN):.3f} | "
            f"{', '.join(f'{r:.1f}' for r in rates[name])} | "
            f"{sorted(counts[name])} |"
            for name in ROWS
        ],
    ]
    if not args.no_write:
        write_section("PPO: guidance's cost", "\n".join(body), notes=args.note)
    return 0


if __name__ == "__main__":
    sys.exit(main())
