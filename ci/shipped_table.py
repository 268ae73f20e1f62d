"""Prints the README's table of shipped demonstrations from their provenance files."""

import json
import os
import sys

DATA = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "rllib_moeguide", "demos", "data")
PAPER = {"Swimmer-v5": 359.51, "Hopper-v5": 3760.69, "Walker2d-v5": 5413.74, "HalfCheetah-v5": 13550.97, "Ant-v5": 5514.02}
PAPER_COUNT = {"Swimmer-v5": 1, "Hopper-v5": 4, "Walker2d-v5": 10, "HalfCheetah-v5": 10, "Ant-v5": 10}


def main() -> int:
    for env in PAPER:
        stem = env.split("-")[0].lower()
        with open(os.path.join(DATA, f"{stem}_open_loop.npz.json")) as handle:
            p = json.load(handle)
        print(f"| {env} | {p['episodes']} ({PAPER_COUNT[env]}) | {p['states']} | {p['return_mean']:.1f} ± {p['return_std']:.1f} | {PAPER[env]:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
