"""The reduced table: the paper at 1M env steps against this project at 100k, env by env.

    python bench/reduced_table.py [--no-write]

Reads the per-env reports that ``bench/reproduction.py results/reduced-<env>/reduced --name reduced_<env>`` wrote
(``bench/reduced_<env>/final_per_trial.csv`` and ``episodes.csv``; the ER+pretraining controls ran into their own
outputs and are reported as ``reduced_<env>_control``), and writes

* ``bench/reduced/table.md``: per env ER-only, MoE-GUIDE and (where run) ER+pretraining as mean ± std over seeds of
  each trial's last 20 episodes, Σ R_sim per episode beside MoE-GUIDE's return, the pre-registered verdict (ahead /
  within / behind by more than the larger std over seeds) and the paper's 1M values (Table 2 of its appendix);
* ``bench/reduced/learning_curves.png``: a panel per env, mean ± std over seeds of each trial's rolling mean over its
  last 10 episodes against env steps, the paper's 1M values as dashed lines;
* the section "reduced table" of ``bench/RESULTS.md``.

Envs whose runs have not finished are listed with the env steps they reached (the verdict waits for 100k).
"""

from __future__ import annotations

import argparse
import glob
import os
import sys
import warnings

import numpy as np
import pandas as pd

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from results import write_table  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "reduced")
ENVS = ("Hopper-v5", "Walker2d-v5", "HalfCheetah-v5", "Ant-v5", "Swimmer-v5")
ARMS = ("ER-only", "MoE-GUIDE", "ER+pretraining")
BUDGET = 100_000
#: The paper's perfect-expert table at 1M env steps (mean ± std over 5 seeds, last 100 episodes).
PAPER = {
    "Swimmer-v5": {"ER-only": (100.66, 38.36), "MoE-GUIDE": (329.50, 1.70), "ER+pretraining": (86.59, 15.25)},
    "Hopper-v5": {"ER-only": (2946.26, 672.87), "MoE-GUIDE": (3642.78, 196.37), "ER+pretraining": (2556.55, 551.80)},
    "Walker2d-v5": {"ER-only": (4201.02, 646.91), "MoE-GUIDE": (4776.34, 168.72), "ER+pretraining": (3746.44, 1953.40)},
    "HalfCheetah-v5": {
        "ER-only": (11216.96, 508.09),
        "MoE-GUIDE": (9867.41, 907.54),
        "ER+pretraining": (2112.67, 2250.98),
    },
    "Ant-v5": {"ER-only": (3603.56, 1704.07), "MoE-GUIDE": (5282.29, 222.13), "ER+pretraining": (4815.93, 324.09)},
}
#: Swimmer's ER-only and ER+pretraining at 100k are not in this sweep: repro_swimmer.yaml's (same budget, SAC and
#: seeds; its ER+pretraining is the same 10k env steps of pretraining from demonstration states, no intrinsic reward).
SWIMMER_CONTROLS = {"ER-only": "repro_swimmer", "ER+pretraining": "repro_swimmer_er_pretraining"}


def verdict(moe: pd.Series, er: pd.Series) -> str:
    """The pre-registered rule: ahead / behind if the means differ by more than the larger std over seeds, else
    within."""
    margin = max(moe.std(ddof=1), er.std(ddof=1))
    diff = moe.mean() - er.mean()
    return "ahead" if diff > margin else "behind" if diff < -margin else "within"


def load(env: str) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Every per-trial row and episode record of ``env``'s report directories (main arms and control)."""
    key = env.split("-")[0].lower()
    trials, episodes = [], []
    for directory in sorted(glob.glob(os.path.join(HERE, f"reduced_{key}*"))):
        if os.path.isfile(os.path.join(directory, "final_per_trial.csv")):
            trials.append(pd.read_csv(os.path.join(directory, "final_per_trial.csv")))
        if os.path.isfile(os.path.join(directory, "episodes.csv")):
            episodes.append(pd.read_csv(os.path.join(directory, "episodes.csv")))
    for arm, name in SWIMMER_CONTROLS.items() if env == "Swimmer-v5" else ():
        per_trial = os.path.join(HERE, name, "final_per_trial.csv")
        if not os.path.isfile(per_trial):
            continue
        arm_trials = pd.read_csv(per_trial)
        trials.append(arm_trials[arm_trials["row"] == arm].assign(source=name))
        arm_episodes = os.path.join(HERE, name, "episodes.csv")
        if os.path.isfile(arm_episodes):
            e = pd.read_csv(arm_episodes)
            episodes.append(e[e["method"] == arm])
    cat = lambda frames: pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()  # noqa: E731
    return cat(trials), cat(episodes)


