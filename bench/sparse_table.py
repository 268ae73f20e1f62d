"""The sparse reduced table: the paper's sparse envs at 1M against this project at 100k, env by env.

    python bench/sparse_table.py [--no-write] [--readme]

Reads the per-env reports that ``bench/reproduction.py results/sparse-reduced-<env>/sparse_reduced --name
sparse_reduced_<env>`` wrote (``bench/sparse_reduced_<env>/final_per_trial.csv`` and ``episodes.csv``; <env> is
``walker2d``, ``halfcheetah`` or ``ant``), and writes

* ``bench/sparse_reduced/table.md``: two tables. The first, per env, the paper's final return at 1M (Table 10 of its
  appendix) beside ours at 100k -- checkpoints reached per episode over each trial's last 20 episodes (two decimals;
  mean ± std over seeds; an episode that fell keeps the checkpoints it crossed before the fall, its return is -1)
  for ER-only, IR+pretraining and MoE-GUIDE, MoE-GUIDE's Σ R_sim per episode, and the pre-registered verdict of each
  guided arm against ER-only (ahead / within / behind by more than the larger std over seeds), and under it where
  the issue's goal stands (:func:`goal`). The second, over the whole run: seeds that ever reached a checkpoint, the
  first env step that did, the share of the last 20 episodes that fell, the furthest x an episode ended at (the
  first checkpoint is at 2.5 / 11 / 5 units for Walker2d / HalfCheetah / Ant), and per seed how many of the
  pretraining episodes (started from demonstration states) reached a checkpoint -- the paper says pretraining never
  crossed one;
* ``bench/sparse_reduced/learning_curves.png``: a panel per env, mean ± std over seeds of each trial's rolling mean
  of checkpoints reached per episode over its last 10 episodes, against env steps;
* the section "sparse reduced table" of ``bench/RESULTS.md`` (and, with ``--readme``, README.md's block between
  ``<!-- sparse-reduced-table -->`` markers).

The paper's figures are returns of its checkpoint reward, whose size per checkpoint it does not state (its Ant value,
~530 with a checkpoint every 5 units, is more than +1 per checkpoint could pay in 1000 steps); ours pay +1 per
checkpoint, so the comparison is by direction (guided arm against ER-only), not by size. Envs whose runs have not
finished are listed with the env steps they reached.
"""

from __future__ import annotations

import argparse
import os
import sys

import pandas as pd

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from reduced_table import cell, plot_arms, verdict  # noqa: E402
from results import write_table  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "sparse_reduced")
#: env id -> (report key, checkpoint interval in x units)
ENVS = {
    "rllib_moeguide/SparseWalker2d-v5": ("walker2d", 2.5),
    "rllib_moeguide/SparseHalfCheetah-v5": ("halfcheetah", 11.0),
    "rllib_moeguide/SparseAnt-v5": ("ant", 5.0),
}
ARMS = ("ER-only", "IR+pretraining", "MoE-GUIDE")
GUIDED = ("IR+pretraining", "MoE-GUIDE")
BUDGET = 100_000
#: The paper's sparse-environment table at 1M env steps (final mean reward ± std over 5 seeds).
PAPER = {
    "rllib_moeguide/SparseWalker2d-v5": {
        "ER-only": (23.50, 11.85),
        "ER+pretraining": (23.04, 16.13),
        "IR+pretraining": (48.83, 7.77),
        "MoE-GUIDE": (34.95, 48.01),
    },
    "rllib_moeguide/SparseHalfCheetah-v5": {
        "ER-only": (89.26, 29.96),
        "ER+pretraining": (13.04, 8.31),
        "IR+pretraining": (263.42, 147.87),
        "MoE-GUIDE": (127.90, 174.62),
    },
    "rllib_moeguide/SparseAnt-v5": {
        "ER-only": (4.33, 8.47),
        "ER+pretraining": (76.39, 157.01),
        "IR+pretraining": (530.58, 35.52),
        "MoE-GUIDE": (526.62, 5.14),
    },
}


