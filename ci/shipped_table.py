"""Prints the README's table of shipped demonstrations (every env and tier) from their provenance files."""

import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from rllib_moeguide.demos.shipped import shipped_demos  # noqa: E402

PAPER = {"Swimmer-v5": 359.51, "Hopper-v5": 3760.69, "Walker2d-v5": 5413.74, "HalfCheetah-v5": 13550.97, "Ant-v5": 5514.02}
PAPER_COUNT = {"Swimmer-v5": 1, "Hopper-v5": 4, "Walker2d-v5": 10, "HalfCheetah-v5": 10, "Ant-v5": 10}


def main() -> int:
    print("| env | tier | episodes (paper's count) | states | return (mean ± std) | expert | paper's expert |")
    print("|---|---|---:|---:|---|---|---:|")
    shipped = shipped_demos()
    for env in PAPER:
        for tier, path in shipped.get(env.split("-")[0].lower(), {}).items():
            with open(path + ".json") as handle:
                p = json.load(handle)
            expert = f"SAC, {p['steps_trained'] / 1000:.0f}k env steps" if p["source"] == "policy" else "open-loop oscillator"
            print(f"| {env} | {tier} | {p['episodes']} ({PAPER_COUNT[env]}) | {p['states']} | {p['return_mean']:.1f} ± {p['return_std']:.1f} "
                  f"| {expert} | {PAPER[env]:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
