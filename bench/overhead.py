"""MoE-GUIDE's cost inside RLlib: env steps/s of MoE-GUIDE SAC vs plain RLlib SAC, same config.

    python bench/overhead.py [--rounds 4] [--steps 200] [--no-write]

Hopper-v5, the paper's SAC (batch 256, 2 x 256 ReLU, classic critic for both), one
update per env step, no remote env runners, both on RLlib's own training loop (episode
replay, stock learner; the fast path is measured by bench/throughput.py). Both algorithms are built once and trained
alternately in ABBA order (plain, guided, guided, plain, ...) so that drift of this
shared machine hits both alike; the first iteration of each (warm-up, learning start) is not timed.
Goal (RLlib issue): guided / plain >= 0.97. Writes its section of bench/RESULTS.md.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from results import write_section  # noqa: E402

GOAL = 0.97


def hopper_states(path: str, steps: int = 2000, seed: int = 0) -> None:
    """States of a seeded random policy on Hopper (content is irrelevant to throughput)."""
    import gymnasium as gym

    from rllib_moeguide.demos import Demonstrations

    env = gym.make("Hopper-v5")
    rng = np.random.default_rng(seed)
    episodes, states = [], []
    obs, _ = env.reset(seed=seed)
    for _ in range(steps):
        states.append(obs)
        obs, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, size=3).astype(np.float32))
        if terminated or truncated:
            episodes.append(np.array(states, np.float32))
            states = []
            obs, _ = env.reset()
    if states:
        episodes.append(np.array(states, np.float32))
    Demonstrations.from_episodes(episodes).save(path)


def configs(demos: str, steps: int):
    from ray.rllib.algorithms.sac import SACConfig
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    from rllib_moeguide import MoEGuideConfig
    from rllib_moeguide.rllib.fast.catalog import PaperSACCatalog
    from rllib_moeguide.rllib.sac import PAPER_MODEL_CONFIG, PAPER_SAC_TRAINING

    def common(config):
        return (
            config.environment("Hopper-v5")
            .env_runners(num_env_runners=0)
            .training(**PAPER_SAC_TRAINING, num_steps_sampled_before_learning_starts=256)
            .reporting(min_sample_timesteps_per_iteration=steps, min_time_s_per_iteration=0)
            .debugging(seed=0)
        )

    plain = common(SACConfig()).rl_module(
        rl_module_spec=RLModuleSpec(catalog_class=PaperSACCatalog), model_config=PAPER_MODEL_CONFIG
    )
    guided = (
        common(MoEGuideConfig())
        .moe_guide(
            method="moe_guide",
            demos=demos,
            gap=5,
            num_experts=2,
            bottleneck=4,
            l_min=0.03,
            l_max=0.05,
            steepness=100,
            scale=2,
            beta0=1.0,
            decay=0.999999,
        )
        .fast_path(replay="episode", learner="rllib")
    )  # RLlib's own loop, as plain SAC (bench/throughput.py: the fast path)
    return {"plain RLlib SAC": plain, "MoE-GUIDE SAC": guided}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=4, help="timed iterations per algorithm (alternating)")
    parser.add_argument("--steps", type=int, default=200, help="env steps per iteration")
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args()

    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    demos = os.path.join(tempfile.mkdtemp(), "hopper_random.npz")
    hopper_states(demos)
    algos = {name: config.build_algo() for name, config in configs(demos, args.steps).items()}
    rates: dict[str, list[float]] = {name: [] for name in algos}
    for algo in algos.values():  # warm-up: fills past learning start
        algo.train()
    for round_ in range(args.rounds):
        # ABBA order: speed drifts within a round too, so neither always goes first.
        order = list(algos.items()) if round_ % 2 == 0 else list(reversed(algos.items()))
        for name, algo in order:
            before = algo.metrics.peek(("env_runners", "num_env_steps_sampled_lifetime"))
            start = time.perf_counter()
            algo.train()
            seconds = time.perf_counter() - start
            steps = algo.metrics.peek(("env_runners", "num_env_steps_sampled_lifetime")) - before
            rates[name].append(steps / seconds)
            print(
                f"round {round_ + 1}/{args.rounds}  {name:<16} {steps:.0f} steps in {seconds:5.1f} s = "
                f"{steps / seconds:6.2f} steps/s",
                flush=True,
            )
    for algo in algos.values():
        algo.stop()
    ray.shutdown()

    medians = {name: statistics.median(r) for name, r in rates.items()}
    ratio = medians["MoE-GUIDE SAC"] / medians["plain RLlib SAC"]
    print(
        "median steps/s: "
        + ", ".join(f"{n} {v:.2f}" for n, v in medians.items())
        + f"; ratio {ratio:.3f} (goal >= {GOAL})"
    )
    body = [
        f"Hopper-v5, batch 256, 2 x 256 ReLU (classic critic in both), one update per env step, "
        f"{args.rounds} iterations each in ABBA order, {args.steps} env steps per iteration, after one warm-up "
        "iteration.",
        "",
        f"**MoE-GUIDE / plain = {ratio:.3f} — goal >= {GOAL} {'met' if ratio >= GOAL else 'NOT met'}.**",
        "",
        "| algorithm | median env steps/s | per round |",
        "|---|---:|---|",
        *[f"| {name} | {medians[name]:.2f} | {', '.join(f'{r:.2f}' for r in rates[name])} |" for name in rates],
    ]
    if not args.no_write:
        write_section("overhead", "\n".join(body))
    return 0


if __name__ == "__main__":
    sys.exit(main())