def load(env: str) -> tuple[pd.DataFrame, pd.DataFrame, pd.Series]:
    """The env's per-trial rows, episode records and env steps each trial reached (from its report directory)."""
    directory = os.path.join(HERE, f"sparse_reduced_{ENVS[env][0]}")

    def read(name: str) -> pd.DataFrame:
        path = os.path.join(directory, name)
        return pd.read_csv(path) if os.path.isfile(path) else pd.DataFrame()

    trials, episodes, curves = read("final_per_trial.csv"), read("episodes.csv"), read("curves.csv")
    reached = (
        curves.groupby("trial")["env_steps"].max()
        if len(curves)
        else episodes.groupby("trial")["env_steps"].max()
        if len(episodes)
        else pd.Series(dtype=float)
    )
    return trials, episodes, reached


def _paper(env: str, arm: str) -> str:
    mean, std = PAPER[env][arm]
    return f"{mean:.1f} ± {std:.1f}"


def _first_steps(rows: pd.DataFrame) -> str:
    steps = rows.sort_values("seed")["first_checkpoint_env_steps"]
    return " / ".join("–" if pd.isna(s) else f"{int(s) / 1000:.0f}k" for s in steps) if len(steps) else "–"


def _pretraining(rows: pd.DataFrame) -> str:
    """Per seed: pretraining episodes that reached a checkpoint / pretraining episodes ("–": the arm does not
    pretrain)."""
    if "pretraining_episodes" not in rows or not (rows["pretraining_episodes"].fillna(0) > 0).any():
        return "–"
    rows = rows.sort_values("seed")
    return " / ".join(
        f"{int(hit)} of {int(n)}" if not pd.isna(n) and not pd.isna(hit) else "–"
        for hit, n in zip(rows["pretraining_episodes_with_checkpoints"], rows["pretraining_episodes"])
    )


def goal(verdicts: dict) -> str:
    """The issue's goal, pre-registered: a guided arm ahead of ER-only in at least 2 of the 3 sparse envs.

    ``verdicts`` maps every env to its guided arms' verdicts, or to None while the env has not finished."""
    ahead = [env for env, v in verdicts.items() if v and "ahead" in v]
    open_envs = [env for env, v in verdicts.items() if v is None]
    short = lambda envs: ", ".join(e.split("/")[-1] for e in envs) or "none"  # noqa: E731
    if len(ahead) >= 2:
        state = "**met**"
    elif len(ahead) + len(open_envs) < 2:
        state = "**not met**"
    else:
        state = f"not decided yet ({short(open_envs)} to finish)"
    return (
        f"Goal (pre-registered: a guided arm ahead in at least 2 of the {len(verdicts)} envs at 100k): {state}; "
        f"ahead in {short(ahead)}."
    )