def cell(values: pd.Series, digits: int = 1) -> str:
    """``mean ± std`` over seeds (sample std), ``digits`` decimals; one value alone, or "–" for none."""
    if not len(values):
        return "–"
    return (
        f"{values.mean():.{digits}f} ± {values.std(ddof=1):.{digits}f}"
        if len(values) > 1
        else f"{values.mean():.{digits}f}"
    )


def _env_row(env: str) -> tuple[str, pd.DataFrame | None]:
    """One env's row of the table and its episode records (None before any trial ran)."""
    trials, episodes = load(env)
    paper = PAPER[env]
    if trials.empty:
        return f"| {env} | {paper['ER-only'][0]:.1f} | {paper['MoE-GUIDE'][0]:.1f} | not run yet | | | | | |", None
    rows = {arm: trials[trials["row"] == arm] for arm in ARMS}
    # Env steps each trial reached: its last iteration (curves.csv), not its last finished episode.
    curves_of = [
        pd.read_csv(os.path.join(d, "curves.csv"))
        for d in glob.glob(os.path.join(HERE, f"reduced_{env.split('-')[0].lower()}*"))
        if os.path.isfile(os.path.join(d, "curves.csv"))
    ]
    reached = (
        pd.concat(curves_of).groupby("trial")["env_steps"].max()
        if curves_of
        else episodes.groupby("trial")["env_steps"].max()
        if len(episodes)
        else pd.Series(dtype=float)
    )
    finished = len(reached) > 0 and reached.min() >= BUDGET
    er, moe = rows["ER-only"]["final_extrinsic"], rows["MoE-GUIDE"]["final_extrinsic"]
    if moe.empty:
        judged = "MoE-GUIDE not run yet"
    elif finished and len(er) > 1 and len(moe) > 1:
        judged = verdict(moe, er)
    else:
        judged = "–" if finished else f"running ({int(reached.min()):,}–{int(reached.max()):,} env steps)"
    links = ", ".join(
        f"[{os.path.basename(d)}]({os.path.relpath(d, OUT)}/final_per_trial.csv)"
        for d in sorted(glob.glob(os.path.join(HERE, f"reduced_{env.split('-')[0].lower()}*")))
    )
    if env == "Swimmer-v5":
        links = ", ".join(
            filter(
                None,
                [
                    links,
                    *(
                        f"{arm}: [{name}](../{name}/final_per_trial.csv)"
                        for arm, name in SWIMMER_CONTROLS.items()
                        if os.path.isfile(os.path.join(HERE, name, "final_per_trial.csv"))
                    ),
                ],
            )
        )
    line = (
        f"| {env} | {paper['ER-only'][0]:.1f} ± {paper['ER-only'][1]:.1f} | {paper['MoE-GUIDE'][0]:.1f} ± "
        f"{paper['MoE-GUIDE'][1]:.1f} | "
        f"{cell(er)} | {cell(moe)} | {cell(rows['MoE-GUIDE']['final_intrinsic'].dropna())} | "
        f"{cell(rows['ER+pretraining']['final_extrinsic']) if len(rows['ER+pretraining']) else 'not run'} "
        f"| {judged} | {links} |"
    )
    return line, episodes


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--no-write", action="store_true", help="print only")
    parser.add_argument(
        "--readme",
        action="store_true",
        help="also put the table into README.md between its <!-- reduced-table --> markers",
    )
    args = parser.parse_args()

    lines = [
        "| env | paper 1M: ER-only | paper 1M: MoE-GUIDE | ER-only (100k) | MoE-GUIDE (100k) | Σ R_sim per "
        "episode (MoE-GUIDE) | "
        "ER+pretraining (100k) | verdict | per trial |",
        "|---|---:|---:|---:|---:|---:|---:|---|---|",
    ]
    curves = {}
    for env in ENVS:
        line, episodes = _env_row(env)
        lines.append(line)
        if episodes is not None:
            curves[env] = episodes
    table = "\n".join(lines)
    print(table)
    if args.no_write:
        return 0
    body = (
        "Each 100k figure: mean ± std over seeds 0–2 of each trial's mean extrinsic return over its last 20 episodes "
        "(episode records); Σ R_sim over the same episodes. Paper: last 100 episodes at 1M, 5 seeds, its own experts. "
        "Verdict (pre-registered): ahead / behind when the means differ by more than the larger std over seeds. "
        "Recipe, budget and decay: the pre-registration above. Figure: `bench/reduced/learning_curves.png`.\n\n" + table
    )
    write_table(
        OUT,
        table,
        "reduced table",
        body,
        plot=lambda path: plot(curves, path),
        readme="reduced-table" if args.readme else None,
        readme_table=table.replace("](reduced_", "](../reduced_"),
    )
    return 0


