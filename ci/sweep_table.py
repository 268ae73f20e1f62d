"""The docs' table of shipped sweep files: trials, env steps and what they cost on the kind of machine we measured.

    python ci/sweep_table.py            # print it
    python ci/sweep_table.py --write    # replace the table between the <!-- sweep-table --> markers (README.md, docs/)

Cost = trials x stop_env_steps at the Tune CLI's measured rate per algorithm (``RATES``: ``STEPS_PER_CORE_SECOND``
env steps/s per core for fast-path SAC with 2x256 nets, ``PPO_STEPS_PER_CORE_SECOND`` for PPO), the figure
``--dry-run`` prints.
"""

import glob
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "ci"))
import doc_blocks  # noqa: E402
from rllib_moeguide.rllib.quiet import quiet_libraries  # noqa: E402
from rllib_moeguide.tune.cli import PPO_STEPS_PER_CORE_SECOND, RATES, STEPS_PER_CORE_SECOND  # noqa: E402
from rllib_moeguide.tune.sweep import load_sweep  # noqa: E402

quiet_libraries()  # building each trial's config for validation logs RLlib's new-API-stack notice per trial

NAME = "sweep-table"


def _duration(core_hours: float, cores: int) -> str:
    hours = core_hours / cores
    return f"{hours * 60:.0f} min" if hours < 1 else f"{hours:.1f} h" if hours < 48 else f"{hours / 24:.0f} days"


def table_lines() -> list[str]:
    lines = [
        f"| file | trials | env steps per trial | env steps in all | core-hours (SAC ~{STEPS_PER_CORE_SECOND}, "
        f"PPO ~{PPO_STEPS_PER_CORE_SECOND} steps/s/core) "
        "| on 2 cores | on 32 cores |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for path in sorted(glob.glob(os.path.join(ROOT, "tune_configs", "*.yaml"))):
        spec = load_sweep(path)
        total = len(spec.trials) * spec.stop_env_steps
        core_hours = total / RATES[spec.algorithm][0] / 3600
        lines.append(
            f"| `{os.path.basename(path)}` | {len(spec.trials)} | {spec.stop_env_steps:,} | {total:,} | "
            f"{core_hours:,.1f} "
            f"| {_duration(core_hours, 2)} | {_duration(core_hours, 32)} |"
        )
    return lines


def written() -> dict[str, list[str]]:
    """The table as each page holding it has it (path -> lines)."""
    return doc_blocks.read_all(NAME)


if __name__ == "__main__":
    sys.exit(doc_blocks.main(__doc__.split("\n\n")[0], NAME, table_lines))
