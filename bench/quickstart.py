"""Choose the quick start: run candidate sparse tasks and budgets, ER-only vs MoE-GUIDE, and tabulate them.

    python bench/quickstart.py --candidates umaze-r5,medium-r5 [--seeds 0 1] [--out /tmp/qs] [--note TEXT]
    python bench/quickstart.py --list
    python bench/quickstart.py --out /tmp/qs --rewrite --note TEXT   # the RESULTS.md section again, from
      OUT/candidates.csv

Each candidate is a small Tune sweep (written as ``OUT/<candidate>.yaml``, run with
``python -m rllib_moeguide.tune``): a point maze (``rllib_moeguide/PointMaze_*-v0``), an
action repeat and episode length, SAC's settings, a budget in env steps, and the arms to
compare, all with the same seeds. Per arm it reports the final extrinsic return (each
trial's mean over its last ``final_episodes`` episodes: the number of agent steps at the
goal), the share of those episodes that reached the goal, mean ± std over seeds, and
whether the best MoE-GUIDE arm beats ER-only by more than one standard deviation (the
larger of the two) -- the test of "beyond seed noise" -- together with the sweep's
wall time. Rows accumulate in ``OUT/candidates.csv`` across invocations, and the section
``quickstart candidates`` of bench/RESULTS.md lists every row of it.

Run it on an otherwise idle box when the wall time matters (it is part of the choice: the
Tune part of ``make run`` must finish in 5 minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import copy
import csv
import os
import subprocess
import sys
import time

import yaml

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from results import add_note_option, write_section  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)

#: What every candidate shares (a sweep file's body); a candidate overrides parts of it.
BASE = {
    "checkpoint_every": 1000,
    "max_failures": 0,
    "final_episodes": 20,
    "base": {
        "env_runners": {"num_env_runners": 0},
        "resources": {"num_cpus_for_main_process": 0.2},
        "learners": {"num_cpus_per_learner": 0.2},
        "training": {
            "num_steps_sampled_before_learning_starts": 500,
            "replay_buffer_config": {"type": "PrioritizedEpisodeReplayBuffer", "capacity": 100000},
        },
        "rl_module": {
            "model_config": {"fcnet_hiddens": [64, 64], "fcnet_activation": "relu", "head_fcnet_hiddens": []}
        },
        "reporting": {"min_sample_timesteps_per_iteration": 300, "min_time_s_per_iteration": 0},
        "fast_path": {"replay_ratio": 0.5},
        "moe_guide": {
            "gap": 5,
            "num_experts": 3,
            "bottleneck": 2,
            "similarity_epochs": 1000,
            "l_min": "auto",
            "l_max": "auto",
            "steepness": 5,
            "scale": 1,
            "beta0": 1.0,
            "decay": 0.9998,
        },
    },
}
FAST_SAC = {"initial_alpha": 0.1, "actor_lr": 1e-3, "critic_lr": 1e-3, "alpha_lr": 1e-3}
ER = {"label": "ER-only", "moe_guide": {"method": "er"}}
MOE = {"label": "MoE-GUIDE", "moe_guide": {"method": "moe_guide"}}
MOE_RECENT = {"label": "MoE-GUIDE (recent novelty)", "moe_guide": {"method": "moe_guide", "novelty": "recent"}}


def _maze(maze: str, repeat: int, steps: int, demo: str) -> dict:
    return {
        "environment": {
            "env": f"rllib_moeguide/PointMaze_{maze}-v0",
            "env_config": {"action_repeat": repeat, "max_episode_steps": steps},
        },
        "moe_guide": {"demos": demo},
    }


#: name -> (what it is, budget in env steps, base overrides, variants).
CANDIDATES = {
    "umaze-r5": (
        "UMaze, action repeat 5, 60-step episodes",
        6000,
        _maze("UMaze", 5, 60, "shipped:rllib_moeguide/PointMaze_UMaze-v0"),
        [ER, MOE],
    ),
    "medium-r5": (
        "Medium, action repeat 5, 120-step episodes",
        6000,
        _maze("Medium", 5, 120, "shipped:rllib_moeguide/PointMaze_Medium-v0"),
        [ER, MOE_RECENT],
    ),
    "medium-r5-fast": (
        "Medium, action repeat 5, 120-step episodes, SAC alpha0 0.1, lr 1e-3",
        6000,
        {**_maze("Medium", 5, 120, "shipped:rllib_moeguide/PointMaze_Medium-v0"), "training": FAST_SAC},
        [ER, MOE, MOE_RECENT],
    ),
    "umaze-r5-fast": (
        "UMaze, action repeat 5, 60-step episodes, SAC alpha0 0.1, lr 1e-3",
        6000,
        {**_maze("UMaze", 5, 60, "shipped:rllib_moeguide/PointMaze_UMaze-v0"), "training": FAST_SAC},
        [ER, MOE],
    ),
    # The sparse-env check, beyond the quick start: the large maze (random policy: goal in ~0.5 % of episodes).
    "large-r5-fast": (
        "Large, action repeat 5, 160-step episodes, SAC alpha0 0.1, lr 1e-3",
        20000,
        {
            **_maze("Large", 5, 160, "shipped:rllib_moeguide/PointMaze_Large-v0"),
            "training": FAST_SAC,
            "moe_guide": {"demos": "shipped:rllib_moeguide/PointMaze_Large-v0", "decay": 0.99995},
        },
        [ER, MOE],
    ),
    # The shipped quick start, exactly as `make run` runs it (its own seeds, budget and settings; --seeds is ignored).
    "quickstart": (
        "tune_configs/quickstart.yaml as shipped",
        None,
        os.path.join(REPO, "tune_configs", "quickstart.yaml"),
        None,
    ),
}


def _merge(base: dict, extra: dict) -> dict:
    out = copy.deepcopy(base)
    for key, value in extra.items():
        out[key] = (
            _merge(out[key], value)
            if isinstance(value, dict) and isinstance(out.get(key), dict)
            else copy.deepcopy(value)
        )
    return out


def sweep_for(name: str, seeds: list[int]) -> dict:
    """The sweep file (as a dict) of candidate ``name``."""
    what, budget, overrides, variants = CANDIDATES[name]
    if isinstance(overrides, str):  # a sweep file, run as it is
        with open(overrides) as handle:
            sweep = yaml.safe_load(handle)
        return dict(sweep, name=name.replace("-", "_"), description=what)
    sweep = _merge(BASE, {"base": overrides})
    sweep.update(
        name=name.replace("-", "_"),
        description=what,
        stop_env_steps=budget,
        seeds=list(seeds),
        max_concurrent=len(seeds) * len(variants),
        variants=variants,
    )
    return sweep


def run_candidate(name: str, seeds: list[int], out: str) -> list[dict]:
    """Run one candidate's sweep; one row per arm (see the module docstring)."""
    sweep = sweep_for(name, seeds)
    path = os.path.join(out, f"{name}.yaml")
    with open(path, "w") as handle:
        yaml.safe_dump(sweep, handle, sort_keys=False)
    output = os.path.join(out, name)
    print(
        f"== {name}: {sweep['description']}, {sweep['stop_env_steps']} env steps, seeds {sweep['seeds']} ...",
        flush=True,
    )
    start = time.monotonic()
    log = open(os.path.join(out, f"{name}.log"), "w")
    rc = subprocess.run(
        [sys.executable, "-m", "rllib_moeguide.tune", "--config", path, "--output", output],
        cwd=REPO,
        stdout=log,
        stderr=subprocess.STDOUT,
    ).returncode
    return rows_of(name, sweep, os.path.join(output, sweep["name"]), round(time.monotonic() - start), rc)


