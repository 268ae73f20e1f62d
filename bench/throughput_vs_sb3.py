"""Env steps/s of SAC on Hopper-v5 side by side: a bare torch loop, Stable-Baselines3, this package's fast path.

    pip install "stable-baselines3>=2.4"      # bench-only (pip install -e .[bench])
    python bench/throughput_vs_sb3.py [--rounds 4] [--steps 1000] [--no-write] [--note TEXT]
    python bench/throughput_vs_sb3.py --ab [--rounds 8] [--steps 300]   # lean EnvRunner / one-batch update A/B, one process
    python bench/throughput_vs_sb3.py --threads 1      # every row with one torch thread (default: torch's, 2 here)

The same settings everywhere (as in bench/throughput.py): Hopper-v5, one env, batch 256,
2 x 256 ReLU actor and twin critics, Adam lr 3e-4, tau 0.005, gamma 0.99, automatic
entropy, one gradient update per env step, learning from step 256, CPU, torch's default
threads (``--threads N``: every row with N intra-op threads, checked after the timed steps). Rows:

* ``bare torch SAC``: bench/throughput.py's CleanRL-style loop (numpy ring buffer, uniform);
* ``SB3 SAC``: ``stable_baselines3.SAC("MlpPolicy", ..., net_arch=[256, 256], buffer_size=100_000,
  train_freq=1, gradient_steps=1, learning_starts=256)`` (uniform replay; SB3's defaults otherwise);
* ``fast path, uniform``: ``MoEGuideConfig`` (method ``er``: plain SAC) with uniform replay, like
  the two above -- the like-for-like row;
* ``fast path, prioritized``: the same with RLlib's default prioritized replay;
* ``fast path, uniform, RLlib EnvRunner``: ``fast_path(env_runner="rllib")`` (RLlib's own
  ``SingleAgentEnvRunner`` in place of the lean one): what the lean runner gives.

Each measurement is a fresh process (build, warm-up past learning start, timed steps); rounds
interleave the rows (order reversed every other round) so drift of this shared box hits all
alike; ratios are medians of per-round ratios. Run it on an idle box. Goals (issue 31): fast
path >= 0.95 x the bare loop and >= 1.2 x SB3, like for like (uniform replay).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from results import run_child, write_section  # noqa: E402
from throughput import ENV, LEARNING_STARTS, BareSAC, RLlibRunner, rllib_configs, round_parser  # noqa: E402

GOAL_BARE, GOAL_SB3 = 0.95, 1.2
BARE, SB3 = "bare torch SAC", "SB3 SAC"
UNIFORM, PRIORITIZED, RLLIB_RUNNER = "fast path, uniform", "fast path, prioritized", "fast path, uniform, RLlib EnvRunner"
ROWS = (BARE, SB3, UNIFORM, PRIORITIZED, RLLIB_RUNNER)


class SB3Runner:
    """Stable-Baselines3's SAC with the shared settings, trained ``steps`` env steps per call (one continuing run)."""

    def __init__(self, seed: int = 0) -> None:
        try:
            import gymnasium as gym
            from stable_baselines3 import SAC
        except ImportError as err:
            raise SystemExit(f"bench/throughput_vs_sb3.py needs Stable-Baselines3 ({err}): pip install 'stable-baselines3>=2.4'") from err
        self.model = SAC("MlpPolicy", gym.make(ENV), learning_rate=3e-4, buffer_size=100_000, learning_starts=LEARNING_STARTS,
                         batch_size=256, tau=0.005, gamma=0.99, train_freq=1, gradient_steps=1, ent_coef="auto",
                         policy_kwargs=dict(net_arch=[256, 256]), device="cpu", seed=seed, verbose=0)
        self.started = False

    def run(self, steps: int) -> None:
        self.model.learn(total_timesteps=steps, reset_num_timesteps=not self.started, progress_bar=False)
        self.started = True


def make_runner(name: str):
    if name == BARE:
        return BareSAC()
    if name == SB3:
        return SB3Runner()
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    configs = rllib_configs()
    config = configs["fast path, er"] if name == PRIORITIZED else configs["fast path, er, uniform replay"]
    if name == RLLIB_RUNNER:
        config.fast_path(env_runner="rllib")
    runner = RLlibRunner(config)
    expected = "SingleAgentEnvRunner" if name == RLLIB_RUNNER else "LeanSingleAgentEnvRunner"
    actual = type(runner.algo.env_runner_group.local_env_runner).__name__
    if actual != expected:
        raise RuntimeError(f"{name}: the EnvRunner is {actual}, expected {expected}")
    return runner


