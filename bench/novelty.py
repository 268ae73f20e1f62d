"""How novelty decay (``.moe_guide(novelty=...)``) treats a swimming expert, a random policy and a motionless body.

    python bench/novelty.py [--env Swimmer-v5] [--bits 8 12 16 24] [--windows 10 25 50 100] [--no-write]

For one episode each of the shipped demonstration (the expert), a random policy and a
zero-action rollout in ``--env``, standardised with the demonstrations' mean and std (as
the similarity model's input is), it counts the SimHash regions the episode visits and the
share of R_sim that decay (power 0.5) leaves: ``mean over steps of n**-0.5`` (1.0 = nothing
decayed), n = visits of the step's region so far in the episode (``novelty="episodic"``, one
column per ``--bits``) or among the episode's last W steps (``novelty="recent"``, 16 bits,
one column per ``--windows``). A remedy for posing should leave the expert most of its
reward and take it from standing still. Writes the tables to bench/RESULTS.md (section
``novelty``).
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from results import add_note_option, write_section  # noqa: E402


def _state_sets(env: str) -> tuple:
    """The shipped demonstrations, their mean and std (the regions' standardisation), and the episodes scored:
    the expert's, a random policy's, zero actions, jitter around the demonstrations' mean."""
    from rllib_moeguide.calibration import RandomPolicy, ZeroPolicy
    from rllib_moeguide.demos import load_demos, rollout

    demos = load_demos(f"shipped:{env}")
    expert = demos.episode(0)
    mean, std = np.nanmean(demos.states, axis=0), np.nanstd(demos.states, axis=0)
    std = np.where(std < 1e-6, 1.0, std)
    rng = np.random.default_rng(0)
    sets = {
        "expert (shipped demo, episode 0)": expert,
        "random policy": rollout(env, RandomPolicy(0), episodes=1, seed=1).demos.states,
        "zero actions": rollout(env, ZeroPolicy(), episodes=1, seed=2).demos.states,
        # What RL agents found with planes through the mean: a small jitter around the demonstrations' mean state.
        "jitter at the demo mean (0.05 std)": mean + 0.05 * std * rng.normal(size=(len(expert), demos.obs_dim)),
        "jitter at the demo mean (0.1 std)": mean + 0.1 * std * rng.normal(size=(len(expert), demos.obs_dim)),
    }
    return demos, mean, std, sets


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="Swimmer-v5")
    parser.add_argument("--bits", type=int, nargs="+", default=[8, 12, 16, 24])
    parser.add_argument("--windows", type=int, nargs="+", default=[10, 25, 50, 100])
    parser.add_argument("--power", type=float, default=0.5)
    parser.add_argument("--no-write", action="store_true")
    add_note_option(parser)
    args = parser.parse_args()

    from rllib_moeguide.intrinsic import RecentVisits, RegionCounts

    demos, mean, std, sets = _state_sets(args.env)
    lines = [
        "| states | steps | " + " | ".join(f"regions / R_sim kept, {b} bits" for b in args.bits) + " |",
        "|---|---:|" + "---:|" * len(args.bits),
    ]
    for name, states in sets.items():
        cells = []
        for bits in args.bits:
            regions = RegionCounts(demos.obs_dim, bits=bits, power=args.power, mean=mean, std=std, seed=0)
            factors = regions.visit(regions.keys(states), {})
            cells.append(f"{regions.num_regions} / {factors.mean():.2f}")
        lines.append(f"| {name} | {len(states)} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "| states (16 bits) | steps | " + " | ".join(f"R_sim kept, recent W = {w}" for w in args.windows) + " |",
        "|---|---:|" + "---:|" * len(args.windows),
    ]
    for name, states in sets.items():
        cells = []
        for window in args.windows:
            regions = RegionCounts(demos.obs_dim, bits=16, power=args.power, mean=mean, std=std, seed=0)
            cells.append(f"{regions.visit(regions.keys(states), RecentVisits(window)).mean():.2f}")
        lines.append(f"| {name} | {len(states)} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "| states (16 bits, W = 25) | episodic, planes through the mean (spread 0) | episodic, offset planes | "
        "recent, planes through the mean | recent, offset planes |",
        "|---|---:|---:|---:|---:|",
    ]
    for name, states in sets.items():
        cells = []
        for mode in ("episodic", "recent"):
            for spread in (0.0, None):
                extra = {} if spread is None else {"spread": spread}
                regions = RegionCounts(demos.obs_dim, bits=16, power=args.power, mean=mean, std=std, seed=0, **extra)
                cells.append(
                    f"{regions.visit(regions.keys(states), {} if mode == 'episodic' else RecentVisits(25)).mean():.2f}"
                )
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    table = "\n".join(lines)
    print(table)
    if not args.no_write:
        body = (
            f"{args.env}, one episode of each, states standardised with the shipped demonstrations' mean/std; "
            "SimHash seed 0; "
            f"'R_sim kept' = mean over the episode's steps of n**-{args.power} (episodic counts), the share of "
            "a uniform "
            "R_sim that episodic novelty leaves (first table) and that recent novelty leaves, n counted over "
            "the episode's "
            "last W steps (second table), both with the default offset hyperplanes (+-2 std); the third table "
            "compares them "
            f"with plain SimHash, every plane through the demonstrations' mean (the first version).\n\n{table}"
        )
        write_section(f"novelty ({args.env})", body, notes=args.note)
    return 0


if __name__ == "__main__":
    sys.exit(main())