def random_success(sweep: dict, episodes: int = 100) -> float:
    """Share of ``episodes`` episodes of a uniformly random policy that reach the goal in the candidate's env."""
    import gymnasium as gym
    import numpy as np

    import rllib_moeguide.envs  # noqa: F401

    environment = sweep["base"]["environment"]
    env = gym.make(environment["env"], **environment.get("env_config", {}))
    rng = np.random.default_rng(0)
    reached = 0
    for episode in range(episodes):
        env.reset(seed=episode)
        done, info = False, {}
        while not done:
            _, _, terminated, truncated, info = env.step(
                rng.uniform(-1.0, 1.0, size=env.action_space.shape).astype(np.float32)
            )
            done = terminated or truncated
        reached += int(info.get("checkpoints_reached", 0) > 0)
    env.close()
    return reached / episodes


def rows_of(name: str, sweep: dict, experiment: str, wall, rc) -> list[dict]:
    """One row per arm of a finished candidate sweep at ``experiment`` (its report is (re)written first)."""
    from rllib_moeguide.tune.report import write_report

    per_trial = write_report(experiment, final_episodes=sweep["final_episodes"]).per_trial
    chance = random_success(sweep)
    rows = []
    for row, group in per_trial.groupby("row", sort=False):
        rows.append(
            {
                "candidate": name,
                "what": sweep["description"],
                "env_steps": sweep["stop_env_steps"],
                "seeds": len(group),
                "arm": row,
                "final_extrinsic_mean": group["final_extrinsic"].mean(),
                "final_extrinsic_std": group["final_extrinsic"].std(ddof=1),
                "per_seed": " / ".join(f"{v:.1f}" for v in group.sort_values("seed")["final_extrinsic"]),
                "goal_reached_share": group["final_checkpoints"].mean(),
                "final_episodes": sweep["final_episodes"],
                "random_policy_goal": chance,
                "wall_s": wall,
                "exit": rc,
            }
        )
    return rows


