"""How to spend a small box on long sweep trials: one trial at 1 or 2 torch threads, or two trials at once.

    python bench/trial_threads.py [--rounds 2] [--budget 0.1] [--no-write] [--note TEXT]

Each measurement is a fresh ``python -m rllib_moeguide.tune --config tune_configs/sparse_reduced.yaml --env
rllib_moeguide/SparseAnt-v5 --seeds 0 --budget B`` (B x the file's ``stop_env_steps``, in iterations of its
``min_sample_timesteps_per_iteration``; both read from the file) alone on the box, in interleaved rounds (order
reversed every other round), as one of three variants:

* ``1 trial, 1 thread`` -- ``--only MoE-GUIDE --cpus-per-trial 1`` (the file's 0.2-CPU request gives one thread too);
* ``1 trial, 2 threads`` -- ``--only MoE-GUIDE --cpus-per-trial 2``;
* ``2 trials at once`` -- ``--only ER-only --only MoE-GUIDE`` with the file's request (one thread each).

A trial's figure is the median over its iterations from the 4th on (the 1st samples before learning starts, the next
two warm up) of ``time_this_iter_s`` per 1,000 env steps the iteration sampled; a run's is its slowest trial's.
The similarity model is fitted once, by the
first run, into a cache the others share. The question it answers: how many of the SparseAnt 300k run's trials fit in
one session. Section "trial threads (--cpus-per-trial)".
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from results import add_note_option, write_section  # noqa: E402
from rllib_moeguide.tune.sweep import load_sweep  # noqa: E402
from rllib_moeguide.tune.trial_files import RESULT_FILE, result_lines  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFIG = os.path.join(ROOT, "tune_configs", "sparse_reduced.yaml")
ENV = "rllib_moeguide/SparseAnt-v5"
FIRST_MEASURED = 4  # iterations before this one are not timed
#: The longer SparseAnt run these figures plan (its pre-registration: 300k env steps per trial).
LONG_RUN_STEPS = 300_000
#: The session a long trial must fit in, with time to keep and commit it.
SESSION_HOURS = 2.5


#: (name, --cpus-per-trial or None for the file's request, --only labels)
VARIANTS = (
    ("1 trial, 1 thread", 1.0, ["MoE-GUIDE"]),
    ("1 trial, 2 threads", 2.0, ["MoE-GUIDE"]),
    ("2 trials at once, 1 thread each", None, ["ER-only", "MoE-GUIDE"]),
)


def seconds_per_1k(results: list[dict]) -> list[float]:
    """``time_this_iter_s`` per 1,000 env steps sampled in that iteration, for the iterations from FIRST_MEASURED on."""
    seconds, before = [], 0
    for r in results:
        steps = r["env_runners"]["num_env_steps_sampled_lifetime"]
        if r["training_iteration"] >= FIRST_MEASURED and steps > before:
            seconds.append(r["time_this_iter_s"] * 1000 / (steps - before))
        before = steps
    return seconds


def one_run(cpus, only, budget: float, scratch: str, cache: str, tag: str) -> dict:
    """A fresh sweep; per trial the median seconds per 1,000 env steps of its iterations, from its result.json."""
    output = os.path.join(scratch, tag)
    os.makedirs(output)
    os.symlink(cache, os.path.join(output, "model_cache"))  # the sweep's OUTPUT/model_cache: fitted once, shared
    command = [
        sys.executable,
        "-m",
        "rllib_moeguide.tune",
        "--config",
        CONFIG,
        "--env",
        ENV,
        "--seeds",
        "0",
        "--budget",
        str(budget),
        "--output",
        output,
    ]
    for label in only:
        command += ["--only", label]
    if cpus is not None:
        command += ["--cpus-per-trial", str(cpus)]
    started = time.time()
    proc = subprocess.run(command, capture_output=True, text=True, cwd=ROOT, env=dict(os.environ, PYTHONPATH=ROOT))
    if proc.returncode != 0:
        raise SystemExit(f"{tag} failed (exit {proc.returncode}):\n{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}")
    per_trial = {}
    for root, _, names in os.walk(output):
        if RESULT_FILE in names:
            seconds = seconds_per_1k(list(result_lines(os.path.join(root, RESULT_FILE))))
            if not seconds:
                raise SystemExit(f"{tag}: no iteration from the {FIRST_MEASURED}th on; give a larger --budget")
            per_trial[os.path.basename(root)] = statistics.median(seconds)
    if len(per_trial) != len(only):
        raise SystemExit(f"{tag}: {len(per_trial)} trial(s) with results, expected {len(only)}")
    return {"median_s": max(per_trial.values()), "trials": len(per_trial), "wall_s": time.time() - started}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=2, help="interleaved rounds (each runs every variant once)")
    parser.add_argument(
        "--budget", type=float, default=0.1, help="the sweep's --budget: B x the file's stop_env_steps per run"
    )
    parser.add_argument("--no-write", action="store_true", help="print only; bench/RESULTS.md is left alone")
    add_note_option(parser)
    args = parser.parse_args()
    if args.rounds < 1:
        parser.error(f"--rounds must be >= 1, got {args.rounds}")
    spec = load_sweep(CONFIG, validate_configs=False)
    per_iteration = int(spec.raw.get("base", {}).get("reporting", {}).get("min_sample_timesteps_per_iteration", 1000))
    env_steps = spec.scaled_stop(args.budget)
    if not FIRST_MEASURED * per_iteration <= env_steps <= LONG_RUN_STEPS:
        parser.error(
            f"--budget {args.budget:g} gives {env_steps:,} env steps per run ({spec.stop_env_steps:,} in "
            f"{CONFIG}); allowed: {FIRST_MEASURED * per_iteration:,} (at least {FIRST_MEASURED} iterations of "
            f"{per_iteration:,}) to {LONG_RUN_STEPS:,}"
        )
    seconds: dict[str, list[float]] = {name: [] for name, _, _ in VARIANTS}
    with tempfile.TemporaryDirectory(prefix="trial-threads-") as scratch:
        cache = os.path.join(scratch, "model_cache")
        os.makedirs(cache)
        for r in range(args.rounds):
            order = VARIANTS if r % 2 == 0 else tuple(reversed(VARIANTS))
            for i, (name, cpus, only) in enumerate(order):
                run = one_run(cpus, only, args.budget, scratch, cache, f"r{r}-v{i}")
                seconds[name].append(run["median_s"])
                print(
                    f"round {r + 1}/{args.rounds}, {name}: {run['median_s']:.1f} s per 1k env steps per trial "
                    f"(slowest of {run['trials']}; run {run['wall_s']:.0f} s)",
                    flush=True,
                )
    rows = [
        f"| variant | median s per 1k env steps (each trial) | per round | {LONG_RUN_STEPS // 1000}k env steps: wall | "
        f"trials per {SESSION_HOURS:g} h |",
        "|---|---:|---|---:|---:|",
    ]
    for name, _cpus, only in VARIANTS:
        median = statistics.median(seconds[name])
        hours = median * LONG_RUN_STEPS / 1000 / 3600
        rows.append(
            f"| {name} | {median:.1f} | {', '.join(f'{v:.1f}' for v in seconds[name])} | {hours:.1f} h | "
            f"{len(only) if hours <= SESSION_HOURS else 0} |"
        )
    base = VARIANTS[0][0]
    ratios = {
        name: statistics.median([b / v for b, v in zip(seconds[base], seconds[name])]) for name, _, _ in VARIANTS[1:]
    }
    summary = "; ".join(f"{name}: {ratio:.2f}x the per-trial speed of {base}" for name, ratio in ratios.items())
    print(summary)
    body = "\n".join(
        [
            f"{ENV}, seed 0 of tune_configs/sparse_reduced.yaml at --budget {args.budget:g} ({env_steps:,} env "
            f"steps, {per_iteration:,} per iteration), each run a fresh sweep alone on the box, {args.rounds} "
            "interleaved rounds; "
            f"a trial's figure is the median time_this_iter_s per 1k env steps from iteration {FIRST_MEASURED} "
            "on, a run's its "
            f"slowest trial's. "
            "Variants: one MoE-GUIDE trial with --cpus-per-trial 1 or 2 (torch threads 1 or 2), or ER-only and "
            "MoE-GUIDE at "
            "once with the file's request (0.2 CPUs, one thread each).",
            "",
            f"**{summary} (medians of per-round ratios).**",
            "",
            *rows,
        ]
    )
    if not args.no_write:
        write_section("trial threads (--cpus-per-trial)", body, notes=args.note)
    return 0


if __name__ == "__main__":
    sys.exit(main())
