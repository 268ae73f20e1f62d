"""The docs' table of shipped demonstrations (every env and tier), from their provenance files.

python ci/shipped_table.py            # print it
python ci/shipped_table.py --write    # replace the table between the <!-- shipped-table --> markers (README.md, docs/)
"""

import json
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "ci"))
import doc_blocks  # noqa: E402
from rllib_moeguide.demos.shipped import shipped_tiers  # noqa: E402

NAME = "shipped-table"
PAPER = {
    "Swimmer-v5": 359.51,
    "Hopper-v5": 3760.69,
    "Walker2d-v5": 5413.74,
    "HalfCheetah-v5": 13550.97,
    "Ant-v5": 5514.02,
}
PAPER_COUNT = {"Swimmer-v5": 1, "Hopper-v5": 4, "Walker2d-v5": 10, "HalfCheetah-v5": 10, "Ant-v5": 10}
#: Envs the paper did not use (no count or expert of its own to compare with).
OURS = ("rllib_moeguide/PointMaze_UMaze-v0", "rllib_moeguide/PointMaze_Medium-v0", "rllib_moeguide/PointMaze_Large-v0")


def table_lines() -> list[str]:
    lines = [
        "| env | tier | episodes (paper's count) | states | return (mean ± std) | expert | paper's expert |",
        "|---|---|---:|---:|---|---|---:|",
    ]
    for env in (*PAPER, *OURS):
        for tier, path in shipped_tiers(env).items():
            with open(path + ".json") as handle:
                p = json.load(handle)
            if p["source"] == "policy":
                # A best/ snapshot knows when it was taken; the training log's end may be later.
                trained = p.get("snapshot") or p.get("training") or {}
                expert = f"SAC, {p['steps_trained'] / 1000:.0f}k env steps" + (
                    f" ({trained['minutes']:.0f} min here)" if "minutes" in trained else ""
                )
                expert += "" if p.get("deterministic", True) else ", sampled actions"
            elif p["source"] == "planner":
                expert = "waypoint planner + PD (return: steps at the goal)"
            elif tier == "open-loop-half":
                expert = "open-loop oscillator, imperfect: searched for half the open-loop tier's return"
            else:
                expert = "open-loop oscillator"
            count = f" ({PAPER_COUNT[env]})" if env in PAPER_COUNT else " (—)"
            paper = f"{PAPER[env]:.1f}" if env in PAPER else "—"
            lines.append(
                f"| {env} | {tier} | {p['episodes']}{count} | {p['states']} | "
                f"{p['return_mean']:.1f} ± {p['return_std']:.1f} | {expert} | {paper} |"
            )
    return lines


def written() -> dict[str, list[str]]:
    """The table as each page holding it has it (path -> lines)."""
    return doc_blocks.read_all(NAME)


if __name__ == "__main__":
    sys.exit(doc_blocks.main(__doc__.split("\n\n")[0], NAME, table_lines))