def checked_threads(name: str, threads: int | None) -> int:
    """torch's intra-op threads now; with ``--threads``, an error if a library reset them (the row would not be what it says)."""
    import torch

    if threads and torch.get_num_threads() != threads:
        raise RuntimeError(f"{name}: --threads {threads} asked, torch ran with {torch.get_num_threads()}")
    return torch.get_num_threads()


def measure(name: str, steps: int, threads: int | None = None) -> dict:
    import torch

    if threads:
        torch.set_num_threads(threads)
    runner = make_runner(name)
    runner.run(LEARNING_STARTS + 100)  # warm-up: past learning start, first updates
    start = time.perf_counter()
    runner.run(steps)
    elapsed = time.perf_counter() - start
    return {"steps_per_s": steps / elapsed, "threads": checked_threads(name, threads)}


AB_VARIANTS = (("lean", True), ("rllib", True), ("lean", False), ("rllib", False))


def ab_label(runner: str, one_batch: bool) -> str:
    return f"{runner} EnvRunner, {'one-batch' if one_batch else 'RLlib'} update"


def in_process_ab(args) -> int:
    """``--ab``: the lean EnvRunner and the one-batch update against RLlib's, switched inside one algorithm.

    One fast-path algorithm (uniform replay) trains throughout; every ``--steps`` env steps
    its local EnvRunner's class (``LeanSingleAgentEnvRunner`` <-> RLlib's ``SingleAgentEnvRunner``:
    the lean class only adds methods and buffers, flushed before a switch) and its learner's
    ``one_batch_update`` switch change, over the four combinations, order reversed every other
    round -- the trajectory and the box's drift are shared, so small differences show.
    """
    import ray
    from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner

    from rllib_moeguide.rllib.fast.env_runner import LeanSingleAgentEnvRunner

    import torch

    if args.threads:
        torch.set_num_threads(args.threads)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    runner = RLlibRunner(rllib_configs()["fast path, er, uniform replay"])
    runner.run(LEARNING_STARTS + 100)
    env_runner = runner.algo.env_runner_group.local_env_runner
    learner = runner.algo.learner_group._learner
    if type(env_runner) is not LeanSingleAgentEnvRunner:
        raise RuntimeError(f"--ab: the fast path built a {type(env_runner).__name__}")
    rates = {variant: [] for variant in AB_VARIANTS}
    for round_ in range(args.rounds):
        for variant in (AB_VARIANTS if round_ % 2 == 0 else tuple(reversed(AB_VARIANTS))):
            kind, one_batch = variant
            if isinstance(env_runner, LeanSingleAgentEnvRunner):
                env_runner.flush_metrics()
            env_runner.__class__ = LeanSingleAgentEnvRunner if kind == "lean" else SingleAgentEnvRunner
            learner.one_batch_update = one_batch
            start = time.perf_counter()
            runner.run(args.steps)
            rates[variant].append(args.steps / (time.perf_counter() - start))
            print(f"round {round_ + 1}/{args.rounds}  {ab_label(*variant):<36} {rates[variant][-1]:6.1f} env steps/s", flush=True)
    env_runner.__class__ = LeanSingleAgentEnvRunner
    checked_threads("--ab", args.threads)
    base = ("rllib", False)

    def vs_base(variant):
        return statistics.median(a / b for a, b in zip(rates[variant], rates[base]))

    verdict = (f"lean EnvRunner + one-batch update / RLlib's EnvRunner + update = {vs_base(('lean', True)):.3f} env steps/s "
               f"(median of {args.rounds} per-round ratios); the EnvRunner alone {vs_base(('lean', False)):.3f}, "
               f"the update alone {vs_base(('rllib', True)):.3f}")
    print(verdict)
    body = [
        f"{ENV}, the fast path (er, uniform replay, eager) as in the throughput rows; one algorithm whose local EnvRunner class "
        f"and learner update switch every {args.steps} env steps over the four combinations, {args.rounds} rounds (order "
        "reversed every other round): all share the trajectory and the box's drift.",
        "",
        f"**{verdict}.**",
        "",
        "| variant | median env steps/s | vs RLlib's both (median per round) | per round |",
        "|---|---:|---:|---|",
        *[f"| {ab_label(*v)} | {statistics.median(rates[v]):.1f} | {vs_base(v):.3f} | {', '.join(f'{r:.1f}' for r in rates[v])} |"
          for v in AB_VARIANTS],
    ]
    if not args.no_write:
        write_section("throughput: lean EnvRunner and one-batch update, in one process", "\n".join(body),
                      notes=args.note, threads=args.threads)
        print("written to bench/RESULTS.md")
    return 0