def _run_lines(env: str, interval: float, rows: dict) -> list[str]:
    """An env's rows of the whole-run table: per arm, seeds that reached a checkpoint, when, falls, how far."""
    lines = []
    for arm in ARMS:
        r = rows[arm]
        if r.empty:
            continue
        hits = int((r["episodes_with_checkpoints"].fillna(0) > 0).sum())
        furthest = r["furthest_x_progress"].dropna() if "furthest_x_progress" in r else pd.Series(dtype=float)
        lines.append(
            f"| {env} | {arm} | {hits} of {len(r)} | {_first_steps(r)} | "
            f"{' / '.join(str(int(v)) for v in r.sort_values('seed')['episodes_with_checkpoints'].fillna(0))} | "
            f"{cell(r['final_falls'].dropna() * 100)} % | "
            f"{(f'{furthest.max():.1f}' if len(furthest) else '–')} ({interval:g}) | {_pretraining(r)} |"
        )
    return lines


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--no-write", action="store_true", help="print only")
    parser.add_argument(
        "--readme",
        action="store_true",
        help="also put the tables into README.md between its <!-- sparse-reduced-table --> markers",
    )
    args = parser.parse_args()

    main_lines = [
        "| env | paper 1M: ER-only | paper 1M: IR+pretraining | paper 1M: MoE-GUIDE | ER-only (100k) | "
        "IR+pretraining (100k) | "
        "MoE-GUIDE (100k) | Σ R_sim per episode (MoE-GUIDE) | verdict IR+pretraining | verdict MoE-GUIDE | per trial |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---|---|---|",
    ]
    run_lines = [
        "| env | arm | seeds that reached a checkpoint | first at (per seed) | episodes with one (whole run) | "
        "fell (last 20) | "
        "furthest x at an episode's end (first checkpoint at) | pretraining episodes with one (per seed) |",
        "|---|---|---:|---|---:|---:|---:|---:|",
    ]
    curves, verdicts = {}, {env: None for env in ENVS}
    for env, (key, interval) in ENVS.items():
        trials, episodes, reached = load(env)
        paper = [_paper(env, arm) for arm in ARMS]
        if trials.empty:
            main_lines.append(f"| {env} | " + " | ".join(paper) + " | not run yet | | | | | | |")
            continue
        rows = {arm: trials[trials["row"] == arm] for arm in ARMS}
        finished = len(reached) > 0 and reached.min() >= BUDGET
        er = rows["ER-only"]["final_checkpoints"]
        judged = []
        for arm in GUIDED:
            guided = rows[arm]["final_checkpoints"]
            if guided.empty:
                judged.append(f"{arm} not run yet")
            elif finished and len(er) > 1 and len(guided) > 1:
                judged.append(verdict(guided, er))
            else:
                judged.append("–" if finished else f"running ({int(reached.min()):,}–{int(reached.max()):,} env steps)")
        if all(v in ("ahead", "within", "behind") for v in judged):
            verdicts[env] = judged
        link = f"[sparse_reduced_{key}](../sparse_reduced_{key}/final_per_trial.csv)"
        main_lines.append(
            f"| {env} | "
            + " | ".join(paper)
            + " | "
            + " | ".join(cell(rows[arm]["final_checkpoints"].dropna(), digits=2) for arm in ARMS)
            + f" | {cell(rows['MoE-GUIDE']['final_intrinsic'].dropna())} | {judged[0]} | {judged[1]} | {link} |"
        )
        run_lines += _run_lines(env, interval, rows)
        curves[env] = episodes
    table = "\n".join(main_lines) + "\n\n" + goal(verdicts)
    if len(run_lines) > 2:  # some env has trials
        table += "\n\nOver the whole run (episode records):\n\n" + "\n".join(run_lines)
    print(table)
    if args.no_write:
        return 0
    body = (
        "Each 100k figure: mean ± std over seeds 0–2 of each trial's mean checkpoints reached per episode over "
        "its last 20 "
        "episodes (episode records; an episode that fell counts the checkpoints it crossed before the fall, while its "
        "return is −1). Paper: final mean return of its checkpoint reward at 1M, 5 seeds (its "
        "size per checkpoint unstated; compare directions, not sizes). Verdict (pre-registered): a guided arm "
        "ahead of / "
        "behind ER-only when the means differ by more than the larger std over seeds. Recipe and budget: the "
        "pre-registration "
        "above. Figure: `bench/sparse_reduced/learning_curves.png`.\n\n" + table
    )
    write_table(
        OUT,
        table,
        "sparse reduced table",
        body,
        plot=lambda path: plot(curves, path),
        readme="sparse-reduced-table" if args.readme else None,
    )
    return 0


def plot(curves: dict, path: str) -> None:
    plot_arms(
        curves,
        "checkpoints",
        path,
        envs=ENVS,
        arms=ARMS,
        panel_width=4.6,
        ylabel="checkpoints reached per episode\n(last 10 episodes; mean ± std over seeds)",
        title="sparse envs at 100k env steps, seeds 0-2",
        budget=BUDGET,
    )


if __name__ == "__main__":
    sys.exit(main())
