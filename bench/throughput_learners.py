"""The fast path's learner set: the bare loop against the fast path eager / compiled x prioritized / uniform.

    python bench/throughput_learners.py [--rounds 4] [--steps 400] [--no-write] [--note TEXT]

The variants and measurements of bench/throughput.py (fresh processes, interleaved rounds), with the per-part
breakdown of an env step's time and the compile time of each compiled process (one inductor cache, fresh for the
run: the first compiles cold); its own section "throughput (compiled learner)". Goals (compiled-learner issue):
compiled >= 1.0x, eager >= 0.9x the bare loop.
"""

from __future__ import annotations

import os
import statistics
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from results import write_section  # noqa: E402
from throughput import (
    COMPILED,
    COMPILED_UNIFORM,
    ENV,
    GOAL_COMPILED,
    GOAL_EAGER_PER,
    LEARNER_SET,
    LEARNING_STARTS,
    RLLIB_SAMPLER,
    round_parser,
    run_rounds,
)  # noqa: E402,E501


def parse(description: str):
    return round_parser(description, rounds=3, steps=400).parse_args()


def learner_set_report(args, rates: dict, compile_s: dict, phases: dict) -> int:
    """The compiled-learner comparison (this script): each fast-path variant against the bare loop of the same round."""

    def per_round(name, against):
        return [a / b for a, b in zip(rates[name], rates[against])]

    bare = "bare torch SAC"
    med = {name: statistics.median(r) for name, r in rates.items()}
    ratio = {name: statistics.median(per_round(name, bare)) for name in rates}
    per_vs_uniform = statistics.median(per_round("fast path, er", "fast path, er, uniform replay"))
    compiled_vs_eager = statistics.median(per_round(COMPILED, "fast path, er"))
    lean_vs_rllib = statistics.median(per_round("fast path, er", RLLIB_SAMPLER))
    lines = [f"{name:<42} {med[name]:6.1f} steps/s  {ratio[name]:.2f} x bare" for name in rates]
    print("\n".join(lines))
    verdict = (
        f"compiled fast path, prioritized / bare = {ratio[COMPILED]:.2f} — goal >= {GOAL_COMPILED} "
        f"{'met' if ratio[COMPILED] >= GOAL_COMPILED else 'NOT met'}; eager fast path, prioritized / bare = "
        f"{ratio['fast path, er']:.2f} — goal >= {GOAL_EAGER_PER} "
        f"{'met' if ratio['fast path, er'] >= GOAL_EAGER_PER else 'NOT met'}"
    )
    print(verdict)
    cold = [f"{v:.1f}" for v in compile_s[COMPILED] + compile_s[COMPILED_UNIFORM]]
    print("\n".join(phase_table(phases)))
    body = [
        f"{ENV}, as in the throughput section (batch 256, 2 x 256 nets, one update per env step, one env, "
        "learning from "
        f"step {LEARNING_STARTS}); {args.rounds} interleaved rounds of {args.steps} env steps, each "
        "measurement a fresh process. "
        "Ratios are medians of per-round ratios (runs made side by side), so drift of this shared box cancels. "
        "`compiled`: "
        "`fast_path(compile=True)` (torch.compile, inductor's C++ backend); its processes share one inductor "
        "cache made "
        "fresh for this run, so the first compiled process compiles cold and the others load from the cache. "
        "Every fast-path "
        'row samples with `fast_path(sampler="lean")` (the default) except `RLlib sampler` (RLlib\'s connector '
        "pipelines piece by piece).",
        "",
        f"**{verdict}.**",
        "",
        "| variant | median env steps/s | vs bare torch (median per round) | per round |",
        "|---|---:|---:|---|",
        *[
            f"| {name} | {med[name]:.1f} | {ratio[name]:.2f} | {', '.join(f'{r:.1f}' for r in rates[name])} |"
            for name in rates
        ],
        "",
        "Prioritized / uniform replay (eager), per round: "
        f"{', '.join(f'{r:.3f}' for r in per_round('fast path, er', 'fast path, er, uniform replay'))} "
        f"(median {per_vs_uniform:.3f}). Compiled / eager (prioritized), per round: "
        f"{', '.join(f'{r:.3f}' for r in per_round(COMPILED, 'fast path, er'))} (median {compiled_vs_eager:.3f}). "
        "Lean / RLlib sampler (eager, prioritized), per round: "
        f"{', '.join(f'{r:.3f}' for r in per_round('fast path, er', RLLIB_SAMPLER))} "
        f"(median {lean_vs_rllib:.3f}). "
        f"Compile time of the first update per compiled process, in run order by variant (s): {', '.join(cold)}.",
        "",
        "Where an env step's time goes (ms per env step, median over rounds; timers around each part; `rest` = the "
        "training step's own work, weight sync, metrics and RLlib's iteration):",
        "",
        *phase_table(phases),
    ]
    if not args.no_write:
        write_section("throughput (compiled learner)", "\n".join(body), notes=args.note)
    return 0


def phase_table(phases: dict) -> list[str]:
    labels = []
    for runs in phases.values():
        for run in runs:
            labels.extend(label for label in run if label not in labels)
    names = [name for name, runs in phases.items() if runs]
    rows = ["| part | " + " | ".join(names) + " |", "|---|" + "---:|" * len(names)]
    for label in labels:
        cells = [statistics.median([run.get(label, 0.0) for run in phases[name]]) for name in names]
        rows.append(f"| {label} | " + " | ".join(f"{c:.2f}" for c in cells) + " |")
    totals = [statistics.median([sum(run.values()) for run in phases[name]]) for name in names]
    rows.append("| **total** | " + " | ".join(f"**{t:.2f}**" for t in totals) + " |")
    return rows


def main() -> int:
    args = parse(__doc__.split("\n\n")[0])
    measured = run_rounds(LEARNER_SET, args)
    return learner_set_report(args, measured["rates"], measured["compile_s"], measured["phases"])


if __name__ == "__main__":
    sys.exit(main())