def rolling_on_grid(episodes: pd.DataFrame, column: str, grid: np.ndarray, window: int = 10) -> np.ndarray:
    """Per trial (a row each): the rolling mean of ``column`` over its last ``window`` episodes at each env step
    of ``grid``
    (NaN before its first episode ended)."""
    rows = []
    for _, group in episodes.groupby("trial"):
        group = group.sort_values("env_steps")
        rolling = group[column].fillna(0).rolling(window, min_periods=1).mean().to_numpy()
        idx = np.searchsorted(group["env_steps"].to_numpy(), grid, side="right") - 1
        rows.append(np.where(idx >= 0, rolling[np.clip(idx, 0, None)], np.nan))
    return np.array(rows)


def plot(curves: dict, path: str) -> None:
    def paper(env, arm):  # the paper's 1M mean, dashed (ER+pretraining is ours, not the paper's)
        return PAPER[env][arm][0] if arm in PAPER[env] and arm != "ER+pretraining" else None

    plot_arms(
        curves,
        "return",
        path,
        envs=ENVS,
        arms=ARMS,
        ylabel="extrinsic return (last 10 episodes)",
        title="100k env steps, seeds 0-2 (mean ± std); dashed: the paper at 1M",
        reference=paper,
    )


def plot_arms(
    curves: dict,
    column: str,
    path: str,
    *,
    envs,
    arms,
    ylabel: str,
    title: str,
    reference=None,
    panel_width: float = 4.2,
    budget: int = BUDGET,
) -> None:
    """One panel per env of ``curves`` (env -> episode records): each arm's per-trial rolling mean of ``column``
    over its
    last 10 episodes, mean ± std over trials; ``reference(env, arm)`` gives an optional dashed level."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rllib_moeguide.tune.styles import row_style

    envs = [env for env in envs if env in curves and len(curves[env])]
    if not envs:
        return
    fig, axes = plt.subplots(1, len(envs), figsize=(panel_width * len(envs), 3.4), squeeze=False)
    grid = np.arange(2_000, budget + 1, 2_000)
    for ax, env in zip(axes[0], envs):
        episodes = curves[env]
        for i, arm in enumerate(arms):
            arm_eps = episodes[episodes["method"] == arm]
            if arm_eps.empty:
                continue
            values = rolling_on_grid(arm_eps, column, grid)
            with warnings.catch_warnings():  # grid points before any trial's first episode: NaN, said once here
                warnings.simplefilter("ignore", RuntimeWarning)
                mean, std = np.nanmean(values, axis=0), np.nanstd(values, axis=0)
            color, linestyle = row_style(i)
            ax.plot(grid, mean, color=color, linestyle=linestyle, label=f"{arm} (n={len(values)})")
            ax.fill_between(grid, mean - std, mean + std, color=color, alpha=0.2)
            level = reference(env, arm) if reference else None
            if level is not None:
                ax.axhline(level, color=color, linestyle="--", linewidth=0.8)
        ax.set_title(env.split("/")[-1])
        ax.set_xlabel("env steps")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel(ylabel, fontsize=8)
    labels = {}  # every arm once, from whichever panel drew it (an arm may be run in some envs only)
    for ax in axes[0]:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            labels.setdefault(label.split(" (n=")[0], handle)
    axes[0][0].legend(list(labels.values()), list(labels), fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