def _verdict(rows: list[dict]) -> str:
    er = [r for r in rows if r["arm"] == "ER-only"]
    moe = [r for r in rows if r["arm"] != "ER-only"]
    if not er or not moe:
        return ""
    best = max(moe, key=lambda r: r["final_extrinsic_mean"])
    spread = max(er[0]["final_extrinsic_std"], best["final_extrinsic_std"])
    diff = best["final_extrinsic_mean"] - er[0]["final_extrinsic_mean"]
    return f"{best['arm']} - ER-only = {diff:+.1f} ({diff / spread:+.1f} std)" if spread > 0 else f"{diff:+.1f}"


FIELDS = [
    "candidate",
    "what",
    "env_steps",
    "seeds",
    "arm",
    "final_extrinsic_mean",
    "final_extrinsic_std",
    "per_seed",
    "goal_reached_share",
    "random_policy_goal",
    "final_episodes",
    "wall_s",
    "exit",
]


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--candidates", help="comma-separated candidate names (see --list)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1], help="seeds of every arm")
    parser.add_argument(
        "--out", default=os.path.join(REPO, "results", "quickstart_candidates"), help="sweeps, logs and candidates.csv"
    )
    parser.add_argument("--list", action="store_true", help="list the candidates and exit")
    parser.add_argument(
        "--rewrite",
        action="store_true",
        help="run nothing: rewrite the RESULTS.md section from OUT/candidates.csv (e.g. with new notes)",
    )
    parser.add_argument(
        "--tabulate",
        metavar="NAME=DIR",
        action="append",
        default=[],
        help="add the rows of candidate NAME's sweep already run at DIR (Tune experiment dir; same file, run "
        "by hand: no wall time)",
    )
    add_note_option(parser)
    parser.add_argument("--no-write", action="store_true", help="do not touch bench/RESULTS.md")
    return parser


