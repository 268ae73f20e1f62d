"""MoE-GUIDE's cost on the fast path: plain SAC (method er) against moe_guide with R_sim = 0 (er's exact
trajectory) and active.

    python bench/throughput_guided.py [--rounds 8] [--steps 400] [--no-write] [--note TEXT]

The variants and measurements of bench/throughput.py (fresh processes, interleaved rounds); its own section
"throughput (moe_guide vs er)". Goal (fast-path issue): moe_guide (R_sim = 0) / er >= 0.97.
"""

from __future__ import annotations

import os
import statistics
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from results import write_section  # noqa: E402
from throughput import ENV, GOAL_GUIDED, GUIDED_PAIR, guidance_cost, round_parser, run_rounds  # noqa: E402


def parse(description: str):
    return round_parser(description, rounds=3, steps=400).parse_args()


def guided_only_report(args, rates: dict, r_sim_us: list, episodes: dict) -> int:
    """moe_guide / er from side-by-side runs only (this script)."""
    per_round, r_sim_share = guidance_cost(rates, r_sim_us)
    active = [g / e for g, e in zip(rates["fast path, moe_guide"], rates["fast path, er"])]
    ratio = statistics.median(per_round)
    print(
        f"moe_guide (R_sim = 0) / er: median of {len(per_round)} per-round ratios {ratio:.3f} (goal >= {GOAL_GUIDED}); "
        f"active guidance / er {statistics.median(active):.3f}; "
        f"R_sim {statistics.median(r_sim_us):.0f} us = {100 * r_sim_share:.1f} % of an er env step"
    )
    body = [
        f"{ENV}, the fast path with method er and with moe_guide only, {args.rounds} interleaved rounds of "
        f"{args.steps} env steps "
        "(order reversed every other round), each run a fresh process; otherwise as in the throughput section. "
        "`moe_guide, R_sim = 0` has thresholds below every state's loss: it does all of guidance's work but "
        "its rewards "
        "equal er's, so it follows er's trajectory and the ratio is guidance's cost alone; with active "
        "guidance the agent "
        "behaves differently (other episode lengths, hence resets), which changes the per-step work too.",
        "",
        f"**moe_guide (R_sim = 0) / er = {ratio:.3f} (median of the per-round ratios) — goal >= {GOAL_GUIDED} "
        f"{'met' if ratio >= GOAL_GUIDED else 'NOT met'}.**",
        "",
        "| variant | median env steps/s | per round | episodes by the end of a run |",
        "|---|---:|---|---|",
        *[
            f"| {name} | {statistics.median(r):.1f} | {', '.join(f'{v:.1f}' for v in r)} | "
            f"{', '.join(map(str, sorted(episodes[name])))} |"
            for name, r in rates.items()
        ],
        "",
        f"Per-round ratios, R_sim = 0: {', '.join(f'{r:.3f}' for r in per_round)}; active guidance: "
        f"{', '.join(f'{r:.3f}' for r in active)} (median {statistics.median(active):.3f}). R_sim of the "
        "incoming transition, timed on its own: "
        f"{statistics.median(r_sim_us):.0f} us = {100 * r_sim_share:.1f} % of an er env step.",
    ]
    if not args.no_write:
        write_section("throughput (moe_guide vs er)", "\n".join(body), notes=args.note)
    return 0


def main() -> int:
    args = parse(__doc__.split("\n\n")[0])
    measured = run_rounds(GUIDED_PAIR, args)
    return guided_only_report(args, measured["rates"], measured["r_sim_us"], measured["episodes"])


if __name__ == "__main__":
    sys.exit(main())