def threads_text(threads: dict[str, set[int]]) -> str:
    """"N torch thread(s) in every row" when all rows ran alike, else each row's counts."""
    seen = set().union(*threads.values())
    if len(seen) == 1:
        return f"{seen.pop()} torch thread(s) in every row"
    return "torch threads per row: " + ", ".join(f"{name} {'/'.join(map(str, sorted(n)))}" for name, n in threads.items())


def main() -> int:
    parser = round_parser(__doc__.split("\n\n")[0], rounds=4, steps=1000)
    parser.add_argument("--threads", type=int, help="torch intra-op threads in every row (default: torch's own)")
    parser.add_argument("--ab", action="store_true",
                        help="the lean EnvRunner and one-batch update vs RLlib's, switched inside one process (own section)")
    parser.add_argument("--row", choices=ROWS, help=argparse.SUPPRESS)  # child mode: one measurement
    args = parser.parse_args()
    if args.rounds < 1 or args.steps < 1:
        parser.error(f"--rounds {args.rounds} / --steps {args.steps}: both must be >= 1")
    if args.threads is not None and args.threads < 1:
        parser.error(f"--threads {args.threads}: must be >= 1")
    if args.ab:
        return in_process_ab(args)
    if args.row:
        print(json.dumps(measure(args.row, args.steps, args.threads)))
        return 0
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        parser.error("Stable-Baselines3 is not installed: pip install 'stable-baselines3>=2.4' (a bench-only dependency)")

    rates: dict[str, list[float]] = {name: [] for name in ROWS}
    threads: dict[str, set[int]] = {name: set() for name in ROWS}  # torch's threads per row, as each child ran
    for round_ in range(args.rounds):
        for name in (ROWS if round_ % 2 == 0 else tuple(reversed(ROWS))):
            extra = ["--threads", args.threads] if args.threads else []
            result = run_child(__file__, ["--row", name, "--steps", args.steps, *extra], f"throughput_vs_sb3: row {name!r}")
            threads[name].add(result["threads"])
            rates[name].append(result["steps_per_s"])
            print(f"round {round_ + 1}/{args.rounds}  {name:<38} {rates[name][-1]:6.1f} env steps/s", flush=True)

    def ratio(a: str, b: str) -> float:
        return statistics.median(x / y for x, y in zip(rates[a], rates[b]))

    vs_bare, vs_sb3 = ratio(UNIFORM, BARE), ratio(UNIFORM, SB3)
    verdict = (f"fast path (uniform) / bare torch = {vs_bare:.2f} — goal >= {GOAL_BARE} {'met' if vs_bare >= GOAL_BARE else 'NOT met'}; "
               f"fast path (uniform) / SB3 = {vs_sb3:.2f} — goal >= {GOAL_SB3} {'met' if vs_sb3 >= GOAL_SB3 else 'NOT met'}")
    print(verdict)
    import stable_baselines3

    body = [
        f"{ENV}, one env, batch 256, 2 x 256 ReLU nets, one update per env step, learning from step {LEARNING_STARTS}; "
        f"{args.rounds} interleaved rounds of {args.steps} timed env steps per row after a warm-up, each a fresh process; "
        f"Stable-Baselines3 {stable_baselines3.__version__}; {threads_text(threads)}"
        f"{' (--threads)' if args.threads else ' (torch default)'}. Ratios are medians of per-round ratios (runs made side by side).",
        "",
        f"**{verdict}.**",
        "",
        "| row | median env steps/s | vs bare torch | vs SB3 | per round |",
        "|---|---:|---:|---:|---|",
        *[f"| {name} | {statistics.median(rates[name]):.1f} | {ratio(name, BARE):.2f} | {ratio(name, SB3):.2f} | "
          f"{', '.join(f'{r:.1f}' for r in rates[name])} |" for name in ROWS],
        "",
        f"Lean / RLlib EnvRunner (uniform replay), per round: {', '.join(f'{a / b:.3f}' for a, b in zip(rates[UNIFORM], rates[RLLIB_RUNNER]))} "
        f"(median {ratio(UNIFORM, RLLIB_RUNNER):.3f}). Prioritized / uniform: median {ratio(PRIORITIZED, UNIFORM):.3f}.",
    ]
    if not args.no_write:
        write_section("throughput vs Stable-Baselines3" + (f", {args.threads} thread(s)" if args.threads else ""), "\n".join(body),
                      notes=args.note, threads=args.threads)
        print("written to bench/RESULTS.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