def _run_and_append(jobs: list, seeds: list[int], out: str, table: str) -> None:
    """Run (or tabulate, for a sweep already run) each candidate and append its rows to ``table``."""
    for name, done in jobs:
        if done is None:
            rows = run_candidate(name, seeds, out)
        else:
            rows = rows_of(name, sweep_for(name, seeds), done, "", "")
        new = not os.path.exists(table)
        with open(table, "a", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=FIELDS)
            if new:
                writer.writeheader()
            writer.writerows(rows)
        for r in rows:
            print(
                f"  {r['arm']:28s} {r['final_extrinsic_mean']:7.2f} ± {r['final_extrinsic_std']:6.2f} "
                f"({r['per_seed']})  "
                f"goal reached {r['goal_reached_share']:.2f}  [{r['wall_s'] or '-'} s]"
            )
        print("  " + _verdict(rows), flush=True)


def _table_lines(table: str) -> list[str]:
    """The section's table, every candidate of ``table`` (candidates.csv) with its verdict."""
    with open(table) as handle:
        every = list(csv.DictReader(handle))
    lines = [
        "| candidate | env steps | random policy reaches goal | arm | final extrinsic, mean ± std (per seed) | "
        "goal reached | wall | verdict |",
        "|---|---:|---:|---|---|---:|---:|---|",
    ]
    for name in dict.fromkeys(r["candidate"] for r in every):
        rows = [
            dict(
                r,
                final_extrinsic_mean=float(r["final_extrinsic_mean"]),
                final_extrinsic_std=float(r["final_extrinsic_std"] or 0),
            )
            for r in every
            if r["candidate"] == name
        ]
        verdict = _verdict(rows)
        for i, r in enumerate(rows):
            chance = f"{float(r['random_policy_goal']):.0%} of 100 episodes" if i == 0 else ""
            lines.append(
                f"| {name if i == 0 else ''} | {r['env_steps']} | {chance} | {r['arm']} | "
                f"{r['final_extrinsic_mean']:.2f} ± {r['final_extrinsic_std']:.2f} "
                f"({r['per_seed']}) | {float(r['goal_reached_share']):.2f} | "
                f"{(r['wall_s'] + ' s') if r['wall_s'] else 'not timed'} | {verdict if i == 0 else ''} |"
            )
    return lines


def main() -> int:
    args = _parser().parse_args()
    if args.list or not (args.candidates or args.tabulate or args.rewrite):
        for name in CANDIDATES:
            sweep = sweep_for(name, args.seeds)
            print(
                f"{name:16s} {sweep['stop_env_steps']:6d} env steps  {sweep['description']}; arms: "
                f"{', '.join(v['label'] for v in sweep['variants'])}"
            )
        return 0
    names = args.candidates.split(",") if args.candidates else []
    given = dict(item.split("=", 1) for item in args.tabulate if "=" in item)
    if len(given) != len(args.tabulate):
        print(f"error: --tabulate takes NAME=DIR, got {args.tabulate}", file=sys.stderr)
        return 2
    unknown = [n for n in [*names, *given] if n not in CANDIDATES]
    if unknown:
        print(f"error: unknown candidate(s) {unknown}; known: {list(CANDIDATES)}", file=sys.stderr)
        return 2
    os.makedirs(args.out, exist_ok=True)
    table = os.path.join(args.out, "candidates.csv")
    if args.rewrite and not os.path.exists(table):
        print(f"error: --rewrite: {table} does not exist (run some candidates first)", file=sys.stderr)
        return 2
    _run_and_append([(name, None) for name in names] + list(given.items()), args.seeds, args.out, table)
    lines = _table_lines(table)
    body = (
        "Candidates for the quick start, each a Tune sweep of ER-only vs MoE-GUIDE on a sparse "
        "point maze with "
        "the shipped planner demonstration (every 5th state). Final extrinsic return = each trial's mean over its last "
        "`final_episodes` episodes (steps at the goal per episode), mean ± std over seeds; goal reached = "
        "share of those "
        "episodes. Wall = the whole sweep, Ray start and model fit included. Definitions: bench/quickstart.py "
        "(CANDIDATES).\n\n" + "\n".join(lines)
    )
    print("\n".join(lines))
    if not args.no_write:
        write_section("quickstart candidates", body, args.note)
    return 0


if __name__ == "__main__":
    sys.exit(main())
