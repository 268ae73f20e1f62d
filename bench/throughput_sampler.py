"""``fast_path(sampler="lean")`` against RLlib's connector pipelines, alternating inside one process.

    python bench/throughput_sampler.py [--rounds 10] [--steps 200] [--no-write] [--note TEXT]

One fast-path algorithm whose local EnvRunner alternates between the two pairs of pipelines every ``--steps`` env
steps (``--rounds`` times each; the pipelines hold no state, so swapping them changes nothing else): the box's
drift and the trajectory are shared by both. Its own section "throughput (lean sampler, in one process)".
"""

from __future__ import annotations

import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from results import write_section  # noqa: E402
from throughput import ENV, LEARNING_STARTS, RLlibRunner, rllib_configs, round_parser, time_phases  # noqa: E402


def parse(description: str):
    return round_parser(description, rounds=10, steps=200).parse_args()


def sampler_ab(args) -> int:
    """Lean vs RLlib pipelines, alternating in one process (module docstring)."""
    import ray

    from rllib_moeguide.rllib.fast.connectors import LeanEnvToModulePipeline, LeanModuleToEnvPipeline

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    runner = RLlibRunner(rllib_configs()["fast path, er"])
    runner.run(LEARNING_STARTS + 100)
    env_runner = runner.algo.env_runner_group.local_env_runner
    lean = (env_runner._env_to_module, env_runner._module_to_env)
    if not (isinstance(lean[0], LeanEnvToModulePipeline) and isinstance(lean[1], LeanModuleToEnvPipeline)):
        raise RuntimeError("the fast path did not build the lean pipelines")
    # RLlib's own pipelines over the same pieces (the lean classes only add a __call__).
    stock = tuple(
        base(
            input_observation_space=p.input_observation_space,
            input_action_space=p.input_action_space,
            connectors=list(p.connectors),
        )
        for base, p in zip((LeanEnvToModulePipeline.__bases__[0], LeanModuleToEnvPipeline.__bases__[0]), lean)
    )
    timer = time_phases(runner, "fast path, er")
    label = "EnvRunner.sample (act + env step)"
    rates: dict[str, list[float]] = {"lean": [], "rllib": []}
    sample_ms: dict[str, list[float]] = {"lean": [], "rllib": []}
    for round_ in range(args.rounds):
        for name in ("lean", "rllib") if round_ % 2 == 0 else ("rllib", "lean"):
            env_runner._env_to_module, env_runner._module_to_env = lean if name == "lean" else stock
            timer.seconds = dict.fromkeys(timer.seconds, 0.0)
            start = time.perf_counter()
            runner.run(args.steps)
            rates[name].append(args.steps / (time.perf_counter() - start))
            sample_ms[name].append(timer.per_step_ms(args.steps)[label])
            print(
                f"round {round_ + 1}/{args.rounds}  {name:<6} {rates[name][-1]:6.1f} env steps/s, "
                f"EnvRunner.sample {sample_ms[name][-1]:.2f} ms per step",
                flush=True,
            )
    env_runner._env_to_module, env_runner._module_to_env = lean
    ratios = [a / b for a, b in zip(rates["lean"], rates["rllib"])]
    saved = [b - a for a, b in zip(sample_ms["lean"], sample_ms["rllib"])]
    verdict = (
        f"lean / RLlib pipelines = {statistics.median(ratios):.3f} env steps/s (median of {args.rounds} "
        "rounds); EnvRunner.sample "
        f"{statistics.median(sample_ms['lean']):.2f} vs {statistics.median(sample_ms['rllib']):.2f} ms per env step "
        f"(median saving {statistics.median(saved):.2f} ms)"
    )
    print(verdict)
    body = [
        f"{ENV}, the fast path (er, prioritized, eager) as in the throughput sections; one algorithm, whose "
        "local EnvRunner "
        f"alternates between the lean pipelines and RLlib's every {args.steps} env steps, {args.rounds} rounds "
        "each (order "
        "swapped every other round): both share the trajectory and the box's drift.",
        "",
        f"**{verdict}.**",
        "",
        "| round | lean env steps/s | RLlib env steps/s | ratio | EnvRunner.sample ms/step, lean | RLlib |",
        "|---:|---:|---:|---:|---:|---:|",
        *[
            f"| {i + 1} | {a:.1f} | {b:.1f} | {a / b:.3f} | {c:.2f} | {d:.2f} |"
            for i, (a, b, c, d) in enumerate(zip(rates["lean"], rates["rllib"], sample_ms["lean"], sample_ms["rllib"]))
        ],
    ]
    if not args.no_write:
        write_section("throughput (lean sampler, in one process)", "\n".join(body), notes=args.note)
    return 0


def main() -> int:
    return sampler_ab(parse(__doc__.split("\n\n")[0]))


if __name__ == "__main__":
    sys.exit(main())
