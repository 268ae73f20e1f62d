"""Swimmer side by side: ER-only vs MoE-GUIDE at 100k env steps vs the demonstration, as one GIF.

    python bench/watch_swimmer.py [--er TRIAL_DIR] [--moe TRIAL_DIR] [--seed 0] [--out bench/watch/swimmer.gif]

Without ``--er`` / ``--moe`` it trains them itself, one seed each, with the committed sweep files (resumed if a
previous call was cut short): ER-only from ``tune_configs/repro_swimmer.yaml`` and MoE-GUIDE with the default recipe
from ``tune_configs/reduced.yaml`` (``--env Swimmer-v5``), 100k env steps each (~40 min for the two on an idle 2-core
box), into ``results/watch-swimmer-er`` / ``results/watch-swimmer-moe``. Then it renders the two final policies (mean
action) and the shipped demonstration for the same number of steps shown, each labelled with its whole episode's return
(``python -m rllib_moeguide.render --compare``).
"""

from __future__ import annotations

import argparse
import glob
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def trained(config: str, output: str, only: str, seed: int, env: str | None = None) -> str:
    """The trial directory of ``only`` in ``config`` at ``seed``, trained (or resumed) into ``output`` if it has
    not finished."""
    command = [
        sys.executable,
        "-m",
        "rllib_moeguide.tune",
        "--config",
        config,
        "--only",
        only,
        "--seeds",
        str(seed),
        "--output",
        output,
    ]
    if env:
        command += ["--env", env]
    if not _finished(output):
        resume = ["--resume"] if glob.glob(os.path.join(output, "*", "sweep_plan.json")) else []
        print("training:", " ".join(command + resume), flush=True)
        subprocess.run(command + resume, check=True, cwd=ROOT)
    trials = [d for d in glob.glob(os.path.join(output, "*", "*")) if os.path.isfile(os.path.join(d, "params.json"))]
    if len(trials) != 1:
        raise SystemExit(f"expected one trial under {output}, found {len(trials)}")
    return trials[0]


def _finished(output: str) -> bool:
    import json

    for result in glob.glob(os.path.join(output, "*", "*", "result.json")):
        lines = open(result).read().splitlines()
        if lines and json.loads(lines[-1])["env_runners"]["num_env_steps_sampled_lifetime"] >= 100_000:
            return True
    return False


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--er", help="an ER-only Swimmer trial directory (default: train one)")
    parser.add_argument("--moe", help="a MoE-GUIDE Swimmer trial directory (default: train one)")
    parser.add_argument(
        "--seed", type=int, default=0, help="training seed of the trials trained here; also the render's episode seed"
    )
    parser.add_argument("--steps", type=int, default=250, help="steps shown of each episode")
    parser.add_argument("--out", default=os.path.join(HERE, "watch", "swimmer.gif"))
    args = parser.parse_args()
    er = args.er or trained(
        "tune_configs/repro_swimmer.yaml", os.path.join(ROOT, "results", "watch-swimmer-er"), "ER-only", args.seed
    )
    moe = args.moe or trained(
        "tune_configs/reduced.yaml",
        os.path.join(ROOT, "results", "watch-swimmer-moe"),
        "MoE-GUIDE",
        args.seed,
        env="Swimmer-v5",
    )
    command = [
        sys.executable,
        "-m",
        "rllib_moeguide.render",
        "--compare",
        f"ER-only={er}",
        f"MoE-GUIDE={moe}",
        "demonstration=shipped:Swimmer-v5",
        "--steps",
        str(args.steps),
        "--size",
        "240",
        "180",
        "--fps",
        "25",
        "--seed",
        str(args.seed),
        "--out",
        args.out,
    ]
    print(" ".join(command), flush=True)
    return subprocess.run(command, cwd=ROOT).returncode


if __name__ == "__main__":
    sys.exit(main())
